"""Ito's offline method (sections 3.3-3.4), reproduced as the paper describes it, biases included.

1. Frequency: the power-spectrum peak of each wheel angle, the two peaks averaged (the plain
   periodogram of the session, so its resolution is 1/duration).
2. Each input (alpha_1, -alpha_2, F_N) through a causal 2nd-order band-pass at that frequency.
3. Phase: the lag (in whole samples) maximising the cross-correlation of the filtered signal
   with ``sin(2 pi f t)`` (zero phase at 0 s); the causal filter's phase shift is *not* undone,
   so a frequency off the filter's peak, or a quantised lag, biases the phase as in the paper.
4. Amplitude: least squares of the filtered signal on ``sin(2 pi f t + phi)``.
5. T_A: RK4 simulations (CasterBoard.simulate, step 1/120 s) from the first frame's pose, at
   rest; T_A on a 0.1 N m grid minimising the RMS error of the travelled distance x. A coarse
   grid finds the basin, then a ternary search on the 0.1 N m grid inside it (unimodal there).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skate_ros.core.estimation.bandpass import design_bandpass, filter_causal
from skate_ros.core.board.caster import BoardParams, CasterBoard, IntegrationParams, SineInputs
from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.interfaces import SINE_FIT_KEYS, Session
from skate_ros.core.board.observe import ObserveParams, observe, resample_to_grid
from skate_ros.core.params import section_from_config, spec
from skate_ros.core.estimation.sinefit import canonical_row

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class PaperParams:
    """``config/estimator.yaml`` section ``paper``."""

    fft_pad_factor: int = field(metadata=spec('', 'int>0'))
    bandpass_relative_bandwidth: float = field(metadata=spec('', 'positive'))
    min_speed_mps: float = field(metadata=spec('m/s', 'nonnegative'))
    torque_min_nm: float = field(metadata=spec('N m'))
    torque_max_nm: float = field(metadata=spec('N m'))
    torque_step_nm: float = field(metadata=spec('N m', 'positive'))
    torque_coarse_step_nm: float = field(metadata=spec('N m', 'positive'))

    def validate(self, where: str) -> None:
        if self.torque_max_nm <= self.torque_min_nm:
            raise ParameterError(f'{where}: torque_max_nm must exceed torque_min_nm')

    @classmethod
    def from_config(cls, path: str = 'estimator.yaml', **overrides) -> 'PaperParams':
        return section_from_config(cls, path, 'paper', overrides)


@dataclass
class PaperFit:
    """Result: the row (SINE_FIT_KEYS order, SI), peaks and the T_A search curve."""

    row: np.ndarray
    peaks_hz: tuple[float, float]
    torque_grid_nm: np.ndarray
    torque_rms_m: np.ndarray

    def as_dict(self) -> dict[str, float]:
        return dict(zip(SINE_FIT_KEYS, (float(v) for v in self.row)))


def _fill(t: np.ndarray, y: np.ndarray, what: str) -> np.ndarray:
    ok = np.isfinite(y)
    if ok.sum() < 8:
        raise DataError(f'paper fit: {what} has {int(ok.sum())} valid samples (need 8)')
    return np.interp(t, t[ok], y[ok])


def spectrum_peak(y: np.ndarray, fs: float, pad: int = 1) -> float:
    """Frequency of the periodogram's maximum (mean removed), Hz; DC excluded."""
    n = len(y)
    spec_ = np.abs(np.fft.rfft(y - y.mean(), n * pad)) ** 2
    freqs = np.fft.rfftfreq(n * pad, 1.0 / fs)
    return float(freqs[1 + int(np.argmax(spec_[1:]))])


def phase_by_correlation(y: np.ndarray, t: np.ndarray, f: float, fs: float) -> float:
    """Phase phi (rad) of ``y ~ A sin(2 pi f t + phi)``: the whole-sample lag, within one
    period, that maximises the cross-correlation with the zero-phase sine."""
    period = max(1, int(round(fs / f)))
    best, best_lag = -np.inf, 0
    for lag in range(period):
        c = float(np.dot(y, np.sin(TWO_PI * f * (t + lag / fs))))
        if c > best:
            best, best_lag = c, lag
    return float(TWO_PI * f * best_lag / fs)


def amplitude_ls(y: np.ndarray, t: np.ndarray, f: float, phi: float) -> float:
    """Least-squares amplitude of ``y`` on ``sin(2 pi f t + phi)``."""
    s = np.sin(TWO_PI * f * t + phi)
    return float(np.dot(y, s) / np.dot(s, s))


