# Independent MCAP reader for the recorder tests (tests/tests/record_*.rs): Foxglove's PyPI
# `mcap` library plus its ROS 1 decoder, in a venv under .peers/ (sourced by scripts/test;
# lib.sh provides venv_need). Versions as checked in shared notes/mcap.md §6.
if ! .peers/mcap/bin/python -c 'import mcap, mcap_ros1' 2>/dev/null; then
    echo "scripts/test: installing the MCAP validator venv in .peers/mcap"
    venv_need .peers/mcap mcap==1.6.0 mcap-ros1-support==0.9.0
fi
