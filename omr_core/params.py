"""The parameter table: how a field is annotated, what the page reads of it, the cross-field rules, the schema.

A parameter is a pydantic ``Field`` made by :func:`param` with bounds, a unit and the annotations the page
reads (design.md §2): ``x-group``, ``x-scope`` (``scenario`` or ``lane``), ``x-live`` (false: changing it
resets the session), ``x-unit``, ``x-scale``, and optionally ``x-symbol`` (the short label) and ``x-span``
(the slider's range). The models that use it are :mod:`omr_core.config`; this module reads them back: one
table entry per leaf parameter (:func:`table`), what a parameter accepts (:func:`allowed_of`), the cross-field
rules (:data:`RULES`: the validators apply them, the schema sends them as ``x-rules``) and the schema sent to
the page (:func:`schema`). It imports no model, so the models can use it.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Iterator, Mapping
from typing import Any, Literal

import annotated_types as at
from pydantic import BaseModel, Field
from pydantic.fields import FieldInfo
from pydantic_core import PydanticCustomError

from .errors import Allowed, ConfigError

GROUPS = (
    "lane",
    "outer loop",
    "inner loop",
    "fuzzy network",
    "preview",
    "trajectory",
    "uncertainty",
    "initial pose",
    "robot",
    "simulation",
)
SCOPES = ("scenario", "lane")
SCHEMA_VERSION = 1

Entries = Mapping[str, dict[str, Any]]
"""One scope's table: dotted path → entry (:func:`entry`)."""


def param(
    default: Any = None,
    title: str = "",
    description: str = "",
    *,
    group: str,
    scope: str,
    live: bool,
    unit: str = "",
    scale: str = "linear",
    symbol: str | None = None,
    span: tuple[float, float] | None = None,
    **kw: Any,
) -> Any:
    """A pydantic ``Field`` with the annotations the page reads.

    Parameters
    ----------
    default : object
        The default (ignored when ``default_factory`` is given in ``kw``).
    title, description : str
        The field's title and description (with the equation it enters).
    group : str
        One of :data:`GROUPS` (``x-group``).
    scope : {"scenario", "lane"}
        Where the parameter lives (``x-scope``).
    live : bool
        Applied while running (``x-live``); False: changing it resets the session.
    unit, scale : str
        ``x-unit`` and ``x-scale`` (``linear`` or ``log``).
    symbol : str, optional
        The short label (``x-symbol``); the title is used without it.
    span : (float, float), optional
        The slider's range (``x-span``) when it should not cover the whole allowed range.
    **kw
        Bounds and other ``Field`` arguments (``ge``, ``le``, ``gt``, ``lt``, ``min_length``, ...).

    Returns
    -------
    pydantic.fields.FieldInfo
    """
    extra = {"x-group": group, "x-scope": scope, "x-live": live, "x-unit": unit, "x-scale": scale}
    if symbol is not None:
        extra["x-symbol"] = symbol
    if span is not None:
        extra["x-span"] = list(span)
    if "default_factory" not in kw:
        kw["default"] = default
    return Field(title=title, description=description, json_schema_extra=extra, **kw)


# --- the parameter table the page and the server read -------------------------------------------------


def is_model(fi: FieldInfo) -> bool:
    """Whether a field holds a nested model (a node of the table, not a parameter)."""
    return isinstance(fi.annotation, type) and issubclass(fi.annotation, BaseModel)


def walk(model: type[BaseModel], prefix: str = "") -> Iterator[tuple[str, FieldInfo]]:
    """Every field of ``model`` and of its nested models, as (dotted path, field), parents first."""
    for name, fi in model.model_fields.items():
        yield prefix + name, fi
        if is_model(fi):
            yield from walk(fi.annotation, prefix + name + ".")


