"""The whole-session likelihood of the raw markers and force (output error).

The model is Ito's reduced-order board (MODEL.md section 1) driven by its sinusoidal inputs:
every parameter is fitted jointly to the raw data of the whole session, with no differentiated
data anywhere:

- inputs: ``f, A1, phi1, A2, phi2`` (wheel angles), ``F_A, phi_F`` (the recorded force),
  ``release_s, ramp_s`` when the inputs fade out
  (:class:`~skate_ros.core.board.inputs.ReleasedSineInputs`),
  ``T_A`` (the yaw moment, in phase with the true force);
- the initial state ``x0, y0, theta0, u0`` at the first frame with a complete pose;
- the effect parameters (names as in :mod:`skate_ros.core.identification.identify`).

Predicted measurements: the three markers (centre; the caster joints at board ``x = +-d``, plus
the toe offset) and the recorded force. The residuals are Gaussian with one variance for the
marker coordinates and one for the force; both are profiled out of the log-likelihood
(estimated from the data). The fit is Levenberg-Marquardt on the residuals whitened by the
fourth-difference noise levels; its Jacobian is a forward difference, all columns integrated
at once (:func:`~skate_ros.core.identification.trajectory.simulate_batch`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy import stats

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.board.effects import GRAVITY_MPS2
from skate_ros.core.errors import DataError
from skate_ros.core.identification.identify import (LINEAR_PARAMETERS, NONLINEAR_PARAMETERS,
                                                    NONNEGATIVE, parameter_names)
from skate_ros.core.identification.trajectory import (INPUT_NAMES, RELEASE_NAMES,  # noqa: F401
                                                      STATE_NAMES, SessionData, simulate_batch)

# Forward-difference steps of the Jacobian, per unit of each parameter (double precision
# simulations: a step of ~1e-6 of the parameter's scale keeps the truncation and the rounding
# error both below 1e-6 of the column).
STEP = {'f_hz': 1e-7, 'A1_rad': 1e-6, 'phi1_rad': 1e-6, 'A2_rad': 1e-6, 'phi2_rad': 1e-6,
        'FA_N': 1e-4, 'phiF_rad': 1e-6, 'release_s': 1e-5, 'ramp_s': 1e-5, 'T_A_Nm': 1e-5,
        'x0_m': 1e-6, 'y0_m': 1e-6, 'theta0_rad': 1e-6, 'u0_mps': 1e-6,
        'c_v': 1e-5, 'f_c': 1e-5, 'c_d': 1e-6, 'g_x_N': 1e-5, 'g_y_N': 1e-5, 'c_yaw': 1e-6,
        'm_w_kg': 1e-6, 'dt_s': 1e-7, 'offset_x_m': 1e-6, 'offset_y_m': 1e-6,
        'compliance_rad_per_N': 1e-9, 'k_creep_m_per_Ns': 1e-9, 'tau_s': 1e-7}



def effect_names(kinds) -> list[str]:
    """The parameters of ``kinds`` (T_A_Nm excluded), in :func:`parameter_names` order."""
    lin, nonlin = parameter_names(kinds)
    return lin[1:] + nonlin


def kind_names(kind: str) -> tuple[str, ...]:
    return LINEAR_PARAMETERS.get(kind) or NONLINEAR_PARAMETERS[kind]



@dataclass
class OutputFit:
    """One model fitted to the whole session by output error.

    Attributes:
        kinds: the effects in the model; names, x: its parameters and their values.
        cov: covariance of x (inverse Fisher information at the profiled noise levels).
        rss_marker, rss_force: residual sums of squares (m^2, N^2).
        markers, force, state: the fitted model's predictions (N, 3, 2), (N,), (N, 4).
        jac: the whitened Jacobian at x (rows: the finite marker entries, then the force).
    """

    kinds: tuple[str, ...]
    names: list[str]
    x: np.ndarray
    cov: np.ndarray
    rss_marker: float
    rss_force: float
    markers: np.ndarray
    force: np.ndarray
    state: np.ndarray
    data: SessionData
    jac: np.ndarray
    iterations: int
    converged: bool

    @property
    def values(self) -> dict[str, float]:
        return dict(zip(self.names, map(float, self.x)))

    @property
    def sigma(self) -> dict[str, float]:
        return {n: float(math.sqrt(max(self.cov[i, i], 0.0))) for i, n in enumerate(self.names)}

    @property
    def sigma_marker(self) -> float:
        return math.sqrt(self.rss_marker / self.data.n_marker)

    @property
    def sigma_force(self) -> float:
        return math.sqrt(self.rss_force / max(self.data.n_force, 1))

    def log_likelihood(self) -> float:
        """Gaussian log-likelihood with both noise variances profiled out (constants dropped)."""
        d = self.data
        return float(-0.5 * d.n_marker * math.log(max(self.rss_marker / d.n_marker, 1e-300))
                     - 0.5 * d.n_force * math.log(max(self.rss_force / max(d.n_force, 1), 1e-300)))

    def residual_series(self) -> dict[str, np.ndarray]:
        """Residual time series of each measured channel (NaN where missing), for whiteness."""
        out = {}
        for i, role in enumerate(('board', 'front', 'rear')):
            for j, axis in enumerate('xy'):
                r = self.data.markers[:, i, j] - self.markers[:, i, j]
                out[f'{role}_{axis}'] = r[self.data.start:]
        out['force'] = self.data.force - self.force
        return out

    def errors(self) -> dict[str, float]:
        """RMS errors of the fitted model's trajectory against the measured pose: travel (world
        x), lateral (world y), position (both) of the centre marker; yaw (heading from the toe
        markers); the recorded force against the force model."""
        d = self.data
        ok = d.marker_ok[:, 0, 0] & d.marker_ok[:, 0, 1] & d.marker_ok[:, 1:, :].all(axis=(1, 2))
        if ok.sum() < 2:
            raise DataError('fewer than two frames to compare the fitted model with')
        ex = self.markers[ok, 0, 0] - d.markers[ok, 0, 0]
        ey = self.markers[ok, 0, 1] - d.markers[ok, 0, 1]
        gap = self.markers[ok, 1] - self.markers[ok, 2]
        et = np.angle(np.exp(1j * (np.arctan2(gap[:, 1], gap[:, 0]) - d.theta[ok])))
        fr = (d.force - self.force)[d.force_ok]
        return {'travel_rms_m': float(np.sqrt(np.mean(ex ** 2))),
                'lateral_rms_m': float(np.sqrt(np.mean(ey ** 2))),
                'position_rms_m': float(np.sqrt(np.mean(ex ** 2 + ey ** 2))),
                'yaw_rms_rad': float(np.sqrt(np.mean(et ** 2))),
                'force_channel_rms_N': float(np.sqrt(np.mean(fr ** 2)))}


def _residuals(data: SessionData, markers: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Whitened residual rows (finite marker entries, then finite force samples) x columns."""
    rm = (data.markers[..., None] - markers)[data.marker_ok] / data.sigma_marker
    rf = (data.force[:, None] - force)[data.force_ok] / data.sigma_force
    return np.concatenate([rm, rf], axis=0)


