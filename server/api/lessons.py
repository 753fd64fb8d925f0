"""Lessons: guided steps through the paper's figures, read from JSON files a lecturer can edit.

Each ``lessons/*.json`` file is one lesson (README "Lessons"). Files are data from the disk, so every one is
bounded in size, parsed strictly and checked against the presets and the configuration before it is
served; a bad file is left out and reported by name, the others are still served.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from omr_core.config import ConfigError, LaneIndex, apply_change
from omr_core.scenarios import PRESETS

MAX_FILES = 100
MAX_FILE_BYTES = 65_536
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}\.json$")


class LessonChange(BaseModel):
    """The one parameter change a lesson asks for (the same shape as a ``set``)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    scope: Literal["scenario", "lane"]
    lane: LaneIndex | None = Field(None, description="Lane index when scope is 'lane'.")
    path: str = Field(min_length=1, max_length=80, pattern=r"^[A-Za-z_][A-Za-z0-9_.]*$")
    value: float | bool | str | list[float] = Field(description="The new value.")
    label: str = Field("", max_length=200, description="What the change is, in words.")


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

    @model_validator(mode="after")
    def _check(self) -> Lesson:
        """The preset exists and the change applies to it (scope, lane, path and value)."""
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
        return self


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
            where = ".".join(str(x) for x in e["loc"])
            problems.append(LessonProblem(file=path.name, message=f"{where}: {e['msg']}"[:400]))
        except (ValueError, OSError) as exc:
            problems.append(LessonProblem(file=path.name, message=str(exc)[:400]))
    return LessonsPublic(lessons=lessons, problems=problems)
