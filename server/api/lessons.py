"""Lessons: guided steps through the paper's figures, read from JSON files a lecturer can edit.

Each ``lessons/*.json`` file is one lesson (README "Lessons"). Files are data from the disk, so every one is
bounded in size, parsed strictly and checked against the presets and the configuration before it is
served; a bad file is left out and reported by name, the others are still served.

A lesson states what the class should see as claims (:class:`LessonClaim`): a metric of one lane over a
window, smaller, larger or similar by a factor against another lane or against the same run without the
change. :func:`check_claims` runs the lesson through the engine and measures them.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, computed_field, model_validator

from omr_core.checks import turning
from omr_core.config import ConfigError, LaneIndex, RunConfig, apply_change
from omr_core.engine import Simulation
from omr_core.errors import field_path
from omr_core.scenarios import PRESETS

MAX_FILES = 100
MAX_FILE_BYTES = 65_536
MAX_CLAIMS = 4
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}\.json$")

# what a claim can measure over its window: (in words, unit)
CLAIM_METRICS = {
    "rms_e_p": ("RMS position error e_p", "m"),
    "max_e_p": ("largest position error e_p", "m"),
    "rms_e_theta": ("RMS heading error e_θ", "rad"),
    "peak_tau": ("peak wheel torque max |τ_i|", "N·m"),
    "effort": ("control effort Σ τ² dt", "N²·m²·s"),
    "rules": ("rule count R_1 + … + R_4 (at the window's end)", ""),
    "turning": ("total turning of the velocity direction", "deg"),
    "mean_s": ("mean |s|", "rad/s"),
    "mean_band": ("mean band |F − F̂|/λmin(H) of eq. (27)", "rad/s"),
    "mean_f_err": ("mean |F − F̂|", "N·m"),
}


class LessonChange(BaseModel):
    """The one parameter change a lesson asks for (the same shape as a ``set``)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    scope: Literal["scenario", "lane"]
    lane: LaneIndex | None = Field(None, description="Lane index when scope is 'lane'.")
    path: str = Field(min_length=1, max_length=80, pattern=r"^[A-Za-z_][A-Za-z0-9_.]*$")
    value: float | bool | str | list[float] = Field(description="The new value.")
    label: str = Field("", max_length=200, description="What the change is, in words.")
    at: float = Field(0.0, ge=0.0, le=1e4, description="When the lesson's claims apply the change [s].")


class LessonClaim(BaseModel):
    """What the class should see, as a measurement of one lane over a window, against another lane or without.

    ``metric`` of ``lane`` over ``window`` is ``direction`` by ``factor`` against ``versus``: a lane index of
    the same run, or ``"without"``: the same lane in the run without the change. ``smaller``: value · factor
    ≤ other; ``larger``: value ≥ other · factor; ``similar``: neither is more than ``factor`` times the other.
    """

    model_config = ConfigDict(extra="forbid", strict=True)

    metric: Literal[tuple(CLAIM_METRICS)] = Field(description="What is measured (CLAIM_METRICS).")  # type: ignore[valid-type]
    lane: LaneIndex
    window: list[float] = Field(
        min_length=2, max_length=2, description="[t0, t1] [s], 0 ≤ t0 < t1 ≤ the preset's horizon."
    )
    direction: Literal["smaller", "larger", "similar"]
    factor: float = Field(
        ge=1.0, le=1e6, description="At least this many times smaller or larger; for similar, at most."
    )
    versus: LaneIndex | Literal["without"] = Field(description="Another lane, or 'without' the lesson's change.")


