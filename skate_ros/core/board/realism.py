"""A rider who is not a metronome: Ito's inputs with a wandering stride, breathing amplitudes,
stride-to-stride variability, a cadence that drifts or steps, and marker dropout bursts.

Every input is ``g(t) x`` its Table 1 amplitude ``x sin(theta(t) + psi(t) + phi)``:

- ``theta(t)`` is the chirp's phase (:class:`~skate_ros.core.board.chirp.ChirpInputs`: a
  frequency step and a linear drift);
- ``psi(t)``, the stride phase wander, a random walk of ``phase_wander_deg_per_sqrt_s``
  (increments drawn every ``wander_knot_s`` and joined by a cubic spline, so the wheel-angle
  rates the board's dynamics need exist), common to the four inputs: a rider's legs keep their
  relative timing when the stride as a whole comes early or late;
- ``g(t) = (1 + m sin(2 pi f_m t + c)) (1 + s(t))``: amplitude modulation of depth
  ``am_depth`` at ``am_rate_hz`` (random start phase ``c``), and stride-to-stride variability
  ``s``, one normal draw of sd ``stride_amplitude_sd`` per stride joined by a cubic spline.

Marker dropout bursts (:func:`dropout_mask`) hide one marker (drawn at random) for
``dropout_min_s``-``dropout_max_s`` at Poisson times of rate ``dropout_rate_hz``.
All draws come from a generator seeded by the session's seed (its own stream, so a rider with
every parameter zero gives the session of the paper's metronome exactly). The truth the
estimator is held against is the row averaged over a window (:meth:`RealisticInputs.row_over`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from skate_ros.core.board.caster import InputSample, SineInputs
from skate_ros.core.board.chirp import ChirpInputs
from skate_ros.core.errors import ParameterError
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

REALISM_CONFIG = 'rider_realism.yaml'
TWO_PI = 2.0 * math.pi
STREAM = 0x5EED   # the realism draws' own stream beside the session seed (noise unchanged)


@dataclass(frozen=True)
class RealismParams:
    """One rider of ``config/rider_realism.yaml`` ``presets`` (see the comments there)."""

    phase_wander_deg_per_sqrt_s: float = field(metadata=spec('deg/sqrt(s)', 'nonnegative'))
    wander_knot_s: float = field(metadata=spec('s', 'positive'))
    am_depth: float = field(metadata=spec('', 'nonnegative'))
    am_rate_hz: float = field(metadata=spec('Hz', 'nonnegative'))
    stride_amplitude_sd: float = field(metadata=spec('', 'nonnegative'))
    drift_hz_per_s: float = field(metadata=spec('Hz/s', 'finite'))
    step_hz: float = field(metadata=spec('Hz', 'finite'))
    step_time_s: float = field(metadata=spec('s', 'nonnegative'))
    dropout_rate_hz: float = field(metadata=spec('1/s', 'nonnegative'))
    dropout_min_s: float = field(metadata=spec('s', 'nonnegative'))
    dropout_max_s: float = field(metadata=spec('s', 'nonnegative'))

    def validate(self, where: str) -> None:
        if self.am_depth >= 1.0:
            raise ParameterError(f'{where}: am_depth must be below 1, got {self.am_depth}')
        if self.stride_amplitude_sd >= 0.3:
            raise ParameterError(f'{where}: stride_amplitude_sd must be below 0.3 (an '
                                 f'amplitude factor that stays positive), got '
                                 f'{self.stride_amplitude_sd}')
        if self.dropout_max_s < self.dropout_min_s:
            raise ParameterError(f'{where}: dropout_max_s below dropout_min_s')

    @property
    def is_metronome(self) -> bool:
        """No wander, modulation, variability, drift or step: Ito's sinusoids exactly."""
        return not any((self.phase_wander_deg_per_sqrt_s, self.am_depth,
                        self.stride_amplitude_sd, self.drift_hz_per_s, self.step_hz))

    @classmethod
    def preset(cls, name: str, path: str = REALISM_CONFIG) -> 'RealismParams':
        presets = load_ros_parameters(path)['presets']
        if name not in presets:
            raise ParameterError(f'{path}: no rider {name!r} (have {sorted(presets)})')
        return from_mapping(cls, presets[name], f'{path}: presets.{name}')


def _spline(knots_t: np.ndarray, values: np.ndarray) -> CubicSpline:
    return CubicSpline(knots_t, values, bc_type='natural')


