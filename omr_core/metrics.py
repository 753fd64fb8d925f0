"""Tracking metrics per lane over a window, from accumulators kept at full rate: the metric catalogue.

:data:`CATALOGUE` is the one list of metrics: each :class:`Metric` has its name, label, unit, window rule and
the signal it applies to, and :func:`window_metrics` is its one implementation on the server. Everything else
reads the catalogue: the run file's and the frames' metrics (``Simulation.metrics``), the CLI's table, the
tuner's objectives (``tuning.evaluate.METRICS``), and the page (``GET /api/schema`` sends it as ``metrics``;
web/js/winmetrics.js applies the same rules to the page's samples for its windows).

The kernel integrates every step (rectangle rule, dt): ISE = Σ e² dt, IAE = Σ |e| dt, ITAE = Σ t |e| dt for
e ∈ {e_x, e_y, e_θ, e_p} (body-frame errors against the reference the lane tracks, e_p = √(e_x² + e_y²)), the
control effort Σ_i Σ τ_i² dt, the chattering Σ_i Σ |τ_i[k] − τ_i[k−1]| (total variation of τ), and the maxima
of |e| and FR_i since the previous recorded sample. Each sample row carries the accumulators as they stood
before its step, so a window [t0, t1] is the difference of two rows: exact at full rate, with the window
ends on sample times. RMS = √(ISE / duration). The peak torque max_i |τ_i| is read from the recorded samples
(:func:`peak_torque`), and so is the error to the original reference e_pd = |Pd − P| (``rms_e_pd``, ``max_e_pd``):
both are exact at the recording rate only (the kernel keeps no full-rate torque maximum nor e_pd integral).
What a window reads from its rows is a :class:`RowFold`; the whole run's is kept running by the simulation
(``LaneRecord.whole``), folded on over the rows appended since it was last read, so the live stream's
metrics do not read every recorded row five times a second.
A simulation made with ``record=False`` keeps no rows: its metrics are over the whole run, straight from the
accumulators (whose maxima were never reset).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from . import _kernel as K

ERRORS = ("e_x", "e_y", "e_theta", "e_p")

Rule = Literal["rms", "iae", "ise", "itae", "max", "variation", "last", "machine"]
Signal = Literal["e_x", "e_y", "e_theta", "e_p", "e_pd", "tau", "R", "FR", "kernel"]


@dataclass(frozen=True)
class Metric:
    """One metric of the catalogue: what it is called and shown as, and its window rule.

    Attributes
    ----------
    name : str
        The key in every metrics dict (the run file, the frames, the tuner's objectives, the CLI).
    label, unit : str
        How a table heads it (the unit without prefix: the page picks mm, µrad, ...).
    rule, signal : str
        The window rule applied to the signal over [t0, t1], the one definition both evaluators follow:
        ``rms`` √(∫x² dt / T), ``ise`` ∫x² dt (for τ: Σ_i ∫τ_i² dt), ``iae`` ∫|x| dt, ``itae`` ∫t|x| dt, ``max``
        max |x| (per wheel for FR; over the wheels for τ), ``variation`` Σ_i Σ_k |τ_i[k] − τ_i[k−1]|, ``last`` the
        value at t1 (per wheel), ``machine`` the kernel's time per step (not a property of the run). Signals: the
        body-frame errors e_x, e_y, e_θ, e_p = √(e_x² + e_y²) against the reference the lane tracks; e_pd = |Pd − P|
        against the original reference; the wheel torques τ; the rule counts R and firing counts FR; the kernel.
    doc : str
        One sentence for tooltips and docs.
    objective : str or None
        The tuner's name for it (a per-wheel metric is scored by its largest wheel); None: not an objective.
    page : int or None
        Its row in the page's metrics table, 1 first (None: not shown).
    """

    name: str
    label: str
    unit: str
    rule: Rule
    signal: Signal
    doc: str
    objective: str | None = None
    page: int | None = None

    @property
    def sampled(self) -> bool:
        """Whether it is read from the recorded rows (exact at the recording rate only; 0 without recording)."""
        return self.signal == "e_pd" or (self.rule, self.signal) == ("max", "tau")

    def wire(self) -> dict[str, Any]:
        """As ``GET /api/schema`` sends it (``metrics``): every attribute."""
        return dataclasses.asdict(self)


_ERROR_TEXT = {
    "e_x": ("e_x", "m", "body-x error to the reference the lane tracks"),
    "e_y": ("e_y", "m", "body-y error to the reference the lane tracks"),
    "e_theta": ("e_θ", "rad", "heading error to the reference the lane tracks"),
    "e_p": ("e_p", "m", "position error √(e_x² + e_y²) to the reference the lane tracks (P_ref)"),
}
_ERROR_RULES = {
    "rms": ("RMS", "", "root mean square of the"),
    "iae": ("IAE", "·s", "integral of the absolute"),
    "ise": ("ISE", "²·s", "integral of the squared"),
    "itae": ("ITAE", "·s²", "time-weighted integral of the absolute"),
    "max": ("max", "", "largest"),
}
_PD_TEXT = (
    "{} error to the original reference Pd(t) at the same time, |Pd − P|: includes the phase shift a preview plan "
    "introduces (at the recorded samples)"
)
_PAGE_ERRORS = {  # (rule, error) → its row on the page
    ("rms", "e_p"): 1,
    ("rms", "e_x"): 3,
    ("rms", "e_y"): 4,
    ("rms", "e_theta"): 5,
    ("iae", "e_p"): 6,
    ("max", "e_p"): 7,
}

CATALOGUE: tuple[Metric, ...] = (
    *(
        Metric(
            f"{rule}_{e}",
            f"{short} {_ERROR_TEXT[e][0]}",
            _ERROR_TEXT[e][1] + suffix,
            rule,
            e,
            f"{what} {_ERROR_TEXT[e][2]}",
            objective=f"{rule}_{e}",
            page=_PAGE_ERRORS.get((rule, e)),
        )
        for e in ERRORS
        for rule, (short, suffix, what) in _ERROR_RULES.items()
    ),
    Metric("effort", "effort ∫Στ²", "N²·m²·s", "ise", "tau", "control effort Σ_i ∫τ_i² dt", "effort", page=9),
    Metric("chattering", "chattering Σ|Δτ|", "N·m", "variation", "tau", "total variation of τ", "chattering", page=10),
    Metric("rules", "rules R₁…R₄", "", "last", "R", "rule count R_i of each wheel at t1", "rules_max", page=11),
    Metric("firing_peak", "firing peak FR₁…FR₄", "", "max", "FR", "most rules firing at once", "firing_peak", page=12),
    Metric("rms_e_pd", "RMS e_p to Pd", "m", "rms", "e_pd", _PD_TEXT.format("RMS"), "rms_e_pd", page=2),
    Metric("max_e_pd", "max e_p to Pd", "m", "max", "e_pd", _PD_TEXT.format("largest"), "max_e_pd", page=8),
    Metric("peak_tau", "peak |τ|", "N·m", "max", "tau", "largest wheel torque max_i |τ_i|", "peak_tau"),
    Metric("time_per_step_us", "time / step", "µs", "machine", "kernel", "kernel time per step", page=13),
)
MACHINE = tuple(m.name for m in CATALOGUE if m.rule == "machine")  # what measures the machine, not the run
_ACCUMULATED = {"iae": K.A_IAE, "ise": K.A_ISE, "itae": K.A_ITAE}  # the kernel's full-rate integrals of the errors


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
    whole : callable, optional
        The :class:`RowFold` of every recorded row, kept running by its caller; None: folded here when asked.
    """

    times: np.ndarray
    cols: np.ndarray
    acc: np.ndarray
    n_rules: np.ndarray
    now: float
    recorded: bool
    step_us: float
    whole: Callable[[], RowFold] | None = None


@dataclass(frozen=True)
class RowFold:
    """What a window's metrics read from its recorded rows k = a, …, b: exact at the recording rate only.

    e_pd,k = |Pd − P| at row k; each row k > a weights the interval before it, h_k = t_k − t_{k−1} (the
    rectangle rule, as the page does). Folding on over rows appended later extends the window to them:
    :meth:`over` of all rows equals any chain of :meth:`fold` over consecutive blocks of them, to the bit (the
    maxima fold; the sums are taken anew over the terms kept, in row order, as one read of the rows would:
    a run file's metrics then do not depend on when a live session's were read).

    Attributes
    ----------
    rows : int
        Rows folded (b − a + 1).
    t_last : float
        Time of the last row folded, t_b [s].
    terms : ndarray, shape (2, capacity)
        e_pd,k² h_k and h_k of the rows k > a, in order (the first ``rows − 1`` columns; later folds append
        in place, so an earlier fold's columns stay as they were).
    pd_max : float
        max_{k>a} e_pd,k [m].
    tau_max : float
        max_{a≤k≤b} max_i |τ_i,k| [N·m].
    acc_max : ndarray, shape (N_ACC,)
        max_{k>a} of each accumulator that is a maximum since the previous row (``A_MAX_E`` on); 0 for others.
    thinned : int
        How many times the recorder had thinned its rows when they were folded (a running fold starts again
        when it differs: thinning changes the rows).
    """

    rows: int = 0
    t_last: float = 0.0
    terms: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((2, 0)))
    pd_max: float = 0.0
    tau_max: float = 0.0
    acc_max: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(K.N_ACC))
    thinned: int = 0

    @property
    def pd2_h(self) -> float:
        """Σ_{k>a} e_pd,k² h_k [m²·s]."""
        return float(np.sum(self.terms[0, : max(self.rows - 1, 0)]))

    @property
    def h(self) -> float:
        """Σ_{k>a} h_k = t_b − t_a [s] (summed as the terms are)."""
        return float(np.sum(self.terms[1, : max(self.rows - 1, 0)]))

    @classmethod
    def over(cls, times: np.ndarray, cols: np.ndarray) -> RowFold:
        """The fold of the rows ``times``, ``cols`` (one lane's, :func:`lane_columns`), the first being t_a."""
        return cls().fold(times, cols)

    def fold(self, times: np.ndarray, cols: np.ndarray) -> RowFold:
        """The fold extended by the rows that follow its last one (``times``, ``cols``: one lane's)."""
        if not len(times):
            return self
        first = 0 if self.rows else 1  # the window's first row weights no interval: only its τ counts
        h = np.diff(times, prepend=self.t_last)[first:]
        c = cols[first:]
        pd = np.hypot(c[:, K.C_XD] - c[:, K.C_X], c[:, K.C_YD] - c[:, K.C_Y])
        n0 = max(self.rows - 1, 0)
        terms = self.terms
        if terms.shape[1] < n0 + len(h):  # room for twice as many: appends copy the terms O(log n) times
            terms = np.zeros((2, 2 * (n0 + len(h))))
            terms[:, :n0] = self.terms[:, :n0]
        terms[0, n0 : n0 + len(h)] = pd * pd * h
        terms[1, n0 : n0 + len(h)] = h
        return dataclasses.replace(
            self,
            rows=self.rows + len(times),
            t_last=float(times[-1]),
            terms=terms,
            pd_max=float(np.maximum(self.pd_max, pd.max())) if len(pd) else self.pd_max,  # a NaN stays
            tau_max=float(np.maximum(self.tau_max, _peak(cols))),
            acc_max=np.maximum(self.acc_max, _maxima(c[:, K.N_SIG :])),
        )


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
        The window actually used (``t0``, ``t1``) and every metric of :data:`CATALOGUE` by name: ``rms_*``,
        ``iae_*``, ``ise_*``, ``itae_*``, ``max_*`` for e_x, e_y, e_theta [rad], e_p [m]; ``effort`` [N²·m²·s],
        ``chattering`` [N·m], ``rules`` (R_i at t1), ``firing_peak`` (max FR_i), ``rms_e_pd``, ``max_e_pd``
        [m], ``peak_tau`` [N·m] (at the recorded samples) and ``time_per_step_us``.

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
        return _summary(_Window(acc, acc, 0.0, now, rules, lane.step_us, RowFold()))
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
    rows = slice(a, b + 1)  # the window's recorded rows, its start row first
    fold = lane.whole() if a == 0 and at_now and lane.whole else RowFold.over(times[rows], cols[rows])
    maxima = np.maximum(fold.acc_max, acc) if at_now else fold.acc_max
    last = cols[min(b, len(times) - 1)]
    rules = [int(lane.n_rules[i]) if at_now else int(last[K.C_R + i]) for i in range(4)]
    return _summary(_Window(end - start, maxima, float(times[a]), float(t_end), rules, lane.step_us, fold))