class Lesson(BaseModel):
    """One lesson: a short text, a preset, a change to make, a question and what the class should see."""

    model_config = ConfigDict(extra="forbid", strict=True)

    id: str = Field(min_length=1, max_length=64, description="The file's name without .json.")
    title: str = Field(min_length=1, max_length=120)
    figure: str = Field("", max_length=40, description="Paper figure, e.g. 'Fig. 8'.")
    preset: str = Field(description="Preset the lesson starts from (GET /api/presets).")
    text: str = Field(max_length=4000, description="Paragraphs separated by a blank line; **bold** and `code`.")
    change: LessonChange | None = None
    question: str = Field("", max_length=1000)
    expect: str = Field("", max_length=2000, description="What the class should see.")
    chart: str = Field("", max_length=32, pattern=r"^[a-z]*$", description="Chart tab to show.")
    claims: list[LessonClaim] = Field(
        default_factory=list, max_length=MAX_CLAIMS, description="What the class should see, as measurements."
    )

    @computed_field(description="The claims in words, with the preset's lane names.")  # type: ignore[prop-decorator]
    @property
    def claim_texts(self) -> list[str]:
        """Each claim as a sentence (served with the lesson, shown under what the class should see)."""
        names = [lane.name for lane in PRESETS[self.preset].config.lanes]
        return [claim_words(c, names) for c in self.claims]

    @model_validator(mode="after")
    def _check(self) -> Lesson:
        """The preset exists, the change applies to it (scope, lane, path and value) and the claims fit it."""
        preset = PRESETS.get(self.preset)
        if preset is None:
            raise ValueError(f"unknown preset {self.preset!r}; allowed: {', '.join(PRESETS)}")
        c = self.change
        if c is not None:
            if (c.scope == "lane") != (c.lane is not None):
                raise ValueError("change.lane is required with scope 'lane' and not allowed with 'scenario'")
            if c.lane is not None and c.lane >= len(preset.config.lanes):
                raise ValueError(f"change.lane {c.lane}: preset {self.preset} has {len(preset.config.lanes)} lanes")
            try:
                apply_change(preset.config, c.scope, c.lane, c.path, c.value)
            except ConfigError as exc:
                raise ValueError(f"change does not apply to {self.preset}: {exc}") from None
        for k, claim in enumerate(self.claims):
            _check_claim(claim, preset.config, c, f"claims[{k}]")
        return self


def claim_words(claim: LessonClaim, names: list[str]) -> str:
    """A claim as a sentence with the preset's lane names ``names``.

    E.g. "RMS position error e_p of SOFNN-SMC over [3, 12.57] s: at least 20× smaller than SMC".
    """
    c, what = claim, CLAIM_METRICS[claim.metric][0]
    other = f"{names[c.lane]} without the change" if c.versus == "without" else names[int(c.versus)]
    if c.direction == "similar":
        rel = f"within {c.factor:g}× of"
    elif c.factor == 1.0:
        rel = "no larger than" if c.direction == "smaller" else "no smaller than"
    else:
        rel = f"at least {c.factor:g}× {c.direction} than"
    return f"{what} of {names[c.lane]} over [{c.window[0]:g}, {c.window[1]:g}] s: {rel} {other}"


def _check_claim(claim: LessonClaim, cfg: RunConfig, change: LessonChange | None, where: str) -> None:
    """A claim's lanes, window and comparison fit the preset and the change (ValueError with what is allowed)."""
    n, horizon = len(cfg.lanes), cfg.scenario.horizon
    for name, lane in (("lane", claim.lane), ("versus", claim.versus)):
        if isinstance(lane, int) and lane >= n:
            raise ValueError(f"{where}.{name} {lane}: the preset has {n} lanes (0..{n - 1})")
    t0, t1 = claim.window
    if not (math.isfinite(t0) and math.isfinite(t1) and 0.0 <= t0 < t1 <= horizon + 1e-9):
        raise ValueError(f"{where}.window [{t0}, {t1}]: allowed 0 ≤ t0 < t1 ≤ {horizon:.6g} s (the horizon)")
    if claim.versus == claim.lane:
        raise ValueError(f"{where}.versus: another lane than {claim.lane}, or 'without'")
    if claim.versus == "without" and change is None:
        raise ValueError(f"{where}.versus 'without' needs the lesson's change; allowed: a lane index")
    if change is not None and change.at >= t1:
        raise ValueError(f"{where}.window ends at {t1} s, before the change at {change.at} s")


class LessonProblem(BaseModel):
    """A lesson file that was left out, and why."""

    file: str
    message: str


class LessonsPublic(BaseModel):
    """``GET /api/lessons``: the lessons in file-name order, and the files that were refused."""

    lessons: list[Lesson]
    problems: list[LessonProblem]


