"""The simulation engine: a scenario and its lanes stepped in lockstep (design.md §2, method.md §11).

``Simulation`` validates a :class:`~omr_core.config.RunConfig`, allocates every array once, and advances all
lanes by chunks of the compiled kernel in ``_kernel.py``. Between chunks, live parameters change through
:meth:`Simulation.set`, each change recorded as an :class:`Event`. Samples are recorded at a decimated rate with
bounded memory; the digest is SHA-256 over the full-rate (q, ω) of every lane in step order.
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import _kernel as K
from .config import (
    ConfigError,
    LaneConfig,
    RunConfig,
    ScenarioConfig,
    apply_change,
    get_value,
    is_live,
)
from .control import CONTROLLERS, outer_loop, tracking_errors
from .disturbances import Disturbed, Plant
from .dynamics import READINGS, inertia_matrix, stability_ratios
from .fuzzy import RuleBase, empty_rule_bases, rule_base, rule_base_snapshot
from .kinematics import jacobian_pinv, wheel_speeds
from .margin import (
    ADVICE,
    LOOK_AHEAD,
    Margin,
    MarginSeries,
    advance_checked,
    birth_numbers,
    check_due,
    jacobian_terms,
    margin_at,
    margin_check,
    pose_counts,
    segment,
    spectral_margin,
    step_limit,
)
from .metrics import LaneRecord, RowFold, lane_columns, peak_torque, time_per_step_us, window_metrics
from .preview import Plan, lag_at, no_plan_array, phase_at, plan_entry, reference_point
from .recorder import Recorder
from .scenarios import trajectory_array

CHUNK = 20_000  # steps per kernel call at most (bounds the full-rate digest buffer)
_COUNT = np.arange(CHUNK + 1)  # 0, 1, 2, …: sliced per chunk (np.arange releases the GIL, a slice does not)
SIGNAL_NAMES = sorted(K.SIGNAL_COLUMNS, key=K.SIGNAL_COLUMNS.get)  # sample columns 1 .. N_SIG - 1, in order
NO_RECOVERY = (
    "a diverged lane does not recover by itself: change the gain, then restart the lane (it starts again from its "
    "start state at the current time) or reset the run"
)
REPLAN_PATHS = {"preview", "kappa", "D_min", "eps_lag", "tf_floor"}
RESTART = "restart"  # the kind of an event that restarts a lane (:meth:`Simulation.restart_lane`)


class _CheckedLoop:
    """Whether runs step through the compiled checked loop or defer their checks while it compiles.

    Compiling ``margin.advance_checked`` (the kernel with the live margin check between its segments) costs
    several times what the plain kernel costs. The server compiles the plain kernel first (:func:`warm_kernel`)
    and the checked loop after it (:func:`warm_checks`), and calls :func:`defer_checks` before both: until the
    checked loop is compiled, runs step the plain kernel in the same segments and keep the inputs of each check
    they pass; they compute those checks, in step order, once it is (:meth:`Simulation._settle_checks`). The run
    is the same bit for bit, and so are its checks; they only arrive later.
    """

    def __init__(self) -> None:
        self.deferring = False
        self.compiled = threading.Event()


_LOOP = _CheckedLoop()


@dataclass(frozen=True)
class DeferredCheck:
    """A live check passed while the checked loop compiled: its step and a copy of the lane (``K.LaneArgs``).

    ``birth``: the check after a step that grew a rule (``margin.birth_numbers``), whose look-ahead steps a copy of
    the whole lane; a regular check's copy has its rule arrays cut to the rules in use (:func:`_lane_copy`).
    """

    step: int
    lane: K.LaneArgs
    birth: bool = False


@dataclass(frozen=True)
class Event:
    """One applied change: where in the run, to what, from which value to which.

    ``drag`` marks an intermediate value of a slider drag (it acted, so it is kept; the page shows a drag as one
    change); ``kind`` is ``"set"`` for a parameter change or ``"restart"`` for a lane restart (path ``""``,
    ``old`` and ``new`` None).
    """

    step: int
    scope: str  # "scenario" or the lane index as a string
    path: str
    old: Any
    new: Any
    drag: bool = False
    kind: str = "set"

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form (``drag`` and ``kind`` only when not their defaults, as older files lack them)."""
        out = {"step": self.step, "scope": self.scope, "path": self.path, "old": self.old, "new": self.new}
        if self.drag:
            out["drag"] = True
        if self.kind != "set":
            out["kind"] = self.kind
        return out