def entry(scope: str, path: str, fi: FieldInfo) -> dict[str, Any]:
    """The table entry of one parameter: its annotations, type, bounds, default and slider span.

    Parameters
    ----------
    scope : {"scenario", "lane"}
        Where the parameter lives.
    path : str
        Its dotted path in the scope.
    fi : pydantic.fields.FieldInfo
        The field, made by :func:`param`.

    Returns
    -------
    dict
        The ``x-parameters`` entry (keys listed in :func:`omr_core.config.config_schema`).
    """
    extra, ann = fi.json_schema_extra, fi.annotation
    e = {
        "scope": scope,
        "path": path,
        "title": fi.title,
        "label": extra.get("x-symbol", fi.title),
        "description": fi.description,
        "group": extra["x-group"],
        "unit": extra["x-unit"],
        "live": extra["x-live"],
        "scale": extra["x-scale"],
        "type": None,
        "minimum": None,
        "maximum": None,
        "exclusive_minimum": False,
        "exclusive_maximum": False,
        "default": fi.get_default(call_default_factory=True),
        "enum": None,
        "items": None,
        "min_length": None,
        "max_length": None,
        "pattern": None,
        "span": None,
    }
    meta = list(fi.metadata)
    if typing.get_origin(ann) is Literal:
        e["type"], e["enum"] = "string", list(typing.get_args(ann))
    elif typing.get_origin(ann) is list:
        item = typing.get_args(typing.get_args(ann)[0])[1]
        e["type"], e["items"] = "array", fi.get_default(call_default_factory=True).__len__()
        meta = list(item.metadata)
    else:
        e["type"] = {bool: "boolean", int: "integer", float: "number", str: "string"}[ann]
    for m in meta:
        if isinstance(m, (at.Gt, at.Ge)):
            e["minimum"] = m.gt if isinstance(m, at.Gt) else m.ge
            e["exclusive_minimum"] = isinstance(m, at.Gt)
        elif isinstance(m, (at.Lt, at.Le)):
            e["maximum"] = m.lt if isinstance(m, at.Lt) else m.le
            e["exclusive_maximum"] = isinstance(m, at.Lt)
        elif isinstance(m, at.MinLen):
            e["min_length"] = m.min_length
        elif isinstance(m, at.MaxLen):
            e["max_length"] = m.max_length
        elif getattr(m, "pattern", None):
            e["pattern"] = m.pattern
    if e["type"] in ("number", "array"):
        e["minimum"], e["maximum"] = float(e["minimum"]), float(e["maximum"])
    if e["type"] in ("number", "integer", "array"):
        e["span"] = [float(x) for x in extra.get("x-span", (e["minimum"], e["maximum"]))]
    return e


def table(scope: str, nodes: Mapping[str, FieldInfo]) -> dict[str, dict[str, Any]]:
    """One scope's parameter table: an :func:`entry` per leaf of ``nodes`` (the fields :func:`walk` gives)."""
    return {path: entry(scope, path, fi) for path, fi in nodes.items() if not is_model(fi)}


def allowed_of(e: dict[str, Any]) -> Allowed:
    """What a parameter accepts, from its table entry: its range, choices or format, and the text of it."""
    if e["enum"] is not None:
        return Allowed(choices=list(e["enum"]), text="one of " + ", ".join(repr(x) for x in e["enum"]))
    if e["type"] == "boolean":
        return Allowed(choices=[True, False], text="true or false")
    if e["type"] == "string":
        return Allowed(text=f"{e['min_length']} to {e['max_length']} characters" if e["pattern"] is None else "#rrggbb")
    prefix = "integers in " if e["type"] == "integer" else ""
    out = Allowed.interval(e["minimum"], e["maximum"], e["exclusive_minimum"], e["exclusive_maximum"], prefix)
    if e["type"] == "array":
        text = f"{e['items']} values, each in {out.text} (a single number is used for all)"
        return out.model_copy(update={"text": text})
    return out


# --- cross-field rules (one declaration: the validators apply them, the schema sends them, x-rules) ---------


def _bounds(e: dict[str, Any]) -> tuple[float, float, bool, bool]:
    """A parameter's own bounds (lo, hi, lo exclusive, hi exclusive) from its table entry."""
    return e["minimum"], e["maximum"], e["exclusive_minimum"], e["exclusive_maximum"]


