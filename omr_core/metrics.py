"""Tracking metrics per lane over a window, from accumulators kept at full rate.

The kernel integrates every step (rectangle rule, dt): ISE = Σ e² dt, IAE = Σ |e| dt, ITAE = Σ t |e| dt for
e ∈ {e_x, e_y, e_θ, e_p} (body-frame errors against the reference the lane tracks, e_p = √(e_x² + e_y²)), the
control effort Σ_i Σ τ_i² dt, the chattering Σ_i Σ |τ_i[k] − τ_i[k−1]| (total variation of τ), and the maxima
of |e| and FR_i since the previous recorded sample. Each sample row carries the accumulators as they stood
before its step, so a window [t0, t1] is the difference of two rows: exact at full rate, with the window
ends on sample times. RMS = √(ISE / duration). The peak torque max_i |τ_i| is read from the recorded samples
(:func:`peak_torque`), so it is exact at the recording rate only: the kernel keeps no full-rate torque maximum.
A simulation made with ``record=False`` keeps no rows: its metrics are over the whole run, straight from the
accumulators (whose maxima were never reset).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _kernel as K

ERRORS = ("e_x", "e_y", "e_theta", "e_p")


def lane_columns(rows: np.ndarray, lane: int) -> tuple[np.ndarray, np.ndarray]:
    """Times and one lane's columns of the recorded sample rows (internals.md: ``t``, then N_COL - 1 per lane).

    Parameters
    ----------
    rows : ndarray, shape (n, 1 + lanes·(N_COL - 1))
        The recorder's retained rows.
    lane : int
        Lane index.

    Returns
    -------
    times : ndarray, shape (n,)
        Sample times [s].
    cols : ndarray, shape (n, N_COL)
        The lane's columns, column 0 the time (the kernel's ``C_*`` and ``N_SIG + A_*`` indices apply).
    """
    base = 1 + lane * (K.N_COL - 1)
    return rows[:, 0], rows[:, base - 1 : base - 1 + K.N_COL]


@dataclass(frozen=True)
class LaneRecord:
    """What the metrics of one lane read: its recorded columns and where its accumulators stand now.

    Attributes
    ----------
    times, cols : ndarray
        :func:`lane_columns` of the recorded rows (empty without recording).
    acc : ndarray, shape (N_ACC,)
        The lane's accumulators now (the kernel's ``A_*``).
    n_rules : ndarray, shape (4,)
        The rule count R_i of each wheel now.
    now : float
        The current time [s].
    recorded : bool
        Whether rows are kept (``Simulation(..., record=False)``: no, only the whole run has metrics).
    step_us : float
        Kernel time per step [µs] (:func:`time_per_step_us`).
    """

    times: np.ndarray
    cols: np.ndarray
    acc: np.ndarray
    n_rules: np.ndarray
    now: float
    recorded: bool
    step_us: float


def window_metrics(lane: LaneRecord, t0: float | None = None, t1: float | None = None) -> dict[str, Any]:
    """Metrics of one lane over [t0, t1].

    Parameters
    ----------
    lane : LaneRecord
        The lane's recorded columns and accumulators.
    t0, t1 : float, optional
        Window [s]; ``t0`` defaults to 0 and ``t1`` to the current time. Both snap to recorded sample times
        (``t1`` at or after the current time means "now", exact to the last step). Without recording
        (``Simulation(..., record=False)``) only the whole run [0, now] is available.

    Returns
    -------
    dict
        ``rms_*``, ``iae_*``, ``ise_*``, ``itae_*``, ``max_*`` for e_x, e_y, e_theta [rad], e_p [m];
        ``effort`` [N²·m²·s], ``chattering`` [N·m], ``rules`` (R_i at t1), ``firing_peak`` (max FR_i),
        ``time_per_step_us`` and the window actually used (``t0``, ``t1``).

    Raises
    ------
    ValueError
        For a window other than the whole run of a simulation without recording.
    """
    now, acc = lane.now, lane.acc
    t0 = 0.0 if t0 is None else max(0.0, t0)
    t1 = now if t1 is None or t1 >= now else t1
    if not lane.recorded:
        if t0 > 0.0 or t1 < now:
            raise ValueError(
                f"window [{t0:g}, {t1:g}] s asked of a simulation without recording: only the whole run "
                f"[0, {now:g}] s is available (make the Simulation with record=True for windows)"
            )
        if now <= 0.0:
            return _empty(0.0, now)
        rules = [int(lane.n_rules[i]) for i in range(4)]
        return _summary(acc, acc, 0.0, now, rules, lane.step_us)
    times, cols = lane.times, lane.cols
    if len(times) == 0 or t1 <= t0:
        return _empty(t0, t1)
    a = min(int(np.searchsorted(times, t0 - 1e-12)), len(times) - 1)
    at_now = t1 >= now
    b = len(times) if at_now else max(a, int(np.searchsorted(times, t1 + 1e-12)) - 1)
    start = cols[a, K.N_SIG :]
    end = acc if at_now else cols[b, K.N_SIG :]
    t_end = now if at_now else times[b]
    duration = t_end - times[a]
    if duration <= 0:
        return _empty(times[a], t_end)
    inner = cols[a + 1 : b + 1, K.N_SIG :]
    maxima = inner.max(axis=0) if len(inner) else np.zeros(K.N_ACC)
    if at_now:
        maxima = np.maximum(maxima, acc)
    last = cols[min(b, len(times) - 1)]
    rules = [int(lane.n_rules[i]) if at_now else int(last[K.C_R + i]) for i in range(4)]
    return _summary(end - start, maxima, float(times[a]), float(t_end), rules, lane.step_us)


def _summary(
    diff: np.ndarray, maxima: np.ndarray, t0: float, t1: float, rules: list[int], step_us: float
) -> dict[str, Any]:
    """The metrics dict from accumulator differences and maxima over a window [t0, t1] of positive length."""
    duration = t1 - t0
    out: dict[str, Any] = {"t0": t0, "t1": t1}
    for j, name in enumerate(ERRORS):
        out[f"rms_{name}"] = math.sqrt(max(diff[K.A_ISE + j], 0.0) / duration)
        out[f"iae_{name}"] = float(diff[K.A_IAE + j])
        out[f"ise_{name}"] = float(diff[K.A_ISE + j])
        out[f"itae_{name}"] = float(diff[K.A_ITAE + j])
        out[f"max_{name}"] = float(maxima[K.A_MAX_E + j])
    out["effort"] = float(diff[K.A_EFFORT])
    out["chattering"] = float(diff[K.A_CHATTER])
    out["rules"] = rules
    out["firing_peak"] = [int(maxima[K.A_MAX_FR + i]) for i in range(4)]
    out["time_per_step_us"] = step_us
    return out


def time_per_step_us(lane: Any) -> float:
    """Kernel time per step [µs], without the lane's first kernel call (dispatch, possibly compilation).

    The first call is used only while it is the only one; 0 before any.
    """
    seconds, steps = lane.kernel_seconds - lane.first_call_seconds, lane.kernel_steps - lane.first_call_steps
    if steps <= 0:
        seconds, steps = lane.kernel_seconds, lane.kernel_steps
    return 1e6 * seconds / steps if steps else 0.0


def _empty(t0: float, t1: float) -> dict[str, Any]:
    """Metrics of an empty window."""
    out: dict[str, Any] = {"t0": float(t0), "t1": float(t1)}
    for name in ERRORS:
        for kind in ("rms", "iae", "ise", "itae", "max"):
            out[f"{kind}_{name}"] = 0.0
    out.update(effort=0.0, chattering=0.0, rules=[0, 0, 0, 0], firing_peak=[0, 0, 0, 0], time_per_step_us=0.0)
    return out


def peak_torque(times: np.ndarray, cols: np.ndarray, t0: float, t1: float) -> float:
    """Largest wheel torque max_i |τ_i| of one lane over [t0, t1], at the recorded samples.

    Parameters
    ----------
    times, cols : ndarray
        The lane's recorded columns (:func:`lane_columns`).
    t0, t1 : float
        Window [s].

    Returns
    -------
    float
        The peak [N·m] over the samples whose time lies in the window (0 when there is none); torques between
        samples are not seen (the recording rate, default 200 Hz, bounds what this sees).
    """
    inside = (times >= t0 - 1e-12) & (times <= t1 + 1e-12)
    tau = cols[inside, K.C_TAU : K.C_TAU + 4]
    return float(np.abs(tau).max()) if tau.size else 0.0


def _inside(times: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Mask of the samples whose time lies in [t0, t1] (ends snapped like :func:`peak_torque`)."""
    return (times >= t0 - 1e-12) & (times <= t1 + 1e-12)


