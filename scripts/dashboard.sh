#!/usr/bin/env bash
# Install the package from the runtime lock (requirements/runtime.txt) into .venv and the page's npm packages, then
# open the dashboard with the default preset at http://127.0.0.1:8000 (arguments go to omr-dashboard).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/venv.sh requirements/runtime.txt
(cd web && npm ci --no-audit --no-fund --loglevel=error)
exec "${OMR_VENV:-.venv}/bin/python" -m server.main "$@"