@dataclasses.dataclass(frozen=True)
class _Rule:
    """A rule between fields of one scope; ``text`` says it, :meth:`allowed` narrows one field's range.

    ``entries`` is the scope's parameter table (:func:`table`): the fields' own bounds and units.
    """

    name: str
    scope: str
    fields: tuple[str, ...]
    text: str
    kind: typing.ClassVar[str]

    def ok(self, v: Any) -> bool:
        """Whether the values ``v`` (a mapping with the fields) satisfy the rule."""
        raise NotImplementedError

    def allowed(self, subject: str, v: Any, entries: Entries) -> Allowed:
        """The range of ``subject`` that satisfies the rule, the other fields held at ``v``."""
        raise NotImplementedError

    def spec(self) -> dict[str, Any]:
        """The rule as the schema's ``x-rules`` entry (the page applies it: web/js/checks.js)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "scope": self.scope,
            "fields": list(self.fields),
            "text": self.text,
        }

    def hit(self, v: Any, entries: Entries, subject: str | None = None) -> ConfigError | None:
        """None if ``v`` satisfies the rule, else the error of ``subject`` (default: the first field)."""
        if self.ok(v):
            return None
        subject = subject if subject in self.fields else self.fields[0]
        units = {f: entries[f]["unit"] for f in self.fields}
        got = ", ".join(
            f"{f}={float(v[f]):g}" + (f" {units[f]}" if units[f] else "")
            for f in (subject, *(f for f in self.fields if f != subject))
        )
        out = self.allowed(subject, v, entries)
        return ConfigError(subject, f"{self.text}: got {got}; allowed {subject} in {out.text}", out)


class _Below(_Rule):
    """``fields[0] < fields[1]``."""

    kind = "less_than"

    def ok(self, v: Any) -> bool:
        return float(v[self.fields[0]]) < float(v[self.fields[1]])

    def allowed(self, subject: str, v: Any, entries: Entries) -> Allowed:
        left, right = self.fields
        if subject == left:
            lo, _, lo_open, _ = _bounds(entries[left])
            return Allowed.interval(lo, float(v[right]), lo_open, True)
        _, hi, _, hi_open = _bounds(entries[right])
        return Allowed.interval(float(v[left]), hi, True, hi_open)


class _ProductAtMost(_Rule):
    """``fields[0] · fields[1] ≤ 1`` (to a relative 1e-12)."""

    kind = "product_at_most_1"

    def ok(self, v: Any) -> bool:
        return float(v[self.fields[0]]) * float(v[self.fields[1]]) <= 1.0 + 1e-12

    def allowed(self, subject: str, v: Any, entries: Entries) -> Allowed:
        other = self.fields[1] if subject == self.fields[0] else self.fields[0]
        lo, hi, lo_open, hi_open = _bounds(entries[subject])
        cap = 1.0 / float(v[other])
        return Allowed.interval(lo, cap, lo_open, False) if cap < hi else Allowed.interval(lo, hi, lo_open, hi_open)


class _MatchesOwnInput(_Rule):
    r"""A new rule matches its own input, method.md §5: :math:`|c| < \sigma \sqrt{\ln(1/M_t)}`.

    ``fields`` are (offset c, width σ, threshold Mt): the new rule's membership at its input, exp(-(c/σ)²),
    must exceed Mt.
    """

    kind = "matches_own_input"

    def ok(self, v: Any) -> bool:
        off, width, mt = (float(v[f]) for f in self.fields)
        return abs(off) < width * math.sqrt(math.log(1.0 / mt))

    def allowed(self, subject: str, v: Any, entries: Entries) -> Allowed:
        off_f, width_f, mt_f = self.fields
        off, width, mt = (float(v[f]) for f in self.fields)
        if subject == off_f:
            bound = width * math.sqrt(math.log(1.0 / mt))
            return Allowed.interval(-bound, bound, True, True)
        if subject == width_f:
            _, hi, _, hi_open = _bounds(entries[width_f])
            return Allowed.interval(abs(off) / math.sqrt(math.log(1.0 / mt)), hi, True, hi_open)
        lo, _, lo_open, _ = _bounds(entries[mt_f])
        return Allowed.interval(lo, math.exp(-((off / width) ** 2)), lo_open, True)


RULES = (
    _ProductAtMost(
        "record_rate",
        "scenario",
        ("record_rate", "dt"),
        "record_rate must not exceed the step rate 1/dt (record_rate·dt ≤ 1)",
    ),
    _Below("thresholds", "lane", ("Mt1", "Mt"), "Mt1 (access threshold) must be below Mt (growth threshold)"),
    _MatchesOwnInput(
        "rule_offset",
        "lane",
        ("rule_offset", "rule_width", "Mt"),
        "|rule_offset| must be below rule_width·sqrt(ln(1/Mt)): otherwise a new rule does not match its own "
        "input (membership exp(-(offset/width)²) ≤ Mt) and a rule is added every step",
    ),
)
RULE_BY_NAME = {r.name: r for r in RULES}


def check_rules(values: Any, scope: str, entries: Entries) -> None:
    """Raise the pydantic error of the first rule of ``scope`` that ``values`` break (a model validator's check).

    Parameters
    ----------
    values : mapping
        The scope's field values.
    scope : {"scenario", "lane"}
        Which rules apply.
    entries : mapping
        The scope's parameter table (:func:`table`).

    Raises
    ------
    pydantic_core.PydanticCustomError
        Type ``cross_field``, its context carrying the rule, the field, the message and the allowed range.
    """
    for rule in RULES:
        err = rule.hit(values, entries) if rule.scope == scope else None
        if err:
            raise PydanticCustomError(
                "cross_field",
                "{message}",
                {"rule": rule.name, "field": err.field, "message": err.message, "allowed": err.allowed.wire()},
            )


def schema(run: type[BaseModel], parameters: Mapping[str, Entries]) -> dict[str, Any]:
    """The JSON schema of the run model with the page's annotations.

    Parameters
    ----------
    run : type of pydantic.BaseModel
        The run configuration model (:class:`omr_core.config.RunConfig`).
    parameters : mapping
        Scope → its parameter table (:func:`table`), in :data:`SCOPES` order.

    Returns
    -------
    dict
        ``run.model_json_schema()`` with ``x-schema-version``, ``x-groups``, ``x-parameters`` and ``x-rules``.
    """
    out = run.model_json_schema()
    out["x-schema-version"] = SCHEMA_VERSION
    out["x-groups"] = list(GROUPS)
    out["x-parameters"] = [dict(e) for scope in SCOPES for e in parameters[scope].values()]
    out["x-rules"] = [rule.spec() for rule in RULES]
    return out
