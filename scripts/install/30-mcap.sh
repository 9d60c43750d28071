# MCAP recording (bridge::record, tests/tests/record_*.rs).
# * The mcap crate's lz4 chunk compression compiles vendored C (lz4-sys via the cc crate):
#   a C compiler must exist at build time.
# * The independent MCAP reader of the tests: Foxglove's PyPI `mcap` library with its ROS 1
#   decoder, in a venv under .peers/ (versions as checked in shared notes mcap.md §6).
# Sourced by scripts/test after lib.sh (apt_need, venv_need).
command -v cc >/dev/null 2>&1 || apt_need gcc libc6-dev
if ! .peers/mcap/bin/python -c 'import mcap, mcap_ros1, lz4, zstandard' 2>/dev/null; then
    echo "scripts/test: installing the MCAP validator venv in .peers/mcap"
    venv_need .peers/mcap mcap==1.6.0 mcap-ros1-support==0.9.0
fi
