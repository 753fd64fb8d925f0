"""The step loop's helpers are compiled without reference counting, whoever compiles them first (issue 18).

numba compiles a jitted callee once per signature and reuses that compilation for every caller. A helper that
inherits ``_nrt=False`` from the kernel therefore runs with reference counting if the engine, the margin loop
or a test compiled it first (and the cache keeps that version): measured with ``NUMBA_DEBUG_NRT=1`` on a fresh
cache, 10.7 atomic increments and decrements per step of an SMC lane when ``engine.warm()`` ran before the
kernel's first call, and none once every helper states the option itself (docs/internals.md §1).
"""

from __future__ import annotations

from numba.core.registry import CPUDispatcher

from omr_core import _kernel as K


def jitted_callees(root: CPUDispatcher) -> dict[str, CPUDispatcher]:
    """Every jitted function ``root`` calls by a global name, directly or through others (not ``root``)."""
    found: dict[str, CPUDispatcher] = {}
    todo = [root]
    while todo:
        d = todo.pop()
        names = d.py_func.__code__.co_names
        for callee in (d.py_func.__globals__.get(n) for n in names):
            if isinstance(callee, CPUDispatcher) and callee is not root:
                key = f"{callee.py_func.__module__}.{callee.__name__}"
                if key not in found:
                    found[key] = callee
                    todo.append(callee)
    return found


def test_walk_finds_the_paper_modules() -> None:
    names = set(jitted_callees(K.advance_lane))
    assert {"omr_core.fuzzy.sofnn_output", "omr_core.control.smc_torque", "omr_core.trajectories.reference"} <= names
    assert {"omr_core.fuzzy.membership", "omr_core.trajectories._rounded_square"} <= names  # callees of callees


def test_every_helper_of_the_step_loop_states_nrt_false() -> None:
    counted = sorted(name for name, d in jitted_callees(K.advance_lane).items() if d.targetoptions.get("_nrt", True))
    assert not counted, f"compiled with reference counting when something else compiles them first: {counted}"
