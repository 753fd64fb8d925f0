"""Camera views of the 3D scene: pure geometry (no viser types), applied per viser client by the scene.

A view is a look-at point and a camera position. ``fit`` frames a ground-plane bounding box with the camera
south of it, raised by ``ELEVATION``; ``top`` frames the same box from straight above (tilted by a hair, so
the orbit controls keep +z up); ``follow`` keeps a fixed offset from one robot.
"""

from __future__ import annotations

import math

import numpy as np

ELEVATION = math.radians(58.0)  # oblique views: camera elevation above the ground plane
MARGIN = 1.18  # the box fills 1/MARGIN of the view
MIN_HALF = 0.12  # smallest half-extent framed [m] (a lone robot still shows its surroundings)
TOP_TILT = 1e-3  # top-down: horizontal offset per metre of height (look direction not parallel to +z)
FOLLOW_DISTANCE = 1.6  # follow view: camera distance from the robot at display scale 1 [m]
FOLLOW_MIN = 0.45  # nearest follow distance [m] (a small robot still shows the path around it)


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


def fit_view(box: np.ndarray, aspect: float, fov: float, top: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Camera ``(position, look_at)`` that frames ``box`` in a view of ``aspect`` (w/h) and vertical ``fov``.

    The half extents (h_x, h_y), at least ``MIN_HALF``, times ``MARGIN``, must fit the half-angles:
    distance d = max(h_y·s / tan(fov/2), h_x / (aspect·tan(fov/2))), with s = sin(elevation) the
    foreshortening of the ground's y extent seen from the south (s = 1 from above).
    """
    centre = box.mean(axis=0)
    hx, hy = np.maximum((box[1] - box[0]) / 2.0, MIN_HALF) * MARGIN
    t = math.tan(max(fov, 0.1) / 2.0)
    elev = math.pi / 2 if top else ELEVATION
    d = max(hy * math.sin(elev) / t, hx / (max(aspect, 0.2) * t))
    look = np.array([centre[0], centre[1], 0.0])
    if top:
        return look + np.array([0.0, -TOP_TILT * d, d]), look
    return look + d * np.array([0.0, -math.cos(elev), math.sin(elev)]), look


def follow_view(x: float, y: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Camera ``(position, look_at)`` a fixed oblique offset from a robot at (x, y) shown at ``scale``."""
    d = max(FOLLOW_DISTANCE * scale, FOLLOW_MIN)
    look = np.array([x, y, 0.0])
    return look + d * np.array([0.0, -math.cos(ELEVATION), math.sin(ELEVATION)]), look
