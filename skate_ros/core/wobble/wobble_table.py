"""Rosatello's margins tabulated over speed, for the 120 Hz monitor (gain scheduling).

Evaluating both models' poles costs ~0.3 ms; the rider warning has a few ms in all. The
parameter set is fixed while the node runs, so the margins are computed once on a fine speed
grid and interpolated linearly. Between grid points the error is second order in the spacing:
with 0.01 m/s and pole real parts that change by < 1 /s per m/s, it is below 1e-4 /s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skate_ros.core.wobble.wobble import WobbleAnalyzer


@dataclass(frozen=True)
class Margins:
    """Interpolated margins at one speed (1/s, Hz, m/s). Speed margins > 0 on the safe side."""

    speed_mps: float
    model1_margin_per_s: float
    model2_margin_per_s: float
    wobble_real_part_per_s: float
    wobble_freq_hz: float
    model1_critical_speed_mps: float
    model2_critical_speed_mps: float | None

    @property
    def model1_speed_margin_mps(self) -> float:
        return self.speed_mps - self.model1_critical_speed_mps

    @property
    def model2_speed_margin_mps(self) -> float | None:
        u = self.model2_critical_speed_mps
        return None if u is None else u - self.speed_mps


class WobbleTable:
    """Margins of both models on ``[0, max_speed]`` every ``step`` m/s, interpolated."""

    def __init__(self, analyzer: WobbleAnalyzer, max_speed_mps: float, step_mps: float):
        self.analyzer = analyzer
        self.speeds = np.arange(0.0, max_speed_mps + 0.5 * step_mps, step_mps)
        rows = []
        for u in self.speeds:
            s = analyzer.at_speed(float(u))
            pole = s.wobble_pole
            rows.append((s.model1.margin, s.model2.margin,
                         pole.real if pole is not None else s.model2.margin,
                         s.wobble_frequency_hz or 0.0))
        self.table = np.array(rows)

    def at_speed(self, u: float) -> Margins:
        u = abs(float(u))
        if not math.isfinite(u):
            raise ValueError(f'speed must be finite, got {u}')
        m1, m2, real, freq = (np.interp(u, self.speeds, self.table[:, k]) for k in range(4))
        if u > self.speeds[-1]:  # beyond the table: evaluate exactly (rare, slower)
            s = self.analyzer.at_speed(u)
            pole = s.wobble_pole
            m1, m2 = s.model1.margin, s.model2.margin
            real = pole.real if pole is not None else m2
            freq = s.wobble_frequency_hz or 0.0
        return Margins(u, float(m1), float(m2), float(real), float(freq),
                       self.analyzer.model1_critical_speed_mps,
                       self.analyzer.model2_critical_wobble_speed_mps)