def _maxima(acc_rows: np.ndarray) -> np.ndarray:
    """The largest value of each accumulator that is a maximum (``A_MAX_E`` on) over rows; 0 for the others.

    Column by column: over a strided view of many rows, a 1-D max per column is several times faster than
    ``max(axis=0)`` (a window's rows, or the whole run's after the recorder thinned them: :class:`RowFold`).
    """
    maxima = np.zeros(K.N_ACC)
    if len(acc_rows):
        for c in range(K.A_MAX_E, K.N_ACC):
            maxima[c] = acc_rows[:, c].max()
    return maxima


@dataclass
class _Window:
    """What a window [t0, t1] holds: accumulator differences and maxima at full rate, and its rows' fold."""

    diff: np.ndarray
    maxima: np.ndarray
    t0: float
    t1: float
    rules: list[int]
    step_us: float
    rows: RowFold


def _evaluate(m: Metric, w: _Window) -> Any:
    """One metric over a window of positive length (its rule applied to its signal).

    From the full-rate accumulators where the kernel keeps the signal's integral or maximum (the errors, τ's
    effort and variation, FR), else from the recorded rows (e_pd, τ's peak: exact at the recording rate only; 0
    without rows).

    Raises
    ------
    ValueError
        For a rule and signal that have no evaluator here (a catalogue entry needs one: docs/architecture.md §4).
    """
    duration = w.t1 - w.t0
    if m.signal in ERRORS:
        j = ERRORS.index(m.signal)
        if m.rule == "rms":
            return math.sqrt(max(w.diff[K.A_ISE + j], 0.0) / duration)
        return float(w.maxima[K.A_MAX_E + j] if m.rule == "max" else w.diff[_ACCUMULATED[m.rule] + j])
    rule = (m.rule, m.signal)
    if rule == ("ise", "tau"):
        return float(w.diff[K.A_EFFORT])
    if rule == ("variation", "tau"):
        return float(w.diff[K.A_CHATTER])
    if rule == ("last", "R"):
        return w.rules
    if rule == ("max", "FR"):
        return [int(w.maxima[K.A_MAX_FR + i]) for i in range(4)]
    if rule == ("machine", "kernel"):
        return w.step_us
    if rule == ("max", "tau"):
        return w.rows.tau_max
    if m.signal == "e_pd" and m.rule in ("rms", "max"):
        return _sampled_pd(m.rule, w.rows)
    raise ValueError(f"metric {m.name!r}: no evaluator of rule {m.rule!r} on signal {m.signal!r}")


