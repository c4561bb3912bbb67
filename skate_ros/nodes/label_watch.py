"""Which of the configured labels the bridge's frames have lost (plain Python, no rclpy).

A label is missing once it has been absent (occluded, unlabelled, or its marker set gone from
the stream) from every frame for ``window_s`` of capture time. Capture time, not wall time: the
decision falls on the same frame however the bridge's thread is scheduled, and a stream that
stops altogether is the bridge's ``stale_after_s`` check, on wall time.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np


class LabelWatch:
    """Fed every published frame; ``missing`` holds the labels lost for longer than the window.

    Attributes:
        missing: labels absent from every frame for more than ``window_s``, in label order.
        visible: labels visible in the last frame.
        changed: ``missing`` differs from what was last reported (:meth:`reported`).
    """

    def __init__(self, labels: Sequence[str], window_s: float):
        self.labels = tuple(labels)
        self.window_s = float(window_s)
        self._seen: list[float] = []   # capture stamp at which each label was last visible
        self._stamp: float | None = None
        self.missing: tuple[str, ...] = ()
        self.visible: tuple[str, ...] = ()
        self.changed = False

    def add(self, stamp_s: float, positions: np.ndarray) -> None:
        """One frame: its capture stamp (finite) and (K, 3) positions, NaN rows occluded."""
        if self._stamp is None or stamp_s < self._stamp:   # the first frame, or a new take
            self._seen = [stamp_s] * len(self.labels)
        self._stamp = stamp_s
        visible, missing = [], []
        # row by row: a board has a few markers, fewer than numpy's cost per call is worth
        for i, (label, row) in enumerate(zip(self.labels, positions.tolist())):
            if math.isfinite(row[0]) and math.isfinite(row[1]) and math.isfinite(row[2]):
                self._seen[i] = stamp_s
                visible.append(label)
            elif stamp_s - self._seen[i] > self.window_s:
                missing.append(label)
        self.visible = tuple(visible)
        if tuple(missing) != self.missing:
            self.missing = tuple(missing)
            self.changed = True

    def missing_for_s(self) -> float:
        """Capture time since the longest-missing label was last seen (0 if none is)."""
        if not self.missing or self._stamp is None:
            return 0.0
        return max(self._stamp - self._seen[self.labels.index(label)] for label in self.missing)

    def reported(self) -> None:
        self.changed = False