def _split_rss(data: SessionData, r: np.ndarray) -> tuple[float, float]:
    nm = data.n_marker
    return (float(np.sum(r[:nm] ** 2)) * data.sigma_marker ** 2,
            float(np.sum(r[nm:] ** 2)) * data.sigma_force ** 2)


def _batch(data: SessionData, names: list[str], points: np.ndarray, at: int):
    """Residuals at each column of ``points`` (P, K), and the whitened Jacobian at column
    ``at`` (forward differences integrated in the same batch). Returns (costs (K,), residual
    at ``at``, Jacobian, predictions at ``at``); costs are inf where the simulation diverged."""
    steps = np.array([STEP[n] for n in names])
    base = points[:, at]
    probe = np.repeat(base[:, None], len(base), axis=1)
    probe[np.arange(len(base)), np.arange(len(base))] += steps
    cols = np.concatenate([points, probe], axis=1)
    try:
        markers, force, state = simulate_batch(data, names, cols)
    except DataError:
        markers = force = state = None
    k = points.shape[1]
    if markers is None:
        return np.full(k, np.inf), None, None, None
    r = _residuals(data, markers, force)
    costs = np.sum(r[:, :k] ** 2, axis=0)
    costs = np.where(np.isfinite(costs), costs, np.inf)
    jac = (r[:, at:at + 1] - r[:, k:]) / steps[None, :]  # d(prediction)/dx, whitened
    return costs, r[:, at], jac, (markers[..., at], force[:, at], state[..., at])


def jacobian(data: SessionData, names: list[str], x: np.ndarray):
    """(whitened residual at x, whitened Jacobian of the prediction, predictions) in one batch.

    Raises:
        DataError: the model diverges at ``x``.
    """
    costs, r, jac, pred = _batch(data, names, x[:, None], 0)
    if r is None or not np.isfinite(costs[0]):
        raise DataError('the whole-session simulation diverged at the starting point')
    return r, jac, pred


def _profiled_log_likelihood(data: SessionData, r: np.ndarray) -> float:
    rss_m, rss_f = _split_rss(data, r)
    return float(-0.5 * data.n_marker * math.log(max(rss_m / data.n_marker, 1e-300))
                 - 0.5 * data.n_force * math.log(max(rss_f / max(data.n_force, 1), 1e-300)))


