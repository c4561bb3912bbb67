"""Band-pass filters that track the estimated stride frequency, with their phase compensated.

Three channels, alpha_1, alpha_2 (the EKF's a-posteriori wheel angles) and F_N (the measured
force), each through a :class:`.bandpass.StreamingBandpass` centred on the EKF's frequency and
re-centred when it (or the frame rate) moves by more than ``retune_tolerance``. The outputs are
the denoised inputs a person or the wearable can plot.

Each channel's sinusoid at the tracked frequency f is read from two consecutive outputs
``y_k = A sin(theta_k)``, ``y_(k-1) = A sin(theta_k - w dt)``: ``A cos(theta_k) = (y_k cos(w dt)
- y_(k-1)) / sin(w dt)``. The filter's gain and phase at f (its transfer function at
``exp(i w dt)``, about 1 and 0 near the centre, known exactly off it) are undone, so amplitude
and phase refer to the input. That gives a row (f from the EKF, A and phi per channel, T_A
from the EKF): :meth:`TrackingBandpass.row`.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, field

import numpy as np

from skate_ros.core.estimation.bandpass import StreamingBandpass, design_bandpass
from skate_ros.core.estimation.sinefit import canonical_row
from skate_ros.core.params import section_from_config, spec

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class BandpassParams:
    """``config/estimator.yaml`` section ``bandpass``."""

    relative_bandwidth: float = field(metadata=spec('', 'positive'))
    retune_tolerance: float = field(metadata=spec('', 'positive'))
    settle_cycles: float = field(metadata=spec('', 'positive'))

    @classmethod
    def from_config(cls, path: str = 'estimator.yaml', **overrides) -> 'BandpassParams':
        return section_from_config(cls, path, 'bandpass', overrides)


def sos_response(sos: np.ndarray, w_dt: float) -> complex:
    """The SOS filter's transfer function at ``z = exp(i w dt)``."""
    z1 = cmath.exp(-1j * w_dt)
    z2 = z1 * z1
    h = 1.0 + 0j
    for b0, b1, b2, _, a1, a2 in sos.tolist():
        h *= (b0 + b1 * z1 + b2 * z2) / (1.0 + a1 * z1 + a2 * z2)
    return h


class TrackingBandpass:
    """alpha_1, alpha_2 and F_N band-passed around the tracked frequency.

    Attributes:
        output: (3,) the latest filtered alpha_1 (rad), alpha_2 (rad), F_N (N); NaN before the
            first sample.
        settled: the filters have run ``settle_cycles`` cycles since the (re)start.
    """

    def __init__(self, params: BandpassParams):
        self.p = params
        self.clear()

    def clear(self) -> None:
        self._filters: list[StreamingBandpass] | None = None
        self._prev = None                     # (3,) previous outputs
        self._t_last: float | None = None
        self._dt: float | None = None
        self._cycles = 0.0
        self.output = np.full(3, math.nan)
        self._force_seen = False

    @property
    def settled(self) -> bool:
        return self._cycles >= self.p.settle_cycles

    def step(self, t: float, f_hz: float, alpha1: float, alpha2: float, force: float) -> None:
        """One frame at time ``t`` (s) with the tracked frequency ``f_hz``."""
        if self._t_last is not None:
            dt = t - self._t_last
            if not dt > 0.0:
                return
            # the frame interval, smoothed (a dropped frame must not retune the filters)
            self._dt = dt if self._dt is None else self._dt + 0.05 * (min(dt, 2 * self._dt)
                                                                      - self._dt)
        self._t_last = t
        if self._dt is None or not 0.0 < f_hz < 0.5 / self._dt:
            return
        fs = 1.0 / self._dt
        if self._filters is None:
            self._filters = [StreamingBandpass(f_hz, fs, self.p.relative_bandwidth,
                                               self.p.retune_tolerance) for _ in range(3)]
        else:
            # one design for the three channels (same f, same rate), each keeping its state
            first = self._filters[0]
            if abs(fs - first.fs) > self.p.retune_tolerance * first.fs:
                first.fs, first.f0_hz = fs, f_hz  # a new frame rate: redesign
                first.sos = design_bandpass(f_hz, fs, self.p.relative_bandwidth)
                changed = True
            else:
                changed = first.retune(f_hz)
            if changed:
                for bp in self._filters[1:]:
                    bp.fs, bp.f0_hz, bp.sos = first.fs, first.f0_hz, first.sos
        self._force_seen = self._force_seen or math.isfinite(force)
        self._prev = self.output.copy()
        self.output = np.array([bp.step(x) for bp, x in zip(self._filters,
                                                            (alpha1, alpha2, force))])
        self._cycles += f_hz * self._dt

    def row(self, t: float, f_hz: float, ekf_row: np.ndarray, ekf_sigma: np.ndarray):
        """The row from the filtered channels at session time ``t`` (phases referred to t = 0),
        canonical, with the EKF's f, T_A and sigmas (the band-pass adds no sigma of its own);
        None until settled."""
        if not self.settled or self._prev is None or not np.isfinite(self._prev).all():
            return None
        w_dt = TWO_PI * f_hz * self._dt
        s = math.sin(w_dt)
        if abs(s) < 1e-6:
            return None
        h = sos_response(self._filters[0].sos, w_dt)
        row = np.array(ekf_row, dtype=float)
        if self._force_seen and row[6] < 0:
            # the EKF's canonical row flipped F_A and T_A; F_A is replaced by a positive
            # amplitude at F_N's own phase, so T_A goes back to F_N's phase too
            row[7] = -row[7]
        for k, (ip, ia, sign) in enumerate(((1, 4, 1.0), (2, 5, -1.0), (3, 6, 1.0))):
            if k == 2 and not self._force_seen:
                continue                      # no F_N: phi_F and F_A stay the EKF's
            y, y0 = sign * self.output[k], sign * self._prev[k]
            quad = (y * math.cos(w_dt) - y0) / s          # A cos(theta)
            amp = math.hypot(y, quad) / abs(h)
            theta = math.atan2(y, quad) - cmath.phase(h)
            row[ip], row[ia] = theta - TWO_PI * f_hz * t, amp
        return canonical_row(row), np.array(ekf_sigma, dtype=float)
