"""Output-error fit of Ito's row to the raw markers (and F_N) over a sliding window.

Why: the wheel angles are never measured; the markers' *positions* are, and they integrate the
angles (heading is the integral of ``b u``, position a double integral), so a fit to the
positions sees the frequency and the wheel-angle phases over the whole window's drift, which a
fit to an angle series (core/estimation/window_fit.py) cannot. This is the maximum-likelihood estimate under
the paper's model (white marker and force noise, Ito's eqs. 1-4 over the window, no process
noise), so its errors approach the Cramer-Rao bound of the window (benchmarks/accuracy.py),
and it is the one estimate of T_A (and, without a force channel, of F_A under the paper's
same-phase assumption) made from everything the markers say.

Model (MODEL.md section 1, ``Q_extra = 0``): with ``m = m_eff(a, b)``, ``dm/dt = 2 (M a a' + I
b b')``, so the power balance ``m u' = a F_N + b T - (M a a' + I b b') u`` is exactly
``d(sqrt(m) u)/dt = (a F_N + b T) / sqrt(m)``. Given the row, every input is known at every
instant, so ``u``, ``theta``, ``x``, ``y`` are cumulative integrals: cumulative Simpson on a
uniform grid of ``grid_substeps`` points per frame interval, vectorised over time (a few dozen
numpy calls per evaluation, no per-step loop), read at the frame times by linear interpolation.

Parameters (14): ``f``, the phases ``theta_1, theta_2, theta_F`` at the window centre ``t_c``
(uncorrelated there with ``f``), ``A1, A2, F_A, T_A``, the board state ``x, y, heading, u``
at the window's first sample and the toe-marker offset ``(ox, oy)`` (nuisance; held at the
configured value when the estimator's offset is fixed: with it held at the EKF's early
estimate, the first windows after a start did not fit, chi^2/dof 1.15-1.3). Jacobian: forward
mode written out (:func:`jacobian_stages`), checked against the complex-step derivative of
:func:`predict`. Gauss-Newton, damped only after a failed step, warm-started from the previous
window's solution.

Measurement model: the centre marker at (x, y); each toe marker at its joint ``(+-d, 0)`` plus
the offset rotated by the heading; F_N when present. The window is the last ``window_s``,
shorter after a (re)start or a detected change (from there it grows back; a fit needs
``min_window_s``). Validity: the window holds ``min_fill`` of its frames; the fit converged
(last step below ``max_step_sigma`` of its own sigma); the markers' and the force's reduced
chi^2 are within ``max_chi2_sigmas`` of 1 (one sinusoid does not describe the window: a step,
an effect the model lacks); a score test finds no frequency rate, and the EKF's frequency stayed
put (a drift).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import cumulative_simpson

from skate_ros.core.board.caster import BoardParams, effective_mass, no_slip_coefficients
from skate_ros.core.params import section_from_config, spec
from skate_ros.core.estimation.ring import SampleRing
from skate_ros.core.estimation.staged import StagedFit, drain

TWO_PI = 2.0 * math.pi
N_DYN = 12                  # row (8) and board state at the window start (4)
N_PARAMS = N_DYN + 2        # and the toe-marker offset (ox, oy), board frame
# sample columns: t, centre xy, front xy, rear xy, F_N, EKF x y heading u, toe offset xy
COLUMNS = 14


@dataclass(frozen=True)
class MarkerFitParams:
    """``config/estimator.yaml`` section ``marker_fit`` (see the comments there)."""

    fit_every_frames: int = field(metadata=spec('', 'int>0'))
    max_stages_per_frame: int = field(metadata=spec('', 'int>0'))
    min_window_s: float = field(metadata=spec('s', 'positive'))
    grid_substeps: int = field(metadata=spec('', 'int>0'))
    max_samples: int = field(metadata=spec('', 'int>0'))
    min_fill: float = field(metadata=spec('', 'positive'))
    cold_iterations: int = field(metadata=spec('', 'int>0'))
    cold_frequency_span_hz: float = field(metadata=spec('Hz', 'positive'))
    warm_iterations: int = field(metadata=spec('', 'int>0'))
    stop_step_sigma: float = field(metadata=spec('', 'positive'))
    damping: float = field(metadata=spec('', 'nonnegative'))
    max_chi2_sigmas: float = field(metadata=spec('', 'positive'))
    chi2_floor: float = field(metadata=spec('', 'nonnegative'))
    max_step_sigma: float = field(metadata=spec('', 'positive'))
    max_held_fits: int = field(metadata=spec('', 'int>=0'))
    max_ekf_disagreement: float = field(metadata=spec('', 'positive'))
    max_drift_lag_hz: float = field(metadata=spec('Hz', 'positive'))
    drift_rate_sigmas: float = field(metadata=spec('', 'positive'))
    drift_lead_share: float = field(metadata=spec('', 'positive'))
    max_drift_chi2: float = field(metadata=spec('', 'positive'))
    max_frequency_move_sigmas: float = field(metadata=spec('', 'positive'))
    drift_share: float = field(metadata=spec('', 'positive'))

    @classmethod
    def from_config(cls, path: str = 'estimator.yaml', **overrides) -> 'MarkerFitParams':
        return section_from_config(cls, path, 'marker_fit', overrides)


@dataclass
class MarkerFitSolution:
    """One window's fit.

    Attributes:
        row: (8,) ``[f, phi_1, phi_2, phi_F, A1, A2, F_A, T_A]`` SI, phases referred to t = 0
            (not canonicalised).
        sigma: (8,) their 1-sigma (phases at t = 0 carry ``2 pi t_c sigma_f``).
        centre_s, start_s: the window centre and first sample (s since t = 0).
        chi2_ratio: (2,) reduced chi^2 of the markers and of F_N (0 if no force in the window).
        drift_chi2: the score test's statistic for a frequency rate (chi^2(1) if none).
        frequency_move_z: |f - f of the previous converged window| over their sigmas combined
            (0 when there is none since a restart).
        force_in_window: F_N samples entered the fit (else F_A from the dynamics alone).
        converged, valid: see the module docstring.
    """

    row: np.ndarray
    sigma: np.ndarray
    centre_s: float
    start_s: float
    chi2_ratio: np.ndarray
    drift_chi2: float
    frequency_move_z: float
    force_in_window: bool
    converged: bool
    valid: bool


def predict(board: BoardParams, params: np.ndarray, t_grid: np.ndarray, t_centre: float):
    """The model's board state on ``t_grid`` for each column of ``params``.

    Args:
        params: (12+, K) real or complex (the parameter vector per column).
        t_grid: (n,) uniform times (s since t = 0), ``t_grid[0]`` the state's instant.
        t_centre: the instant the phases refer to.

    Returns:
        (x, y, heading, u, force), each (K, n).
    """
    return drain(predict_stages(board, params, t_grid, t_centre))


def predict_stages(board: BoardParams, params: np.ndarray, t_grid: np.ndarray,
                   t_centre: float):
    """Generator form of :func:`predict` (two stages)."""
    f, th1, th2, thf, a1, a2, fa, ta, x0, y0, h0, u0 = (params[i][:, None] for i in range(12))
    w = TWO_PI * f
    tc = (t_grid - t_centre)[None, :]
    al1, al2 = a1 * np.sin(w * tc + th1), -a2 * np.sin(w * tc + th2)
    sf = np.sin(w * tc + thf)
    force = fa * sf
    # only a, b enter the sqrt(m) u form (the angles' rates are inside d(sqrt m)/dt)
    a, b, _, _ = no_slip_coefficients(al1, al2, 0.0, 0.0, board.half_wheelbase_m)
    root_m = np.sqrt(effective_mass(board, a, b))
    h = float(t_grid[1] - t_grid[0])
    # d(sqrt(m) u)/dt = (a F + b T) / sqrt(m): the power balance, exactly
    mom = root_m[:, :1] * u0 + cumulative_simpson_uniform((a * force + b * ta * sf) / root_m, h)
    u = mom / root_m
    yield
    heading = h0 + cumulative_simpson_uniform(b * u, h)
    c, s = np.cos(heading), np.sin(heading)
    k = len(u)
    xy = cumulative_simpson_uniform(np.concatenate([u * (c - a * s), u * (s + a * c)]), h)
    return x0 + xy[:k], y0 + xy[k:], heading, u, force


def predict_with_jacobian(board: BoardParams, p: np.ndarray, t_grid: np.ndarray,
                          t_centre: float):
    """:func:`predict` for one real parameter vector, with its derivatives (forward mode).

    Returns:
        (values, derivatives): values (5, n) x, y, heading, u, force; derivatives (5, 12, n).
    """
    return drain(jacobian_stages(board, p, t_grid, t_centre))


def jacobian_stages(board: BoardParams, p: np.ndarray, t_grid: np.ndarray, t_centre: float):
    """Generator form of :func:`predict_with_jacobian`: yields between sections (each about a
    fifth of the cost), returns ``(values, derivatives)``.

    Each quantity ``z`` (n,) carries ``dz`` (12, n), its derivative with respect to the 12
    parameters, through the same chain as :func:`predict` (whose complex-step derivative
    checks it in test/core/estimation/test_marker_fit.py). Real arithmetic: ~10x cheaper than the
    complex step, whose complex transcendentals dominated (measured). Value and derivatives
    are integrated in one call per stage (calls, not flops, cost here).
    """
    f, th1, th2, thf, A1, A2, fa, ta, x0, y0, h0, u0 = (float(v) for v in p[:N_DYN])
    M, I, d = board.mass_kg, board.inertia_kgm2, board.half_wheelbase_m
    n = len(t_grid)
    w = TWO_PI * f
    tc = t_grid - t_centre
    h = float(t_grid[1] - t_grid[0])
    z = np.zeros((N_DYN, n))
    # the sinusoids: d arg/d f = 2 pi tc, d arg_k/d theta_k = 1
    arg1, arg2, argf = w * tc + th1, w * tc + th2, w * tc + thf
    s1, c1, s2, c2 = np.sin(arg1), np.cos(arg1), np.sin(arg2), np.cos(arg2)
    sf, cf = np.sin(argf), np.cos(argf)
    al1, al2 = A1 * s1, -A2 * s2
    dal1, dal2 = z.copy(), z.copy()
    dal1[0], dal1[1], dal1[4] = A1 * c1 * TWO_PI * tc, A1 * c1, s1
    dal2[0], dal2[2], dal2[5] = -A2 * c2 * TWO_PI * tc, -A2 * c2, -s2
    yield
    # a = (tan a1 + tan a2)/2, b = (tan a1 - tan a2)/(2d); in the sqrt(m) u form only the
    # angles enter (their rates are inside d(sqrt m)/dt)
    t1, t2 = np.tan(al1), np.tan(al2)
    dt1, dt2 = (1.0 + t1 * t1) * dal1, (1.0 + t2 * t2) * dal2
    a, b = 0.5 * (t1 + t2), (t1 - t2) / (2.0 * d)
    da, db = 0.5 * (dt1 + dt2), (dt1 - dt2) / (2.0 * d)
    root = np.sqrt(M * (1.0 + a * a) + I * b * b)
    droot = (M * a * da + I * b * db) / root
    force, torque = fa * sf, ta * sf
    dforce, dtorque = z.copy(), z.copy()
    dforce[0], dforce[3], dforce[6] = fa * cf * TWO_PI * tc, fa * cf, sf
    dtorque[0], dtorque[3], dtorque[7] = ta * cf * TWO_PI * tc, ta * cf, sf
    q = (a * force + b * torque) / root
    dq = (da * force + a * dforce + db * torque + b * dtorque - q * droot) / root
    yield
    both = cumulative_simpson_uniform(np.vstack([q, dq]), h)       # row 0: q, then dq
    mom = root[0] * u0 + both[0]
    dmom = droot[:, :1] * u0 + both[1:]
    dmom[11] += root[0]
    u = mom / root
    du = (dmom - u * droot) / root
    both = cumulative_simpson_uniform(np.vstack([b * u, db * u + b * du]), h)
    heading = h0 + both[0]
    dheading = both[1:]
    dheading[10] += 1.0
    yield
    c, s = np.cos(heading), np.sin(heading)
    ex, ey = c - a * s, s + a * c              # d(x, y)/dt over u
    k = N_DYN + 1
    rates = np.empty((2 * k, n))
    rates[0], rates[k] = u * ex, u * ey
    rates[1:k] = du * ex - u * (ey * dheading + da * s)
    rates[k + 1:] = du * ey + u * (ex * dheading + da * c)
    pos = cumulative_simpson_uniform(rates, h)
    pos[0] += x0
    pos[k] += y0
    pos[1 + 8] += 1.0
    pos[k + 1 + 9] += 1.0
    return (np.stack([pos[0], pos[k], heading, u, force]),
            np.stack([pos[1:k], pos[k + 1:], dheading, du, dforce]))


def _sigmas(N: np.ndarray) -> np.ndarray:
    """The parameters' 1-sigma from the normal matrix (floored: a step over it is finite)."""
    return np.sqrt(np.maximum(np.diag(np.linalg.inv(N)), 1e-300))