def _sampled_pd(rule: str, rows: RowFold) -> float:
    """RMS √(Σ e_pd² h / Σ h) or max of e_pd = |Pd − P| over the recorded rows of a window (:class:`RowFold`)."""
    if rows.rows < 2:
        return 0.0
    if rule == "max":
        return rows.pd_max
    return math.sqrt(rows.pd2_h / rows.h)


def _summary(w: _Window) -> dict[str, Any]:
    """The metrics dict of a window of positive length: ``t0``, ``t1``, then every metric of the catalogue."""
    return {"t0": w.t0, "t1": w.t1, **{m.name: _evaluate(m, w) for m in CATALOGUE}}


def time_per_step_us(lane: Any) -> float:
    """Kernel time per step [µs], without the lane's first kernel call (dispatch, possibly compilation).

    The first call is used only while it is the only one; 0 before any.
    """
    seconds, steps = lane.kernel_seconds - lane.first_call_seconds, lane.kernel_steps - lane.first_call_steps
    if steps <= 0:
        seconds, steps = lane.kernel_seconds, lane.kernel_steps
    return 1e6 * seconds / steps if steps else 0.0


def _empty(t0: float, t1: float) -> dict[str, Any]:
    """Metrics of an empty window: 0 each (per wheel: four 0)."""
    zero = {m.name: [0, 0, 0, 0] if m.signal in ("R", "FR") else 0.0 for m in CATALOGUE}
    return {"t0": float(t0), "t1": float(t1), **zero}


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
    return _peak(cols[_inside(times, t0, t1)])


def _peak(cols: np.ndarray) -> float:
    """max_i |τ_i| over the rows ``cols`` of one lane (0 for no rows)."""
    tau = cols[:, K.C_TAU : K.C_TAU + 4]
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
