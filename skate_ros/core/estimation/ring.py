"""A fixed-capacity buffer of the newest samples, readable as one contiguous slice."""
from __future__ import annotations

import numpy as np


class SampleRing:
    """The newest ``capacity`` rows of ``columns`` floats.

    Each row is written twice, at i and i + capacity, so that the newest n rows are always one
    contiguous slice of the storage: reading is a view (no copy, no index arithmetic), which
    matters on a per-frame path where every numpy call costs microseconds.
    """

    def __init__(self, capacity: int, columns: int):
        self.capacity = capacity
        self._buf = np.full((2 * capacity, columns), np.nan)
        self.clear()

    def clear(self) -> None:
        self._n = 0              # rows stored (<= capacity)
        self._head = 0           # next write position

    def __len__(self) -> int:
        return self._n

    def push(self, row) -> None:
        h = self._head
        self._buf[h] = row
        self._buf[h + self.capacity] = row
        self._head = (h + 1) % self.capacity
        self._n = min(self._n + 1, self.capacity)

    def newest(self) -> np.ndarray:
        """(n, columns) every stored row, oldest first: a view, valid until ``capacity - n``
        more pushes overwrite its start."""
        end = self._head + self.capacity
        return self._buf[end - self._n:end]

    def since(self, t_start: float, strict: bool = False) -> np.ndarray:
        """The stored rows whose column 0 (time, increasing) is at least ``t_start`` (after
        it if ``strict``): a view."""
        data = self.newest()
        if not self._n:
            return data
        side = 'right' if strict else 'left'
        return data[int(np.searchsorted(data[:, 0], t_start, side=side)):]
