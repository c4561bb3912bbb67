"""Rosatello's margins tabulated over speed, for the 120 Hz monitor (gain scheduling).

Evaluating both models' poles and following the wobble mode costs ~0.3 ms; the rider warning
has a few ms in all. The parameter set is fixed while the node runs, so the margins are
computed once on a fine speed grid and interpolated linearly. Between grid points the error is
second order in the spacing: with 0.01 m/s and pole real parts that change by < 1 /s per m/s,
it is below 1e-4 /s.

The wobble columns carry the tracked mode (:func:`skate_ros.core.wobble.wobble.wobble_track`):
NaN where it does not exist (below its band, or a real pole), and a speed between a grid
point with it and one without has none (the band edge is known to 0.01 m/s).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from skate_ros.core.wobble.wobble import WobbleAnalyzer, WobbleState


def _none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


@dataclass(frozen=True)
class Margins:
    """Margins at one speed (1/s, Hz, m/s). Speed margins > 0 on the safe side.

    ``wobble_real_part_per_s`` and ``wobble_freq_hz`` are None where there is no wobble mode;
    ``divergence_rate_per_s`` is None where Model 2 has no unstable real pole.
    """

    speed_mps: float
    model1_margin_per_s: float
    model2_margin_per_s: float
    wobble_real_part_per_s: float | None
    wobble_freq_hz: float | None
    divergence_rate_per_s: float | None
    model1_critical_speed_mps: float
    model2_critical_speed_mps: float | None
    self_stable_speed_mps: float

    @property
    def model1_speed_margin_mps(self) -> float:
        return self.speed_mps - self.model1_critical_speed_mps

    @property
    def model2_speed_margin_mps(self) -> float | None:
        u = self.model2_critical_speed_mps
        return None if u is None else u - self.speed_mps

    @property
    def below_self_stable_speed(self) -> bool:
        return self.speed_mps < self.self_stable_speed_mps


def _row(s: WobbleState) -> tuple[float, ...]:
    nan = math.nan
    pole = s.wobble_pole
    return (s.model1.margin, s.model2.margin, nan if pole is None else pole.real,
            nan if pole is None else pole.imag / (2 * math.pi),
            nan if s.divergence_rate_per_s is None else s.divergence_rate_per_s)


class WobbleTable:
    """Margins of both models on ``[0, max_speed]`` every ``step`` m/s, interpolated."""

    def __init__(self, analyzer: WobbleAnalyzer, max_speed_mps: float, step_mps: float):
        self.analyzer = analyzer
        self.speeds = np.arange(0.0, max_speed_mps + 0.5 * step_mps, step_mps)
        self.table = np.array([_row(analyzer.at_speed(float(u))) for u in self.speeds])
        # the same as Python lists: a frame's lookup is a bisection and five products, no
        # numpy call (each costs tens of microseconds on a core that idled since the last frame)
        self._speeds = self.speeds.tolist()
        self._rows = self.table.tolist()

    def interpolated(self, u: float) -> list[float]:
        """The table's row at ``0 <= u <= max speed``, as ``np.interp`` of each column gives
        it (a NaN neighbour gives NaN, a grid speed its own row)."""
        speeds, rows = self._speeds, self._rows
        j = bisect.bisect_right(speeds, u) - 1       # speeds[j] <= u < speeds[j + 1]
        if j >= len(speeds) - 1 or speeds[j] == u:
            return list(rows[min(j, len(speeds) - 1)])
        x0, x1 = speeds[j], speeds[j + 1]
        return [(b - a) / (x1 - x0) * (u - x0) + a for a, b in zip(rows[j], rows[j + 1])]

    def at_speed(self, u: float) -> Margins:
        u = abs(float(u))
        if not math.isfinite(u):
            raise ValueError(f'speed must be finite, got {u}')
        if u > self.speeds[-1]:  # beyond the table: evaluate exactly (rare, slower)
            row = _row(self.analyzer.at_speed(u))
        else:
            row = self.interpolated(u)
        m1, m2, real, freq, divergence = (float(v) for v in row)
        an = self.analyzer
        return Margins(u, m1, m2, _none(real), _none(freq), _none(divergence),
                       an.model1_critical_speed_mps, an.model2_critical_wobble_speed_mps,
                       an.model2_self_stable_speed_mps)
