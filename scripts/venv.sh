#!/usr/bin/env bash
# Make the virtual environment .venv (or $OMR_VENV) from a lock file, as a new machine would:
#   bash scripts/venv.sh requirements/dev.txt --fresh   # remove .venv first (the test command and CI)
#   bash scripts/venv.sh requirements/runtime.txt       # keep an existing .venv and bring it to the lock's pins
# The package itself is installed editable with --no-deps, so every dependency comes from the lock. With uv on the
# PATH it is used (fast, cached); else python's venv and pip, from the same lock to the same pins.
set -euo pipefail
cd "$(dirname "$0")/.."
lock=$1
venv=${OMR_VENV:-.venv}
python=${PYTHON:-python3}
if [ "${2:-}" = --fresh ]; then rm -rf "$venv"; fi
if command -v uv >/dev/null 2>&1; then
  export UV_PYTHON_DOWNLOADS=never  # the machine's Python, never a downloaded one
  [ -x "$venv/bin/python" ] || uv venv -q --python "$python" "$venv"
  uv pip install -q --python "$venv/bin/python" -r "$lock"
  uv pip install -q --python "$venv/bin/python" --no-deps -e .
else
  [ -x "$venv/bin/python" ] || "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install -q -r "$lock"
  "$venv/bin/python" -m pip install -q --no-deps -e .
fi
