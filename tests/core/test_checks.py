"""omr_core.checks helpers against their plain definitions (the figure checks themselves: test_figures.py)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from omr_core.checks import nearest_sample

coords = st.floats(-5.0, 5.0, allow_nan=False, width=64)


@settings(max_examples=200, deadline=None)
@given(
    P=st.lists(st.tuples(coords, coords), min_size=1, max_size=40),
    curve=st.lists(st.tuples(coords, coords), min_size=1, max_size=30),
    chunk=st.integers(1, 2000),
)
def test_nearest_sample_is_the_dense_argmin(P, curve, chunk):
    """Block by block, the same index as the argmin of one dense squared-distance matrix (ties: the first), for
    every block size, one row at a time (chunk < len(x)) included."""
    P, (x, y) = np.array(P), np.array(curve).T
    dense = np.argmin((P[:, :1] - x) ** 2 + (P[:, 1:] - y) ** 2, axis=1)
    np.testing.assert_array_equal(nearest_sample(P, x, y, chunk=chunk), dense)


def test_nearest_sample_ties_take_the_first():
    """Two curve samples at the same distance: the first one, as np.argmin gives."""
    x, y = np.array([1.0, -1.0, 1.0]), np.zeros(3)
    assert nearest_sample(np.zeros((1, 2)), x, y, chunk=1)[0] == 0
