"""Decimated sample recording with bounded memory (design.md §2).

Rows are appended in time order, each with a sequence number. When the buffer is full, the oldest half is
thinned by two (every other row dropped), so old history grows progressively coarser while memory stays fixed.
Columns holding "maximum since the previous row" are merged so that a window maximum stays exact at row
granularity; cumulative columns need no merge.
"""

from __future__ import annotations

import numpy as np


class Recorder:
    """A fixed-capacity, progressively decimated table of samples.

    Parameters
    ----------
    n_cols : int
        Columns per row.
    capacity : int
        Rows kept at most (≥ 8; an odd number is rounded up).
    max_cols : sequence of int
        Columns that hold maxima since the previous row.
    """

    def __init__(self, n_cols: int, capacity: int, max_cols: list[int] | np.ndarray) -> None:
        if capacity < 8:
            raise ValueError(f"capacity must be at least 8 rows, got {capacity}")
        capacity += capacity % 2
        # empty, not zeros: only the first n rows are ever read, and zeroing the whole buffer (9 MB for one lane at
        # the default cap) cost every run about 0.5 ms of CPU, 2 ns per step of eq. (30) (issue 18)
        self.data = np.empty((capacity, n_cols))
        self.seq = np.empty(capacity, dtype=np.int64)
        self.n = 0
        self.appended = 0
        self.thinned = 0  # times the oldest half was thinned (rows already read may have changed since)
        self._max_cols = np.asarray(max_cols, dtype=np.int64)
        self._count = np.arange(capacity, dtype=np.int64)  # 0, 1, 2, …, sliced per append (see append)

    @property
    def rows(self) -> np.ndarray:
        """The retained rows, oldest first (a view)."""
        return self.data[: self.n]

    def append(self, block: np.ndarray) -> None:
        """Append rows (shape (m, n_cols)), thinning the oldest half whenever the buffer fills.

        Called at every chunk of a live session: it avoids ``np.arange``, which releases the GIL (with many
        session threads each release is a hand-off; ``benchmarks/tick_cost.py``).
        """
        start = 0
        while start < len(block):
            if self.n == len(self.data):
                self._thin_oldest_half()
            take = min(len(block) - start, len(self.data) - self.n)
            self.data[self.n : self.n + take] = block[start : start + take]
            self.seq[self.n : self.n + take] = self.appended + self._count[:take]
            self.n += take
            self.appended += take
            start += take

    def _thin_oldest_half(self) -> None:
        """Drop the odd rows of the oldest half, folding their maxima into the next kept row."""
        h = self.n // 2
        odd = np.arange(1, h, 2)
        cols = self._max_cols
        self.data[np.ix_(odd + 1, cols)] = np.maximum(self.data[np.ix_(odd, cols)], self.data[np.ix_(odd + 1, cols)])
        keep = np.concatenate([np.arange(0, h, 2), np.arange(h, self.n)])
        m = len(keep)
        self.data[:m] = self.data[keep]
        self.seq[:m] = self.seq[keep]
        self.n = m
        self.thinned += 1

    def since(self, seq: int) -> tuple[np.ndarray, int]:
        """Rows whose sequence number is ≥ ``seq`` and the next sequence number.

        Parameters
        ----------
        seq : int
            First sequence number wanted.

        Returns
        -------
        rows : ndarray, shape (m, n_cols)
            A copy of the rows.
        next_seq : int
            The sequence number to ask for next.
        """
        i = self.n - (self.appended - seq)  # the newest rows are never thinned: their numbers run on
        if not (0 <= i <= self.n and (i == self.n or self.seq[i] == seq)):
            i = int(np.searchsorted(self.seq[: self.n], seq))
        return self.data[i : self.n].copy(), self.appended
