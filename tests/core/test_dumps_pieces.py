"""omr_core.runs.dumps writes json.dumps's exact text in pieces, so that no call of the C encoder holds the GIL long."""

from __future__ import annotations

import csv
import io
import json
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from omr_core import runs
from omr_core.engine import Simulation

from .helpers import preset

SCALARS = st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.text()
JSONISH = st.recursive(
    SCALARS,
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=5), inner, max_size=5),
    max_leaves=40,
)


def reference(obj) -> str:
    return json.dumps(obj, allow_nan=False, separators=(",", ":"))


@given(JSONISH)
def test_the_text_is_json_dumps_for_any_json_value(obj):
    assert runs.dumps(obj) == reference(obj)


@given(st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=1, max_size=40), st.integers(1, 7))
def test_long_flat_lists_split_at_any_chunk_give_the_same_text(values, chunk):
    old = runs.CHUNK
    runs.CHUNK = chunk
    try:
        assert runs.dumps({"samples": {"x": values}, "lanes": [{"v": values}]}) == reference(
            {"samples": {"x": values}, "lanes": [{"v": values}]}
        )
    finally:
        runs.CHUNK = old


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_and_infinity_are_refused_inside_a_long_column(bad):
    column = [0.0] * (3 * runs.CHUNK)
    column[-1] = bad
    with pytest.raises(ValueError, match="JSON compliant"):
        runs.dumps({"samples": {"x": column}})


def test_a_real_record_is_written_in_pieces_of_at_most_chunk_numbers():
    """Each piece the C encoder makes holds at most CHUNK numbers (one piece of the whole text before)."""
    sim = Simulation(preset("fig8_figure_eight", horizon=15.0))
    sim.run_to_end()
    record = runs.export_run(sim)
    assert max(len(c) for c in record["samples"].values() if isinstance(c, list)) > runs.CHUNK
    pieces = list(runs._pieces(record))
    assert "".join(pieces) == reference(record)
    assert max(p.count(",") for p in pieces) < runs.CHUNK


def test_the_csv_written_in_blocks_is_every_sample_row():
    sim = Simulation(preset("fig8_figure_eight", horizon=15.0))
    sim.run_to_end()
    rows = list(csv.reader(io.StringIO(runs.samples_csv(sim))))
    cols = sim.samples()
    assert rows[0] == list(cols)
    n = len(next(iter(cols.values())))
    assert n > runs.CHUNK and len(rows) == n + 1
    assert [float(v) for v in rows[-1]] == [float(c[-1]) for c in cols.values()]
