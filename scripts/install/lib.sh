# Shared helpers for scripts/install/*.sh (sourced, not run).
# apt_need PKG...: installs the Debian packages that are not installed yet, running
# `apt-get update` at most once per test run.
apt_need() {
    local missing=()
    for p in "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    echo "scripts/test: installing Debian packages: ${missing[*]}"
    local sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    if [ -z "${SEROCS_APT_UPDATED:-}" ]; then
        $sudo apt-get update -q
        export SEROCS_APT_UPDATED=1
    fi
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y --no-install-recommends "${missing[@]}"
}

# venv_need DIR PKG==VER...: a Python venv at DIR with the given PyPI packages.
venv_need() {
    local dir="$1"; shift
    local py="${SEROCS_PYTHON:-python3}"
    [ -x "$dir/bin/python" ] || "$py" -m venv "$dir"
    "$dir/bin/python" -m pip install -q --disable-pip-version-check "$@"
}