def remaining_gain(data: SessionData, r: np.ndarray, jac: np.ndarray) -> tuple[float, float]:
    """(log-likelihood, twice the gain in it that a Gauss-Newton step would make) at a point
    with whitened residual ``r`` and Jacobian ``jac``: the step weighted by both noise
    variances at their profiled values (the score statistic's), its gain the profiled
    log-likelihood of the linearised residual ``r - J step`` (exact for a quadratic cost)."""
    nm = data.n_marker
    rss_m, rss_f = _split_rss(data, r)
    wm = data.sigma_marker ** 2 / max(rss_m / nm, 1e-300)
    wf = data.sigma_force ** 2 / max(rss_f / max(data.n_force, 1), 1e-300)
    info = wm * (jac[:nm].T @ jac[:nm]) + wf * (jac[nm:].T @ jac[nm:])
    g = wm * (jac[:nm].T @ r[:nm]) + wf * (jac[nm:].T @ r[nm:])
    step = np.linalg.lstsq(info, g, rcond=None)[0]
    ll = _profiled_log_likelihood(data, r)
    return ll, max(0.0, 2.0 * (_profiled_log_likelihood(data, r - jac @ step) - ll))


def fit_output_error(data: SessionData, kinds, x0: dict[str, float], max_iterations: int = 12,
                     tolerance: float = 1e-7,
                     give_up: Callable[[float, float], bool] | None = None) -> OutputFit:
    """Levenberg-Marquardt fit of the model ``kinds`` to the raw data, from ``x0``.

    Each iteration integrates four damped steps and the Jacobian at the least damped one in one
    batch, and keeps the step of lowest cost (none that raises it); the Jacobian is integrated
    again only when a more damped step wins. ``give_up(log_likelihood, remaining)``
    (:func:`remaining_gain`), asked before every iteration, ends the fit early (unconverged)
    when it returns True.
    """
    names = data.base_names() + effect_names(kinds)
    x = np.array([float(x0.get(n, 0.0)) for n in names])
    lam = 1e-3
    it, converged = 0, False
    r, jac, pred = jacobian(data, names, x)
    cost = float(r @ r)
    for it in range(1, max_iterations + 1):
        if give_up is not None and give_up(*remaining_gain(data, r, jac)):
            it -= 1
            break
        jtj, g = jac.T @ jac, jac.T @ r
        scale = np.sqrt(np.maximum(np.diag(jtj), 1e-300))
        a = jtj / np.outer(scale, scale)
        gs = g / scale
        mus = (lam * 0.1, lam, lam * 10.0, lam * 1000.0)
        points = np.stack([x + np.linalg.lstsq(a + mu * np.eye(len(x)), gs, rcond=None)[0]
                           / scale for mu in mus], 1)
        costs, r_new, jac_new, pred_new = _batch(data, names, points, 0)
        best = int(np.argmin(costs))
        if not costs[best] < cost:
            lam *= 1e4
            if lam > 1e8:
                converged = True  # no step lowers the cost: a minimum to rounding
                break
            continue
        gain = (cost - costs[best]) / cost
        lam = max(mus[best], 1e-9)
        x = points[:, best]
        if best == 0:
            r, jac, pred = r_new, jac_new, pred_new
        else:
            r, jac, pred = jacobian(data, names, x)
        cost = float(r @ r)
        if gain < tolerance:
            converged = True
            break
    rss_m, rss_f = _split_rss(data, r)
    # Fisher information at the profiled noise levels
    nm = data.n_marker
    wm = data.sigma_marker ** 2 / max(rss_m / nm, 1e-300)
    wf = data.sigma_force ** 2 / max(rss_f / max(data.n_force, 1), 1e-300)
    jw = np.concatenate([jac[:nm] * math.sqrt(wm), jac[nm:] * math.sqrt(wf)])
    cov = np.linalg.pinv(jw.T @ jw)
    return OutputFit(tuple(kinds), names, x, cov, rss_m, rss_f, pred[0], pred[1], pred[2],
                     data, jw, it, converged)


def likelihood_ratio(null: OutputFit, alt: OutputFit) -> float:
    """``2 (log L_alt - log L_null)``, floored at 0; 0 when a sign-constrained parameter of the
    effects that ``alt`` adds comes out negative (the constrained fit is then ``null`` itself)."""
    added = [n for n in alt.names if n not in null.names]
    vals = alt.values
    if any(vals[n] < 0.0 for n in added if n in NONNEGATIVE + ('compliance_rad_per_N',
                                                                  'k_creep_m_per_Ns', 'tau_s')):
        return 0.0
    return max(0.0, 2.0 * (alt.log_likelihood() - null.log_likelihood()))


