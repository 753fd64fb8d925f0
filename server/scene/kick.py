"""Kick by click-and-drag in the 3D view (issue 13): a drag from a robot gives the kick's size and direction.

A left-button drag on a lane's chassis or tyre (viser's scene-node drag, :meth:`SessionScene.set_lanes`)
ends where the pointer is released; the vector from the grab point on the robot to that point, on the
ground plane (its z dropped: viser moves the pointer on a camera-aligned plane, so an oblique view
foreshortens the drag), is the direction of the body impulse p, and its length gives |p| at
``DRAG_IMPULSE`` N·s per metre, clipped to the :class:`~omr_core.disturbances.Kick` model's bound (the same
contract as the ``disturb`` command). A plain drag kicks every lane (the same kick at the same step, the
comparison the Disturb panel's "all lanes" gives); a Shift-drag kicks the dragged lane only.

Only an editor's drag reaches viser: the proxy drops a watcher's interaction messages
(:mod:`server.viser_proxy`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from omr_core.disturbances import Kick

DRAG_IMPULSE = 10.0  # N·s of |p| per metre of drag on the ground
MIN_DRAG = 1e-3  # a drag shorter than this [m] is no kick (a press that barely moved)
LANE_ONLY = "shift"  # the modifier that kicks the dragged lane only


def impulse_bound() -> float:
    """The largest |p| the kick model allows [N·s] (its schema's ``maximum``)."""
    return float(Kick.model_json_schema()["properties"]["impulse"]["maximum"])


def drag_kick(start: Sequence[float], end: Sequence[float]) -> Kick | None:
    """The kick of a drag from ``start`` (the grab point) to ``end`` (world coordinates [m]).

    Parameters
    ----------
    start, end : sequence of float
        World positions (x, y, z) of the grab point on the robot and of the pointer at release.

    Returns
    -------
    Kick or None
        |p| = min(``DRAG_IMPULSE``·|Δ|, bound) with Δ the xy part of end − start, rounded to 0.01 N·s, and
        ∠p = atan2(Δy, Δx) in degrees (0.1°); None for a drag shorter than ``MIN_DRAG``.
    """
    dx, dy = float(end[0]) - float(start[0]), float(end[1]) - float(start[1])
    length = math.hypot(dx, dy)
    if not math.isfinite(length) or length < MIN_DRAG:
        return None
    impulse = min(round(DRAG_IMPULSE * length, 2), impulse_bound())
    return Kick(impulse=impulse, direction=round(math.degrees(math.atan2(dy, dx)), 1))