class RealisticInputs:
    """Ito's inputs for one trial as a non-metronome rider pumps them (module docstring).

    Callable as ``t -> InputSample`` (scalars or arrays) like
    :class:`~skate_ros.core.board.caster.SineInputs`, so ``simulate_session`` takes it.

    Args:
        base: the trial's Table 1 row.
        params: the rider.
        duration_s: the session's length (the random draws cover it and one second more).
        seed: the session's seed.
    """

    def __init__(self, base: SineInputs, params: RealismParams, duration_s: float, seed: int):
        self.base, self.params = base, params
        self.chirp = ChirpInputs(base, params.step_time_s, params.step_hz,
                                 params.drift_hz_per_s)
        rng = np.random.default_rng([int(seed), STREAM])
        span = duration_s + 1.0
        knots = np.arange(0.0, span + params.wander_knot_s, params.wander_knot_s)
        steps = rng.normal(0.0, math.radians(params.phase_wander_deg_per_sqrt_s)
                           * math.sqrt(params.wander_knot_s), len(knots) - 1)
        self._wander = _spline(knots, np.concatenate([[0.0], np.cumsum(steps)]))
        self._dwander = self._wander.derivative()
        stride = 1.0 / base.f_hz
        s_knots = np.arange(0.0, span + stride, stride)
        self._stride = _spline(s_knots, rng.normal(0.0, params.stride_amplitude_sd,
                                                   len(s_knots)))
        self._dstride = self._stride.derivative()
        self._am_phase = float(rng.uniform(0.0, TWO_PI))

    def wander(self, t):
        """psi(t), rad."""
        return self._wander(t)

    def envelope(self, t):
        """``(g, dg/dt)``: the amplitude factor common to the four inputs."""
        p = self.params
        wm = TWO_PI * p.am_rate_hz
        am = 1.0 + p.am_depth * np.sin(wm * np.asarray(t) + self._am_phase)
        dam = p.am_depth * wm * np.cos(wm * np.asarray(t) + self._am_phase)
        st, dst = 1.0 + self._stride(t), self._dstride(t)
        return am * st, dam * st + am * dst

    def frequency(self, t):
        """Instantaneous stride frequency ``f(t) + psi'(t) / 2 pi``, Hz."""
        return self.chirp.frequency(t) + self._dwander(t) / TWO_PI

    def phase(self, t):
        """``theta(t) + psi(t)``, rad."""
        return self.chirp.phase(t) + self._wander(t)

    def __call__(self, t) -> InputSample:
        b = self.base
        th, w = self.phase(t), TWO_PI * self.frequency(t)
        g, dg = self.envelope(t)
        s1, c1 = np.sin(th + b.phi1_rad), np.cos(th + b.phi1_rad)
        s2, c2 = np.sin(th + b.phi2_rad), np.cos(th + b.phi2_rad)
        sf = np.sin(th + b.phiF_rad)
        out = InputSample(alpha1=b.A1_rad * g * s1, alpha2=-b.A2_rad * g * s2,
                          dalpha1=b.A1_rad * (g * w * c1 + dg * s1),
                          dalpha2=-b.A2_rad * (g * w * c2 + dg * s2),
                          force=b.FA_N * g * sf, torque=b.TA_Nm * g * sf)
        if np.ndim(t) == 0:   # the forward simulation's scalar steps: plain floats
            out = InputSample(*(float(v) for v in (out.alpha1, out.alpha2, out.dalpha1,
                                                   out.dalpha2, out.force, out.torque)))
        return out

    def table_row(self) -> dict[str, float]:
        """The trial's nominal row (paper's units)."""
        return self.base.table_row()

    def row_over(self, t0: float, t1: float, samples: int = 400) -> np.ndarray:
        """The true row averaged over ``[t0, t1]`` (SINE_FIT_KEYS order, SI).

        f and the phases: the straight line of least squares through the stride phase
        ``theta + psi`` over the window (its slope / 2 pi and its value at t = 0), which is what a
        constant-frequency sinusoid fitted to the window estimates; amplitudes: the nominal ones
        times the mean of ``g``. The phases' differences are the nominal ones (the wander is
        common to the four inputs).
        """
        t = np.linspace(t0, t1, samples)
        b = self.base
        slope, intercept = np.polyfit(t - 0.5 * (t0 + t1), self.phase(t), 1)
        f = float(slope / TWO_PI)
        shift = float(intercept - slope * 0.5 * (t0 + t1))
        g = float(np.mean(self.envelope(t)[0]))
        return np.array([f, b.phi1_rad + shift, b.phi2_rad + shift, b.phiF_rad + shift,
                         b.A1_rad * g, b.A2_rad * g, b.FA_N * g, b.TA_Nm * g])


def dropout_mask(t: np.ndarray, n_markers: int, params: RealismParams,
                 seed: int) -> np.ndarray:
    """(N, n_markers) bool, True where a dropout burst hides the marker."""
    hidden = np.zeros((len(t), n_markers), dtype=bool)
    if params.dropout_rate_hz <= 0.0 or len(t) == 0:
        return hidden
    rng = np.random.default_rng([int(seed), STREAM, 1])
    start = float(t[0])
    while True:
        start += rng.exponential(1.0 / params.dropout_rate_hz)
        if start > t[-1]:
            return hidden
        length = rng.uniform(params.dropout_min_s, params.dropout_max_s)
        hidden[(t >= start) & (t < start + length), rng.integers(n_markers)] = True
        start += length


__all__ = ['RealismParams', 'RealisticInputs', 'dropout_mask', 'REALISM_CONFIG']
