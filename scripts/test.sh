#!/usr/bin/env bash
# The whole test suite on a fresh machine: Python packages, the page's npm packages, Debian's Chromium, then
# the JS unit tests (node --test) and pytest (core, server, browser).
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null 2>&1; then
  echo "installing Debian's chromium for the browser tests"
  if [ "$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq chromium; else sudo apt-get update -qq && sudo apt-get install -y -qq chromium; fi
fi
python -m pip install -q -e ".[dev]"
(cd web && npm ci --no-audit --no-fund --loglevel=error && npm test)
python -m pytest "$@"
