"""The server's warm-up in two stages, with a progress report read from numba's own compile events (issue 18).

1. ``kernel``: what a run's first steps need, the plain kernel with its live checks deferred
   (:func:`~omr_core.engine.warm_kernel`). The dashboard is ready when this stage ends.
2. ``checks``: the kernel with the live margin check between its segments
   (:func:`~omr_core.engine.warm_checks`); runs compute the checks they deferred once it is compiled.

Progress is measured, not assumed: a stage's work is the package's compiled functions it reaches (its entry
points and, through their code, every compiled function they call, found by reading each function's global
names), weighted by their source lines; a function counts as done when numba's ``numba:compile`` event for it
ends (a function loaded from the cache sends none, and its stage then ends within a second). The time left is
the elapsed time scaled by the lines still to compile: an estimate, said as such.
"""

from __future__ import annotations

import inspect
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

from numba.core import event
from numba.core.registry import CPUDispatcher

from . import _kernel, engine, margin


def reachable(entries: list[CPUDispatcher]) -> dict[CPUDispatcher, int]:
    """The package's compiled functions that ``entries`` call, directly or not, with their source lines.

    The entries are included. A compiled function can only call what its code names: a global of its module
    (``sofnn_output``) or an attribute of a module global (``K.advance_lane``).
    """
    out: dict[CPUDispatcher, int] = {}
    todo = list(entries)
    while todo:
        d = todo.pop()
        if d in out:
            continue
        out[d] = len(inspect.getsourcelines(d.py_func)[0])
        names = d.py_func.__code__.co_names
        for name in names:
            g = d.py_func.__globals__.get(name)
            if isinstance(g, CPUDispatcher):
                todo.append(g)
            elif isinstance(g, ModuleType):
                todo.extend(a for n in names if isinstance(a := getattr(g, n, None), CPUDispatcher))
    return {d: n for d, n in out.items() if d.py_func.__module__.startswith(__package__)}


@dataclass
class Stage:
    """One warm-up stage: its name, what it waits for (a sentence for the page), how to run it, its work."""

    name: str
    what: str
    run: Callable[[], None]
    work: dict[CPUDispatcher, int]


_KERNEL = reachable([_kernel.advance_lane, margin.check_due, margin.segment])
STAGES = (
    Stage(
        "kernel", "compiling the simulation kernel (the closed-loop step of every lane)", engine.warm_kernel, _KERNEL
    ),
    Stage(
        "checks",
        "compiling the live stability-margin check (runs play meanwhile; their checks follow when it is ready)",
        engine.warm_checks,
        {
            d: n
            for d, n in reachable([margin.advance_checked, margin.jacobian_terms, margin.envelope_numbers]).items()
            if d not in _KERNEL
        },
    ),
)


@dataclass
class Warmup(event.Listener):
    """Runs the stages in order (:meth:`run`) and reports how far they are (:meth:`status`), thread-safely."""

    stage: int = -1
    started: float = 0.0
    cpu: float = 0.0
    done: set[CPUDispatcher] = field(default_factory=set)
    failed: str = ""
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def run(self, on_ready: Callable[[], None]) -> None:
        """Defer the runs' checks, run the stages, call ``on_ready`` after the first (the dashboard can play)."""
        engine.defer_checks()
        event.register("numba:compile", self)
        try:
            for i, stage in enumerate(STAGES):
                with self._lock:
                    self.stage, self.started, self.cpu = i, time.perf_counter(), time.process_time()
                try:
                    stage.run()
                except Exception as e:  # the next compile happens in the first run that needs it
                    self.failed = f"{stage.name}: {e}"
                if i == 0:
                    on_ready()
            with self._lock:
                self.stage = len(STAGES)
        finally:
            event.unregister("numba:compile", self)

    def on_start(self, ev: event.Event) -> None:  # noqa: D102 - numba's listener interface
        pass

    def on_end(self, ev: event.Event) -> None:
        """A compile ended: count its function as done (numba sends this in the compiling thread)."""
        d = (ev.data or {}).get("dispatcher")
        if d is not None:
            with self._lock:
                self.done.add(d)

    def status(self) -> dict[str, Any]:
        """Where the warm-up is: ``stage``, ``what``, functions and source lines done of the stage's, seconds.

        ``remaining_s`` is the elapsed time scaled by the source lines still to compile (None before any).
        """
        with self._lock:
            if self.stage < 0 or self.stage >= len(STAGES):
                return {"stage": "done" if self.stage >= 0 else "not started", "failed": self.failed or None}
            s = STAGES[self.stage]
            done = [n for d, n in s.work.items() if d in self.done]
            lines, total = sum(done), sum(s.work.values())
            elapsed = time.perf_counter() - self.started
            return {
                "stage": s.name,
                "what": s.what,
                "step": self.stage + 1,
                "steps": len(STAGES),
                "functions_done": len(done),
                "functions": len(s.work),
                "fraction": lines / total,
                "elapsed_s": round(elapsed, 1),
                "cpu_s": round(time.process_time() - self.cpu, 1),
                "remaining_s": round(elapsed * (total - lines) / lines, 1) if lines else None,
                "failed": self.failed or None,
            }