def cumulative_simpson_uniform(z: np.ndarray, h: float) -> np.ndarray:
    """scipy's ``cumulative_simpson(z, dx=h, axis=-1, initial=0)`` for a uniform grid, in
    O(n) numpy calls without its per-call overhead (~0.25 ms each, four or more per
    evaluation, measured; equal to it to round-off, test/core/estimation/test_marker_fit.py). Interval
    [i, i+1]: the quadratic through i, i+1, i+2 for even i, through i-1, i, i+1 for odd i and
    the last."""
    n = z.shape[-1]
    sub = np.empty(z.shape[:-1] + (n - 1,), dtype=z.dtype)
    lo, mid, hi = z[..., :-2], z[..., 1:-1], z[..., 2:]
    sub[..., 0:n - 2:2] = (5.0 * lo + 8.0 * mid - hi)[..., 0::2]
    back = -lo + 8.0 * mid + 5.0 * hi               # interval j + 1
    sub[..., 1::2] = back[..., 0::2]
    sub[..., -1] = back[..., -1]
    out = np.zeros(z.shape, dtype=z.dtype)
    np.cumsum(sub, axis=-1, out=out[..., 1:])
    out *= h / 12.0
    return out


class MarkerFit(StagedFit):
    """Ring buffer of the last ``window_s`` of raw samples and the output-error fit.

    Args:
        params: the ``marker_fit`` section.
        board: the board's parameters.
        window_s: the window length (the estimator's ``fit_window_s``).
        marker_noise_m, force_noise_n: the measurement noise (1-sigma per axis / sample).
        min_frequency_hz, max_frequency_hz: the fitted frequency is kept inside these.
    """

    def __init__(self, params: MarkerFitParams, board: BoardParams, window_s: float,
                 marker_noise_m: float, force_noise_n: float,
                 min_frequency_hz: float, max_frequency_hz: float, fit_offset: bool = True):
        self.p, self.board, self.window_s = params, board, window_s
        self.fit_offset = fit_offset
        self.sig_m, self.sig_f = marker_noise_m, force_noise_n
        self.f_min, self.f_max = min_frequency_hz, max_frequency_hz
        self._ring = SampleRing(params.max_samples, COLUMNS)
        self.clear()

    def clear(self) -> None:
        """Forget the samples and the warm start (a restart of the filter)."""
        self._ring.clear()
        self._frames = 0
        self._first_t: float | None = None
        self._warm: tuple | None = None   # (grid, (4, n) trajectory, params, centre)
        self.solution: MarkerFitSolution | None = None
        self._acquired = False            # a valid window since the (re)start
        self._held = 0                    # unconverged fits since the valid solution kept
        self._last_converged = None       # (f, sigma_f) of the last converged fit since a restart
        self._job = None

    def push(self, t: float, markers: np.ndarray, force: float, ekf_state, offset) -> bool:
        """Store one frame (NaN markers or force are left out of the fit); True when a fit is due.

        Args:
            t: s since t = 0. markers: (3, 2) centre, front, rear (NaN rows if absent).
            force: F_N, N (NaN if absent). ekf_state: the EKF's (x, y, heading, u) now (the
            cold start's guess). offset: the toe-marker offset (board frame, m).
        """
        row = [t, *markers.ravel().tolist(), force, *ekf_state, *offset]
        self._ring.push(row)
        if self._first_t is None:
            self._first_t = t
        self._frames += 1
        return self._frames >= self.p.fit_every_frames

    def samples(self) -> np.ndarray:
        """(n, COLUMNS) the samples inside the window, oldest first (a view)."""
        data = self._ring.newest()
        if not len(data):
            return data
        return self._ring.since(max(data[-1, 0] - self.window_s, self._first_t))

    # ---- the fit -------------------------------------------------------------------------------
    def fit(self, guess_row: np.ndarray | None) -> MarkerFitSolution | None:
        """Fit the current window now (all stages)."""
        self._run_now(guess_row)
        return self.solution

    def _fit_steps(self, guess_row):
        """Generator: the fit in stages (up to ``max_stages_per_frame`` per frame on short
        windows); ``solution`` is updated at the end. Warm: at most ``warm_iterations``
        Gauss-Newton steps from the previous window's solution (usually one: the window moves
        by ``fit_every_frames``, the optimum by a fraction of a sigma), then the rest of the
        cold budget if the last step was still large; cold: ``cold_iterations`` from
        ``guess_row`` (a row referred to t = 0: the one reported now), with f, the wheel angles,
        F_A, phi_F, T_A and u_0 re-solved from the window's own data first when it holds F_N."""
        self._frames = 0
        data = np.array(self.samples())          # a copy: pushes continue while staged
        n = len(data)
        if n < 4 * N_PARAMS:
            return
        w = _Window(data, self.p.grid_substeps, self.board, self.sig_m, self.sig_f)
        # a stage costs about its window's length: a window a k-th of the full one runs k
        # stages per frame, at most max_stages_per_frame (a stage's fixed cost: numpy calls)
        self._stages_per_advance = min(self.p.max_stages_per_frame, max(1, int(
            self.window_s / (w.t_e - w.t_s + w.frame_dt))))
        guess = self._initial_guess(data, guess_row, w.t_s, w.t_c)
        if guess is None:
            return
        p, cold = guess
        if not cold:
            result = yield from self._gauss_newton(w, p, self.p.warm_iterations)
            if result is not None and not self._small_step(result):
                # a window grown after a start moves its optimum by a few sigma, more than
                # warm_iterations cover along its ridges (measured, trial 3): go on, as cold
                result = yield from self._gauss_newton(
                    w, result[0], self.p.cold_iterations - self.p.warm_iterations)
        elif w.n_force:
            # the EKF's frequency can be 0.05-0.3 Hz off in the first second (measured, trials
            # 3 and 4): f from the force samples instead (their periodogram peak near it), the
            # wheel-angle phases kept at the newest sample, where the EKF knows them
            f_old = p[0]
            p[0] = w.frequency_from_force(f_old, self.p.cold_frequency_span_hz, self.f_min,
                                          self.f_max)
            p[1:3] += TWO_PI * (f_old - p[0]) * (w.t_e - w.t_c)
            angles = w.wheel_angles_from_markers(p, data[-1, 12:14])
            if angles is not None:
                p = angles
            yield
            # the EKF's T_A can be far off: u_0 and T_A from its speed (linear given the
            # kinematics and the force samples' F_A, phi_F), then Gauss-Newton
            p = w.inputs_from_speed(p, data[:, 11])
            result = yield from self._gauss_newton(w, p, self.p.cold_iterations)
        else:
            # without F_N, F_A reaches the markers only through u(t), where (F_A, T_A,
            # phi_F) have two solutions of equal chi^2 (docs/ESTIMATION.md, measured on
            # trials 3 and 5): the estimator reports them as unobserved then; the kinematic
            # part of the row is still this fit's.
            result = yield from self._gauss_newton(w, p, self.p.cold_iterations)
        if result is None:
            return
        p, chi2, parts, N, step, J, r = result
        yield
        try:
            cov = np.linalg.inv(N)
        except np.linalg.LinAlgError:
            return
        # known noise: the bound's covariance; inflated by the fit's own chi^2 when worse
        cov = cov * max(1.0, chi2 / max(w.n_obs - N_PARAMS, 1))
        sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
        # converged: the last step was small in the solution's own sigmas
        converged = bool(np.max(np.abs(step) / np.maximum(sd, 1e-300)) <= self.p.max_step_sigma)
        # phases at t = 0: theta - w t_c; their variance carries the f-phase covariance
        G = np.eye(8, N_PARAMS)
        G[1:4, 0] = -TWO_PI * w.t_c
        row = G @ p
        sigma = np.sqrt(np.maximum(np.diag(G @ cov @ G.T), 0.0))
        ratio_m = parts[0] / max(w.n_markers - N_PARAMS, 1)
        ratio_f = parts[1] / w.n_force if w.n_force else 0.0
        # chi^2/dof within max_chi2_sigmas of its sd sqrt(2/dof) of 1 (plus the model floor):
        # the window is described by one sinusoid (not: a step, an effect the model lacks)
        fits = all(ratio <= 1.0 + self.p.chi2_floor + self.p.max_chi2_sigmas * math.sqrt(2.0 / dof)
                   for ratio, dof in ((ratio_m, max(w.n_markers - N_PARAMS, 1)),
                                      (ratio_f, max(w.n_force, 1))))
        length = w.t_e - w.t_s
        span_ok = (length >= self.p.min_window_s - 1.5 * w.frame_dt
                   and w.n_centre >= self.p.min_fill * length / w.frame_dt)
        # stationarity: a score (Lagrange-multiplier) test for a frequency rate, i.e. the
        # residual's correlation with the chirp direction d(model)/df * tc / 2, taken
        # orthogonal to the fitted directions: chi^2(1) at a constant frequency. Under a
        # drift one sinusoid fits a small-amplitude window well enough for chi^2 (measured:
        # trials 3 and 4 at 0.05 Hz/s passed it) but lags by fdot T / 2 (30 mHz, measured).
        # (The EKF's frequency spread, the window fit's check, also moves while the EKF is
        # still settling: measured up to 3.5 s after a start.)
        chirp = J[:, 0] * (0.5 * w.tc_rows)
        across = chirp - J @ np.linalg.solve(N, J.T @ chirp)
        w.chi2(p)                           # the residual at the solution (cached)
        r = w.residual
        drift_chi2 = float((across @ r) ** 2 / max(float(across @ across), 1e-300))
        yield
        # the cadence moving between fits: successive converged windows (no restart between)
        # overlap by most of their data, so their f differ by less than the two sigmas
        # combined at a constant cadence (at most 1.8 of it over 875 pairs, trials 1, 3, 4, 5,
        # measured), while a drift moves f by fdot x 0.2 s per fit: a drift the score test
        # misses on a small-amplitude window (trials 3, 4) shows here
        move_z = 0.0
        last = self._last_converged
        if converged and fits and last is not None:
            move_z = abs(row[0] - last[0]) / math.hypot(sigma[0], last[1])
        if converged and fits:
            self._last_converged = (row[0], sigma[0])
        moving = move_z > self.p.max_frequency_move_sigmas
        valid = bool(span_ok and converged and fits and drift_chi2 <= self.p.max_drift_chi2
                     and not moving)
        # a window the model does not describe: the next one starts cold (from the guess),
        # not from this solution (it may sit in a wrong basin)
        self._warm = (w.grid, w.chi2(p)[2], p, w.t_c) if fits else None
        excess = chi2 - (w.n_obs - N_PARAMS)
        drifting = drift_chi2 >= self.p.drift_share * max(excess, 0.0) or moving
        self._acquired = self._acquired or valid
        if not fits and length > self.p.min_window_s and not drifting and self._acquired:
            # a change inside the window (a step, a new cadence; only once a window was
            # valid since the start: before that a misfit is a wrong basin from a rough guess,
            # and restarting the window delayed the first valid row by 1 s, trial 3 seed 5):
            # the next windows start here and grow to window_s again, so the new regime is
            # fitted after min_window_s instead of a whole window (starting further back let
            # windows with a sliver of the old regime through: f 4.5 sigma off, measured);
            # the frequency-move test compares within one regime only
            self._first_t = w.t_e
            self._last_converged = None
        if (not converged and fits and span_ok and drift_chi2 <= self.p.max_drift_chi2
                and self.solution is not None and self.solution.valid
                and self._held < self.p.max_held_fits):
            # only the iterations ran out (a window grown after a start moves its optimum by
            # a few sigma): nothing against the data, so the last valid row stays (the
            # estimator's EKF and drift guards still apply to it); measured on trial 3
            self._held += 1
            return
        self._held = 0
        self.solution = MarkerFitSolution(
            row=row, sigma=sigma, centre_s=w.t_c, start_s=w.t_s,
            chi2_ratio=np.array([ratio_m, ratio_f]), drift_chi2=drift_chi2,
            force_in_window=w.n_force > 0, frequency_move_z=move_z,
            converged=converged, valid=valid)

    def _gauss_newton(self, w: '_Window', p: np.ndarray, iterations: int):
        """Generator: Levenberg-damped Gauss-Newton from ``p``, at most ``iterations``
        steps, stopping once a step is below ``stop_step_sigma`` of the parameters' sigmas;
        returns ``(p, chi2, parts, normal matrix, last step)`` or None (a singular or
        non-finite system)."""
        lam = self.p.damping
        step = None
        for k in range(iterations):
            if k == 0:
                yield           # later iterations: the accepted point's chi^2 is cached, so
                                # linearise's first stage is the Jacobian's
            J, r, chi2, parts = yield from w.linearise(p)
            N = J.T @ J
            g = J.T @ r
            if not self.fit_offset:                 # a configured offset: held (a stiff prior)
                N[N_DYN:, N_DYN:] += np.eye(2) * 1e6 * np.trace(N)
            if not np.all(np.isfinite(N)):
                return None
            while True:
                used = lam
                try:
                    step = np.linalg.solve(N + lam * np.diag(np.diag(N)), g)
                except np.linalg.LinAlgError:
                    return None
                trial = p + step
                trial[0] = min(max(trial[0], self.f_min), self.f_max)
                yield
                chi2_t, parts_t, _ = yield from w.chi2_stages(trial)
                if chi2_t <= chi2 * (1.0 + 1e-9):
                    p, chi2, parts = trial, chi2_t, parts_t
                    lam = max(0.3 * lam, self.p.damping)
                    break
                lam = max(10.0 * lam, 1e-3)       # worse: damp harder, from the same point
                if lam > 1e6:
                    return None
            # a small step only means convergence if it was (nearly) Gauss-Newton's own,
            # not one shortened by a raised damping
            sd = _sigmas(N)
            if used <= self.p.damping and np.max(np.abs(step) / sd) <= self.p.stop_step_sigma:
                break
        return (p, chi2, parts, N, step, J, r) if step is not None else None

    def _small_step(self, result) -> bool:
        """Gauss-Newton's last step below ``max_step_sigma`` of the sigmas (converged)."""
        N, step = result[3], result[4]
        sd = _sigmas(N)
        return bool(np.max(np.abs(step) / sd) <= self.p.max_step_sigma)

    def _initial_guess(self, data, guess_row, t_s: float, t_c: float):
        """``(12 parameters, cold)`` for this window (None: no guess): from the previous
        window's solution (its trajectory gives the state at this window's start) or, cold,
        from ``guess_row`` and the EKF's state stored with the first sample."""
        if self._warm is not None:
            grid, traj, p_old, old_centre = self._warm
            if grid[0] <= t_s <= grid[-1]:
                p = p_old.copy()
                p[1:4] = p_old[1:4] + TWO_PI * p_old[0] * (t_c - old_centre)   # new centre
                p[8:12] = [float(np.interp(t_s, grid, z)) for z in traj]
                if not self.fit_offset:
                    p[N_DYN:] = data[-1, 12:14]
                return p, False
        if guess_row is None or not np.all(np.isfinite(guess_row)):
            return None
        g = np.asarray(guess_row, dtype=float)
        state = data[0, 8:12]
        if not np.all(np.isfinite(state)):
            return None
        p = np.empty(N_PARAMS)
        p[:8] = g
        p[1:4] = g[1:4] + TWO_PI * g[0] * t_c          # phases at t = 0 -> at the centre
        p[8:12] = state
        p[N_DYN:] = data[-1, 12:14]                    # the EKF's toe-marker offset
        return p, True



