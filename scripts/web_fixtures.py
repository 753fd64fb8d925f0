"""Write the page tests' fixtures from the code (``npm test`` runs this first, so they cannot drift).

``schema.json`` is :func:`omr_core.config.config_schema`; ``metrics.json`` the metric catalogue as
``GET /api/schema`` sends it (``metrics``); ``rule_cases.json`` holds, for every cross-field
rule of :data:`omr_core.params.RULES` and each of its fields, values that pass and values that break it with
the range omr_core.params allows (web/test/rules.test.js checks that web/js/checks.js agrees).

Usage: ``python scripts/web_fixtures.py DIR``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from omr_core.config import PARAMETERS, config_schema
from omr_core.metrics import CATALOGUE
from omr_core.params import RULES


def _draw(rule: Any, rng: np.random.Generator) -> dict[str, float]:
    """Values of the rule's fields drawn inside each field's slider span (log-uniform on a log scale)."""
    out = {}
    for f in rule.fields:
        e = PARAMETERS[rule.scope][f]
        lo, hi = e["span"]
        lo = max(lo, 1e-6) if e["scale"] == "log" or e["exclusive_minimum"] else lo
        hi = hi * (1 - 1e-9) if e["exclusive_maximum"] else hi
        x = np.exp(rng.uniform(np.log(lo), np.log(hi))) if e["scale"] == "log" else rng.uniform(lo, hi)
        out[f] = float(x)
    return out


def rule_cases(n: int = 40, seed: int = 7) -> list[dict[str, Any]]:
    """``n`` random value sets per rule, each with the rule's verdict and the allowed range of every field."""
    rng = np.random.default_rng(seed)
    cases = []
    for rule in RULES:
        for _ in range(n):
            v = _draw(rule, rng)
            ok = rule.ok(v)
            for subject in rule.fields:
                allowed = None if ok else rule.allowed(subject, v, PARAMETERS[rule.scope]).wire()
                cases.append({"rule": rule.name, "subject": subject, "values": v, "ok": ok, "allowed": allowed})
    return cases


def main(out: str) -> None:
    """Write the fixtures into ``out``."""
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    (d / "schema.json").write_text(json.dumps(config_schema(), indent=1))
    (d / "rule_cases.json").write_text(json.dumps(rule_cases(), indent=1))
    (d / "metrics.json").write_text(json.dumps([m.wire() for m in CATALOGUE], indent=1))


if __name__ == "__main__":
    main(sys.argv[1])
