"""The browser tests beside a CPU hog: do they still pass with the machine's cores busy?

Starts ``--hogs`` busy-loop processes (default: one per core), each ending by itself after ``--max-seconds``, runs
``pytest tests/browser`` (extra arguments after ``--`` go to pytest, e.g. ``-- -k preset -n 2``) with this Python,
stops the hogs, and prints the pytest summary, the wall time and the load average before and after.

    python benchmarks/browser_under_load.py                  # the whole browser suite, two hogs on two cores
    python benchmarks/browser_under_load.py --hogs 4 -- -k "preset or scene_view"
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HOG = "import sys, time\nend = time.monotonic() + float(sys.argv[1])\nwhile time.monotonic() < end:\n    pass\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hogs", type=int, default=os.cpu_count() or 2, help="busy-loop processes (default: cores)")
    ap.add_argument("--max-seconds", type=float, default=3600.0, help="each hog stops by itself after this")
    ap.add_argument("pytest_args", nargs="*", help="after --: arguments for pytest")
    args = ap.parse_args(argv)
    if not 0 <= args.hogs <= 64 or not 0 < args.max_seconds <= 4 * 3600:
        ap.error("--hogs is 0..64 and --max-seconds in (0, 14400]")

    load_before = os.getloadavg()
    hogs = [subprocess.Popen([sys.executable, "-c", HOG, str(args.max_seconds)]) for _ in range(args.hogs)]
    t0 = time.monotonic()
    try:
        cmd = [sys.executable, "-m", "pytest", "tests/browser", "-q", "-p", "no:cacheprovider", *args.pytest_args]
        run = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
        load_during = os.getloadavg()
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    wall = time.monotonic() - t0

    summary = [line for line in run.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    print(f"browser tests beside {args.hogs} busy-loop process(es) on {os.cpu_count()} cores: {' '.join(cmd[1:])}")
    print(f"load average before {load_before[0]:.1f}, at the end {load_during[0]:.1f} (1 min), wall {wall:.0f} s")
    print(*summary, sep="\n")
    print(run.stdout.strip().splitlines()[-1] if run.stdout.strip() else run.stderr[-2000:])
    return run.returncode


if __name__ == "__main__":
    raise SystemExit(main())