def overshoot(times: np.ndarray, e: np.ndarray, t0: float, t1: float) -> float:
    """Overshoot of an error signal over [t0, t1], at the recorded samples, as a fraction of its start.

    OS = max(0, max_k −sgn(e_a)·e_k) / |e_a|, with e_a the first sample of the window: how far the error
    swings past zero to the other side of where it started. For a step response y → r, e = r − y starts at r
    and −e peaks at y_max − r, so OS is the classical (y_max − r) / r (MATLAB's stepinfo Overshoot / 100).

    Parameters
    ----------
    times, e : ndarray, shape (n,)
        Sample times [s] and the error (e_x, e_y [m] or e_θ [rad]) at them.
    t0, t1 : float
        Window [s].

    Returns
    -------
    float
        OS ≥ 0 (dimensionless); 0 for an empty window or one that starts on e = 0 (or so near it that the
        ratio overflows: there is no start to overshoot).
    """
    w = e[_inside(times, t0, t1)]
    if not len(w) or w[0] == 0.0:
        return 0.0
    with np.errstate(over="ignore"):
        ratio = max(0.0, float(np.max(-np.sign(w[0]) * w))) / abs(float(w[0]))
    return ratio if math.isfinite(ratio) else 0.0


def settling_time(times: np.ndarray, e: np.ndarray, band: float, t0: float, t1: float) -> float:
    """Time from the window's start until |e| stays within the band for the rest of the window [s].

    T_s = t_s − t_a, t_a the first sample of [t0, t1] and t_s the first sample after the last one with
    |e| > band (t_a when none is outside). When the last sample is outside the band the error has not settled
    in the window: T_s is the window's length t_b − t_a, its largest value.

    Parameters
    ----------
    times, e : ndarray, shape (n,)
        Sample times [s] and the error (e.g. e_p [m]) at them.
    band : float
        Half-width of the band, in the error's unit (> 0).
    t0, t1 : float
        Window [s].

    Returns
    -------
    float
        T_s [s] (0 for an empty window).
    """
    inside = _inside(times, t0, t1)
    t, w = times[inside], np.abs(e[inside])
    if not len(t):
        return 0.0
    out = np.flatnonzero(w > band)
    if not len(out):
        return 0.0
    return float(t[min(out[-1] + 1, len(t) - 1)] - t[0])
