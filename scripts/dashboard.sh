#!/usr/bin/env bash
# Install everything and open the dashboard with the default preset at http://127.0.0.1:8000
set -euo pipefail
cd "$(dirname "$0")/.."
python -m pip install -q -e .
(cd web && npm ci --no-audit --no-fund --loglevel=error)
exec omr-dashboard "$@"
