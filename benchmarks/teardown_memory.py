"""Memory of deleted sessions: the server's RSS growth over create/step/delete cycles (issue 19 item 4).

Starts ``omr-dashboard`` in a subprocess (``--root``: the checkout whose server runs, to compare two versions),
then ``--cycles`` times creates a session of preset ``fig8_figure_eight`` (four lanes by cloning, horizon
``--horizon`` s), steps it to its end and deletes it. Prints the RSS after a warm-up cycle, after every tenth
cycle and at the end, and the growth per cycle. A session that is freed by reference counting on delete gives
back its recorder at once; one held by a reference cycle waits for a full garbage collection.

    python benchmarks/teardown_memory.py [--cycles 50] [--horizon 60] [--root PATH]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import httpx
from _harness import ROOT, ServerProcess


def cycle(http: httpx.Client, horizon: float) -> None:
    """One session: created, four lanes, stepped to its horizon, deleted."""
    config = http.get("/api/presets/fig8_figure_eight").json()["config"]
    config["scenario"]["horizon"] = horizon
    sid = http.post("/api/sessions", json={"config": config}).raise_for_status().json()["id"]
    for _ in range(4 - len(config["lanes"])):
        http.post(f"/api/sessions/{sid}/lanes", json={"clone": 0}).raise_for_status()
    steps = round(horizon / config["scenario"]["dt"])
    for _ in range(0, steps, 100_000):
        http.post(f"/api/sessions/{sid}/transport", json={"command": "step", "n": 100_000}).raise_for_status()
    http.delete(f"/api/sessions/{sid}").raise_for_status()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=50)
    ap.add_argument("--horizon", type=float, default=60.0)
    ap.add_argument("--root", type=Path, default=ROOT, help="checkout whose server runs")
    args = ap.parse_args()
    server = ServerProcess(args.root)
    try:
        server.wait_ready()
        with httpx.Client(base_url=server.base, timeout=120) as http:
            cycle(http, args.horizon)  # warm-up: imports, first viser server, allocator arenas
            start = server.rss_mb()
            print(f"root {args.root}: RSS after the warm-up cycle {start:.0f} MiB")
            for k in range(1, args.cycles + 1):
                cycle(http, args.horizon)
                if k % 10 == 0 or k == args.cycles:
                    print(f"  after {k:3d} cycles: RSS {server.rss_mb():.0f} MiB (+{server.rss_mb() - start:.0f})")
        grown = server.rss_mb() - start
        print(f"growth over {args.cycles} cycles: {grown:.0f} MiB ({grown / args.cycles:.2f} MiB per cycle)")
    finally:
        server.stop()


if __name__ == "__main__":
    main()
