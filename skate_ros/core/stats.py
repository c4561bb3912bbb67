"""Small running statistics for diagnostics and benchmarks."""
from __future__ import annotations

import math
from collections import deque

import numpy as np


class RunningStats:
    """Percentiles over the last ``window`` samples (diagnostics report p50/p99/max)."""

    def __init__(self, window: int = 2000):
        self.values: deque[float] = deque(maxlen=window)
        self.count = 0

    def add(self, value: float) -> None:
        if math.isfinite(value):   # (a float; numpy's test costs ten times more)
            self.values.append(float(value))
            self.count += 1

    def summary(self, name: str, scale: float = 1.0) -> dict[str, float]:
        if not self.values:
            return {}
        v = np.asarray(self.values) * scale
        return {f'{name}_p50': float(np.percentile(v, 50)),
                f'{name}_p99': float(np.percentile(v, 99)), f'{name}_max': float(v.max())}
