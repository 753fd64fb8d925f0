"""What a refused value could have been: one structured ``allowed`` for every boundary (docs/protocol.md §1).

A :class:`ConfigError` (a config value), a run file's error and the server's ``ApiError`` all carry an
:class:`Allowed`; the REST body, the websocket ``error``, the import answer and the CLI message are built from
it, and the page renders it (web/js/format.js ``fmtAllowed``). A bound is written once, in one spelling:
``min``/``max`` with ``exclusive_min``/``exclusive_max``.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, model_validator


def num_text(x: float) -> str:
    """A bound as a reader writes it: 1048576, 0.5, 1e-09."""
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:.6g}"


class Allowed(BaseModel):
    """What would have been accepted. Every key is optional; a bound always comes with its exclusive flag."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    min: float | None = Field(None, description="Lower bound.")
    max: float | None = Field(None, description="Upper bound.")
    exclusive_min: bool | None = Field(None, description="True: the value must be above `min` (not equal).")
    exclusive_max: bool | None = Field(None, description="True: the value must be below `max` (not equal).")
    choices: list[Any] | None = Field(None, description="The accepted values.")
    states: list[str] | None = Field(None, description="Session states in which the command is allowed.")
    max_bytes: int | None = Field(None, description="Largest accepted size [bytes].")
    max_depth: int | None = Field(None, description="Deepest accepted JSON nesting.")
    max_steps: int | None = Field(None, description="Most simulated steps a job may take.")
    versions: list[int] | None = Field(None, description="Supported versions.")
    text: str | None = Field(None, description="A human-readable range or rule, e.g. '(0, 0.5)'.")

    @model_validator(mode="after")
    def _flags(self) -> Allowed:
        if self.min is not None and self.exclusive_min is None:
            object.__setattr__(self, "exclusive_min", False)
        if self.max is not None and self.exclusive_max is None:
            object.__setattr__(self, "exclusive_max", False)
        return self

    @classmethod
    def interval(cls, lo: float, hi: float, lo_open: bool = False, hi_open: bool = False, prefix: str = "") -> Allowed:
        """A range with its interval text, ``"(0, 0.5)"`` or ``"integers in [256, 1048576]"`` (``prefix``)."""
        text = f"{prefix}{'(' if lo_open else '['}{num_text(lo)}, {num_text(hi)}{')' if hi_open else ']'}"
        return cls(min=lo, max=hi, exclusive_min=lo_open, exclusive_max=hi_open, text=text)

    def wire(self) -> dict[str, Any]:
        """The JSON form: the keys that are set."""
        return self.model_dump(exclude_none=True)

    def __str__(self) -> str:
        if self.text is not None:
            return self.text
        return ", ".join(f"{k} {v}" for k, v in self.wire().items() if not k.startswith("exclusive"))


def field_path(loc: Iterable[str | int], prefix: str | None = None) -> str | None:
    """The protocol's spelling of a location (docs/protocol.md §1): names joined by dots, list indices in brackets.

    ``("lanes", 0, "k1")`` is ``lanes[0].k1``; ``prefix`` (a location in the same spelling) is put in front. A
    pydantic location's leading ``body``, ``query`` or ``path`` (FastAPI's request parts) is dropped. None for an
    empty location without a prefix.
    """
    out = prefix or ""
    for i, part in enumerate(loc):
        if i == 0 and part in ("body", "query", "path"):
            continue
        if isinstance(part, int):
            out += f"[{part}]"
        elif part != "":
            out += f".{part}" if out else str(part)
    return out or None


def as_allowed(value: Allowed | dict[str, Any] | str | None) -> Allowed | None:
    """An :class:`Allowed` from itself, its dict form or a sentence (``text``); None stays None."""
    if value is None or isinstance(value, Allowed):
        return value
    if isinstance(value, str):
        return Allowed(text=value)
    return Allowed.model_validate(value)


CODES = {
    "extra_forbidden": "unknown_field",
    "greater_than": "out_of_range",
    "greater_than_equal": "out_of_range",
    "less_than": "out_of_range",
    "less_than_equal": "out_of_range",
    "finite_number": "not_finite",
}
"""Error code (docs/protocol.md §1) of a pydantic error type; any other type is ``invalid_value``."""


class ConfigError(ValueError):
    """A refused configuration value: which field, why, what is allowed, and the error code (protocol.md §1)."""

    def __init__(
        self,
        field: str,
        message: str,
        allowed: Allowed | dict[str, Any] | str | None = None,
        code: str = "invalid_value",
    ):
        self.field, self.message, self.allowed, self.code = field, message, as_allowed(allowed), code
        super().__init__(f"{field}: {message}" + (f" (allowed: {self.allowed})" if self.allowed else ""))
