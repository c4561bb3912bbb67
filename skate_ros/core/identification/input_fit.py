"""The inputs of one session from its markers and force: the half wheelbase, the noise levels,
Ito's sinusoids (one shared frequency, optionally released).

The frequency scan is :func:`skate_ros.core.estimation.sinefit.explained_power`; the sinusoids
are then polished by ``scipy.optimize.least_squares`` with the release envelope's start and length
when the inputs fade out before the end (:class:`~skate_ros.core.board.inputs.ReleasedSineInputs`).
The parameters of both this and the local regression (:class:`IdentifyParams`, the ``identify``
section of config/analysis.yaml) live here: the regression builds on this module, never the
other way round.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from skate_ros.core.board.caster import SineInputs
from skate_ros.core.board.inputs import ReleasedSineInputs, release_envelope
from skate_ros.core.board.observe import resample_to_grid
from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.estimation.sinefit import explained_power
from skate_ros.core.interfaces import Session
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

ANALYSIS_CONFIG = 'analysis.yaml'
ROLES = ('board', 'front', 'rear')


@dataclass(frozen=True)
class IdentifyParams:
    min_frequency_hz: float = field(metadata=spec('Hz', 'positive'))
    max_frequency_hz: float = field(metadata=spec('Hz', 'positive'))
    frequency_grid_hz: float = field(metadata=spec('Hz', 'positive'))
    max_marker_offset_m: float = field(metadata=spec('m', 'positive'))
    max_time_offset_s: float = field(metadata=spec('s', 'positive'))
    time_offset_grid_s: float = field(metadata=spec('s', 'positive'))
    min_speed_mps: float = field(metadata=spec('m/s', 'nonnegative'))
    noise_floor_m: float = field(metadata=spec('m', 'positive'))
    noise_floor_n: float = field(metadata=spec('N', 'positive'))
    max_cornering_compliance_rad_per_n: float = field(metadata=spec('rad/N', 'positive'))
    max_lateral_creep_m_per_ns: float = field(metadata=spec('m/(N s)', 'positive'))
    max_contact_lag_s: float = field(metadata=spec('s', 'positive'))
    lateral_creep_min_speed_mps: float = field(metadata=spec('m/s', 'positive'))
    release_activity_threshold: float = field(metadata=spec('', 'positive'))
    max_release_ramp_s: float = field(metadata=spec('s', 'positive'))

    def validate(self, where: str) -> None:
        if self.min_frequency_hz >= self.max_frequency_hz:
            raise ParameterError(f'{where}: min_frequency_hz must be below max_frequency_hz')

    @classmethod
    def from_config(cls, path: str = ANALYSIS_CONFIG, **overrides) -> 'IdentifyParams':
        raw = {**load_ros_parameters(path)['identify'], **overrides}
        return from_mapping(cls, raw, f'{path}: identify')


def half_wheelbase(session: Session, roles=ROLES) -> float:
    """d: half the median distance between the toe markers (a common offset keeps it), m."""
    gap = session.marker(roles[1])[:, :2] - session.marker(roles[2])[:, :2]
    dist = np.hypot(gap[:, 0], gap[:, 1])
    dist = dist[np.isfinite(dist)]
    if len(dist) == 0:
        raise DataError('no frame shows both toe markers: cannot measure the wheelbase')
    return 0.5 * float(np.median(dist))


def _fourth_difference_sigma(values: np.ndarray) -> float:
    """White-noise sigma from fourth differences (sum of squared binomial weights = 70), robust."""
    diffs = []
    for col in values.reshape(len(values), -1).T:
        d4 = np.diff(col, 4)
        diffs.append(d4[np.isfinite(d4)])
    d4 = np.concatenate(diffs) if diffs else np.array([])
    if len(d4) < 8:
        return float('nan')
    return float(1.4826 * np.median(np.abs(d4 - np.median(d4))) / math.sqrt(70.0))


def noise_levels(session: Session, params: IdentifyParams, roles=ROLES) -> tuple[float, float]:
    """(marker sigma per axis, m; force sigma, N), floored by the configured noise floors."""
    grid = resample_to_grid(session)
    markers = np.stack([grid.marker(r)[:, :2] for r in roles], axis=1)
    sm = _fourth_difference_sigma(markers)
    sf = _fourth_difference_sigma(grid.force_n)
    if not math.isfinite(sm):
        raise DataError('too few consecutive marker frames to estimate the marker noise')
    if not math.isfinite(sf):
        raise DataError('too few consecutive force samples to estimate the force noise')
    return max(sm, params.noise_floor_m), max(sf, params.noise_floor_n)


def _release_guess(t, chans, f_hz: float, threshold: float):
    """Where the inputs stop, from their running RMS over one stride (None if they never do):
    the release is detected when every channel's RMS over the last stride is below
    ``threshold`` times its RMS over the session's first half."""
    window = max(3, int(round(1.0 / (f_hz * np.median(np.diff(t))))))
    kernel = np.ones(window) / window
    active = None
    for _, tc, yc in chans:
        y = np.interp(t, tc, yc)
        level = np.sqrt(np.mean(y[: len(y) // 2] ** 2))
        run = np.sqrt(np.convolve(y * y, kernel, mode='same')) / max(level, 1e-300)
        if run[-window // 2 - 1] >= threshold:
            return None
        on = run >= 0.5  # half the driven level: the middle of the fade-out
        active = on if active is None else active | on
    if active is None or not active.any():
        return None
    return float(t[np.flatnonzero(active)[-1]])


@dataclass
class SineFit:
    """Ito's sinusoidal inputs fitted to one session (``inputs.TA_Nm`` is a placeholder 0).

    Attributes:
        inputs: the fitted rows in SI units (amplitudes >= 0, phases in (-pi, pi]).
        sigma: 1-sigma of each field of ``inputs`` (same names), from the fit's Jacobian.
        rms: RMS misfit of each channel (alpha1, alpha2 in rad; force in N).
    """

    inputs: SineInputs
    sigma: dict[str, float]
    rms: dict[str, float]


def fit_sines(t, alpha1, alpha2, force, params: IdentifyParams) -> SineFit:
    """Fit ``alpha_1 = A1 sin(w t + phi_1)``, ``alpha_2 = -A2 sin(w t + phi_2)``,
    ``F_N = F_A sin(w t + phi_F)`` with one shared ``w = 2 pi f``.

    Raises:
        DataError: a channel has fewer than 8 finite samples.
    """
    chans = []
    for name, y in (('alpha1', alpha1), ('alpha2', -np.asarray(alpha2)), ('force', force)):
        ok = np.isfinite(y)
        if ok.sum() < 8:
            raise DataError(f'sinusoid fit: channel {name} has {int(ok.sum())} finite samples')
        chans.append((name, np.asarray(t)[ok], np.asarray(y)[ok]))
    freqs = np.arange(params.min_frequency_hz, params.max_frequency_hz, params.frequency_grid_hz)
    # each channel weighted by its own power
    score = sum(explained_power(freqs, tc, yc) / np.dot(yc, yc) for _, tc, yc in chans)
    f0 = float(freqs[int(np.argmax(score))])

    def linear(f):
        out = []
        for _, tc, yc in chans:
            basis = np.stack([np.sin(2 * np.pi * f * tc), np.cos(2 * np.pi * f * tc)], 1)
            coef, *_ = np.linalg.lstsq(basis, yc, rcond=None)
            out.append(coef)
        return np.concatenate(out)

    x0 = np.concatenate([[f0], linear(f0)])
    sig = []
    for i, (_, tc, yc) in enumerate(chans):
        p, q = x0[1 + 2 * i:3 + 2 * i]
        sig.append(max(np.std(yc - p * np.sin(2 * np.pi * f0 * tc) - q * np.cos(2 * np.pi * f0 * tc)),
                       1e-12))

    def resid(x):
        out = []
        for i, (_, tc, yc) in enumerate(chans):
            p, q = x[1 + 2 * i:3 + 2 * i]
            wt = 2 * np.pi * x[0] * tc
            out.append((yc - p * np.sin(wt) - q * np.cos(wt)) / sig[i])
        return np.concatenate(out)

    t_all = np.asarray(t, dtype=float)
    release = _release_guess(t_all, chans, f0, params.release_activity_threshold)
    n_sine = len(x0)
    if release is not None:
        # inputs released: the envelope's start and ramp are fitted with the sinusoids; the
        # raised cosine's middle is at the guess (half the driven level)
        ramp0 = min(0.5 / f0, params.max_release_ramp_s)
        x0 = np.concatenate([x0, [release - 0.5 * ramp0, ramp0]])

    def resid_released(x):
        if release is None:
            return resid(x)
        out = []
        for i, (_, tc, yc) in enumerate(chans):
            p, q = x[1 + 2 * i:3 + 2 * i]
            wt = 2 * np.pi * x[0] * tc
            g, _ = release_envelope(tc, x[n_sine], x[n_sine + 1])
            out.append((yc - g * (p * np.sin(wt) + q * np.cos(wt))) / sig[i])
        return np.concatenate(out)

    if release is None:
        fit = least_squares(resid, x0, x_scale='jac')
    else:
        lo = np.full(len(x0), -np.inf)
        hi = np.full(len(x0), np.inf)
        lo[n_sine:] = (t_all[0], 1e-3)
        hi[n_sine:] = (t_all[-1], params.max_release_ramp_s)
        fit = least_squares(resid_released, np.clip(x0, lo, hi), bounds=(lo, hi),
                            x_scale='jac')
    r = fit.fun
    dof = max(1, len(r) - len(fit.x))
    cov = np.linalg.pinv(fit.jac.T @ fit.jac) * float(r @ r) / dof
    values, sigmas, rms = {'f_hz': float(fit.x[0])}, {'f_hz': float(math.sqrt(max(cov[0, 0], 0.0)))}, {}
    names = (('A1_rad', 'phi1_rad'), ('A2_rad', 'phi2_rad'), ('FA_N', 'phiF_rad'))
    for i, (amp_name, phase_name) in enumerate(names):
        p, q = fit.x[1 + 2 * i:3 + 2 * i]
        amp = math.hypot(p, q)
        c2 = cov[1 + 2 * i:3 + 2 * i, 1 + 2 * i:3 + 2 * i]
        j_amp = np.array([p, q]) / max(amp, 1e-300)
        j_phase = np.array([-q, p]) / max(amp ** 2, 1e-300)
        values[amp_name], values[phase_name] = amp, math.atan2(q, p)
        sigmas[amp_name] = float(math.sqrt(max(j_amp @ c2 @ j_amp, 0.0)))
        sigmas[phase_name] = float(math.sqrt(max(j_phase @ c2 @ j_phase, 0.0)))
    offset = 0
    for i, (name, tc, _) in enumerate(chans):
        rms[name] = float(sig[i] * math.sqrt(np.mean(r[offset:offset + len(tc)] ** 2)))
        offset += len(tc)
    if release is not None:
        for k, name in enumerate(('release_s', 'ramp_s')):
            values[name] = float(fit.x[n_sine + k])
            sigmas[name] = float(math.sqrt(max(cov[n_sine + k, n_sine + k], 0.0)))
    return SineFit(ReleasedSineInputs(TA_Nm=0.0, **values), sigmas, rms)
