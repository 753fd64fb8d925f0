"""The first start with an empty numba cache: what compiling the kernels costs before the first steps run.

Each repeat is a fresh interpreter whose ``NUMBA_CACHE_DIR`` is a new empty folder, so nothing loads from a
previous compile. In it: the first ``Simulation(get_preset("fig8_figure_eight")).advance(1000)`` (two
lanes: the page's first play), then the first one-lane run (a tuning point, a one-lane preset), then every
preset with all its lanes and with its first lane alone, recorded and not, a few hundred steps each; it prints
how many compiled signatures ``margin.advance_checked`` and ``_kernel.advance_lane`` then hold (one each when
every call has the same argument types and layouts). Times are the process's CPU time (on a shared machine
wall time mostly measures the other users) and wall time; the medians over the repeats are printed.

With ``--reference DIR`` (a folder holding another version's ``omr_core``, e.g. from
``git archive <rev> omr_core | tar -x -C DIR``), each repeat runs that version first and this one second, so a
loaded machine slows both alike; the medians of both and their ratios are printed.

    python benchmarks/cold_start.py [--repeats 3] [--reference DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = """
import json, time
import omr_core
from omr_core import _kernel, margin
from omr_core.engine import Simulation
from omr_core.scenarios import PRESETS, get_preset

def timed(fn):
    c, w = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c, time.perf_counter() - w

cfg = get_preset("fig8_figure_eight")
first = timed(lambda: Simulation(cfg).advance(1000))
one_lane = timed(lambda: Simulation(cfg.model_copy(update={"lanes": cfg.lanes[:1]})).advance(1000))
for name in PRESETS:
    p = get_preset(name)
    for lanes in (p.lanes, p.lanes[:1]):
        for record in (True, False):
            Simulation(p.model_copy(update={"lanes": lanes}), record=record).advance(300)
print(json.dumps({
    "first_cpu": first[0], "first_wall": first[1], "one_lane_cpu": one_lane[0], "one_lane_wall": one_lane[1],
    "checked": len(margin.advance_checked.signatures), "lane": len(_kernel.advance_lane.signatures),
    "package": omr_core.__file__,
}))
"""


def cold_run(tree: str) -> dict[str, float | str]:
    """One fresh interpreter with an empty numba cache, importing ``omr_core`` from ``tree``; its figures."""
    with tempfile.TemporaryDirectory(prefix="omr-numba-cold-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": tree}
        cmd = [sys.executable, "-c", CHILD]
        out = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def report(label: str, runs: list[dict[str, float | str]]) -> dict[str, float]:
    """Print the medians of a version's runs; return them."""
    med = {key: statistics.median(r[key] for r in runs) for key in runs[0] if key != "package"}
    print(f"{label} ({runs[0]['package']}), median of {len(runs)} (empty NUMBA_CACHE_DIR each)")
    print(f"  first fig8_figure_eight advance(1000): {med['first_cpu']:.1f} s CPU, {med['first_wall']:.1f} s wall")
    print(f"  then the first one-lane run:          {med['one_lane_cpu']:.1f} s CPU, {med['one_lane_wall']:.1f} s wall")
    print(f"  compiled signatures after every preset: advance_checked {med['checked']:g}, advance_lane {med['lane']:g}")
    return med


def main() -> None:
    """Run the cold starts (interleaved with the reference's, if given) and print medians and ratios."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--reference", help="folder holding another version's omr_core, run first in each repeat")
    args = ap.parse_args()
    trees = {"this": str(ROOT)} if not args.reference else {"reference": args.reference, "this": str(ROOT)}
    runs: dict[str, list[dict[str, float | str]]] = {label: [] for label in trees}
    for k in range(args.repeats):
        for label, tree in trees.items():
            runs[label].append(cold_run(tree))
            shown = {key: v if isinstance(v, str) else round(v, 2) for key, v in runs[label][-1].items()}
            print(f"  run {k + 1} {label}: {json.dumps(shown)}")
    med = {label: report(label, r) for label, r in runs.items()}
    if args.reference:
        ref, this = med["reference"], med["this"]
        before, after = ref["first_cpu"] + ref["one_lane_cpu"], this["first_cpu"] + this["one_lane_cpu"]
        paired = sorted(
            (b["first_cpu"] + b["one_lane_cpu"]) / (a["first_cpu"] + a["one_lane_cpu"])
            for a, b in zip(runs["reference"], runs["this"], strict=True)
        )
        print(
            f"compile CPU until both lane counts ran: reference {before:.1f} s, this {after:.1f} s, "
            f"ratio {after / before:.3f} (median of paired ratios {statistics.median(paired):.3f})"
        )


if __name__ == "__main__":
    main()
