"""Test inputs whose frequency steps or drifts: Ito's eqs. (1)-(4) with a time-varying phase.

``theta(t) = 2 pi integral_0^t f(s) ds`` with ``f(t) = f0 + step_hz [t >= step_time_s] +
drift_hz_per_s t``; every input is its Table 1 amplitude times ``sin(theta(t) + phi)``. An object
of :class:`ChirpInputs` is callable as ``t -> InputSample`` and has ``table_row()`` (the row at
t = 0), so :func:`skate_ros.core.board.rider.simulate_session` accepts it as ``inputs=``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from skate_ros.core.board.caster import InputSample, SineInputs
from skate_ros.core.errors import ParameterError

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class ChirpInputs:
    """A Table 1 row whose frequency steps by ``step_hz`` at ``step_time_s`` and drifts.

    Attributes:
        base: the row at t = 0.
        step_time_s, step_hz: the frequency step (none if step_hz is 0).
        drift_hz_per_s: linear frequency drift from t = 0.
    """

    base: SineInputs
    step_time_s: float = 0.0
    step_hz: float = 0.0
    drift_hz_per_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ('step_time_s', 'step_hz', 'drift_hz_per_s'):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(f'ChirpInputs: {name} must be finite')

    def frequency(self, t):
        """Instantaneous frequency f(t), Hz."""
        t = np.asarray(t, dtype=float)
        return (self.base.f_hz + self.step_hz * (t >= self.step_time_s)
                + self.drift_hz_per_s * t)

    def phase(self, t):
        """theta(t) = 2 pi integral_0^t f, rad."""
        t = np.asarray(t, dtype=float)
        after = np.maximum(t - self.step_time_s, 0.0) * (self.step_hz != 0.0)
        return TWO_PI * (self.base.f_hz * t + self.step_hz * after
                         + 0.5 * self.drift_hz_per_s * t * t)

    def __call__(self, t) -> InputSample:
        b = self.base
        th, w = self.phase(t), TWO_PI * self.frequency(t)
        s1, c1 = np.sin(th + b.phi1_rad), np.cos(th + b.phi1_rad)
        s2, c2 = np.sin(th + b.phi2_rad), np.cos(th + b.phi2_rad)
        sf = np.sin(th + b.phiF_rad)
        if np.ndim(t) == 0:
            s1, c1, s2, c2, sf, w = (float(v) for v in (s1, c1, s2, c2, sf, w))
        return InputSample(alpha1=b.A1_rad * s1, alpha2=-b.A2_rad * s2,
                           dalpha1=b.A1_rad * w * c1, dalpha2=-b.A2_rad * w * c2,
                           force=b.FA_N * sf, torque=b.TA_Nm * sf)

    def table_row(self) -> dict[str, float]:
        """The row at t = 0 (paper's units)."""
        return self.base.table_row()

    def row_at(self, t: float) -> np.ndarray:
        """The instantaneous row at ``t`` in SINE_FIT_KEYS order (SI): the local frequency,
        and the phases that row's constant-frequency sinusoid needs at t = 0 to match now."""
        b = self.base
        f = float(self.frequency(t))
        shift = float(self.phase(t)) - TWO_PI * f * t
        return np.array([f, b.phi1_rad + shift, b.phi2_rad + shift, b.phiF_rad + shift,
                         b.A1_rad, b.A2_rad, b.FA_N, b.TA_Nm])
