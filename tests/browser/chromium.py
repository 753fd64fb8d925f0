"""Debian's Chromium as the browser tests and benchmarks/page_perf.py start it (never a downloaded browser)."""

from __future__ import annotations

import os

CHROMIUM = os.environ.get("OMR_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--use-angle=swiftshader",  # software WebGL
    "--enable-unsafe-swiftshader",
]