@dataclass
class ScoreTest:
    """Candidate effects tested at a fitted model without refitting (Rao's score test).

    Attributes:
        statistic: per kind, ``g' I_eff^-1 g`` (chi2 with the kind's number of parameters under
            the null), g the log-likelihood's gradient in the kind's parameters at 0.
        information: per kind, the Fisher information of its parameters with every parameter
            of the fitted model profiled out (the Schur complement), per unit^2.
    """

    statistic: dict[str, float]
    information: dict[str, np.ndarray]


def score_tests(fit: OutputFit, kinds) -> ScoreTest:
    """Score statistics and profiled Fisher information of ``kinds`` at ``fit`` (one batch)."""
    data = fit.data
    extra = [n for k in kinds for n in kind_names(k)]
    names = fit.names + extra
    x = np.concatenate([fit.x, np.zeros(len(extra))])
    r, jac, _ = jacobian(data, names, x)
    nm = data.n_marker
    wm = data.sigma_marker ** 2 / max(fit.rss_marker / nm, 1e-300)
    wf = data.sigma_force ** 2 / max(fit.rss_force / max(data.n_force, 1), 1e-300)
    w = np.concatenate([np.full(nm, wm), np.full(len(r) - nm, wf)])
    jw = jac * np.sqrt(w)[:, None]
    rw = r * np.sqrt(w)
    p = len(fit.names)
    base = jw[:, :p]
    # project the candidate columns off the fitted model's columns
    q, _ = np.linalg.qr(base)
    stat, info = {}, {}
    col = p
    for k in kinds:
        m = len(kind_names(k))
        c = jw[:, col:col + m]
        col += m
        c_perp = c - q @ (q.T @ c)
        i_eff = c_perp.T @ c_perp
        g = c.T @ rw
        stat[k] = float(g @ np.linalg.pinv(i_eff) @ g)
        info[k] = i_eff
    return ScoreTest(stat, info)


def detection_noncentrality(dof: int, level: float, power: float = 0.5) -> float:
    """Noncentrality lambda at which a chi2(dof) test at ``level`` rejects with ``power``."""
    crit = stats.chi2.isf(level, dof)
    lo, hi = 0.0, 4.0 * crit + 50.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if stats.ncx2.sf(crit, dof, mid) < power:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def detectable(kind: str, info: np.ndarray, level: float, board: BoardParams,
               power: float = 0.5) -> dict[str, float]:
    """Smallest magnitude of ``kind`` that this session detects with ``power`` at ``level``
    (noncentral chi2 with the profiled Fisher information ``info``), in the kind's own unit.

    Two-parameter kinds give one figure per axis (the effect along that axis alone, the other
    parameter still free in the test): slope along world x and y, offset along board x and y.
    """
    names = kind_names(kind)
    lam = detection_noncentrality(len(names), level, power)
    diag = np.maximum(np.diag(np.atleast_2d(info)), 1e-300)
    size = np.sqrt(lam / diag)
    weight = board.mass_kg * GRAVITY_MPS2
    if kind == 'ground_slope':
        return {'angle_x_rad': float(math.asin(min(1.0, size[0] / weight))),
                'angle_y_rad': float(math.asin(min(1.0, size[1] / weight)))}
    if kind == 'marker_offset':
        return {'offset_x_m': float(size[0]), 'offset_y_m': float(size[1])}
    if kind == 'cornering_compliance':
        return {'C_alpha_N_per_rad': float(1.0 / size[0])}
    return {names[0]: float(size[0])}


def bootstrap_floor(fit: OutputFit, replicates: int, seed: int = 0,
                    iterations: int = 3) -> dict[str, float]:
    """The errors of :meth:`OutputFit.errors` on noise alone: ``replicates`` sessions simulated
    from the fitted model with the fitted noise levels (parametric bootstrap), each refitted with
    the same model from the fitted values; the mean of each error."""
    rng = np.random.default_rng(seed)
    data = fit.data
    out: dict[str, list[float]] = {}
    for _ in range(replicates):
        markers = fit.markers + rng.normal(0.0, fit.sigma_marker, fit.markers.shape)
        markers[~data.marker_ok] = data.markers[~data.marker_ok]
        force = fit.force + rng.normal(0.0, fit.sigma_force, fit.force.shape)
        force[~data.force_ok] = np.nan
        rep = SessionData(data.t, markers, force, data.start, data.board, data.sigma_marker,
                          data.sigma_force, data.released, data.creep_min_speed_mps)
        refit = fit_output_error(rep, fit.kinds, fit.values, max_iterations=iterations)
        for key, value in refit.errors().items():
            out.setdefault(key, []).append(value)
    return {k: float(np.mean(v)) for k, v in out.items()}
