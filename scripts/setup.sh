#!/usr/bin/env bash
# Create the virtual environment and install tracopt with its test dependencies.
# Usage: scripts/setup.sh [python] [venv-dir]
set -euo pipefail
PYTHON=${1:-python3}
VENV=${2:-.venv}
cd "$(dirname "$0")/.."

if ! command -v cc >/dev/null 2>&1 && ! command -v gcc >/dev/null 2>&1; then
    # tracopt compiles its model to C for speed; it still works without a compiler
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        apt-get update -qq && apt-get install -y -qq gcc libc6-dev >/dev/null
    else
        echo "setup: no C compiler found; tracopt will run uncompiled (slower)" >&2
    fi
fi

if [ ! -x /usr/bin/chromium ] && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    # headless Chromium for tests/test_report_browser.py (skipped where it is missing)
    echo "setup: installing chromium for the report's browser test" >&2
    if ! { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -qq chromium chromium-driver; } >/dev/null 2>&1; then
        echo "setup: warning: could not install chromium; the browser test will be skipped" >&2
    fi
fi

"$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e '.[test,distributed]'  # distributed: the Dask tests (optional for users)
echo "setup: tracopt installed in $VENV"