def _x_rms(model: CasterBoard, row: np.ndarray, torque: float, t: np.ndarray, x_meas, start,
           step: float) -> float:
    inputs = SineInputs(*row[:7], float(torque))
    traj = model.simulate(inputs, float(t[-1]), step, start)
    x_sim = np.interp(t, traj.t, traj.x)
    ok = np.isfinite(x_meas)
    return float(np.sqrt(np.mean((x_sim[ok] - x_meas[ok]) ** 2)))


def paper_fit(session: Session, board: BoardParams | None = None,
              params: PaperParams | None = None, toe_offset_m=(0.0, 0.0),
              roles=('board', 'front', 'rear')) -> PaperFit:
    """Ito's method on a whole session (see module docstring).

    Raises:
        DataError: too few frames with the wheel angles observable, or no force channel.
    """
    board = board or BoardParams.from_config()
    params = params or PaperParams.from_config()
    integ = IntegrationParams.from_config()
    session = resample_to_grid(session)
    fs = session.rate_hz
    obs = observe(session, board.half_wheelbase_m, toe_offset_m,
                  ObserveParams.from_config(min_speed_mps=params.min_speed_mps), roles)
    t = session.t - session.t[0]
    a1 = _fill(t, obs.alpha1, 'alpha_1')
    a2 = _fill(t, obs.alpha2, 'alpha_2')
    p1, p2 = spectrum_peak(a1, fs, params.fft_pad_factor), spectrum_peak(a2, fs,
                                                                          params.fft_pad_factor)
    f = 0.5 * (p1 + p2)
    sos = design_bandpass(f, fs, params.bandpass_relative_bandwidth)
    channels = [a1, -a2]   # eq. (2): alpha_2 = -A2 sin(...)
    if session.has_force:
        channels.append(_fill(t, session.force_n, 'F_N'))
    phases, amps = [], []
    for y in channels:
        yf = filter_causal(y, sos)
        phi = phase_by_correlation(yf, t, f, fs)
        phases.append(phi)
        amps.append(amplitude_ls(yf, t, f, phi))
    if len(channels) == 2:      # no force: F_A unknown (0); phi_F taken as phi_1
        phases.append(phases[0])
        amps.append(0.0)
    row = np.array([f, phases[0], phases[1], phases[2], amps[0], amps[1], amps[2], 0.0])
    row = canonical_row(row)
    # T_A: grid search on the travelled distance, simulated from rest at the first pose
    model = CasterBoard(board)
    centre = session.marker(roles[0])
    x_meas = centre[:, 0] - _first_finite(centre[:, 0])
    heading = np.unwrap(np.nan_to_num(obs.theta, nan=_first_finite(obs.theta)))
    start = (0.0, 0.0, float(heading[0]), integ.initial_speed_mps)
    coarse = np.arange(params.torque_min_nm, params.torque_max_nm + 1e-9,
                       params.torque_coarse_step_nm)
    grid, rms = [], []
    for tq in coarse:
        grid.append(tq)
        rms.append(_x_rms(model, row, tq, t, x_meas, start, integ.step_s))
    k = int(np.argmin(rms))
    lo = max(params.torque_min_nm, coarse[k] - params.torque_coarse_step_nm)
    hi = min(params.torque_max_nm, coarse[k] + params.torque_coarse_step_nm)
    fine = np.round(np.arange(lo, hi + 1e-9, params.torque_step_nm) / params.torque_step_nm) \
        * params.torque_step_nm
    best = _ternary_on_grid(lambda tq: _x_rms(model, row, tq, t, x_meas, start, integ.step_s),
                            fine, grid, rms)
    row[7] = best
    order = np.argsort(grid)
    return PaperFit(row=canonical_row(row), peaks_hz=(p1, p2),
                    torque_grid_nm=np.asarray(grid)[order], torque_rms_m=np.asarray(rms)[order])


def _first_finite(y: np.ndarray) -> float:
    ok = np.flatnonzero(np.isfinite(y))
    if ok.size == 0:
        raise DataError('paper fit: the centre marker is never visible')
    return float(y[ok[0]])


def _ternary_on_grid(cost, grid: np.ndarray, seen_t: list, seen_c: list) -> float:
    """Minimum of a unimodal ``cost`` over ``grid`` points, each evaluated at most once."""
    cache: dict[int, float] = {}

    def c(i: int) -> float:
        if i not in cache:
            cache[i] = cost(float(grid[i]))
            seen_t.append(float(grid[i]))
            seen_c.append(cache[i])
        return cache[i]

    lo, hi = 0, len(grid) - 1
    while hi - lo > 2:
        m1, m2 = lo + (hi - lo) // 3, hi - (hi - lo) // 3
        if c(m1) <= c(m2):
            hi = m2
        else:
            lo = m1
    i = min(range(lo, hi + 1), key=c)
    return float(grid[i])
