"""The paper's figures as measurable checks (method.md §13): T1-T5 on tracking, P1-P4 on the preview.

Each function measures one quantity on a finished :class:`~omr_core.engine.Simulation`; the thresholds live
with the callers (the test suite and ``omr-sim checks``). P-checks measure against the original trajectory Pd
and need full-rate samples over [0, 3 s].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from . import trajectories
from .kinematics import jacobian_pinv
from .scenarios import trajectory_array

if TYPE_CHECKING:
    from .engine import Simulation


def wheel_columns(cols: dict[str, np.ndarray], lane: int, name: str) -> np.ndarray:
    """Stack the four wheel columns ``name1..name4`` of a lane.

    Parameters
    ----------
    cols : dict
        Columnar samples from :meth:`Simulation.samples`.
    lane : int
        Lane index.
    name : str
        Column stem, e.g. ``"tau"``.

    Returns
    -------
    ndarray, shape (n, 4)
    """
    return np.column_stack([cols[f"L{lane}.{name}{i}"] for i in range(1, 5)])


def world_velocity(sim: Simulation, cols: dict[str, np.ndarray], lane: int) -> np.ndarray:
    """The robot's world velocity from the recorded wheel speeds, eq. (2) and method.md §2.

    Parameters
    ----------
    sim : Simulation
        The simulation (for the robot geometry).
    cols : dict
        Its columnar samples.
    lane : int
        Lane index.

    Returns
    -------
    ndarray, shape (n, 2)
        (Ẋ, Ẏ) [m/s].
    """
    r = sim.config.scenario.robot
    v = wheel_columns(cols, lane, "omega") @ jacobian_pinv(r.R, r.lx, r.ly).T
    c, s = np.cos(cols[f"L{lane}.theta"]), np.sin(cols[f"L{lane}.theta"])
    return np.column_stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]])


def approximation_error(sim: Simulation, lane: int, t0: float = 1.0) -> np.ndarray:
    """Check T4: ‖F_i − F̂_i‖_RMS / ‖F_i‖_RMS per wheel over [t0, T].

    Parameters
    ----------
    sim : Simulation
        A finished simulation.
    lane : int
        A SOFNN-SMC lane.
    t0 : float
        Window start [s].

    Returns
    -------
    ndarray, shape (4,)
    """
    cols = sim.samples()
    keep = cols["t"] >= t0
    F, F_hat = wheel_columns(cols, lane, "F")[keep], wheel_columns(cols, lane, "F_hat")[keep]
    return np.sqrt(np.mean((F - F_hat) ** 2, axis=0)) / np.sqrt(np.mean(F**2, axis=0))


def nearest_sample(P: np.ndarray, x: np.ndarray, y: np.ndarray, chunk: int = 1 << 20) -> np.ndarray:
    """Index of the nearest curve sample (x[k], y[k]) to each point of P, by squared distance (first on a tie).

    The same arithmetic as one dense len(P) × len(x) distance matrix, in row blocks of at most ``chunk`` elements,
    so memory stays bounded (P1 on a 29 500-sample window against 13 000 curve samples would be 3.1 GB per array).

    Parameters
    ----------
    P : ndarray, shape (n, 2)
        Points (X, Y).
    x, y : ndarray, shape (m,)
        Curve samples.
    chunk : int
        Largest block of the distance matrix held at once [elements].

    Returns
    -------
    ndarray of int, shape (n,)
    """
    rows = max(1, chunk // max(1, len(x)))
    nearest = np.empty(len(P), dtype=np.intp)
    for i in range(0, len(P), rows):
        block = P[i : i + rows]
        nearest[i : i + rows] = np.argmin((block[:, :1] - x) ** 2 + (block[:, 1:] - y) ** 2, axis=1)
    return nearest


def v_along(sim: Simulation, lane: int, t_start: float = 0.05, t_end: float = 3.0) -> float:
    """Check P1: min over [t_start, t_end] of the velocity along Pd's tangent at the robot's closest point.

    Parameters
    ----------
    sim : Simulation
        A simulation recorded at full rate.
    lane : int
        Lane index.
    t_start, t_end : float
        Window [s].

    Returns
    -------
    float
        The minimum [m/s]; negative means the robot moves backwards along the path.
    """
    cols = sim.samples()
    traj = trajectory_array(sim.config.scenario.trajectory)
    tc = np.arange(0.0, trajectories.period(traj) or sim.config.scenario.horizon + 10.0, 1e-3)
    x, y, dx, dy = trajectories.sample(traj, tc)
    keep = (cols["t"] >= t_start) & (cols["t"] <= t_end)
    P = np.column_stack([cols[f"L{lane}.X"], cols[f"L{lane}.Y"]])[keep]
    V = world_velocity(sim, cols, lane)[keep]
    nearest = nearest_sample(P, x, y)
    tangent = np.column_stack([dx[nearest], dy[nearest]])
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    return float(np.min(np.sum(V * tangent, axis=1)))


def turning(sim: Simulation, lane: int, t_end: float = 3.0, rate: float = 1000.0, t_start: float = 0.0) -> float:
    """Check P2: total absolute change of the velocity direction over [t_start, t_end].

    Parameters
    ----------
    sim : Simulation
        A simulation recorded at ``rate`` or faster.
    lane : int
        Lane index.
    t_end : float
        Window end [s].
    rate : float
        Rate of the heading samples [Hz]; samples with |v| < 1 cm/s are skipped.
    t_start : float
        Window start [s].

    Returns
    -------
    float
        Degrees.
    """
    cols = sim.samples()
    stride = max(1, int(round(1.0 / (rate * sim.dt * sim.decim))))
    keep = (cols["t"] >= t_start) & (cols["t"] <= t_end)
    V = world_velocity(sim, cols, lane)[keep][::stride]
    V = V[np.linalg.norm(V, axis=1) >= 0.01]
    heading = np.unwrap(np.arctan2(V[:, 1], V[:, 0]))
    return math.degrees(float(np.sum(np.abs(np.diff(heading)))))


def peak_torque(sim: Simulation, lane: int, t_end: float = 3.0) -> float:
    """Check P3: peak |τ_i| over [0, t_end], t = 0 included: :func:`omr_core.metrics.peak_torque` on that window.

    Parameters
    ----------
    sim : Simulation
        A finished simulation.
    lane : int
        Lane index.
    t_end : float
        Window end [s].

    Returns
    -------
    float
        N·m.
    """
    return sim.peak_torque(lane, 0.0, t_end)
