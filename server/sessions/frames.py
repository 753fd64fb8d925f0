"""Turning simulation read-outs into protocol messages (docs/protocol.md §5.2): JSON-safe, columnar.

Everything here is plain data handling (no numerics of the method): naming columns, dropping rows for a
client's decimation, turning non-finite numbers into ``null``, and serialising once per message.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec
import numpy as np
from numba import njit

from omr_core.margin import alarm_rho, step_limit
from omr_core.trajectories import path_span, period, sample

from ..api.models import PROTOCOL_VERSION

REF_POINTS = 1500  # points of the reference path sent to the page (the scene draws its own 2000)
ARC_POINTS = 40  # points of Pd between a plan's mapping and entry times


def clean(obj: Any) -> Any:
    """Copy of a small JSON-like object with numpy scalars made plain and non-finite floats as ``None``."""
    if isinstance(obj, dict):
        return {str(k): clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return column(obj)
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def column(a: np.ndarray) -> list:
    """A 1-D array as a list, non-finite entries as ``None``."""
    if a.dtype.kind == "f" and not np.isfinite(a).all():
        out = a.astype(object)
        out[~np.isfinite(a)] = None
        return out.tolist()
    return a.tolist()


class Layout:
    """Where each named signal column sits in the recorder's rows, and its significant digits (found once)."""

    def __init__(self, sim: Any) -> None:
        cols = sim.signal_columns()
        self.names = list(cols)
        self.index = np.array(list(cols.values()), dtype=np.int64)
        self.digits = np.where(np.arange(len(cols)) == 0, 10, 7)  # t first, with 10 digits


def significant(x: np.ndarray, digits: int | np.ndarray) -> np.ndarray:
    """``x`` rounded to ``digits`` significant digits, so that its shortest decimal form has at most that many.

    ``digits`` may be an array broadcast against ``x`` (e.g. one count per column). Non-finite entries stay
    non-finite (the encoder writes them as ``null``); magnitudes below about 1e-290 become 0.

    One compiled call that keeps the GIL: the dozen numpy operations it replaces each released and re-took
    the GIL on a frame's block, and with ten sessions those hand-offs cost a quarter of a tick's CPU time
    (``benchmarks/load_server.py``; README, Performance).
    """
    x = np.array(x, dtype=np.float64, order="C")  # a writable copy: one compiled signature serves every call
    d = np.empty(x.shape, dtype=np.int64)
    d[...] = digits
    return _significant(x.reshape(-1), d.reshape(-1)).reshape(x.shape)


_POW10 = 10.0 ** np.arange(23)  # 1, 10, …, 1e22: the powers of ten a double holds exactly


@njit(cache=True)
def _significant(x: np.ndarray, digits: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """The loop of :func:`significant`."""
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = _round_significant(x[i], digits[i])
    return out


@njit(cache=True)
def _columns(rows: np.ndarray, index: np.ndarray, digits: np.ndarray) -> np.ndarray:  # pragma: no cover
    """``significant(rows[:, index], digits).T`` in one compiled call (numpy's gather would release the GIL)."""
    out = np.empty((index.size, rows.shape[0]))
    for c in range(index.size):
        for r in range(rows.shape[0]):
            out[c, r] = _round_significant(rows[r, index[c]], digits[c])
    return out


@njit(cache=True, inline="always")
def _round_significant(v: float, digits: int) -> float:  # pragma: no cover - compiled
    """``v`` to ``digits`` significant digits.

    The decimal exponent ``e`` from ``log10`` is checked against ``10**e``, so it does not hang on the last bit
    of the logarithm. The scale ``s = 10**|k|`` is exact up to 1e22, so ``v·s`` (or ``v/s``) rounds once.
    """
    a = abs(v)
    if not np.isfinite(v) or a == 0.0:
        return v
    e = int(min(max(np.floor(np.log10(a)), -290.0), 290.0))
    if -290 < e < 290 and a < _pow10(e):
        e -= 1
    elif -290 < e < 289 and a >= _pow10(e + 1):
        e += 1
    k = digits - 1 - e
    s = _pow10(abs(k))
    return np.round(v * s) / s if k >= 0 else np.round(v / s) * s


@njit(cache=True, inline="always")
def _pow10(n: int) -> float:  # pragma: no cover - compiled
    """10**n, from the table of exact powers where it holds it."""
    if 0 <= n < _POW10.size:
        return _POW10[n]
    if -_POW10.size < n < 0:
        return 1.0 / _POW10[-n]
    return 10.0**n


_significant(np.zeros(1), np.ones(1, dtype=np.int64))  # compile (or load the caches) at import, not in a frame
_columns(np.zeros((1, 1)), np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64))


