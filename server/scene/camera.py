"""Camera views of the 3D scene: pure geometry (no viser types), applied per viser client by the scene.

A view is a look-at point and a camera position. ``fit`` frames a ground-plane bounding box with the camera
south of it, raised by ``ELEVATION``, as close as the perspective projection of its corners allows; ``top``
frames the same box from straight above (tilted by a hair, so the orbit controls keep +z up); ``follow``
keeps a fixed offset from one robot.
"""

from __future__ import annotations

import math

import numpy as np

ELEVATION = math.radians(58.0)  # oblique views: camera elevation above the ground plane
MARGIN = 1.1  # the box fills 1/MARGIN of the view (a thin reference beside a far start still gets half the view)
MIN_HALF = 0.12  # smallest half-extent framed [m] (a lone robot still shows its surroundings)
TOP_TILT = 1e-3  # top-down: horizontal offset per metre of height (look direction not parallel to +z)
FOLLOW_DISTANCE = 1.6  # follow view: camera distance from the robot at display scale 1 [m]
FOLLOW_MIN = 0.2  # nearest follow distance [m] (a small robot still shows the path around it)


def bounds(*clouds: np.ndarray) -> np.ndarray | None:
    """Ground-plane box ``[[x0, y0], [x1, y1]]`` of the finite points of ``clouds`` (each (n, 2)), or None."""
    pts = [np.asarray(c, dtype=np.float64).reshape(-1, 2) for c in clouds if len(c)]
    if not pts:
        return None
    allp = np.vstack(pts)
    allp = allp[np.all(np.isfinite(allp), axis=1)]
    if not len(allp):
        return None
    return np.array([allp.min(axis=0), allp.max(axis=0)])


def _spread(pos: np.ndarray, look: np.ndarray, pts: np.ndarray, aspect: float, t: float) -> float:
    """Largest normalised image coordinate of ``pts`` (1 = the image edge) for a pinhole camera, +z up."""
    fwd = (look - pos) / np.linalg.norm(look - pos)
    right = np.cross(fwd, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    d = pts - pos
    depth = d @ fwd
    return float(np.max(np.maximum(np.abs(d @ right) / (depth * t * aspect), np.abs(d @ up) / (depth * t))))


def fit_view(
    box: np.ndarray, aspect: float, fov: float, top: bool = False, height: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Camera ``(position, look_at)`` that frames ``box`` in a view of ``aspect`` (w/h) and vertical ``fov``.

    The camera looks at the box centre from the south at ``ELEVATION`` (from above if ``top``); its
    distance is found by bisection so that the corners of the box (half extents at least ``MIN_HALF``),
    on the ground and raised by ``height`` (what stands on it: the robots), reach 1/``MARGIN`` of the
    image's half size on the tighter axis (the projection grows monotonically as the camera comes closer).
    """
    centre = box.mean(axis=0)
    half = np.maximum((box[1] - box[0]) / 2.0, MIN_HALF)
    corners = np.array(
        [
            [centre[0] + sx * half[0], centre[1] + sy * half[1], z]
            for sx in (-1, 1)
            for sy in (-1, 1)
            for z in (0.0, height)
        ]
    )
    t, aspect = math.tan(max(fov, 0.1) / 2.0), max(aspect, 0.2)
    look = np.array([centre[0], centre[1], 0.0])
    direction = np.array([0.0, -TOP_TILT, 1.0]) if top else np.array([0.0, -math.cos(ELEVATION), math.sin(ELEVATION)])
    direction /= np.linalg.norm(direction)
    near, far = 1e-3, 10.0 * float(np.max(half)) / t + 1.0
    for _ in range(60):
        mid = (near + far) / 2
        if _spread(look + mid * direction, look, corners, aspect, t) > 1.0 / MARGIN:
            near = mid
        else:
            far = mid
    return look + far * direction, look


def follow_view(x: float, y: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Camera ``(position, look_at)`` a fixed oblique offset from a robot at (x, y) shown at ``scale``."""
    d = max(FOLLOW_DISTANCE * scale, FOLLOW_MIN)
    look = np.array([x, y, 0.0])
    return look + d * np.array([0.0, -math.cos(ELEVATION), math.sin(ELEVATION)]), look
