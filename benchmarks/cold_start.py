"""The first start with an empty numba cache: compile CPU before the dashboard's first moving frame (issue 18).

Each repeat uses a new empty ``NUMBA_CACHE_DIR``, so nothing loads from an earlier compile. Three measurements:

- ``dashboard``: the dashboard as ``scripts/dashboard.sh`` starts it (``server.main`` in a subprocess on a free
  loopback port): wait for ``/api/health`` to say ready, create a session with the default preset
  (``fig8_figure_eight``, two lanes), open its websocket, play, and wait for the first frame whose time is past
  0. The server process's CPU time (user + system, from /proc) is read at ready, at the first moving frame and
  when its warm-up says the live margin check is compiled too. That CPU includes the server's imports and
  start-up, so it bounds the compile CPU from above. **Bar: ≤ 15 s CPU before the first moving frame.**
- ``stages``: the server's warm-up stages in a fresh interpreter (``omr_core.warmup.STAGES``: the kernel, then
  the checked loop), each stage's CPU and, per compiled function, the CPU of its compile (numba's
  ``numba:compile`` events; "own" excludes the functions it compiled in turn), then the first 1000 steps of
  the default preset while the checks are deferred.
- ``library``: what a library user pays without the staged warm-up: the first
  ``Simulation(get_preset("fig8_figure_eight")).advance(1000)``, then every preset with all its lanes and its
  first lane alone, recorded and not; the number of compiled signatures of ``margin.advance_checked`` and
  ``_kernel.advance_lane`` (one each when every call has the same argument types and layouts).

Times are CPU (on a shared machine wall time mostly measures the other users) and wall; medians over the
repeats. The load average is printed at the start and the end.

    python benchmarks/cold_start.py [--repeats 3] [--only dashboard,stages,library]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
from _harness import ServerProcess
from websockets.asyncio.client import connect

ROOT = Path(__file__).resolve().parent.parent

LISTENER = """
import time
from numba.core import event

class Tree(event.Listener):
    '''CPU of each compile, inclusive and own (without the compiles it started), by function name.'''
    def __init__(self):
        self.stack, self.incl, self.own = [], {}, {}
    def on_start(self, ev):
        d = (ev.data or {}).get("dispatcher")
        f = getattr(d, "py_func", None)
        name = f"{f.__module__}.{f.__qualname__}" if f else ev.kind
        self.stack.append([name, time.process_time(), 0.0])
    def on_end(self, ev):
        name, t0, inner = self.stack.pop()
        dt = time.process_time() - t0
        self.incl[name] = self.incl.get(name, 0.0) + dt
        self.own[name] = self.own.get(name, 0.0) + dt - inner
        if self.stack:
            self.stack[-1][2] += dt
    def take(self):
        out = {"incl": self.incl, "own": self.own}
        self.incl, self.own = {}, {}
        return out

tree = Tree()
event.register("numba:compile", tree)
"""

STAGES = (
    LISTENER
    + """
import json
c = time.process_time()
from omr_core import engine, warmup
from omr_core.scenarios import get_preset
out = {"import_cpu": time.process_time() - c, "stages": {}}
engine.defer_checks()
for stage in warmup.STAGES:
    c, w = time.process_time(), time.perf_counter()
    stage.run()
    out["stages"][stage.name] = {"cpu": time.process_time() - c, "wall": time.perf_counter() - w, **tree.take()}
    if stage.name == "kernel":
        c = time.process_time()
        sim = engine.Simulation(get_preset("fig8_figure_eight"))
        sim.advance(1000)
        out["first_steps_cpu"] = time.process_time() - c
        out["deferred"] = sum(len(lane.deferred) for lane in sim.lanes)
print(json.dumps(out))
"""
)

LIBRARY = (
    LISTENER
    + """
import json
import omr_core
from omr_core import _kernel, margin
from omr_core.engine import Simulation
from omr_core.scenarios import PRESETS, get_preset
c, w = time.process_time(), time.perf_counter()
Simulation(get_preset("fig8_figure_eight")).advance(1000)
first = time.process_time() - c, time.perf_counter() - w
compiles = tree.take()
for name in PRESETS:
    p = get_preset(name)
    for lanes in (p.lanes, p.lanes[:1]):
        for record in (True, False):
            Simulation(p.model_copy(update={"lanes": lanes}), record=record).advance(300)
print(json.dumps({
    "first_cpu": first[0], "first_wall": first[1], **compiles,
    "checked": len(margin.advance_checked.signatures), "lane": len(_kernel.advance_lane.signatures),
}))
"""
)


def child(code: str) -> dict:
    """A fresh interpreter with an empty numba cache, importing this checkout's ``omr_core``; its JSON line."""
    with tempfile.TemporaryDirectory(prefix="omr-numba-cold-") as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, check=True
        )
    return json.loads(out.stdout.strip().splitlines()[-1])


async def _first_moving_frame(server: ServerProcess) -> tuple[float, float]:
    """Create a default session, play, and wait for a frame past t = 0: (server CPU, wall since start) then."""
    async with httpx.AsyncClient(base_url=server.base, timeout=120) as http:
        sid = (await http.post("/api/sessions", json={})).json()["id"]
        async with connect(f"{server.ws_base}/ws/{sid}", max_size=None) as ws:
            await ws.recv()  # hello
            await http.post(f"/api/sessions/{sid}/transport", json={"command": "play"})
            while True:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 120))
                if msg.get("type") == "frame" and msg.get("t", 0.0) > 0.0:
                    return server.cpu_seconds(), time.perf_counter()


