"""Callbacks that do not keep their object alive: how an owner hands its methods to what it owns."""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any


def weak_callback(method: Callable[..., Any]) -> Callable[..., None]:
    """A call of the bound ``method`` that does not keep its object alive (a no-op once the object is freed).

    A session hands its methods to the objects it owns (its hub, its scene); held strongly they would make
    reference cycles, and a deleted session would stay in memory until a full garbage collection.
    """
    ref = weakref.WeakMethod(method)

    def call(*args: Any) -> None:
        bound = ref()
        if bound is not None:
            bound(*args)

    return call