def _read(path: Path) -> Lesson:
    """Parse and validate one lesson file (bounded before it is read)."""
    if path.stat().st_size > MAX_FILE_BYTES:
        raise ValueError(f"larger than {MAX_FILE_BYTES} bytes")
    try:
        data: Any = json.loads(path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ValueError(f"not UTF-8 JSON: {str(exc)[:200]}") from None
    if not isinstance(data, dict):
        raise ValueError("the file must hold one JSON object")
    if "id" in data:
        raise ValueError("'id' is the file name and must not be given")
    return Lesson.model_validate({"id": path.name[:-5], **data})


def load_lessons(folder: Path) -> LessonsPublic:
    """Every valid lesson of ``folder`` (at most ``MAX_FILES`` files), with the problems of the others.

    Parameters
    ----------
    folder : Path
        Directory of ``*.json`` lesson files; a missing directory gives no lessons.

    Returns
    -------
    LessonsPublic
        Lessons sorted by file name, and one problem per refused file.
    """
    if not folder.is_dir():
        return LessonsPublic(lessons=[], problems=[])
    files = sorted(p for p in folder.iterdir() if p.suffix == ".json")
    lessons, problems = [], []
    for k, path in enumerate(files):
        if k >= MAX_FILES:
            problems.append(LessonProblem(file=path.name[:80], message=f"more than {MAX_FILES} lesson files"))
            continue
        if not _NAME.match(path.name) or not path.is_file():
            problems.append(LessonProblem(file=path.name[:80], message="name: 1-64 of A-Z a-z 0-9 _ - then .json"))
            continue
        try:
            lessons.append(_read(path))
        except ValidationError as exc:
            e = exc.errors()[0]
            where = field_path(e["loc"])
            text = f"{where}: {e['msg']}" if where else e["msg"]
            problems.append(LessonProblem(file=path.name, message=text[:400]))
        except (ValueError, OSError) as exc:
            problems.append(LessonProblem(file=path.name, message=str(exc)[:400]))
    return LessonsPublic(lessons=lessons, problems=problems)


class ClaimResult(BaseModel):
    """One claim measured: the lane's ``value``, the ``other`` it is compared with, and whether it holds."""

    claim: LessonClaim
    words: str
    value: float
    other: float
    holds: bool

    def text(self) -> str:
        """The claim and its measurement in words (for test failures and reports)."""
        unit = CLAIM_METRICS[self.claim.metric][1]
        verdict = "holds" if self.holds else "does NOT hold"
        return f"{self.words}; measured {self.value:.4g} against {self.other:.4g} {unit}: {verdict}"


def _run(config: RunConfig, change: LessonChange | None, t_end: float) -> Simulation:
    """The preset run to ``t_end``, with the lesson's change made at ``change.at`` (recorded, for windows)."""
    sim = Simulation(config)
    if change is not None:
        sim.advance(int(round(change.at / sim.dt)))
        sim.set("scenario" if change.scope == "scenario" else change.lane, change.path, change.value)
    sim.advance(int(round(t_end / sim.dt)) - sim.step_index)
    return sim


def _measure(sim: Simulation, lane: int, metric: str, t0: float, t1: float) -> float:
    """A claim metric (CLAIM_METRICS) of one lane over [t0, t1]."""
    if metric == "peak_tau":
        return sim.peak_torque(lane, t0, t1)
    if metric == "turning":
        return turning(sim, lane, t1, t_start=t0)
    m = sim.metrics(lane, t0, t1)
    if metric == "rules":
        return float(sum(m["rules"]))
    if metric in m:
        return float(m[metric])
    cols = sim.samples()
    keep = (cols["t"] >= t0 - 1e-12) & (cols["t"] <= t1 + 1e-12)
    s = np.stack([cols[f"L{lane}.s{i}"][keep] for i in range(1, 5)])
    f_err = np.stack([cols[f"L{lane}.F{i}"][keep] - cols[f"L{lane}.F_hat{i}"][keep] for i in range(1, 5)])
    norm = np.linalg.norm(f_err if metric != "mean_s" else s, axis=0)
    if metric == "mean_band":
        norm = norm / min(sim.lanes[lane].config.H)  # eq. (27)
    return float(norm.mean())


def _holds(claim: LessonClaim, value: float, other: float) -> bool:
    if claim.direction == "smaller":
        return value * claim.factor <= other
    if claim.direction == "larger":
        return value >= other * claim.factor
    return value > 0.0 and other > 0.0 and max(value / other, other / value) <= claim.factor


def check_claims(lesson: Lesson) -> list[ClaimResult]:
    """Run the lesson through the engine and measure each of its claims.

    The preset runs to the latest window end with the change made at ``change.at``; a claim ``versus
    "without"`` compares with the same preset run without the change.

    Parameters
    ----------
    lesson : Lesson
        A validated lesson.

    Returns
    -------
    list of ClaimResult
        One per claim, in order.
    """
    if not lesson.claims:
        return []
    config = PRESETS[lesson.preset].config
    t_end = max(c.window[1] for c in lesson.claims)
    runs = {"with": _run(config, lesson.change, t_end)}
    if any(c.versus == "without" for c in lesson.claims):
        runs["without"] = _run(config, None, t_end)
    out = []
    for c, words in zip(lesson.claims, lesson.claim_texts, strict=True):
        value = _measure(runs["with"], c.lane, c.metric, *c.window)
        other_sim, other_lane = (runs["without"], c.lane) if c.versus == "without" else (runs["with"], int(c.versus))
        other = _measure(other_sim, other_lane, c.metric, *c.window)
        out.append(ClaimResult(claim=c, words=words, value=value, other=other, holds=_holds(c, value, other)))
    return out
