"""Second-order band-pass filters (Ito 3.3): design, phase response, and a streaming form.

The paper filters each channel with a "two-order band-pass filter whose peak frequency was set
to the identified one". Here that is a first-order Butterworth band-pass section (order 2 in s)
with its -3 dB band ``f0 * (1 -+ bw/2)`` mapped geometrically around ``f0``. A causal pass shifts
phase away from ``f0`` (REFERENCE.md: +24 deg at 2.5 Hz and -22 deg at 3.1 Hz for a filter
centred at 2.8 Hz), which is why :class:`StreamingBandpass` can be re-centred on a tracked
frequency and reports its own phase and gain so a consumer can undo them.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import sosfilt, sosfilt_zi, sosfreqz

from skate_ros.core.errors import ParameterError


def design_bandpass(f0_hz: float, fs_hz: float, relative_bandwidth: float) -> np.ndarray:
    """SOS of a 2nd-order band-pass peaking at ``f0_hz`` (unity gain, zero phase there).

    Raises:
        ParameterError: f0 not inside (0, fs/2) or a bandwidth that leaves that band.
    """
    if not (math.isfinite(f0_hz) and math.isfinite(fs_hz) and 0 < f0_hz < 0.5 * fs_hz):
        raise ParameterError(f'band-pass: f0 = {f0_hz} Hz must lie in (0, fs/2 = {fs_hz / 2})')
    if not 0 < relative_bandwidth < 2:
        raise ParameterError(f'band-pass: relative_bandwidth must be in (0, 2), got '
                             f'{relative_bandwidth}')
    # geometric edges lo * hi = f0^2, hi - lo = bw f0 (in analog frequency, pre-warped)
    w0 = math.tan(math.pi * f0_hz / fs_hz)
    half = 0.5 * relative_bandwidth * w0
    lo = math.sqrt(w0 * w0 + half * half) - half
    hi = lo + 2.0 * half
    edges = [2.0 * math.atan(lo) / math.pi, 2.0 * math.atan(hi) / math.pi]
    if not 0 < edges[0] < edges[1] < 1:
        raise ParameterError(f'band-pass: band {edges} (x Nyquist) out of range')
    return butter1_bandpass(*edges)


def butter1_bandpass(lo: float, hi: float) -> np.ndarray:
    """``scipy.signal.butter(1, [lo, hi], 'bandpass', output='sos')`` in closed form (edges x
    Nyquist): the same bilinear transform of ``bw s / (s^2 + bw s + w0^2)`` at scipy's
    ``fs = 2``, without butter's ~1 ms of generic zpk handling per design (a tracking filter
    is redesigned as the frequency moves; equal to butter to round-off,
    test/core/estimation/test_bandpass.py)."""
    k = 4.0                                            # bilinear: s = 2 fs (1 - 1/z)/(1 + 1/z)
    w1, w2 = k * math.tan(0.5 * math.pi * lo), k * math.tan(0.5 * math.pi * hi)
    bw, w0sq = w2 - w1, w1 * w2
    a0 = k * k + bw * k + w0sq
    g = bw * k / a0
    return np.array([[g, 0.0, -g, 1.0, 2.0 * (w0sq - k * k) / a0, (k * k - bw * k + w0sq) / a0]])


def response(sos: np.ndarray, f_hz, fs_hz: float):
    """Complex frequency response at ``f_hz`` (gain ``abs``, phase ``angle``, rad)."""
    _, h = sosfreqz(sos, worN=np.atleast_1d(np.asarray(f_hz, dtype=float)), fs=fs_hz)
    return h if np.ndim(f_hz) else complex(h[0])


def filter_causal(x: np.ndarray, sos: np.ndarray) -> np.ndarray:
    """Causal pass with the state started at ``sosfilt_zi(sos) * x[0]`` (no start transient
    for a signal that starts at a steady level)."""
    x = np.asarray(x, dtype=float)
    zi = sosfilt_zi(sos) * x[0]
    y, _ = sosfilt(sos, x, zi=zi)
    return y


class StreamingBandpass:
    """A band-pass run one sample at a time, state kept across calls, re-centrable.

    Attributes:
        f0_hz: current centre frequency. sos: current sections; zi: their state (read-only).
    """

    def __init__(self, f0_hz: float, fs_hz: float, relative_bandwidth: float,
                 retune_tolerance: float = 0.01):
        self.fs, self.bw, self.tol = float(fs_hz), float(relative_bandwidth), retune_tolerance
        self.f0_hz = float(f0_hz)
        self.sos = design_bandpass(self.f0_hz, self.fs, self.bw)
        self.zi: np.ndarray | None = None

    def retune(self, f0_hz: float) -> bool:
        """Re-centre on ``f0_hz`` if it moved by more than the tolerance (relative).

        The state is kept: for a small retune the sections' states of the old and new
        coefficients describe nearly the same signal, so no restart transient appears.
        """
        if abs(f0_hz - self.f0_hz) <= self.tol * self.f0_hz:
            return False
        self.sos = design_bandpass(f0_hz, self.fs, self.bw)
        self.f0_hz = float(f0_hz)
        return True

    def step(self, x: float) -> float:
        """Filter one sample (a NaN sample is held as the previous input, output is kept
        finite).

        One sample is sosfilt's own recurrence (direct form II transposed, the state ``zi``
        in its layout) written out: calling sosfilt per sample costs ~50x more (measured),
        and the two agree to round-off (test/core/estimation/test_bandpass.py)."""
        if not math.isfinite(x):
            x = self._last if self.zi is not None else 0.0
        if self.zi is None:
            self.zi = sosfilt_zi(self.sos) * x           # zi = zi_steady * x0
        zi = self.zi
        y = x
        for k, (b0, b1, b2, _, a1, a2) in enumerate(self.sos.tolist()):
            z0, z1 = zi[k, 0], zi[k, 1]
            out = b0 * y + z0
            zi[k, 0] = b1 * y - a1 * out + z1
            zi[k, 1] = b2 * y - a2 * out
            y = out
        self._last = x
        return float(y)

    def phase_at(self, f_hz: float) -> float:
        """Phase shift of the current filter at ``f_hz``, rad (0 at the centre)."""
        return float(np.angle(response(self.sos, f_hz, self.fs)))

    def gain_at(self, f_hz: float) -> float:
        return float(abs(response(self.sos, f_hz, self.fs)))

    def correct(self, amplitude: float, phase_rad: float, f_hz: float):
        """Undo the filter: the input's amplitude and phase from the output's, at ``f_hz``."""
        h = response(self.sos, f_hz, self.fs)
        return amplitude / abs(h), phase_rad - float(np.angle(h))