@dataclass
class Lane:
    """The state of one lane: arrays the kernel advances, plus status and plans."""

    config: LaneConfig
    state: np.ndarray
    lp: np.ndarray
    plan: np.ndarray
    rules: dict[str, np.ndarray]
    omega_d_prev: np.ndarray = field(default_factory=lambda: np.zeros(4))
    tau_prev: np.ndarray = field(default_factory=lambda: np.zeros(4))
    acc: np.ndarray = field(default_factory=lambda: np.zeros(K.N_ACC))
    status: str = "ready"
    reason: str = ""
    plans: list[Plan] = field(default_factory=list)
    base_shift: float = 0.0  # shift of the reference the active plan replaced (preview.phase_at) [s]
    replans: int = 0  # re-plan decisions so far: a plan, or none for want of lag (method.md §7.5)
    lag: tuple[float, float] = (0.0, 0.0)  # (λ [m], τ_now [s]) of the last decision, §7 step 1
    last_row: np.ndarray | None = None
    diverged_at: float | None = None  # time of the last finite step of a diverged lane [s]
    kernel_seconds: float = 0.0
    kernel_steps: int = 0
    margin: MarginSeries | None = None
    first_call_seconds: float = 0.0  # the lane's first kernel call (dispatch, possibly compilation)
    first_call_steps: int = 0
    plant: Plant | None = None  # where the lane's plant differs from the scenario (disturbances.py)
    scen: np.ndarray | None = None  # the plant's kernel scalars (the scenario's, disturbed)
    M_inv: np.ndarray | None = None  # the plant's M⁻¹ (the controller keeps the nominal M)
    down: list[tuple[float, float]] = field(default_factory=list)  # (diverged at, restarted at) [s]
    deferred: list[DeferredCheck] = field(default_factory=list)  # checks to compute once the loop is compiled


def lane_parameters(lane: LaneConfig, dt: float) -> np.ndarray:
    """Pack a lane's live parameters into the kernel's ``lp`` array."""
    lp = np.zeros(K.N_LP)
    lp[K.LP_K1 : K.LP_K3 + 1] = (lane.k1, lane.k2, lane.k3)
    lp[K.LP_H1 : K.LP_H4 + 1] = lane.H
    lp[K.LP_GAMMA_DT] = dt / lane.Gamma_r  # eq. (12) discretised: dt·γ, γ = 1/Γr
    lp[K.LP_MT], lp[K.LP_MT1] = lane.Mt, lane.Mt1
    lp[K.LP_OFFSET], lp[K.LP_WIDTH] = lane.rule_offset, lane.rule_width
    lp[K.LP_SOFNN] = CONTROLLERS[lane.controller]
    return lp


def scenario_scalars(scenario: ScenarioConfig) -> np.ndarray:
    """Pack the scenario's scalars into the kernel's ``scen`` array."""
    r = scenario.robot
    scen = np.zeros(K.N_SC)
    scen[K.SC_R], scen[K.SC_L] = r.R, r.lx + r.ly
    scen[K.SC_READING] = READINGS[scenario.uncertainty.reading]
    scen[K.SC_SCALE] = scenario.uncertainty.scale
    scen[K.SC_GYRO] = float(r.gyroscopic)
    scen[K.SC_MASS] = r.m
    scen[K.SC_MU : K.SC_MU + 4] = r.mu
    return scen


