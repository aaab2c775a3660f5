#!/usr/bin/env bash
# Set up .venv/ inside the checkout from nothing: find a Python 3.12, create the venv, install the project.
# Idempotent: a stamp file skips the install while pyproject.toml is unchanged.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=.venv
STAMP="$VENV/.installed-stamp"

python_ok() {  # prints the interpreter's version if it is a working CPython 3.12
    "$1" -c 'import sys, venv; assert sys.version_info[:2] == (3, 12); print(sys.version.split()[0])' 2>/dev/null
}

find_python() {
    local cand
    if [[ -n "${RX200_PYTHON:-}" ]]; then
        if python_ok "$RX200_PYTHON" >/dev/null; then echo "$RX200_PYTHON"; return 0; fi
        echo "setup: RX200_PYTHON=$RX200_PYTHON is not a working Python 3.12" >&2; return 1
    fi
    # PATH first (a pyenv shim that cannot run 3.12 fails python_ok and is skipped) ...
    for cand in python3.12 python3 python; do
        if command -v "$cand" >/dev/null && python_ok "$(command -v "$cand")" >/dev/null; then
            command -v "$cand"; return 0
        fi
    done
    # ... then pyenv's installed versions, newest 3.12.x first.
    local root="${PYENV_ROOT:-}"
    if [[ -z "$root" ]] && command -v pyenv >/dev/null; then root="$(pyenv root)"; fi
    [[ -z "$root" ]] && root="$HOME/.pyenv"
    if [[ -d "$root/versions" ]]; then
        for cand in $(ls -d "$root"/versions/3.12* 2>/dev/null | sort -V -r); do
            if python_ok "$cand/bin/python3.12" >/dev/null; then echo "$cand/bin/python3.12"; return 0; fi
        done
    fi
    return 1
}

if [[ -x "$VENV/bin/python" ]] && ! python_ok "$VENV/bin/python" >/dev/null; then
    echo "setup: $VENV is not a Python 3.12 venv; recreating it" >&2
    rm -rf "$VENV"
fi

if [[ ! -x "$VENV/bin/python" ]]; then
    if ! PY="$(find_python)"; then
        cat >&2 <<'MSG'
setup: no Python 3.12 found (lerobot 0.6 needs exactly 3.12).
       Looked on PATH (python3.12, python3, python) and in pyenv's versions ($(pyenv root)/versions/3.12*).
       Install one (e.g. `pyenv install 3.12`) or point RX200_PYTHON at a python3.12 binary.
MSG
        exit 1
    fi
    echo "setup: creating $VENV with $PY ($(python_ok "$PY"))"
    "$PY" -m venv "$VENV"
fi

# pyrealsense2 (the L515, through LeRobot) loads libusb-1.0, a system library: without it every stock lerobot-*
# command fails at import (LeRobot imports pyrealsense2 whenever it is installed). Root with apt-get installs it
# (Debian's libusb-1.0-0); anyone else is told how.
realsense_libraries() {
    local err
    if err="$("$VENV/bin/python" -c 'import pyrealsense2' 2>&1)"; then return 0; fi
    if [[ "$err" != *libusb* ]]; then return 0; fi  # not installed, or another fault: the camera's own error says
    if [[ "$(id -u)" == 0 ]] && command -v apt-get >/dev/null; then
        echo "setup: installing libusb-1.0-0 (pyrealsense2 needs it)"
        if DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null 2>&1 || {
            DEBIAN_FRONTEND=noninteractive apt-get update -qq >/dev/null 2>&1 &&
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0 >/dev/null 2>&1; }; then
            return 0
        fi
    fi
    echo "setup: warning: pyrealsense2 cannot load libusb-1.0 (${err##*ImportError: }); stock lerobot-* commands" \
         "will fail until it is installed: sudo apt-get install libusb-1.0-0" >&2
}

WANT="$(cat pyproject.toml scripts/setup.sh plugins/*/pyproject.toml | sha256sum | cut -d' ' -f1)"
if [[ -f "$STAMP" && "$(cat "$STAMP")" == "$WANT" ]]; then
    realsense_libraries
    exit 0
fi
echo "setup: installing rx200-learn and its dependencies into $VENV (first time: a few minutes, torch is large)"
"$VENV/bin/python" -m pip install --quiet --upgrade pip
"$VENV/bin/python" -m pip install --quiet --progress-bar off -e ".[dev]"
# The LeRobot plugin stubs (plugins/README.md): lerobot-* tools find --robot.type=rx200_follower,
# --teleop.type=rx200_leader and --env.type=rx200 by these distributions' names.
"$VENV/bin/python" -m pip install --quiet --progress-bar off --no-deps \
    -e plugins/lerobot_robot_rx200 -e plugins/lerobot_teleoperator_rx200 -e plugins/lerobot_env_rx200
realsense_libraries
echo "$WANT" > "$STAMP"
echo "setup: done"
