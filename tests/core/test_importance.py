"""Parameter importance with Optuna's fANOVA over a job's rows."""

from __future__ import annotations

import numpy as np
import pytest

from omr_core.config import ConfigError
from omr_core.tuning import Row
from omr_core.tuning.importance import param_importances


def _rows(n: int = 200, lane: str = "L") -> list[Row]:
    rng = np.random.default_rng(1)
    out = []
    for i in range(n):
        a, b, c = rng.uniform(1, 10), rng.uniform(1, 10), 5.0
        out.append(
            Row(
                index=i,
                params={"a": a, "b": b, "c": c},
                lane=lane,
                status="finished",
                metrics={"m": 10 * a + 0.01 * b, "none": None},
            )
        )
    return out


def test_the_parameter_that_drives_the_metric_explains_almost_all_of_it():
    """m = 10 a + 0.01 b: a explains nearly everything; c (one value) is left out; the fractions sum to 1."""
    rows = _rows() + [Row(index=99, params={"a": 1, "b": 1, "c": 5}, lane="L", status="diverged", metrics={"m": None})]
    out = param_importances(rows, "m")
    assert out["trials"] == 200 and out["lane"] == "L"
    assert list(out["importances"]) == ["a", "b"]
    assert out["importances"]["a"] > 0.97
    assert sum(out["importances"].values()) == pytest.approx(1.0)


def test_too_few_rows_or_nothing_varied_is_refused_with_what_is_needed():
    with pytest.raises(ConfigError, match="at least 10"):
        param_importances(_rows(), "none")
    with pytest.raises(ConfigError, match="at least 10"):
        param_importances(_rows(9), "m")
    flat = [r.model_copy(update={"metrics": {"m": 1.0}}) for r in _rows(12)]
    with pytest.raises(ConfigError, match="the parameters change"):
        param_importances(flat, "m")
    fixed = [r.model_copy(update={"params": {"c": 5.0}}) for r in _rows(12)]
    with pytest.raises(ConfigError, match="varies a parameter"):
        param_importances(fixed, "m")
    with pytest.raises(ConfigError):
        param_importances(_rows(), "m", lane="other")
