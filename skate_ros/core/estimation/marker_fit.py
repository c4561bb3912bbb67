"""Output-error fit of Ito's row to the raw markers (and F_N) over a sliding window: the policy.

Why: the wheel angles are never measured; the markers' *positions* are, and they integrate the
angles (heading is the integral of ``b u``, position a double integral), so a fit to the
positions sees the frequency and the wheel-angle phases over the whole window's drift, which a
fit to an angle series (:mod:`.window_fit`) cannot. This is the maximum-likelihood estimate
under the paper's model (white marker and force noise, Ito's eqs. 1-4 over the window, no
process noise), so its errors approach the Cramer-Rao bound of the window
(benchmarks/accuracy.py), and it is the one estimate of T_A (and, without a force channel, of
F_A under the paper's same-phase assumption) made from everything the markers say.

The model (prediction, Jacobian, residual) is :mod:`.marker_model`. This module decides what
to fit and what to believe, in three steps per fit (:meth:`MarkerFit._fit_steps`):

1. **solve** (:meth:`MarkerFit._solve`): Gauss-Newton, damped only after a failed step,
   warm-started from the previous window's solution; cold, from the reported row with the
   frequency, wheel angles, F_A, phi_F, T_A and u_0 re-solved from the window's own data. The
   toe-marker offset is held at the configured value when the estimator's offset is fixed.
2. **assess** (:meth:`MarkerFit._assess`): the covariance (the bound's, inflated by the fit's
   own chi^2 when worse) and four validity tests: the window holds ``min_fill`` of its frames;
   the fit converged (last step below ``max_step_sigma`` of its own sigma); the markers' and
   the force's reduced chi^2 are within ``max_chi2_sigmas`` of 1 (one sinusoid describes the
   window: not a step, not an effect the model lacks); no frequency rate (a score test, and
   the frequency of successive converged windows stayed put).
3. **policy** (:meth:`MarkerFit._apply`): the window is the last ``window_s``, shorter after a
   (re)start or a detected change (it grows back; a fit needs ``min_window_s``); a window that
   does not fit starts the next one cold; a fit that only ran out of iterations keeps the last
   valid row for at most ``max_held_fits`` fits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.estimation.marker_model import N_DYN, N_PARAMS, TWO_PI, WindowModel
from skate_ros.core.estimation.ring import SampleRing
from skate_ros.core.estimation.staged import StagedFit
from skate_ros.core.params import section_from_config, spec

# sample columns: t, centre xy, front xy, rear xy, F_N, EKF x y heading u, toe offset xy
COLUMNS = 14


@dataclass(frozen=True)
class MarkerFitParams:
    """``config/estimator.yaml`` section ``marker_fit`` (see the comments there)."""

    fit_every_frames: int = field(metadata=spec('', 'int>0'))
    fit_max_rate_hz: float = field(metadata=spec('Hz', 'positive'))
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


@dataclass
class _Verdict:
    """What :meth:`MarkerFit._assess` found of one fit (see the module docstring)."""

    p: np.ndarray
    row: np.ndarray
    sigma: np.ndarray
    chi2: float
    chi2_ratio: np.ndarray
    drift_chi2: float
    move_z: float
    converged: bool
    fits: bool
    span_ok: bool
    moving: bool
    valid: bool


def _sigmas(N: np.ndarray) -> np.ndarray:
    """The parameters' 1-sigma from the normal matrix (floored: a step over it is finite)."""
    return np.sqrt(np.maximum(np.diag(np.linalg.inv(N)), 1e-300))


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
        self._fit_t: float | None = None  # the newest sample's t when the last fit started
        self._t_newest: float | None = None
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
        return self._fit_due(t)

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
        """Generator: one fit in stages (up to ``max_stages_per_frame`` per frame on short
        windows): solve, assess, then the window/hold policy, which sets ``solution``."""
        self._frames = 0
        self._fit_t = self._t_newest       # the newest sample when this fit took its window
        data = np.array(self.samples())          # a copy: pushes continue while staged
        if len(data) < 4 * N_PARAMS:
            return
        w = WindowModel(data, self.p.grid_substeps, self.board, self.sig_m, self.sig_f)
        # a stage costs about its window's length: a window a k-th of the full one runs k
        # stages per frame, at most max_stages_per_frame (a stage's fixed cost: numpy calls)
        self._stages_per_advance = min(self.p.max_stages_per_frame, max(1, int(
            self.window_s / (w.t_e - w.t_s + w.frame_dt))))
        result = yield from self._solve(w, data, guess_row)
        if result is None:
            return
        yield
        verdict = yield from self._assess(w, result)
        if verdict is not None:
            self._apply(w, verdict)

    def _solve(self, w: WindowModel, data: np.ndarray, guess_row):
        """Generator: Gauss-Newton on this window; returns :meth:`_gauss_newton`'s result or
        None. Warm: at most ``warm_iterations`` steps from the previous window's solution
        (usually one: the window moves by ``fit_every_frames``, the optimum by a fraction of a
        sigma), then the rest of the cold budget if the last step was still large; cold:
        ``cold_iterations`` from ``guess_row`` (a row referred to t = 0: the one reported
        now), with f, the wheel angles, F_A, phi_F, T_A and u_0 re-solved from the window's own
        data first when it holds F_N."""
        guess = self._initial_guess(data, guess_row, w.t_s, w.t_c)
        if guess is None:
            return None
        p, cold = guess
        if not cold:
            result = yield from self._gauss_newton(w, p, self.p.warm_iterations)
            if result is not None and not self._small_step(result):
                # a window grown after a start moves its optimum by a few sigma, more than
                # warm_iterations cover along its ridges (measured, trial 3): go on, as cold
                result = yield from self._gauss_newton(
                    w, result[0], self.p.cold_iterations - self.p.warm_iterations)
            return result
        if w.n_force:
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
        # (without F_N, F_A reaches the markers only through u(t), where (F_A, T_A, phi_F)
        # have two solutions of equal chi^2 (docs/ESTIMATION.md, measured on trials 3 and 5):
        # the estimator reports them as unobserved then; the kinematic part is this fit's)
        return (yield from self._gauss_newton(w, p, self.p.cold_iterations))

    def _assess(self, w: WindowModel, result):
        """Generator: the solution's row, sigmas and validity tests (a :class:`_Verdict`), or
        None (a singular normal matrix)."""
        p, chi2, parts, N, step, J, r = result
        try:
            cov = np.linalg.inv(N)
        except np.linalg.LinAlgError:
            return None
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
        drift_chi2 = float((across @ w.residual) ** 2 / max(float(across @ across), 1e-300))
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
        moving = move_z > self.p.max_frequency_move_sigmas
        stationary = drift_chi2 <= self.p.max_drift_chi2 and not moving
        return _Verdict(p=p, row=row, sigma=sigma, chi2=chi2,
                        chi2_ratio=np.array([ratio_m, ratio_f]), drift_chi2=drift_chi2,
                        move_z=move_z, converged=converged, fits=fits, span_ok=span_ok,
                        moving=moving, valid=bool(span_ok and converged and fits and stationary))

    def _apply(self, w: WindowModel, v: '_Verdict') -> None:
        """The window and hold policy after a fit: what the next fit starts from, where the
        next window starts, and whether ``solution`` takes this fit."""
        if v.converged and v.fits:
            self._last_converged = (v.row[0], v.sigma[0])
        # a window the model does not describe: the next one starts cold (from the guess),
        # not from this solution (it may sit in a wrong basin)
        self._warm = (w.grid, w.chi2(v.p)[2], v.p, w.t_c) if v.fits else None
        excess = v.chi2 - (w.n_obs - N_PARAMS)
        drifting = v.drift_chi2 >= self.p.drift_share * max(excess, 0.0) or v.moving
        self._acquired = self._acquired or v.valid
        if not v.fits and w.t_e - w.t_s > self.p.min_window_s and not drifting \
                and self._acquired:
            # a change inside the window (a step, a new cadence; only once a window was
            # valid since the start: before that a misfit is a wrong basin from a rough guess,
            # and restarting the window delayed the first valid row by 1 s, trial 3 seed 5):
            # the next windows start here and grow to window_s again, so the new regime is
            # fitted after min_window_s instead of a whole window (starting further back let
            # windows with a sliver of the old regime through: f 4.5 sigma off, measured);
            # the frequency-move test compares within one regime only
            self._first_t = w.t_e
            self._last_converged = None
        if (not v.converged and v.fits and v.span_ok and v.drift_chi2 <= self.p.max_drift_chi2
                and self.solution is not None and self.solution.valid
                and self._held < self.p.max_held_fits):
            # only the iterations ran out (a window grown after a start moves its optimum by
            # a few sigma): nothing against the data, so the last valid row stays (the
            # estimator's EKF and drift guards still apply to it); measured on trial 3
            self._held += 1
            return
        self._held = 0
        self.solution = MarkerFitSolution(
            row=v.row, sigma=v.sigma, centre_s=w.t_c, start_s=w.t_s, chi2_ratio=v.chi2_ratio,
            drift_chi2=v.drift_chi2, force_in_window=w.n_force > 0,
            frequency_move_z=v.move_z, converged=v.converged, valid=v.valid)

    def _gauss_newton(self, w: 'WindowModel', p: np.ndarray, iterations: int):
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
