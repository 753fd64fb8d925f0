#!/usr/bin/env bash
# The whole test suite as a new machine runs it: Debian's Chromium, a fresh .venv from the dev lock
# (requirements/dev.txt), the page's npm packages and the JS unit tests (node --test), then pytest (core, server,
# browser) with that venv's Python over two workers (pytest-xdist; arguments go to pytest, e.g. `-n 0` or a path).
# --dist loadscope keeps a module's tests on one worker, so a module's fixtures (a live server, a Dask cluster, a
# cached simulation) are made once, not once per worker.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null 2>&1; then
  echo "installing Debian's chromium for the browser tests"
  if [ "$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq chromium; else sudo apt-get update -qq && sudo apt-get install -y -qq chromium; fi
fi
# HAProxy for tests/server/test_haproxy.py (docs/deploy.md): tried, never fatal; without it that test skips, saying so.
if ! command -v haproxy >/dev/null 2>&1 && ! [ -x /usr/sbin/haproxy ]; then
  echo "installing Debian's haproxy for the proxy test"
  sudo_=""; [ "$(id -u)" = 0 ] || sudo_=sudo
  ($sudo_ apt-get update -qq && $sudo_ apt-get install -y -qq haproxy) || echo "haproxy not installed: tests/server/test_haproxy.py will skip"
fi
bash scripts/venv.sh requirements/dev.txt --fresh
venv=${OMR_VENV:-.venv}
case $venv in /*) ;; *) venv=$PWD/$venv ;; esac
export PATH="$venv/bin:$PATH"  # `python` is the venv's from here on (npm test's fixtures are written with it)
(cd web && npm ci --no-audit --no-fund --loglevel=error && npm test)
if [ $# -gt 0 ]; then exec python -m pytest -n 2 --dist loadscope "$@"; fi
# Two runs: the browser tests' session-long Playwright loop is the running event loop of every test after them in
# the same worker (asyncio.run() then fails in tests/server), so the browser tests run on their own. Each run
# lists its 15 slowest tests (where the suite's time goes; README "Set up").
status=0
python -m pytest -n 2 --dist loadscope --durations=15 tests/core tests/server || status=$?
python -m pytest -n 2 --dist loadscope --durations=15 tests/browser || status=$?
exit $status
