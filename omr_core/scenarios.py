"""Presets that reproduce each paper figure, method.md §9 and §13, and trajectory shape helpers.

=========================  ==========  ==============================================
preset                     figure      scenario
=========================  ==========  ==============================================
fig8_figure_eight          8-11        eq. (28), SMC vs SOFNN-SMC, PS off, T = 8π
fig12_large_figure_eight   12          eq. (30), SMC vs SOFNN-SMC, PS off, T = 8π
fig13_approximation        13          eq. (28), SOFNN-SMC, F against F̂
fig14_rule_growth          14          eq. (30), SOFNN-SMC, R_i and FR_i
fig15_line_preview         15          eq. (31), SOFNN-SMC with and without PS, T = 10 s
fig16_circle_preview       16          eq. (32), SOFNN-SMC with and without PS, T = 4π
fig16_entry_sweep          16 (P4)     eq. (32), four PS lanes, (κ, D_min) from (1, 0.1) to (6, 0.6)
fig8_kick                  8 + kick    eq. (28), SMC vs SOFNN-SMC, a 20 N·s sideways kick at t = 10 s
fig8_payload               8 + load    eq. (28), SMC vs SOFNN-SMC, the plant's mass doubles at t = 12 s
rounded_square_turn        –           a rounded square (not harmonic), SMC vs SOFNN-SMC, heading swinging
=========================  ==========  ==============================================

Symbols
-------
=========  ===========  ======  =====
code       paper        unit    shape
=========  ===========  ======  =====
ax, ay     amplitudes   m       scalar
w          frequency    rad/s   scalar
r          radius       m       scalar
v          line speed   m/s     scalar
=========  ===========  ======  =====
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import ConfigError, LaneConfig, PoseConfig, RunConfig, ScenarioConfig, TrajectoryConfig
from .disturbances import Kick, MassStep, ScheduledDisturbance
from .trajectories import FAMILIES, period, trajectory_params

# Okabe-Ito, colour-blind safe, in the order lanes take them.
PALETTE = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442", "#000000")


def _family(**params: float) -> TrajectoryConfig:
    """A member of the harmonic family: the given numbers, every other of its fields 0."""
    return TrajectoryConfig(**({name: 0.0 for name in FAMILIES["harmonic"].fields} | params))


def figure_eight(ax: float, ay: float, w: float, *, cx: float = 0.0, cy: float = 0.0) -> TrajectoryConfig:
    r"""Figure-of-eight: y at frequency w, x at w/2, eqs. (28) and (30).

    .. math:: x_d = c_x + a_x \sin(w t / 2), \qquad y_d = c_y + a_y \sin(w t)

    Parameters
    ----------
    ax, ay : float
        Amplitudes along X and Y [m].
    w : float
        Angular frequency of y_d [rad/s]; the period is 4π/w.
    cx, cy : float
        Centre [m].

    Returns
    -------
    TrajectoryConfig
    """
    return _family(centre_x=cx, amp_x=ax, freq_x=w / 2, centre_y=cy, amp_y=ay, freq_y=w)


def circle(r: float, w: float, cx: float = 0.0, cy: float = 0.0) -> TrajectoryConfig:
    r"""Clockwise circle starting at its top, eq. (32).

    .. math:: x_d = c_x + r \sin(w t), \qquad y_d = c_y + r \cos(w t)

    Parameters
    ----------
    r : float
        Radius [m].
    w : float
        Angular rate [rad/s].
    cx, cy : float
        Centre [m].

    Returns
    -------
    TrajectoryConfig
    """
    return _family(
        centre_x=cx, amp_x=r, freq_x=w, centre_y=cy, amp_y=r, freq_y=w, phase_y=math.pi / 2
    )  # sin(w t + π/2) = cos(w t)


def line_sine(v: float, a: float, w: float, y0: float) -> TrajectoryConfig:
    r"""Straight line along X with a sine across it, eq. (31).

    .. math:: x_d = v t, \qquad y_d = y_0 + a \sin(w t)

    Parameters
    ----------
    v : float
        Speed along X [m/s].
    a : float
        Amplitude of the sine [m].
    w : float
        Its angular frequency [rad/s].
    y0 : float
        Offset of the line [m].

    Returns
    -------
    TrajectoryConfig
    """
    return _family(speed_x=v, amp_y=a, freq_y=w, centre_y=y0)


def trajectory_array(cfg: TrajectoryConfig) -> np.ndarray:
    """Kernel parameter array ``traj`` of a trajectory config.

    Parameters
    ----------
    cfg : TrajectoryConfig
        The trajectory.

    Returns
    -------
    ndarray, shape (N_TRAJ,)
        See :func:`omr_core.trajectories.trajectory_params`.
    """
    return trajectory_params(**cfg.model_dump())


@dataclass(frozen=True)
class Preset:
    """A named configuration reproducing one paper figure.

    ``transient`` [s], where set, is when the start transient is over: the page's metrics and the error
    charts' autoscale leave [0, transient) out by default, so the figure's headline (e.g. Fig. 8's ~50×) shows
    while the run is still short of the [T/2, T] window of method.md §13.
    """

    name: str
    title: str
    figure: str
    what_to_watch: str
    config: RunConfig
    transient: float | None = None


EQ28 = figure_eight(0.1, 0.2, 1.0)  # xd = 0.1 sin(0.5t), yd = 0.2 sin(t)
EQ30 = figure_eight(1.0, 2.0, 1.0)  # xd = sin(0.5t), yd = 2 sin(t)
EQ31 = line_sine(1.0, 0.25, 1.0, 2.0)  # xd = t, yd = 0.25 sin(t) + 2
EQ32 = circle(0.3, 1.0, -0.2, -0.1)  # xd = 0.3 sin(t) - 0.2, yd = 0.3 cos(t) - 0.1


def _lane(j: int, name: str, controller: str = "sofnn_smc", **kw: object) -> LaneConfig:
    return LaneConfig(name=name, controller=controller, colour=PALETTE[j], **kw)


def _run(
    name: str,
    traj: TrajectoryConfig,
    horizon: float,
    lanes: list[LaneConfig],
    pose: tuple[float, float, float] = (0.1, 0.2, 0.0),
) -> RunConfig:
    scenario = ScenarioConfig(
        trajectory=traj, horizon=horizon, initial_pose=PoseConfig(X=pose[0], Y=pose[1], theta=pose[2])
    )
    return RunConfig(scenario=scenario, lanes=lanes, preset=name)


def _race(name: str, traj: TrajectoryConfig) -> RunConfig:
    return _run(name, traj, 8 * math.pi, [_lane(0, "SMC", "smc"), _lane(1, "SOFNN-SMC")])


def _preview_pair(name: str, traj: TrajectoryConfig, horizon: float, pose: tuple) -> RunConfig:
    return _run(name, traj, horizon, [_lane(0, "SOFNN-SMC + PS", preview=True), _lane(1, "SOFNN-SMC, no PS")], pose)


_SWEEP = ((1.0, 0.1), (2.0, 0.2), (4.0, 0.4), (6.0, 0.6))


def rounded_square(side: float, r: float, v: float, turn: float = 0.0, heading: float = 0.0) -> TrajectoryConfig:
    """A rounded square centred at the origin (trajectories.py, family rounded_square).

    Parameters
    ----------
    side, r : float
        Side of the square and radius of its corners [m].
    v : float
        Speed along the path [m/s].
    turn, heading : float
        The heading swings by ``turn`` about ``heading`` once per lap [rad].

    Returns
    -------
    TrajectoryConfig
    """
    return TrajectoryConfig(family="rounded_square", side=side, corner_radius=r, speed=v, turn=turn, heading=heading)


SQUARE = rounded_square(2.0, 0.4, 0.3, turn=0.5)


def _disturbed(name: str, at: float, disturbance: object) -> RunConfig:
    """The Fig. 8 race with one scheduled disturbance hitting both lanes at ``at`` [s]."""
    cfg = _race(name, EQ28)
    return cfg.model_copy(update={"disturbances": [ScheduledDisturbance(at=at, disturbance=disturbance)]})


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(
            "fig8_figure_eight",
            "Figure-eight: SMC vs SOFNN-SMC",
            "Figs. 8-11",
            "SOFNN-SMC's error is ~50× smaller than SMC's after the first period: watch the e_x, e_y charts "
            "and the rule count settle at 2-5 rules per wheel.",
            _race("fig8_figure_eight", EQ28),
            transient=3.0,
        ),
        Preset(
            "fig12_large_figure_eight",
            "Larger figure-eight (10× range)",
            "Fig. 12",
            "At ten times the range SOFNN-SMC still tracks to under a millimetre while SMC drifts by "
            "centimetres; compare the two paths on the XY chart.",
            _race("fig12_large_figure_eight", EQ30),
            transient=3.0,
        ),
        Preset(
            "fig13_approximation",
            "Approximating the uncertainty F",
            "Fig. 13",
            "Watch F̂_i follow F_i within a second on every wheel; wheels 1 and 2, driven by the fast "
            "10 sin(ω + 10t) terms, fluctuate most.",
            _run("fig13_approximation", EQ28, 8 * math.pi, [_lane(0, "SOFNN-SMC")]),
        ),
        Preset(
            "fig14_rule_growth",
            "Rule growth of the self-organizing network",
            "Fig. 14",
            "Rules R_i grow during the first period, to about 20 per wheel, then level off, while only a few "
            "rules (FR_i ≤ 5) fire at any step: local access keeps each step cheap.",
            _run("fig14_rule_growth", EQ30, 8 * math.pi, [_lane(0, "SOFNN-SMC")]),
        ),
        Preset(
            "fig15_line_preview",
            "Line: with and without preview",
            "Fig. 15",
            "Without preview the robot first backs up toward the lagging start and makes a corner; with "
            "preview it joins the line smoothly along the Bezier curve, with a lower peak torque.",
            _preview_pair("fig15_line_preview", EQ31, 10.0, (1.0, 1.5, 0.0)),
        ),
        Preset(
            "fig16_circle_preview",
            "Circle: with and without preview",
            "Fig. 16",
            "Preview still removes the reversal at the start, but the entry is short and sharp because the "
            "robot is only 8 cm from the circle: better than no preview, not excellent.",
            _preview_pair("fig16_circle_preview", EQ32, 4 * math.pi, (0.0, 0.0, 0.0)),
        ),
        Preset(
            "fig16_entry_sweep",
            "Circle: longer entry distance, smoother entry",
            "Fig. 16 (check P4)",
            "The longer the entry distance D_min, the gentler the turn onto the circle: compare the four "
            "Bezier entries and the heading changes from D_min = 0.1 m to 0.6 m.",
            _run(
                "fig16_entry_sweep",
                EQ32,
                4 * math.pi,
                [
                    _lane(j, f"PS κ={k:g}, D_min={d:g} m", preview=True, kappa=k, D_min=d)
                    for j, (k, d) in enumerate(_SWEEP)
                ],
                (0.0, 0.0, 0.0),
            ),
        ),
        Preset(
            "fig8_kick",
            "Figure-eight: a kick at 10 s",
            "Figs. 8-11, disturbed",
            "At t = 10 s both robots get the same 20 N·s sideways kick (+Y, world frame; Δv ≈ 1.1 m/s): the inner "
            "loop cancels it within milliseconds with a torque spike of about 450 N·m, SOFNN-SMC's e_p jumps about "
            "fourfold (to ~0.5 mm) and is back near its band within half a second while its rule bases grow to "
            "cover the new wheel speeds, and SMC's ~6 mm error hardly notices.",
            _disturbed("fig8_kick", 10.0, Kick(impulse=20.0, direction=90.0)),
            transient=3.0,
        ),
        Preset(
            "fig8_payload",
            "Figure-eight: payload doubles at 12 s",
            "Figs. 8-11, disturbed",
            "At t = 12 s the plant's mass doubles (10 → 20 kg) while both controllers keep their nominal M, and "
            "almost nothing changes (both RMS errors within 1 % of the undisturbed run): eq. (28) asks for "
            "accelerations of at most 0.2 m/s², so the missing M ω̇_d is a fraction of a N·m against the ~10 N·m of F, "
            "and the stiff inner loop (H = 20) absorbs it; compare with the kick preset.",
            _disturbed("fig8_payload", 12.0, MassStep(m=20.0)),
            transient=3.0,
        ),
        Preset(
            "rounded_square_turn",
            "Rounded square, turning while it translates",
            "beyond the paper",
            "A path no sine makes, straights joined by quarter circles, while the heading swings ±0.5 rad once per "
            "24.4 s lap: the omnidirectional robot turns as it translates. SOFNN-SMC's error stays about 100× below "
            "SMC's (RMS e_p over the second half-lap 0.08 mm against 8.5 mm) with 4 rules per wheel.",
            _run(
                "rounded_square_turn",
                SQUARE,
                period(trajectory_array(SQUARE)),  # one lap
                [_lane(0, "SMC", "smc"), _lane(1, "SOFNN-SMC")],
                (-0.6, -1.0, 0.0),
            ),
        ),
    )
}


def get_preset(name: str) -> RunConfig:
    """Return a fresh copy of a preset's configuration.

    Parameters
    ----------
    name : str
        A key of :data:`PRESETS`.

    Returns
    -------
    RunConfig
        A deep copy, safe to change.

    Raises
    ------
    ConfigError
        For an unknown name.
    """
    if name not in PRESETS:
        raise ConfigError("preset", f"unknown preset {name!r}", ", ".join(PRESETS))
    return PRESETS[name].config.model_copy(deep=True)