def frame_text(base: dict[str, Any], layout: Layout, rows: np.ndarray, keep: np.ndarray | None) -> str:
    """Serialise a frame: ``base`` plus the rows' signal columns.

    Samples are written with 7 significant digits (``t`` with 10), which is what a chart can show and
    halves the message; exports keep every bit. A non-finite sample is written as ``null``.
    """
    block = np.ascontiguousarray(rows if keep is None else rows[keep], dtype=np.float64)
    samples = dict(zip(layout.names, _columns(block, layout.index, layout.digits).tolist(), strict=True))
    return dumps({**base, "samples": samples})


def decimation_mask(first_seq: int, n: int, decimation: int) -> np.ndarray | None:
    """Rows to keep for a client's decimation, by global sample sequence number."""
    if decimation <= 1:
        return None
    return (np.arange(first_seq, first_seq + n) % decimation) == 0


def _plain(obj: Any) -> Any:
    """Plain Python values of numpy scalars and arrays (the encoder's hook for types it does not know)."""
    if isinstance(obj, np.generic | np.ndarray):
        return obj.tolist()
    raise NotImplementedError(f"cannot serialise a {type(obj).__name__}")


_ENCODER = msgspec.json.Encoder(enc_hook=_plain)


def dumps(msg: dict[str, Any]) -> str:
    """Serialise a message (``v`` added); NaN and ±Infinity are written as ``null``."""
    msg.setdefault("v", PROTOCOL_VERSION)
    return _ENCODER.encode(msg).decode()


def history(cols: dict[str, np.ndarray], t_now: float, window: float, max_points: int) -> dict[str, list]:
    """The retained samples of the last ``window`` seconds, uniformly strided to ``max_points`` rows."""
    t = cols["t"]
    start = int(np.searchsorted(t, t_now - window, side="left"))
    n = len(t) - start
    stride = max(1, math.ceil(n / max_points))
    # keep the newest row so that the next frame continues without a gap
    idx = np.arange(len(t) - 1, start - 1, -stride)[::-1]
    return {k: v[idx].tolist() for k, v in cols.items()}  # dumps writes a non-finite sample as null


def margin_dict(series: Any, checks: dict[str, list]) -> dict[str, Any]:
    """A lane's ``margin`` entry in a frame or snapshot: checks (columns), latest level, the alarm, the summary.

    ``level`` is that of the latest check (``MarginSeries.level``): ``unstable`` (the alarm,
    ``omr_core.margin.alarm_at``: ρ̄ above ``alarm`` at two regular checks in a row or far above it, or a
    rule birth that starts an escape), ``warn`` (ρ̄ > 1) or ``ok``; ``null`` before the first check.
    """
    alarm = {"alarm": alarm_rho(series.dt), "rate_limit": step_limit(series.dt) / series.dt}
    return clean({**checks, "level": series.level, **alarm, **series.summary()})


def margin_history(series: Any, t_now: float, window: float) -> dict[str, Any]:
    """The margin entry of a ``hello`` / ``resync``: the checks of the last ``window`` seconds."""
    t = series.arrays()["t"]
    start = int(np.searchsorted(t, t_now - window, side="left")) if window > 0 else 0
    return margin_dict(series, series.since(start))


def plan_dict(plan: Any, traj: np.ndarray) -> dict[str, Any] | None:
    """A preview plan as JSON, with the points of Pd it refers to.

    ``p_map`` = Pd(t_map) and ``arc``, Pd over [t_map, t_ety] (:data:`ARC_POINTS` points): the page draws
    them and evaluates no reference formula.
    """
    if plan is None:
        return None
    out = clean(plan.to_dict())
    mx, my, _, _ = sample(traj, np.array([plan.t_map], dtype=np.float64))
    out["p_map"] = [float(mx[0]), float(my[0])]
    ax, ay, _, _ = sample(traj, np.linspace(plan.t_map, max(plan.t_ety, plan.t_map), ARC_POINTS))
    out["arc"] = {"x": column(significant(ax, 7)), "y": column(significant(ay, 7))}
    return out


def reference_path(traj: np.ndarray, horizon: float) -> dict[str, Any]:
    """The body of a ``reference`` message: Pd(t) over :func:`~omr_core.trajectories.path_span` as points."""
    span = path_span(traj, horizon)
    x, y, _, _ = sample(traj, np.linspace(0.0, span, REF_POINTS))
    return {
        "span": span,
        "closed": period(traj) is not None,
        "x": column(significant(x, 7)),
        "y": column(significant(y, 7)),
    }


def rules_message(lane: int, step: int, bases: list[dict[str, list]], full: bool) -> dict[str, Any]:
    """A ``rules`` message: full rule bases, or only ids and θ."""
    keys = ("id", "centre", "width", "theta") if full else ("id", "theta")
    return {
        "type": "rules",
        "lane": lane,
        "step": step,
        "full": full,
        "wheels": [{k: clean(b[k]) for k in keys} for b in bases],
    }
