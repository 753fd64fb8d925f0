"""What a run costs, from its configuration alone, and the budget that bounds it before any work.

One model for every entry point (docs/protocol.md §7.1): a session's creation, a parameter change that
resets it, a run import, every point of a tuning job (:mod:`omr_core.tuning.jobcost`) and the CLI compute
the same :class:`Cost` from the same five numbers (:class:`Scale`) and check it against one :class:`Budget`.

- **steps** per lane: ``round(horizon / dt)``; a run simulates ``lanes × steps`` lane-steps.
- **recorded rows**: the recorder keeps one row every ``decim = max(1, round(1 / (dt · record_rate)))``
  steps, at most ``sample_cap`` (rounded up to even) rows: ``rows = min(cap, ⌈steps / decim⌉)``.
- **recorded bytes**: ``rows × (8 · (1 + lanes · (N_COL − 1)) + 16)``: a float64 per column (time, then
  each lane's columns) plus the row's sequence number and counter (:class:`omr_core.recorder.Recorder`).
- **frame bytes**: the rows one frame carries at the fastest playback (speed ``SPEED_RANGE[1]`` simulated
  seconds per wall second, ``frame_rate`` frames per second), at most every row kept, times the frame's
  numbers per row (time and each lane's signals) times :data:`FRAME_BYTES_PER_NUMBER`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field

from . import _kernel as K
from .config import MAX_HORIZON, MAX_LANES, SPEED_RANGE, RunConfig
from .errors import Allowed, ConfigError, num_text

MIB = 2**20
ROW_OVERHEAD = 16  # bytes per recorded row besides its values: sequence number and counter (int64 each)
FRAME_BYTES_PER_NUMBER = 14  # the longest number a frame writes: '-1.234567e-05,' (7 significant digits)
N_SIGNALS = len(K.SIGNAL_COLUMNS)  # signals per lane in a frame


@dataclass(frozen=True)
class Scale:
    """The five numbers a run's cost depends on."""

    lanes: int
    horizon: float
    dt: float
    record_rate: float
    sample_cap: int

    @classmethod
    def of(cls, config: RunConfig, lanes: int | None = None) -> Scale:
        """The scale of a configuration (``lanes`` overrides its lane count, e.g. one tuned lane)."""
        sc = config.scenario
        n = len(config.lanes) if lanes is None else lanes
        return cls(n, sc.horizon, sc.dt, sc.record_rate, sc.sample_cap)


@dataclass(frozen=True)
class Cost:
    """What one run costs (module docstring)."""

    steps: int
    lane_steps: int
    rows: int
    row_bytes: int
    recorded_bytes: int
    frame_rows: int
    frame_bytes: int


def row_bytes(lanes: int) -> int:
    """Bytes of one recorded row of ``lanes`` lanes."""
    return 8 * (1 + lanes * (K.N_COL - 1)) + ROW_OVERHEAD


def frame_row_bytes(lanes: int) -> int:
    """Bytes of one row in a frame of ``lanes`` lanes, at most."""
    return (1 + lanes * N_SIGNALS) * FRAME_BYTES_PER_NUMBER


