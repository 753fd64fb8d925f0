#!/usr/bin/env bash
# Write the lock files from pyproject.toml: requirements/runtime.txt (the package's dependencies) and
# requirements/dev.txt (the dev extras, constrained to the runtime pins, so both install the same runtime).
# Without arguments, pins already in the files are kept and only what pyproject.toml changed is resolved;
# `bash scripts/lock.sh --upgrade` refreshes every pin to the newest release pyproject.toml allows.
set -euo pipefail
cd "$(dirname "$0")/.."
lock() { uv pip compile pyproject.toml --python-version 3.11 --quiet --custom-compile-command "bash scripts/lock.sh" "$@"; }
lock -o requirements/runtime.txt "$@"
lock --extra dev -c requirements/runtime.txt -o requirements/dev.txt "$@"