def dashboard(root: Path = ROOT) -> dict[str, float]:
    """The dashboard of checkout ``root`` from a fresh cache to its first moving frame, and on until the margin
    check is compiled (a server without a staged warm-up compiled it before it was ready)."""
    with tempfile.TemporaryDirectory(prefix="omr-numba-cold-") as cache:
        t0 = time.perf_counter()
        server = ServerProcess(root, NUMBA_CACHE_DIR=cache)
        try:
            server.wait_ready(timeout=1800)  # a first compile on a machine under heavy load
            ready_cpu, ready_wall = server.cpu_seconds(), time.perf_counter() - t0
            frame_cpu, frame_at = asyncio.run(_first_moving_frame(server))
            while httpx.get(f"{server.base}/api/health", timeout=5).json().get("warmup", {}).get("stage") not in (
                "done",
                None,
            ):
                time.sleep(0.2)
            return {
                "ready_cpu": ready_cpu, "ready_wall": ready_wall, "frame_cpu": frame_cpu, "frame_wall": frame_at - t0,
                "all_cpu": server.cpu_seconds(), "all_wall": time.perf_counter() - t0,
            }  # fmt: skip
        finally:
            server.stop()


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def _breakdown(runs: list[dict], top: int = 12) -> None:
    """Per function: median inclusive and own compile CPU over the runs, the largest own first."""
    names = {n for r in runs for n in r["own"]}
    rows = [(statistics.median(r["own"].get(n, 0.0) for r in runs), n) for n in names]
    for own, name in sorted(rows, reverse=True)[:top]:
        incl = statistics.median(r["incl"].get(name, 0.0) for r in runs)
        print(f"      {own:6.2f} s own  {incl:6.2f} s incl  {name}")
    rest = sum(o for o, _ in sorted(rows, reverse=True)[top:])
    print(f"      {rest:6.2f} s own in the {max(0, len(rows) - top)} other compiled functions")


def main() -> None:
    """Run the measurements ``--repeats`` times each (alternating) and print medians and the breakdowns."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", default="dashboard,stages,library", help="comma-separated: dashboard, stages, library")
    ap.add_argument(
        "--reference",
        type=Path,
        help="another checkout (e.g. `git archive <rev> | tar -x -C DIR`, with web/node_modules): its dashboard "
        "is measured the same way before this one's in each repeat",
    )
    args = ap.parse_args()
    only = set(args.only.split(","))
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start")
    runs: dict[str, list[dict]] = {"reference": [], "dashboard": [], "stages": [], "library": []}
    for k in range(args.repeats):
        if "dashboard" in only and args.reference:
            runs["reference"].append(dashboard(args.reference.resolve()))
        if "dashboard" in only:
            runs["dashboard"].append(dashboard())
        if "stages" in only:
            runs["stages"].append(child(STAGES))
        if "library" in only:
            runs["library"].append(child(LIBRARY))
        print(f"  repeat {k + 1} done, load average {os.getloadavg()[0]:.2f}")
    n = args.repeats
    for label in ("reference", "dashboard"):
        if not runs[label]:
            continue
        d = runs[label]
        each = ", ".join(f"{r['frame_cpu']:.1f}" for r in d)
        tree = args.reference if label == "reference" else ROOT
        print(f"dashboard of {tree} (empty NUMBA_CACHE_DIR), median of {n}; server process CPU (user + system):")
        print(f"  ready:               {_median(d, 'ready_cpu'):5.1f} s CPU, {_median(d, 'ready_wall'):5.1f} s wall")
        print(
            f"  first moving frame:  {_median(d, 'frame_cpu'):5.1f} s CPU, {_median(d, 'frame_wall'):5.1f} s wall "
            f"(bar ≤ 15 s CPU; runs {each})"
        )
        print(f"  margin check ready:  {_median(d, 'all_cpu'):5.1f} s CPU, {_median(d, 'all_wall'):5.1f} s wall")
    if runs["stages"]:
        s = runs["stages"]
        print(f"warm-up stages in a fresh interpreter, median of {n} (import {_median(s, 'import_cpu'):.1f} s CPU):")
        for name in s[0]["stages"]:
            stage = [r["stages"][name] for r in s]
            print(f"  stage {name}: {_median(stage, 'cpu'):.1f} s CPU, {_median(stage, 'wall'):.1f} s wall; compiles:")
            _breakdown(stage)
            if name == "kernel":
                print(
                    f"  then fig8_figure_eight advance(1000), checks deferred: {_median(s, 'first_steps_cpu'):.2f} s "
                    f"CPU ({s[0]['deferred']} checks deferred)"
                )
    if runs["library"]:
        lib = runs["library"]
        print(f"library (no staged warm-up), median of {n}:")
        print(
            f"  first fig8_figure_eight advance(1000): {_median(lib, 'first_cpu'):.1f} s CPU, "
            f"{_median(lib, 'first_wall'):.1f} s wall; compiles:"
        )
        _breakdown(lib)
        print(
            f"  compiled signatures after every preset: advance_checked {_median(lib, 'checked'):g}, "
            f"advance_lane {_median(lib, 'lane'):g}"
        )
    print(f"load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