def cost(scale: Scale, frame_rate: float) -> Cost:
    """The cost of a run of this scale (module docstring), streamed at ``frame_rate`` frames per second."""
    steps = round(scale.horizon / scale.dt)
    decim = max(1, round(1.0 / (scale.dt * scale.record_rate)))  # as Simulation records
    rows = min(scale.sample_cap + scale.sample_cap % 2, -(-steps // decim))
    frame_rows = min(rows, math.ceil(SPEED_RANGE[1] / (scale.dt * decim) / frame_rate))
    rb = row_bytes(scale.lanes)
    return Cost(
        steps=steps,
        lane_steps=steps * scale.lanes,
        rows=rows,
        row_bytes=rb,
        recorded_bytes=rows * rb,
        frame_rows=frame_rows,
        frame_bytes=frame_rows * frame_row_bytes(scale.lanes),
    )


class Budget(BaseModel):
    """The most one session or job may cost (the server's settings, docs/protocol.md §7.1)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    max_lanes: int = Field(MAX_LANES, ge=1, le=MAX_LANES, description="Lanes per session.")
    max_horizon: float = Field(MAX_HORIZON, gt=0, le=MAX_HORIZON, description="Longest horizon [s].")
    session_bytes: int = Field(512 * MIB, ge=MIB, description="Recorded bytes of one session or one point [bytes].")
    frame_bytes: int | None = Field(
        32 * MIB, ge=MIB, description="Bytes of one frame at the fastest playback [bytes]; None: no frames (the CLI)."
    )
    frame_rate: float = Field(30.0, gt=0, le=60.0, description="Frames per second of a session [Hz].")
    job_steps: float = Field(2e9, gt=0, description="Lane-steps of one tuning job [steps].")
    job_bytes: int = Field(1024 * MIB, ge=MIB, description="Recorded bytes of the points in flight, all jobs [bytes].")

    @classmethod
    def local(cls, max_memory_mb: float) -> Budget:
        """The CLI's budget: ``max_memory_mb`` for the run or a job's points in flight, no frames, any steps."""
        n = int(max_memory_mb * MIB)
        return cls(session_bytes=n, frame_bytes=None, job_steps=math.inf, job_bytes=n)


def _mib(n: float) -> str:
    return f"{n / MIB:.4g} MiB"


def check_run(config: RunConfig, budget: Budget) -> Cost:
    """The cost of a session's (or an imported run's) configuration; refuse it above the budget.

    Parameters
    ----------
    config : RunConfig
        The configuration.
    budget : Budget
        The limits.

    Returns
    -------
    Cost
        The run's cost.

    Raises
    ------
    ConfigError
        Code ``limit``, naming the field to change (``lanes``, ``scenario.horizon``, ``scenario.sample_cap``
        or ``scenario.record_rate``) and, in ``allowed``, the largest value that fits with the others.
    """
    return check_scale(Scale.of(config), budget, "scenario.")


def check_scale(scale: Scale, budget: Budget, prefix: str, what: str = "a session") -> Cost:
    """:func:`check_run` on a :class:`Scale`; fields are ``prefix`` + the scenario field."""
    if scale.lanes > budget.max_lanes:
        raise ConfigError(
            "lanes", f"at most {budget.max_lanes} lanes per session", Allowed(max=budget.max_lanes), "limit"
        )
    if scale.horizon > budget.max_horizon:
        raise ConfigError(
            f"{prefix}horizon",
            f"at most {budget.max_horizon:g} s on this server",
            Allowed.interval(0, budget.max_horizon, lo_open=True),
            "limit",
        )
    c = cost(scale, budget.frame_rate)
    if c.recorded_bytes > budget.session_bytes:
        cap = max(256, budget.session_bytes // c.row_bytes // 2 * 2)
        raise ConfigError(
            f"{prefix}sample_cap",
            f"{scale.lanes} lane(s) recording {c.rows} rows would hold {_mib(c.recorded_bytes)}; this server allows "
            f"{_mib(budget.session_bytes)} for {what} (a smaller sample_cap, a lower record_rate or a shorter horizon)",
            Allowed(max=cap, max_bytes=budget.session_bytes, text=f"sample_cap ≤ {cap} with {scale.lanes} lane(s)"),
            "limit",
        )
    if budget.frame_bytes is not None and c.frame_bytes > budget.frame_bytes:
        rows = budget.frame_bytes // frame_row_bytes(scale.lanes)
        rate = min(1.0 / scale.dt, max(1.0, rows * budget.frame_rate / SPEED_RANGE[1]))
        raise ConfigError(
            f"{prefix}record_rate",
            f"one frame at speed {SPEED_RANGE[1]:g} would carry {c.frame_rows} rows of {scale.lanes} lane(s), "
            f"{_mib(c.frame_bytes)}; this server allows {_mib(budget.frame_bytes)} per frame",
            Allowed(
                max=math.floor(rate), text=f"record_rate ≤ {num_text(math.floor(rate))} Hz with {scale.lanes} lane(s)"
            ),
            "limit",
        )
    return c
