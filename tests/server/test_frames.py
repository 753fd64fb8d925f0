"""Serialisation of protocol messages (server/sessions/frames.py): significant digits, null for non-finite, columns."""

from __future__ import annotations

import json

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from server.sessions import frames


def _digits(v: float) -> int:
    mantissa = repr(v).split("e")[0].lstrip("-").replace(".", "")
    return len(mantissa.strip("0"))


@given(st.floats(min_value=-1e15, max_value=1e15, allow_nan=False).filter(lambda v: v == 0 or abs(v) > 1e-15))
def test_significant_rounds_to_seven_digits(v: float) -> None:
    r = float(frames.significant(np.array([v]), 7)[0])
    assert abs(r - v) <= 5e-7 * abs(v) * (1 + 1e-9)
    assert _digits(r) <= 7


def test_significant_keeps_zero_and_non_finite() -> None:
    r = frames.significant(np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 123456789.0]), 7)
    assert r[0] == 0.0 and np.isnan(r[2]) and r[3] == np.inf and r[4] == -np.inf
    assert r[5] == 123456800.0


def test_dumps_adds_version_and_writes_null_for_non_finite() -> None:
    msg = json.loads(frames.dumps({"type": "x", "a": float("nan"), "b": np.float32(1.5), "c": np.arange(3)}))
    assert msg == {"type": "x", "a": None, "b": 1.5, "c": [0, 1, 2], "v": 1}


class _Sim:
    def signal_columns(self) -> dict[str, int]:
        return {"t": 0, "L0.X": 2, "L0.Y": 1}


def test_frame_text_columns_digits_and_decimation() -> None:
    layout = frames.Layout(_Sim())
    rows = np.array([[0.30000000000000004, 1.0 / 3.0, 2.0 / 3.0], [0.305, np.nan, 1e-7 / 3.0], [0.31, 5.0, 6.0]])
    msg = json.loads(frames.frame_text({"type": "frame"}, layout, rows, None))
    assert list(msg["samples"]) == ["t", "L0.X", "L0.Y"]
    assert msg["samples"]["t"] == [0.3, 0.305, 0.31]
    assert msg["samples"]["L0.X"] == [0.6666667, 3.333333e-08, 6.0]
    assert msg["samples"]["L0.Y"] == [0.3333333, None, 5.0]
    keep = frames.decimation_mask(first_seq=4, n=3, decimation=2)  # sequence numbers 4, 5, 6 → keep 4 and 6
    kept = json.loads(frames.frame_text({"type": "frame"}, layout, rows, keep))["samples"]
    assert kept["t"] == [0.3, 0.31]
    empty = json.loads(frames.frame_text({"type": "frame"}, layout, rows[:0], None))["samples"]
    assert empty == {"t": [], "L0.X": [], "L0.Y": []}


def test_history_strides_to_max_points_keeps_newest_and_nulls_non_finite() -> None:
    cols = {"t": np.arange(10) * 0.1, "L0.X": np.where(np.arange(10) == 9, np.nan, np.arange(10.0))}
    hist = json.loads(frames.dumps({"history": frames.history(cols, t_now=0.9, window=0.55, max_points=3)}))["history"]
    assert hist["t"] == cols["t"][[5, 7, 9]].tolist()  # rows 4..9 in the window, stride 2 from the newest
    assert hist["L0.X"] == [5.0, 7.0, None]