class Simulation(Disturbed):
    """A scenario with one or more lanes, advanced in lockstep chunks.

    Parameters
    ----------
    config : RunConfig
        The validated run configuration (scenario and lanes).
    record : bool
        Keep the decimated samples (default; sweep points keep them too). ``False`` records none: the kernel
        writes no rows, :meth:`samples` is empty and :meth:`metrics` covers the whole run from the full-rate
        accumulators. The digest is the same either way.
    digest : bool
        Keep the SHA-256 digest of the run (default). ``False`` (a sweep point, whose rows carry no digest)
        skips hashing the full-rate (q, ω), about a tenth of a run's CPU; :meth:`digest` then refuses.
    """

    def __init__(self, config: RunConfig, record: bool = True, digest: bool = True) -> None:
        self.initial_config = config
        self.config = config
        self.record = record
        self.keeps_digest = digest
        self._defer: bool | None = None  # defer the checks: None follows :func:`defer_checks`
        sc = config.scenario
        self.dt = sc.dt
        self.total_steps = int(round(sc.horizon / sc.dt))
        self.decim = max(1, int(round(1.0 / (sc.dt * sc.record_rate))))
        # the one-step margin is checked before the steps k = 1 + m·margin_every, m = 0, 1, ... (0: never); from
        # k = 1 on, since step 0 has no ω̇_d (method.md §4) and so is a different map
        self.margin_every = max(1, int(round(1.0 / (sc.dt * sc.margin_rate)))) if sc.margin_rate > 0 else 0
        self.step_index = 0
        self.events: list[Event] = []
        self._hash = hashlib.sha256()
        r = sc.robot
        self.M = inertia_matrix(r.R, r.lx, r.ly, r.m, r.Iz, r.Iw)
        self.M_inv = np.linalg.inv(self.M)
        self.D_omega = np.full(4, r.mu)
        self.J_plus = jacobian_pinv(r.R, r.lx, r.ly)
        self.scen = scenario_scalars(sc)
        self.traj = trajectory_array(sc.trajectory)
        self.lanes = [self._new_lane(lane) for lane in config.lanes]
        self._qw = np.empty((len(self.lanes), 0, 7))
        self._rows = np.empty((len(self.lanes), 1, K.N_COL))
        n_cols = 1 + len(self.lanes) * (K.N_COL - 1)
        max_cols = [
            1 + j * (K.N_COL - 1) + K.N_SIG - 1 + a for j in range(len(self.lanes)) for a in range(K.A_MAX_E, K.N_ACC)
        ]
        self.recorder = Recorder(n_cols, sc.sample_cap if record else 8, max_cols)
        self._folds = [RowFold()] * len(self.lanes)  # each lane's running fold of the recorded rows (metrics)
        self._dist_init()
        for lane in self.lanes:
            if lane.config.preview:
                self._replan(lane)

    def _new_lane(self, cfg: LaneConfig) -> Lane:
        p = self.config.scenario.initial_pose
        state = np.array([p.X, p.Y, p.theta, 0.0, 0.0, 0.0, 0.0])
        lane = Lane(cfg, state, lane_parameters(cfg, self.dt), no_plan_array(0.0), empty_rule_bases(cfg.rule_capacity))
        lane.margin = MarginSeries(self.dt, self.margin_every)
        return lane

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return self.step_index * self.dt

    @property
    def finished(self) -> bool:
        """Whether the horizon is reached."""
        return self.step_index >= self.total_steps

    # --- stepping -------------------------------------------------------------------------------------

    def advance(self, n_steps: int) -> int:
        """Advance every lane by up to ``n_steps`` steps (stops at the horizon); returns the steps done."""
        n_steps = max(0, min(int(n_steps), self.total_steps - self.step_index))
        done = 0
        while done < n_steps:  # disturbances and ramp updates land between chunks, at their steps
            n = min(CHUNK, n_steps - done, self.steps_to_disturbance)
            self._advance_chunk(n)
            done += n
            if self.step_index >= self._dist_next:
                self._dist_due()
        return done

    @property
    def steps_to_disturbance(self) -> int:
        """Steps until the next disturbance or ramp update is due (at least 1; past the horizon: none due)."""
        return max(1, self._dist_next - self.step_index)

    def run_to_end(self) -> None:
        """Advance to the horizon."""
        self.advance(self.total_steps - self.step_index)

    def _buffers(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Full-rate (q, ω) and sample-row buffers for a chunk of n steps, reused across chunks.

        Both are lane-major, (lane, step, column): each lane's block is C-contiguous whatever the number of lanes,
        so the compiled kernel meets one memory layout and compiles once (:func:`warm`).
        """
        if self._qw.shape[1] < n:
            self._qw = np.empty((len(self.lanes), n, 7))
            self._rows = np.empty((len(self.lanes), n // self.decim + 1 if self.record else 0, K.N_COL))
        return self._qw[:, :n], self._rows

    def _advance_chunk(self, n: int) -> None:
        k0 = self.step_index
        qw, rows = self._buffers(n)
        counts = []
        for j, lane in enumerate(self.lanes):
            counts.append(self._advance_lane(lane, k0, n, qw[j], rows[j]))
        if self.keeps_digest:
            self._hash.update(np.ascontiguousarray(qw.transpose(1, 0, 2), dtype="<f8"))  # step order, lane by lane
        if self.record:
            self._append_samples(k0, counts[0], rows)
        self.step_index += n
        for lane in self.lanes:
            if self.finished and lane.status in ("running", "ready", "paused"):
                lane.status = "finished"

    def _append_samples(self, k0: int, m: int, rows: np.ndarray) -> None:
        """Hand the chunk's m sample rows of every lane to the recorder as one block (t, then lane columns)."""
        block = np.empty((m, 1 + len(self.lanes) * (K.N_COL - 1)))
        block[:, 0] = (k0 + self.decim * _COUNT[:m] + (-k0) % self.decim) * self.dt
        for j in range(len(self.lanes)):
            block[:, 1 + j * (K.N_COL - 1) : 1 + (j + 1) * (K.N_COL - 1)] = rows[j, :m, 1:]
        self.recorder.append(block)

    def _advance_lane(self, lane: Lane, k0: int, n: int, qw: np.ndarray, rows: np.ndarray) -> int:
        expected = len(range((-k0) % self.decim, n, self.decim)) if self.record else 0
        if lane.status == "diverged":
            qw[:] = lane.state
            rows[:expected] = lane.last_row
            return expected
        self._settle_checks(lane, wait=False)
        checked = not self._deferring()
        steps, n_samp, bits = 0, 0, 0
        every = self.margin_every
        decim = self.decim if self.record else 0
        args = self.lane_args(lane)
        checks = np.empty((n // every + 2 if every else 1, 5))
        pending = False
        while steps < n and not bits & K.ST_DIVERGED:
            k = k0 + steps
            m = n - steps if lane.kernel_steps or steps else 1  # the lane's first call is step 0 alone
            t0 = time.perf_counter()
            noise = self._dist_noise(lane, k, m)
            if checked:
                done, samp, b, n_checks, pending = advance_checked(
                    k, m, every, not pending, decim, args, noise, checks, qw[steps:], rows[n_samp:]
                )
            else:
                done, samp, b = _advance_deferring(
                    lane.deferred, k, m, every, decim, args, noise, qw[steps:], rows[n_samp:]
                )
                n_checks = 0
            elapsed = time.perf_counter() - t0
            if not lane.kernel_steps and not steps:  # the lane's first kernel call: dispatch, maybe compilation
                lane.first_call_seconds, lane.first_call_steps = elapsed, done
            lane.kernel_seconds += elapsed
            for step, rho, rho_fast, rho_bar, term in checks[:n_checks].tolist():
                lane.margin.append(int(step), float(rho), float(rho_fast), float(rho_bar), int(term))
            steps, n_samp, bits = steps + done, n_samp + samp, bits | b
            if pending:  # the compiled eigenvalues failed at this check: the full margin by LAPACK
                self._check_margin(lane, k0 + steps)
        lane.kernel_steps += steps
        if n_samp:
            lane.last_row = rows[n_samp - 1].copy()
        if lane.status == "ready":
            lane.status = "running"
        if bits & K.ST_RULES_FULL and lane.status == "running":
            lane.status = "rule capacity reached"
            lane.reason = (
                f"rule capacity of {lane.config.rule_capacity} rules per wheel reached: growth stopped, "
                "the lane runs on with the rules it has"
            )
        if bits & K.ST_DIVERGED:
            qw[steps:] = lane.state
            if lane.last_row is None:
                lane.last_row = np.zeros(K.N_COL)
            rows[n_samp:expected] = lane.last_row
            lane.status = "diverged"
            lane.diverged_at = (k0 + steps) * self.dt
            lane.reason = self._divergence_reason(lane, k0 + steps)
        return expected

    def dry_run(self, n: int) -> tuple[list[Lane], np.ndarray]:
        """Advance copies of the lanes by up to ``n`` steps (not past a disturbance), leaving the run untouched.

        The copies go through the same per-lane stepping as :meth:`advance` (kernel segments, margin checks), so
        their first m steps are bit for bit the run's next m steps. The run's state, samples, digest and step
        are not changed: this relies on ``_advance_lane`` changing only the lane it is given (anything it
        consumed from the simulation itself would be consumed by the look-ahead too). Used to find where an
        event (a rule birth, a divergence) will happen, so that the run can then stop exactly there
        (``omr_core.breaks``).

        Parameters
        ----------
        n : int
            Steps to look ahead (clipped to the horizon, to ``CHUNK`` and to the next disturbance, which only
            :meth:`advance` applies).

        Returns
        -------
        lanes : list of Lane
            The lanes' copies after the look-ahead.
        qw : ndarray, shape (m, n_lanes, 7)
            The copies' full-rate (q, ω) after each of the m steps done.
        """
        n = max(0, min(int(n), CHUNK, self.total_steps - self.step_index, self.steps_to_disturbance))
        shadows = [_shadow(lane, self.dt) for lane in self.lanes]
        qw = np.empty((len(self.lanes), n, 7))  # lane-major, as _buffers
        rows = np.empty((len(self.lanes), n // self.decim + 1 if self.record else 0, K.N_COL))
        for j, lane in enumerate(shadows):
            self._advance_lane(lane, self.step_index, n, qw[j], rows[j])
        return shadows, qw.transpose(1, 0, 2)

    def _lane_margin(self, lane: Lane, step: int) -> Margin:
        """The one-step margin of a lane at its current state, before step ``step`` (method.md §10)."""
        return margin_at(step * self.dt, self.lane_args(lane))

    def lane_args(self, lane: Lane) -> K.LaneArgs:
        """A lane as the compiled code takes it (``_kernel.LaneArgs``): the engine's own arrays, not copies.

        The run's step, reference and nominal M, Dω and J⁺; the lane's plant as it is now (after every
        disturbance), its parameters, plan, state, accumulators and rule bases.
        """
        return K.LaneArgs(
            self.dt, self.traj, lane.scen, self.M, lane.M_inv, self.D_omega, self.J_plus, lane.lp, lane.plan,
            lane.state, lane.omega_d_prev, lane.tau_prev, lane.acc, rule_base(lane.rules),
        )  # fmt: skip

    def _deferring(self) -> bool:
        """Whether this run defers its checks now (:class:`_CheckedLoop`; ``_defer`` overrides it)."""
        return _LOOP.deferring if self._defer is None else self._defer

    def _settle_checks(self, lane: Lane, wait: bool = True) -> None:
        """Compute a lane's deferred checks (:class:`_CheckedLoop`), in step order, into its margin series.

        While the checked loop still compiles, ``wait`` waits for it; otherwise the checks stay deferred.
        """
        if not lane.deferred or (not wait and self._deferring()):
            return
        if _LOOP.deferring:
            _LOOP.compiled.wait()
        for check in lane.deferred:
            t = check.step * self.dt
            if check.birth:
                pose = pose_counts(self.dt, check.lane.lp)
                rho, rho_fast, rho_bar, term, ok = birth_numbers(check.step, check.lane, pose)
                if ok:
                    lane.margin.append(check.step, rho, rho_fast, rho_bar, term)
                continue
            rho, rho_fast, rho_bar, term, ok = margin_check(t, check.lane)
            if not ok and math.isnan(rho_bar):  # as advance_checked's caller does: the full margin by LAPACK
                m = spectral_margin(*jacobian_terms(t, check.lane))
                rho, rho_fast, rho_bar, term = m.rho, m.rho_fast, m.rho, m.term_index
            lane.margin.append(check.step, rho, rho_fast, rho_bar, term)
        lane.deferred.clear()

    def _check_margin(self, lane: Lane, step: int) -> None:
        """Record the full margin (LAPACK fallback, no envelope) before step ``step`` in the lane's series."""
        m = self._lane_margin(lane, step)
        lane.margin.append(step, m.rho, m.rho_fast, m.rho, m.term_index)

    def _divergence_reason(self, lane: Lane, step: int) -> str:
        """Why a lane diverged: the ratio over its limit, if one is, and what the one-step margin saw."""
        self._settle_checks(lane)
        ratios = self._ratios(lane.config)
        at = f"diverged at t = {step * self.dt:.4f} s"
        if ratios["inner"] >= ratios["inner_limit"]:
            head = (
                f"{at}: the inner-loop ratio dt·λmax(M⁻¹H) = {ratios['inner']:.3g} exceeds its "
                f"explicit-Euler limit {ratios['inner_limit']}; lower H or dt"
            )
        elif ratios["adaptation"] >= ratios["adaptation_limit"]:
            head = (
                f"{at}: the adaptation ratio dt·γ/h = {ratios['adaptation']:.3g} exceeds its limit "
                f"{ratios['adaptation_limit']}; raise Γr or lower dt"
            )
        else:
            head = f"{at}: " + self._margin_story(lane, step)
            return (
                f"{head} (both explicit-Euler ratios were below their limits: inner {ratios['inner']:.3g} < "
                f"{ratios['inner_limit']:g}, adaptation {ratios['adaptation']:.3g} < {ratios['adaptation_limit']:g})"
                f"; {NO_RECOVERY}"
            )
        return f"{head}; " + self._margin_story(lane, step) + f"; {NO_RECOVERY}"

    def _margin_story(self, lane: Lane, step: int) -> str:
        """What the margin showed before a divergence at ``step``, and at the last sane state."""
        last = self._lane_margin(lane, step)  # the state was left at its last sane value
        series = lane.margin
        s = series.summary()
        if series.first_alarm is not None:
            if series.alarm_escape:
                why = (
                    f"a rule born there started an escape (a copy of the lane run {LOOK_AHEAD * 1000:g} ms ahead "
                    "diverged)"
                )
            else:
                rate = "∞" if s["max_rate"] is None else f"{s['max_rate']:.3g}"
                why = (
                    f"its envelope ρ̄ (the one-step margin over the phase of F) grew a perturbation faster than "
                    f"{step_limit(self.dt) / self.dt:.3g}/s (up to {rate}/s)"
                )
            return (
                f"the stability margin warned at t = {series.first_alarm:.4f} s: {why}, dominated by the "
                f"{series.alarm_term} ({ADVICE[series.alarm_term]}); ρ reached {series.max_rho:.3g}; at the last "
                f"sane state ρ = {last.rho:.3g} ({last.term})"
            )
        if series.n == 0:
            checked = "was not checked before (margin_rate = 0 or too early)"
        else:
            rate = "–" if s["max_rate"] is None else f"{s['max_rate']:.3g}"
            checked = (
                f"did not warn at any check (largest growth rate of ρ̄ {rate}/s, limit "
                f"{step_limit(self.dt) / self.dt:.3g}/s; ρ up to "
                f"{series.max_rho:.4g}): it grew between checks or across passes"
            )
        return (
            f"the stability margin {checked}; at the last sane state ρ = {last.rho:.3g}, dominated by the "
            f"{last.term} ({ADVICE[last.term]})"
        )

    # --- live changes -----------------------------------------------------------------------------------

    def set(self, scope: str | int, path: str, value: Any, drag: bool = False) -> Event:
        """Apply a live change at the current step and record it.

        A change at the same step as the last recorded event, of the same scope and path, replaces that event
        (its ``old`` kept, this ``new``; dropped when they are equal): the earlier value never acted a step, so
        replay stays exact. A drag's final value that changes nothing turns the drag's last event into the final
        one. Neither for a path that re-plans (each change appended a plan); see :meth:`_record`.

        Parameters
        ----------
        scope : "scenario" or int
            The scenario, or the index of a lane.
        path : str
            Dotted parameter path, e.g. ``"k1"`` or ``"trajectory.amp_x"``.
        value : Any
            The new value, validated against the configuration's bounds and cross-field rules.
        drag : bool
            An intermediate value of a slider drag (recorded as such; see :class:`Event`).

        Returns
        -------
        Event
            The change as recorded (merged with the previous one if it replaced it).

        Raises
        ------
        ConfigError
            Unknown path, value out of range, or a parameter that resets the session.
        """
        kind, lane_index = ("scenario", None) if scope == "scenario" else ("lane", self._lane_index(scope))
        if not is_live(kind, path):
            raise ConfigError(path, f"'{path}' is not live: changing it resets the session", None)
        old = get_value(self.config, kind, lane_index, path)
        self.config = apply_change(self.config, kind, lane_index, path, value)
        new = get_value(self.config, kind, lane_index, path)
        self._apply(kind, lane_index, path)
        event = Event(
            self.step_index, "scenario" if lane_index is None else str(lane_index), path, _plain(old), _plain(new), drag
        )
        return self._record(event)

    def _record(self, event: Event) -> Event:
        """Append a change to the events, or fold it into the last one where that is exact.

        The same step, scope and path as the last event: it replaces that event (the earlier value never acted),
        and both go when the value is back where it was. A drag's final value equal to the value its last drag
        event set: that event becomes the final one (the set changed nothing). Never for a path that re-plans.
        """
        last = self.events[-1] if self.events else None
        if not last or (last.scope, last.path, last.kind) != (event.scope, event.path, "set") or _replans(event.path):
            self.events.append(event)
            return event
        if last.step == event.step:
            merged = Event(event.step, event.scope, event.path, last.old, event.new, event.drag)
            self.events[-1:] = [] if merged.old == merged.new else [merged]
            return merged
        if last.drag and not event.drag and event.old == event.new:
            self.events[-1] = Event(last.step, last.scope, last.path, last.old, last.new)
            return self.events[-1]
        self.events.append(event)
        return event

    def restart_lane(self, lane: int) -> Event:
        """Start lane ``lane`` again at the current step, from the scenario's initial pose and an empty rule base.

        The lane keeps its current parameters; its wheels are at rest and its previous ω_d is the outer loop's
        (eqs. (14)-(16), (1)) at the restart state, so ω̇_d = 0 at the first step, as at a start (method.md §4).
        A preview lane re-plans from the start pose. Accumulated metrics and margin checks run on; a diverged
        lane's time down (diverged at, restarted at) is kept in ``lane.down``. Recorded as an event of kind
        ``"restart"``, so a replay restarts it at the same step.

        Parameters
        ----------
        lane : int
            The lane index.

        Returns
        -------
        Event
            The recorded restart.

        Raises
        ------
        ConfigError
            No such lane, or the run is at its horizon.
        """
        j = self._lane_index(lane)
        if self.finished:
            raise ConfigError("lane", "the run is at its horizon: nothing to restart", "before the horizon")
        ln, fresh = self.lanes[j], self._new_lane(self.lanes[j].config)
        if ln.status == "diverged" and ln.diverged_at is not None:
            ln.down.append((ln.diverged_at, self.time))  # its samples in between repeat the last sane state
        ln.state[:], ln.tau_prev[:] = fresh.state, 0.0
        for name, array in fresh.rules.items():
            ln.rules[name][...] = array
        ln.status, ln.reason, ln.diverged_at = "running" if self.step_index else "ready", "", None
        ln.plan[:] = no_plan_array(0.0)
        if ln.config.preview:
            self._replan(ln)
        ln.omega_d_prev[:] = self._omega_d(ln)
        event = Event(self.step_index, str(j), "", None, None, kind=RESTART)
        self.events.append(event)
        return event

    def _omega_d(self, lane: Lane) -> np.ndarray:
        """The desired wheel speeds of the outer loop at the lane's state and the current step, eqs. (14)-(16), (1)."""
        ref, E, e, v_c, omega_d = np.empty(6), np.empty(3), np.empty(3), np.empty(3), np.empty(4)
        reference_point(self.time, self.traj, lane.plan, ref)
        rot = tracking_errors(lane.state[0:3], ref, E, e)
        outer_loop(rot, ref, e, lane.lp[K.LP_K1 : K.LP_K3 + 1], v_c)
        wheel_speeds(v_c, self.scen[K.SC_R], self.scen[K.SC_L], omega_d)
        return omega_d

    def apply_event(self, event: Any) -> Event:
        """Apply a recorded event (an :class:`Event` or a run file's record) at the current step: replay's door."""
        if getattr(event, "kind", "set") == RESTART:
            return self.restart_lane(int(event.scope))
        scope = "scenario" if event.scope == "scenario" else int(event.scope)
        return self.set(scope, event.path, event.new, drag=getattr(event, "drag", False))

    def _lane_index(self, scope: str | int) -> int:
        try:
            index = int(scope)
        except (TypeError, ValueError):
            raise ConfigError("lane", f"unknown scope {scope!r}", "'scenario' or a lane index") from None
        if not 0 <= index < len(self.lanes):
            raise ConfigError("lane", f"no lane {index}", f"0..{len(self.lanes) - 1}")
        return index

    def _apply(self, kind: str, lane_index: int | None, path: str) -> None:
        sc = self.config.scenario
        if kind == "scenario":
            self.scen[:] = scenario_scalars(sc)
            self._dist_refresh()
            if path.startswith("trajectory"):
                self.traj[:] = trajectory_array(sc.trajectory)
                for lane in self.lanes:
                    if lane.config.preview:
                        self._replan(lane)
                    else:
                        lane.plan[:] = no_plan_array(0.0)
            return
        lane = self.lanes[lane_index]
        lane.config = self.config.lanes[lane_index]
        lane.lp[:] = lane_parameters(lane.config, self.dt)
        if path in REPLAN_PATHS:
            if lane.config.preview:
                self._replan(lane)
            else:
                lane.plan[:] = no_plan_array(0.0)  # PS off: the reference jumps back to Pd(t)

    def _replan(self, lane: Lane) -> None:
        """Preview re-plan from the robot's current position (method.md §7, §7.5)."""
        cfg, t_now = lane.config, self.time
        phase_now = phase_at(t_now, lane.plan, lane.base_shift)
        plan = plan_entry(
            t_now,
            phase_now,
            (lane.state[0], lane.state[1]),
            self.traj,
            cfg.kappa,
            cfg.D_min,
            self.config.scenario.horizon,
            eps_lag=cfg.eps_lag,
            tf_floor=cfg.tf_floor,
        )
        lane.replans += 1
        lane.lag = (lag_at(self.traj, (lane.state[0], lane.state[1]), phase_now), phase_now)
        if plan is None:
            lane.plan[:] = no_plan_array(phase_now - t_now)
        else:
            lane.base_shift = phase_now - t_now
            lane.plan[:] = plan.to_array()
            lane.plans.append(plan)

    # --- read-out ---------------------------------------------------------------------------------------

    def signal_columns(self) -> dict[str, int]:
        """Where each named signal sits in the recorder's rows: ``t`` and ``L{j}.{name}`` → column index."""
        out = {"t": 0}
        for j in range(len(self.lanes)):
            base = 1 + j * (K.N_COL - 1)
            out.update({f"L{j}.{name}": base + c for c, name in enumerate(SIGNAL_NAMES)})
        return out

    def columns(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Name the columns of recorder rows: ``t`` and ``L{j}.{name}`` (signals only)."""
        return {name: rows[:, c] for name, c in self.signal_columns().items()}

    def samples(self) -> dict[str, np.ndarray]:
        """All retained decimated samples, columnar."""
        return self.columns(self.recorder.rows)

    def rule_bases(self, lane: int) -> list[dict[str, list]]:
        """Snapshot of each wheel's rule base (id, centre, width, θ, born), sorted by centre."""
        return [rule_base_snapshot(i, self.lanes[lane].rules) for i in range(4)]

    def last_access(self, lane: int) -> list[dict[str, Any]]:
        """Per wheel: the input ω_i and the ids of the rules accessed at the last step."""
        r = self.lanes[lane].rules
        out = []
        for i in range(4):  # scalar indexing: numpy's fancy indexing releases the GIL even for three elements
            ids = r["rule_id"][i]
            pos = r["acc_idx"][i, : r["acc_n"][i]].tolist()
            out.append({"omega": float(self.lanes[lane].state[3 + i]), "ids": [int(ids[p]) for p in pos]})
        return out

    def metrics(self, lane: int, t0: float | None = None, t1: float | None = None) -> dict[str, Any]:
        """Metrics of one lane over the window [t0, t1] (default: the whole run so far); see :mod:`metrics`."""
        times, cols = lane_columns(self.recorder.rows, lane)
        L = self.lanes[lane]
        record = LaneRecord(
            times,
            cols,
            L.acc,
            L.rules["n_rules"],
            self.time,
            self.record,
            time_per_step_us(L),
            lambda: self._fold(lane),
        )
        return window_metrics(record, t0, t1)

    def _fold(self, lane: int) -> RowFold:
        """The running :class:`RowFold` of every recorded row of ``lane``, folded on over the rows appended since.

        It folds again from the first row once the recorder has thinned its rows (which changes them). A new
        fold replaces the old one whole: a read from another thread meanwhile folds the same rows again, never
        twice into one fold.
        """
        rec, fold = self.recorder, self._folds[lane]
        if fold.thinned != rec.thinned:
            fold = RowFold(thinned=rec.thinned)
        fold = fold.fold(*lane_columns(rec.rows[fold.rows :], lane))
        self._folds[lane] = fold
        return fold

    def peak_torque(self, lane: int, t0: float, t1: float) -> float:
        """Largest wheel torque max_i |τ_i| [N·m] of one lane over [t0, t1], at the recorded samples."""
        return peak_torque(*lane_columns(self.recorder.rows, lane), t0, t1)

    def digest(self) -> str:
        """SHA-256 (hex) over the full-rate (q, ω) of every lane, float64 little-endian, step order."""
        if not self.keeps_digest:
            raise RuntimeError("this run keeps no digest: Simulation(config, digest=False)")
        return self._hash.copy().hexdigest()

    def stability(self, lane: int) -> dict[str, float]:
        """Both stability ratios of method.md §10 for a lane (:func:`omr_core.dynamics.stability_ratios`)."""
        return self._ratios(self.lanes[lane].config)

    def _ratios(self, lane: LaneConfig) -> dict[str, float]:
        return stability_ratios(self.M, lane.H, self.dt, None if lane.controller == "smc" else lane.Gamma_r)

    def margin(self, lane: int) -> Margin:
        """The one-step margin ρ of a lane at its current state (method.md §10), computed now."""
        return self._lane_margin(self.lanes[lane], self.step_index)

    def margins(self, lane: int) -> dict[str, np.ndarray]:
        """A lane's recorded margin checks: ``t`` [s], ``rho``, ``rho_fast``, ``rho_bar``, ``term`` (into ``TERMS``)."""
        self._settle_checks(self.lanes[lane])
        return self.lanes[lane].margin.arrays()

    def margin_summary(self, lane: int) -> dict[str, Any]:
        """A lane's maximum ρ (time, term), first ρ > 1, largest growth rate of ρ̄ and first alarm (None: never)."""
        self._settle_checks(self.lanes[lane])
        return self.lanes[lane].margin.summary()


def _shadow(lane: Lane, dt: float) -> Lane:
    """A copy of a lane whose stepping leaves the original as it was (its own arrays and margin series)."""
    arrays = {name: getattr(lane, name).copy() for name in ("state", "lp", "plan", "omega_d_prev", "tau_prev", "acc")}
    rules = {name: a.copy() for name, a in lane.rules.items()}
    last = None if lane.last_row is None else lane.last_row.copy()
    return replace(
        lane,
        **arrays,
        rules=rules,
        plans=list(lane.plans),
        last_row=last,
        margin=MarginSeries(dt, lane.margin.every),
        deferred=[],
    )


def _advance_deferring(
    deferred: list[DeferredCheck],
    k0: int,
    n: int,
    every: int,
    decim: int,
    lane: K.LaneArgs,
    noise: np.ndarray,
    qw_out: np.ndarray,
    samp_out: np.ndarray,
) -> tuple[int, int, int]:
    """``margin.advance_checked`` with its checks deferred (:class:`_CheckedLoop`).

    The plain kernel runs in the same segments, and a copy of the lane at each check is appended to ``deferred``
    (:func:`_lane_copy`). Returns ``(steps, samples, bits)``. A check due at k0 is always kept: a deferring run
    has no LAPACK fallback that did it already.
    """
    steps, n_samp, bits = 0, 0, 0
    while steps < n and not bits & K.ST_DIVERGED:
        k = k0 + steps
        if check_due(k, every):
            deferred.append(DeferredCheck(k, _lane_copy(lane, cut=True)))
        done, samp, b = K.advance_lane(
            k, segment(k, n - steps, every), decim, lane, noise[steps:], qw_out[steps:], samp_out[n_samp:]
        )
        steps, n_samp, bits = steps + done, n_samp + samp, bits | b
        if every > 0 and b & K.ST_BORN and not b & K.ST_DIVERGED:  # as advance_checked: a check after the birth
            deferred.append(DeferredCheck(k0 + steps, _lane_copy(lane, cut=False), birth=True))
    return steps, n_samp, bits


def _lane_copy(lane: K.LaneArgs, cut: bool) -> K.LaneArgs:
    """A copy of every array of a lane (``K.LaneArgs``), for a deferred check.

    ``cut`` keeps of each (4, cap) rule array only the rules in use, which is all a regular check reads; a birth
    check's look-ahead may grow rules, so it gets them whole. Order K keeps the layouts, so the compiled check
    sees the same types as the live one.
    """
    used = max(1, int(lane.rules.n_rules.max())) if cut else None
    rules = RuleBase(*(a[:, :used].copy() if a.ndim == 2 else a.copy() for a in lane.rules))
    return K.LaneArgs(*(a.copy(order="K") if isinstance(a, np.ndarray) else a for a in lane[:-1]), rules)


def _replans(path: str) -> bool:
    """Whether a change of ``path`` re-plans the preview (and appends a plan, even to the same value)."""
    return path in REPLAN_PATHS or path.startswith("trajectory")


def _plain(value: Any) -> Any:
    """Turn a config value into plain JSON types."""
    if hasattr(value, "model_dump"):
        return value.model_dump()
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError("non-finite value")
    return value


def warm() -> None:
    """Compile (or load from the cache) every kernel: :func:`warm_kernel`, then :func:`warm_checks`.

    One run serves every lane count: the kernel's arrays have the same types and layouts whatever the number of
    lanes (the lane-major buffers of ``Simulation._buffers``), so numba compiles it once.
    """
    warm_kernel()
    warm_checks()


def defer_checks() -> None:
    """From now until :func:`warm_checks` returns, runs defer their live checks (:class:`_CheckedLoop`)."""
    _LOOP.deferring = True


def warm_kernel() -> None:
    """Compile (or load) what a run's first steps need: the plain kernel (checks deferred) and the preview."""
    _tiny_run(defer=True)


def warm_checks() -> None:
    """Compile (or load) the checked loop; from then on runs use it and compute the checks they deferred."""
    try:
        _tiny_run(defer=False)
    finally:
        _LOOP.deferring = False
        _LOOP.compiled.set()


def _tiny_run(defer: bool) -> None:
    """A 0.01 s run of the Fig. 15 preset (both controllers, a preview plan), its checks deferred or not."""
    from .scenarios import get_preset

    cfg = get_preset("fig15_line_preview")
    sim = Simulation(cfg.model_copy(update={"scenario": cfg.scenario.model_copy(update={"horizon": 0.01})}))
    sim._defer = defer
    sim.run_to_end()