class _Grid:
    """A uniform integration grid over a window and the frames' places on it."""

    def __init__(self, t: np.ndarray, substeps: int):
        t_s, t_e = float(t[0]), float(t[-1])
        h = (t_e - t_s) / (len(t) - 1) / substeps
        n_grid = int(math.ceil((t_e - t_s) / h - 1e-9)) + 1
        self.t = t_s + h * np.arange(n_grid)
        pos = np.clip((t - t_s) / h, 0.0, n_grid - 1 - 1e-9)
        self.i0 = pos.astype(int)
        self.i1 = np.minimum(self.i0 + 1, n_grid - 1)
        self.w1 = pos - self.i0

    def at(self, z: np.ndarray) -> np.ndarray:
        """Grid values (..., n_grid) at the frame times (linear interpolation)."""
        return z[..., self.i0] * (1.0 - self.w1) + z[..., self.i1] * self.w1


class _Window:
    """One window's data, grids and measurement model (the residual and its Jacobian).

    The residual is evaluated on the fine grid (``substeps`` per frame), the Jacobian on the
    frame grid: a Jacobian only steers the steps and sets the sigmas, and there the 1-substep
    quadrature's error (~1e-4 relative, measured as 0.015 in chi^2/dof) does not matter,
    while its cost is halved (measured: the Jacobian is most of a fit).
    """

    def __init__(self, data: np.ndarray, substeps: int, board: BoardParams,
                 sig_m: float, sig_f: float):
        self.board = board
        t = data[:, 0]
        n = len(t)
        self.t_s, self.t_e = float(t[0]), float(t[-1])
        self.t_c = 0.5 * (self.t_s + self.t_e)
        self.frame_dt = (self.t_e - self.t_s) / (n - 1)
        self.fine = _Grid(t, substeps)
        self.coarse = _Grid(t, 1)
        self.grid = self.fine.t
        meas, force = data[:, 1:7], data[:, 7]
        self.force = force
        self.meas = meas
        self.tc_frames = t - self.t_c
        self.mmask = np.isfinite(meas)
        self.fmask = np.isfinite(force)
        self.n_markers = int(self.mmask.sum())
        self.n_centre = int(self.mmask[:, 0].sum())
        # too few force samples to weigh (a dropout window): the markers alone
        self.n_force = int(self.fmask.sum()) if self.fmask.sum() >= 2 * N_PARAMS else 0
        self.n_obs = self.n_markers + self.n_force
        # each observation's time from the centre, in the order of the residual
        self.tc_rows = np.concatenate(
            [np.repeat(self.tc_frames[:, None], 6, axis=1)[self.mmask],
             self.tc_frames[self.fmask] if self.n_force else []])
        self.y = np.concatenate([meas[self.mmask] / sig_m,
                                 force[self.fmask] / sig_f if self.n_force else []])
        self.sig_m, self.sig_f = sig_m, sig_f
        self.d = board.half_wheelbase_m
        self._last = None                     # (p, chi2 result, residual) of the last point
        self._all_markers = bool(self.mmask.all())

    def inputs_from_speed(self, p: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """``p`` with phi_F, F_A, T_A and u at the start solved from a speed series (the
        EKF's) and the force samples, given p's frequency, wheel-angle phases and amplitudes
        (needs F_N in the window).

        F_A and theta_F: linear least squares of F_N on sin/cos(w tc). Then, with
        ``sf = sin(w tc) cos theta_F + cos(w tc) sin theta_F``, the power balance
        ``sqrt(m) u = sqrt(m_0) u_0 + int (a F_N + b T) / sqrt(m)`` is linear in
        ``sqrt(m_0) u_0`` and T_A: a second least-squares solve.
        """
        terms, target, ok = self._speed_regression(p, speed)
        w = TWO_PI * p[0]
        out = p.copy()
        fm = self.fmask
        basis = np.stack([np.sin(w * self.tc_frames), np.cos(w * self.tc_frames)], axis=1)[fm]
        (c1, c2), *_ = np.linalg.lstsq(basis, self.force[fm], rcond=None)
        fa, thf = math.hypot(c1, c2), math.atan2(c2, c1)
        rest = target - c1 * terms[0] - c2 * terms[1]
        X = np.stack([np.ones_like(rest),
                      math.cos(thf) * terms[2] + math.sin(thf) * terms[3]], axis=1)
        (m0u0, ta), *_ = np.linalg.lstsq(X[ok], rest[ok], rcond=None)
        out[3], out[6], out[7] = thf, fa, ta
        out[11] = m0u0 / self._root0
        return out

    def frequency_from_force(self, f_guess: float, span_hz: float, f_min: float,
                             f_max: float) -> float:
        """The frequency within ``span_hz`` of ``f_guess`` whose sinusoid explains most of
        the force samples (least squares in sin/cos at each f: the periodogram peak of an
        unevenly complete window), on a grid of an eighth of the window's resolution 1/T,
        refined by the parabola through the best three points."""
        fm = self.fmask
        tc, y = self.tc_frames[fm], self.force[fm]
        step = 1.0 / (8.0 * (self.t_e - self.t_s))
        lo, hi = max(f_guess - span_hz, f_min), min(f_guess + span_hz, f_max)
        grid = np.arange(lo, hi + 0.5 * step, step)
        if len(grid) < 3:
            return f_guess
        arg = TWO_PI * grid[:, None] * tc[None, :]
        s, c = np.sin(arg), np.cos(arg)
        ss, cc, sc = (s * s).sum(1), (c * c).sum(1), (s * c).sum(1)
        sy, cy = s @ y, c @ y
        det = ss * cc - sc * sc
        # explained sum of squares of the 2-parameter least-squares fit at each f
        power = (cc * sy * sy - 2.0 * sc * sy * cy + ss * cy * cy) / np.maximum(det, 1e-300)
        k = int(np.clip(np.argmax(power), 1, len(grid) - 2))
        p0, p1, p2 = power[k - 1:k + 2]
        curv = p0 - 2.0 * p1 + p2
        shift = 0.5 * (p0 - p2) / curv if curv < 0 else 0.0
        return float(grid[k] + np.clip(shift, -1.0, 1.0) * step)

    def wheel_angles_from_markers(self, p: np.ndarray, offset) -> np.ndarray | None:
        """``p`` with A1, A2 and the wheel-angle phases at the centre solved, given p's
        frequency, from the toe markers' velocities (None: too few samples).

        No slip: a caster joint moves along its wheel, so in the board frame its velocity is
        ``u (1, tan alpha_i)``. ``tan alpha_i`` is taken as the sinusoid itself (a guess:
        tan 0.37 rad is 5 % above 0.37), and ``v_lat = v_long (c sin + c' cos)(w tc)`` is
        linear in (c, c'): the slow samples weigh little there, so rest is not singular.
        The EKF's angles, the alternative, were 2-4 deg against a true 12 deg at 1 s into
        trial 4 (measured); a cold fit from them ended in a wrong basin (chi^2/dof 3.6).
        """
        t = self.tc_frames
        front, rear = self.meas[:, 2:4], self.meas[:, 4:6]
        axis = front - rear
        heading = np.arctan2(axis[:, 1], axis[:, 0])
        c, s = np.cos(heading), np.sin(heading)
        ox, oy = offset
        # the joints: markers minus the rotated offset
        shift = np.stack([c * ox - s * oy, s * ox + c * oy], axis=1)
        k = 2                                      # central difference over +-2 frames
        if len(t) < 4 * k + 4:
            return None
        dt = t[2 * k:] - t[:-2 * k]
        e_long = np.stack([c, s], axis=1)[k:-k]
        e_lat = np.stack([-s, c], axis=1)[k:-k]
        arg = TWO_PI * p[0] * t[k:-k]
        basis = np.stack([np.sin(arg), np.cos(arg)], axis=1)
        out = p.copy()
        for joint, (ia, ith, sign) in ((front - shift, (4, 1, 1.0)), (rear - shift, (5, 2, -1.0))):
            v = (joint[2 * k:] - joint[:-2 * k]) / dt[:, None]
            v_long, v_lat = (v * e_long).sum(1), (v * e_lat).sum(1)
            ok = np.isfinite(v_long) & np.isfinite(v_lat)
            if ok.sum() < 8:
                return None
            (c1, c2), *_ = np.linalg.lstsq(basis[ok] * v_long[ok, None], v_lat[ok], rcond=None)
            # alpha_1 = A1 sin(w tc + th1); alpha_2 = -A2 sin(w tc + th2)
            out[ia] = math.hypot(c1, c2)
            out[ith] = math.atan2(sign * c2, sign * c1)
        return out

    def _speed_regression(self, p: np.ndarray, speed: np.ndarray):
        """The power balance's regressors at the frames: ``int (a, b) x (sin, cos)(w tc) /
        sqrt(m)`` (4, n), the target ``sqrt(m) u`` (n,) and where it is finite."""
        f, th1, th2, _, A1, A2 = p[:6]
        tc = self.grid - self.t_c
        w = TWO_PI * f
        al1, al2 = A1 * np.sin(w * tc + th1), -A2 * np.sin(w * tc + th2)
        a, b, _, _ = no_slip_coefficients(al1, al2, 0.0, 0.0, self.board.half_wheelbase_m)
        root = np.sqrt(effective_mass(self.board, a, b))
        self._root0 = float(root[0])
        sw, cw = np.sin(w * tc), np.cos(w * tc)
        h = float(self.grid[1] - self.grid[0])
        terms = self.fine.at(cumulative_simpson_uniform(
            np.stack([a * sw, a * cw, b * sw, b * cw]) / root, h))
        target = self.fine.at(root) * speed
        return terms, target, np.isfinite(target)

    def _model(self, xs, ys, hs, fs, offset):
        """Weighted model of the observations from the board state at the frame times: the
        centre marker at (x, y), each toe marker at its joint (+-d, 0) plus ``offset``
        (board frame) rotated by the heading."""
        c, s = np.cos(hs), np.sin(hs)
        ox, oy = offset
        b0, b1 = self.d + ox, -self.d + ox
        model = np.stack([xs, ys, xs + c * b0 - s * oy, ys + s * b0 + c * oy,
                          xs + c * b1 - s * oy, ys + s * b1 + c * oy], axis=-1)   # (n, 6)
        out = model[self.mmask] / self.sig_m
        return np.concatenate([out, fs[self.fmask] / self.sig_f]) if self.n_force else out

    def _chi2(self, r: np.ndarray):
        nm = self.n_markers
        cm, cf = float(r[:nm] @ r[:nm]), float(r[nm:] @ r[nm:])
        return cm + cf, (cm, cf)

    def chi2(self, p: np.ndarray):
        """chi^2 at ``p``: (total, (markers, force), the (4, grid) trajectory x y heading u).
        Sets ``residual``; the last point's result is reused (Gauss-Newton asks again for the
        point it just accepted)."""
        return drain(self.chi2_stages(p))

    def chi2_stages(self, p: np.ndarray):
        """Generator form of :meth:`chi2` (two stages: the trajectory, then the residual)."""
        if self._last is not None and np.array_equal(self._last[0], p):
            self.residual = self._last[2]
            return self._last[1]
        traj = yield from predict_stages(self.board, p[:, None], self.grid, self.t_c)
        x, y, hd, u, fg = (z[0] for z in traj)
        yield
        at = self.fine.at
        r = self.y - self._model(at(x), at(y), at(hd), at(fg), p[N_DYN:])
        self.residual = r
        out = (*self._chi2(r), np.stack([x, y, hd, u]))
        self._last = (p.copy(), out, r)
        return out

    def linearise(self, p: np.ndarray):
        """Generator (yields between stages): returns ``(J, r, chi2, parts)``, the weighted
        Jacobian (n_obs, 12) and the residual and chi^2 at ``p`` (fine grid)."""
        chi2, parts, _ = yield from self.chi2_stages(p)
        r = self.residual
        yield
        values, deriv = yield from jacobian_stages(self.board, p, self.coarse.t, self.t_c)
        yield
        dx, dy, dh, _, df = self.coarse.at(deriv)                  # (12, n) each
        hs = self.coarse.at(values[2])
        c, s = np.cos(hs), np.sin(hs)
        ox, oy = p[N_DYN:]
        b0, b1 = self.d + ox, -self.d + ox
        # toe markers: d/d(ox, oy) = R(heading) e_x, R(heading) e_y; the centre: 0
        n = len(hs)
        jac = np.empty((N_PARAMS, n, 6))                          # d(marker coordinate)/dp
        jac[:N_DYN, :, 0], jac[:N_DYN, :, 1] = dx, dy
        jac[:N_DYN, :, 2] = dx - (s * b0 + c * oy) * dh
        jac[:N_DYN, :, 3] = dy + (c * b0 - s * oy) * dh
        jac[:N_DYN, :, 4] = dx - (s * b1 + c * oy) * dh
        jac[:N_DYN, :, 5] = dy + (c * b1 - s * oy) * dh
        yield
        jac[N_DYN:, :, :2] = 0.0
        jac[N_DYN, :, 2::2], jac[N_DYN, :, 3::2] = c[:, None], s[:, None]
        jac[N_DYN + 1, :, 2::2], jac[N_DYN + 1, :, 3::2] = -s[:, None], c[:, None]
        jac *= 1.0 / self.sig_m
        J = np.empty((self.n_obs, N_PARAMS))
        J[:self.n_markers] = (jac.reshape(N_PARAMS, -1) if self._all_markers
                              else jac[:, self.mmask]).T
        if self.n_force:
            J[self.n_markers:, :N_DYN] = df[:, self.fmask].T / self.sig_f
            J[self.n_markers:, N_DYN:] = 0.0
        return J, r, chi2, parts
