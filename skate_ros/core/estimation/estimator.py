"""The online estimator: one mocap frame in, one :class:`BoardEstimate` out.

It owns the board EKF (:mod:`skate_ros.core.estimation.ekf`), screens the frame stream (out-of-order,
duplicate and backwards frames, gaps, occlusions, a missing force channel) and reports the
Table 1 row from a sliding-window shared-frequency fit (:mod:`skate_ros.core.estimation.window_fit`) once
that is valid, else from the EKF's oscillators (:mod:`skate_ros.core.estimation.sinefit`; T_A always
from the EKF). Phases are referred to the
session's first frame, at its instant on the settled clock mapping (core.estimation.clock's
SessionOrigin, not its own stamp); a stamp that goes back by more than ``reorder_tolerance_s``
starts a new session (status 'restarted').
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.estimation.clock import SessionOrigin
from skate_ros.core.estimation.ekf import (IA1, IDT, IF, IOX, IOY, IR1, IW, IWD, N_STATE, BoardEKF, OnlineParams)
from skate_ros.core.errors import ParameterError
from skate_ros.core.interfaces import BoardEstimate, MarkerFrame
from skate_ros.core.params import from_mapping, load_ros_parameters
from skate_ros.core.estimation.sinefit import canonical_row, row_from_oscillators
from skate_ros.core.estimation.marker_fit import MarkerFit, MarkerFitParams
from skate_ros.core.estimation.window_fit import WindowFit, WindowFitParams

ESTIMATOR_CONFIG = 'estimator.yaml'
FIT_STATES = list(range(IA1, IDT + 1)) + [IW]   # a1 r1 a2 r2 F dF T dT omega_f
FIT_SLICE = slice(IA1, IW + 1)                   # the same states, contiguous: a view
assert FIT_STATES == list(range(N_STATE))[FIT_SLICE]
UNIFORM_PHASE_SIGMA = math.pi / math.sqrt(3.0)
TWO_PI = 2.0 * math.pi   # sd of a phase uniform on (-pi, pi]


class OnlineEstimator:
    """Frame-by-frame estimator of the board state, wheel angles, F_N, T and the Table 1 row.

    The Table 1 row comes from the sliding-window fit (:mod:`skate_ros.core.estimation.window_fit`) once
    it is valid, from the EKF's oscillators otherwise (diagnostics ``row_source``); T_A is
    always the EKF's (T is not in the window data).

    Args:
        params: the ``online`` section of config/estimator.yaml.
        board: board parameters (config/ito_board.yaml by default).
        window: the ``window_fit`` section (default: the package's config/estimator.yaml).
    """

    def __init__(self, params: OnlineParams, board: BoardParams | None = None,
                 window: WindowFitParams | None = None,
                 marker_fit: MarkerFitParams | None = None):
        self.params = params
        self.board = board or BoardParams.from_config()
        self.roles = tuple(params.marker_roles)
        self.ekf = BoardEKF(self.board, params)
        self.window_params = window or WindowFitParams.from_config()
        self.marker_fit_params = marker_fit or MarkerFitParams.from_config()
        self.window = self._new_window()
        self.marker_fit = self._new_marker_fit()
        self._defer_fits = False
        self.counts = {'frames': 0, 'dropped_out_of_order': 0, 'dropped_duplicate': 0,
                       'dropped_invalid': 0, 'restarts': 0, 'coasted': 0, 'rejected': 0}
        self.reset()

    @classmethod
    def from_config(cls, path: str = ESTIMATOR_CONFIG, board: BoardParams | None = None,
                    **overrides: Any) -> 'OnlineEstimator':
        """Build from ``path`` (sections ``online``, ``window_fit`` and ``marker_fit``; a
        file without the last two takes the package's) with keyword overrides of their keys:
        a key goes to the first section that has it (window_fit, marker_fit, online), and
        ``window_fit={...}`` / ``marker_fit={...}`` address one section explicitly."""
        raw = load_ros_parameters(path)
        if 'online' not in raw:
            raise ParameterError(f'{path}: no section online')
        sections = []
        for name, kind in (('window_fit', WindowFitParams), ('marker_fit', MarkerFitParams)):
            keys = {f.name for f in dataclasses.fields(kind)}
            mine = {k: v for k, v in overrides.items() if k in keys}
            mine.update(overrides.pop(name, {}))
            overrides = {k: v for k, v in overrides.items() if k not in keys}
            sections.append(from_mapping(kind, {**raw[name], **mine}, f'{path}: {name}')
                            if name in raw else kind.from_config(**mine))
        return cls(from_mapping(OnlineParams, {**raw['online'], **overrides},
                                f'{path}: online'), board, *sections)

    def _new_window(self) -> WindowFit:
        p = self.params
        return WindowFit(self.window_params, p.fit_window_s, p.frequency_min_hz,
                         p.frequency_max_hz)

    def _new_marker_fit(self) -> MarkerFit:
        p = self.params
        return MarkerFit(self.marker_fit_params, self.board, p.fit_window_s, p.marker_noise_m,
                         p.force_noise_n, p.frequency_min_hz, p.frequency_max_hz,
                         fit_offset=p.toe_marker_offset_sigma_m > 0)

    def reset(self) -> None:
        """Forget everything: the next usable frame starts a new session."""
        self.t0: float | None = None          # session's first frame stamp
        self.origin = SessionOrigin()         # t = 0 of the reported phases
        self.last_stamp: float | None = None
        self.last_frame: int | None = None
        self.started_at: float | None = None  # stamp of the last (re)start of the filter
        self.last_fix: float | None = None    # stamp of the last frame with a usable marker
        self._pending = None                  # first complete frame of a (re)start
        self._restarted = False
        self._labels_seen = None
        self._rows: list[int] = []
        self.last_force: float | None = None  # stamp of the last finite F_N sample
        self.window.clear()
        self.marker_fit.clear()
        self._win_diag = None                 # (solution, its diagnostics)
        self._markers_now = None              # this frame's (3, 2) markers

    # ---- frame screening ---------------------------------------------------------------------
    def _markers(self, frame: MarkerFrame) -> np.ndarray:
        """(3, 2) centre, front, rear positions; a row of NaN if absent or not finite."""
        labels = frame.labels
        if labels is not self._labels_seen:            # the role -> row map, once per labels
            self._labels_seen = labels
            self._rows = [labels.index(r) if r in labels else -1 for r in self.roles]
        pos = np.asarray(frame.positions, dtype=float)
        nan2 = [math.nan, math.nan]
        if pos.ndim != 2 or pos.shape[1] < 2:
            return np.array([nan2] * 3)
        cols = min(pos.shape[1], 3)
        allrows = pos.tolist()
        out = []
        for i in self._rows:
            row = allrows[i] if 0 <= i < len(allrows) else None
            out.append(row[:2] if row is not None and math.isfinite(sum(row[:cols]))
                       else nan2)
        return np.array(out)

    def _restart(self, stamp: float, new_session: bool) -> None:
        if new_session:
            self.t0 = stamp
        self.window.clear()                   # the EKF's series restarts: so does the window
        self.marker_fit.clear()
        self.started_at = None
        self.last_fix = None
        self._pending = None
        self._restarted = True
        self.counts['restarts'] += 1

    def update(self, frame: MarkerFrame, defer_fits: bool = False) -> BoardEstimate | None:
        """Fuse one frame. None until two consecutive frames with all three markers.

        Out-of-order and duplicate frames are dropped (None, counted); a stamp more than
        ``reorder_tolerance_s`` behind the newest restarts the estimator as a new session.

        ``defer_fits``: leave this frame's stage of the window and marker fits to
        :meth:`advance_fits`, so that a live node can publish the EKF's state first (the
        fits' stage is off the latency path to the warning; the row then adopts a new
        solution one frame later). Offline (False) the stage runs here, as before.
        """
        self._defer_fits = defer_fits
        p = self.params
        stamp = float(frame.stamp_s)
        self.counts['frames'] += 1
        if not math.isfinite(stamp):
            self.counts['dropped_invalid'] += 1
            return None
        if self.last_stamp is not None:
            if stamp < self.last_stamp - p.reorder_tolerance_s:
                self._restart(stamp, new_session=True)
                self.origin.start(frame.frame_number, stamp)
                self.last_stamp = None
            elif stamp == self.last_stamp or frame.frame_number == self.last_frame:
                self.counts['dropped_duplicate'] += 1
                return None
            elif stamp < self.last_stamp:
                self.counts['dropped_out_of_order'] += 1
                return None
        markers = self._markers(frame)
        self._markers_now = markers
        force = float(frame.force_n)
        force = force if math.isfinite(force) else float('nan')
        if math.isfinite(force):
            self.last_force = stamp
        if self.started_at is not None and self.last_fix is not None \
                and stamp - self.last_fix > p.restart_gap_s \
                and np.isfinite(markers).all():
            self._restart(stamp, new_session=False)   # a long gap: clean restart, same t = 0
        if self.started_at is None:
            if not np.isfinite(markers).all():
                return None                            # cannot place the board yet
            if self.t0 is None:
                self.t0 = stamp
                self.origin.start(frame.frame_number, stamp)
            pending, self._pending = self._pending, (stamp, markers)
            if pending is None or not 0 < stamp - pending[0] <= p.max_step_s:
                return None                            # two complete frames give the speed
            dt = stamp - pending[0]
            axis = markers[1] - markers[2]
            heading = axis / max(float(np.hypot(*axis)), 1e-9)
            # u: the centre's displacement along the heading; sigma from the marker noise
            speed = float(np.dot(markers[0] - pending[1][0], heading)) / dt
            speed_sigma = 2.0 * math.sqrt(2.0) * p.marker_noise_m / dt
            self.ekf.initialise(markers[0], markers[1], markers[2], force, speed, speed_sigma)
            self.started_at = self.last_fix = self.last_stamp = stamp
            self.last_frame = frame.frame_number
            self._pending = None
            return self._estimate(frame, force, {'markers_used': 3, 'rejected': 0}, False)
        self.ekf.predict(stamp - self.last_stamp)
        self.last_stamp, self.last_frame = stamp, frame.frame_number
        info = self.ekf.update(markers, force, same_phase=not math.isfinite(force))
        self.counts['rejected'] += info['rejected']
        if info['markers_used']:
            self.last_fix = stamp
        coasting = info['markers_used'] == 0
        self.counts['coasted'] += int(coasting)
        estimate = self._estimate(frame, force, info, coasting)
        if info.get('singular'):
            self.counts['singular_updates'] = self.counts.get('singular_updates', 0) + 1
            self._restart(stamp, new_session=False)   # a degenerate covariance: start over
        elif not self.ekf.plausible():
            # diverged (e.g. integrated across a time jump): start over from the next frames
            self.counts['implausible_states'] = self.counts.get('implausible_states', 0) + 1
            self._restart(stamp, new_session=False)
        elif self.ekf.consecutive_rejections >= p.max_consecutive_rejections:
            self._restart(stamp, new_session=False)   # the filter lost the board: start over
        return estimate

    # ---- output ------------------------------------------------------------------------------
    def _estimate(self, frame: MarkerFrame, force: float, info: dict,
                  coasting: bool) -> BoardEstimate:
        ekf, p = self.ekf, self.params
        x, P = ekf.kf.x, ekf.kf.P
        if not math.isfinite(float(x.sum()) + float(P.sum())):   # any NaN/inf in x or P
            # numerical failure: fall back to the last finite posterior and restart from the
            # next complete frame; never emit NaN
            ekf.kf.x, ekf.kf.P = self._good[0].copy(), self._good[1].copy()
            x, P = ekf.kf.x, ekf.kf.P
            self._restart(float(frame.stamp_s), new_session=False)
            self._restarted = False
            status_override = 'restarted'
        else:
            self._good = (x.copy(), P.copy())
            status_override = None
        state, state_cov = ekf.board_state()
        t = float(frame.stamp_s) - float(self.t0)
        fit, fit_sigma = row_from_oscillators(x[FIT_SLICE], P[FIT_SLICE, FIT_SLICE], t)
        sd = np.sqrt(np.maximum(P.diagonal(), 0.0))
        win = self._window_step(t, x, P, force, coasting, status_override is not None)
        row_source = 'ekf'
        mp = self.marker_fit_params
        f_ekf = x[IW] / TWO_PI
        f_tol = mp.max_ekf_disagreement * math.sqrt(P[IW, IW]) / TWO_PI
        if win is not None and win.valid and abs(win.row[0] - f_ekf) <= f_tol:
            fit, fit_sigma = self._window_row(win, fit, fit_sigma)
            row_source = 'window'
        mfit = self._marker_fit_step(t, x, force, fit, status_override is not None)
        # both fits describe windows that ended up to ~0.3 s ago, as an average over them: a
        # step since shows in the EKF's frequency first, and under a drift (the EKF's rate
        # state) the average lags by fdot (t - t_c)
        # and the EKF must lead the fit in the rate's direction, as a drift makes it: while the
        # EKF settles after a start its rate is its own convergence (0.4 Hz on trial 4, the
        # EKF starting at 2.9 Hz), which moves it *towards* the fit, not away
        drifting = False
        if mfit is not None:
            rate_hz = x[IWD] / TWO_PI
            lead = (f_ekf - mfit.row[0]) * math.copysign(1.0, rate_hz)
            lag = abs(rate_hz) * (t - mfit.centre_s)      # the fit's lag, were it a drift
            # (and the fit lags by a good share of that: an EKF overshooting while it settles
            # has a rate 3x what the fit's lag shows, 0.17 Hz/s against 21 mHz, trial 4)
            drifting = lag > mp.max_drift_lag_hz and \
                lead > max(0.5 * mp.max_drift_lag_hz, mp.drift_lead_share * lag) and \
                abs(x[IWD]) > mp.drift_rate_sigmas * math.sqrt(P[IWD, IWD])
        if mfit is not None and mfit.valid and abs(mfit.row[0] - f_ekf) <= f_tol \
                and not drifting:
            fit, fit_sigma = canonical_row(mfit.row), mfit.sigma.copy()
            row_source = 'markers'
        # phases referred to t = 0 on the settled clock mapping, not to frame 0's own stamp
        shift = TWO_PI * fit[0] * self.origin.update(frame.frame_number, float(frame.stamp_s))
        if shift:
            fit = canonical_row(np.concatenate([fit[:1], fit[1:4] + shift, fit[4:]]))
        force_sigma, torque_sigma = float(sd[IF]), float(sd[IF + 2])
        # Without F_N for a whole fit window, F_A (and with it T_A) is not observed: the same-
        # phase model leaves a F_N + b T with little to separate them (its CRB from the markers
        # alone is tens of N, benchmarks/accuracy.py 'CRB noF'), and the EKF's linearised
        # sigma then claims far more than it knows. Report the prior sigma instead.
        force_observed = (self.last_force is not None
                          and float(frame.stamp_s) - self.last_force <= p.fit_window_s)
        if not force_observed:
            fit_sigma[3] = max(fit_sigma[3], UNIFORM_PHASE_SIGMA)   # phi_F: unknown too
            fit_sigma[6] = max(fit_sigma[6], p.initial_force_sigma_n)
            fit_sigma[7] = max(fit_sigma[7], p.initial_torque_sigma_nm)
            force_sigma = max(force_sigma, p.initial_force_sigma_n)
            torque_sigma = max(torque_sigma, p.initial_torque_sigma_nm)
        valid = (float(frame.stamp_s) - float(self.started_at)) >= p.fit_window_s
        if status_override or self._restarted:
            status, self._restarted = 'restarted', False
        elif coasting:
            status = 'coasting'
        else:
            status = 'ok' if valid else 'converging'
        diagnostics = {**self.counts, 'markers_used': info['markers_used'],
                       'nis': info.get('nis', float('nan')),
                       'rejected_this_frame': info['rejected'],
                       'toe_offset_x_m': float(x[IOX]), 'toe_offset_y_m': float(x[IOY]),
                       'frequency_hz': float(x[IW] / (2 * math.pi)),
                       'frequency_rate_hz_per_s': float(x[IWD] / (2 * math.pi)),
                       'nis_average': float(ekf.nis_avg), 'q_scale': float(ekf.q_scale),
                       'force_observed': bool(force_observed), 'row_source': row_source}
        if win is not None:
            diagnostics.update(self._window_diagnostics(win))
        if mfit is not None:
            diagnostics.update({'marker_fit_valid': bool(mfit.valid),
                                'marker_fit_centre_s': mfit.centre_s,
                                'marker_fit_chi2_ratio': mfit.chi2_ratio.tolist(),
                                'marker_fit_drift_chi2': mfit.drift_chi2,
                                'marker_fit_frequency_move_z': mfit.frequency_move_z})
        return BoardEstimate(
            stamp_s=float(frame.stamp_s), frame_number=int(frame.frame_number),
            state=state, state_cov=state_cov,
            wheel_angles=np.array([x[IA1], x[IA1 + 2]]),
            wheel_rates=np.array([x[IR1], x[IR1 + 2]]),
            wheel_angle_sigma=np.array([sd[IA1], sd[IA1 + 2]]),
            force_n=float(x[IF]), force_sigma_n=force_sigma,
            force_measured=math.isfinite(force),
            torque_nm=float(x[IF + 2]), torque_sigma_nm=torque_sigma,
            fit=fit, fit_sigma=fit_sigma, fit_valid=bool(valid), status=status,
            diagnostics=diagnostics)

    def _window_step(self, t: float, x: np.ndarray, P: np.ndarray, force: float,
                     coasting: bool, failed: bool):
        """Push this frame into the window; fit when due. The latest solution (or None).

        The wheel-angle samples are the EKF's a-posteriori angles with their posterior
        variance as reference (left out while coasting: then they are predictions only); the
        force sample is the measured F_N with ``force_noise_n^2``.
        """
        if failed:
            return None
        nan = math.nan
        a1, a2 = (nan, nan) if coasting else (float(x[IA1]), float(x[IA1 + 2]))
        due = self.window.push(t, a1, a2, force, float(P[IA1, IA1]),
                               float(P[IA1 + 2, IA1 + 2]), self.params.force_noise_n ** 2,
                               float(x[IW]) / (2.0 * math.pi))
        if not self._defer_fits:
            self.window.advance()              # one stage of a running fit per frame
        if due:
            self.window.start(float(x[IW]))
        return self.window.solution

    def _marker_fit_step(self, t: float, x: np.ndarray, force: float, row: np.ndarray,
                         failed: bool):
        """Push this frame's raw markers into the output-error fit (core/estimation/marker_fit.py);
        start a fit when due (guessed from the row reported now), run one stage per frame.
        The latest solution (or None)."""
        if failed or self._markers_now is None:
            return None
        mf = self.marker_fit
        due = mf.push(t, self._markers_now, force, (x[0], x[1], x[2], x[3]),
                      (x[IOX], x[IOY]))
        if not self._defer_fits:
            mf.advance()
        if due:
            mf.start(row)
        return mf.solution

    def advance_fits(self) -> None:
        """Run this frame's stage of the window and marker fits (after ``update(...,
        defer_fits=True)``)."""
        self.window.advance()
        self.marker_fit.advance()

    def _window_diagnostics(self, win) -> dict:
        """Diagnostics of a window solution (built once per solution, then reused)."""
        if self._win_diag is None or self._win_diag[0] is not win:
            self._win_diag = (win, {
                'window_valid': bool(win.valid), 'window_centre_s': win.centre_s,
                'window_residual_ratio': win.residual_ratio.tolist(),
                'window_correlation': win.correlation.tolist(),
                'window_frequency_spread_hz': win.frequency_spread_hz,
                # phases (phi_1, phi_2, phi_F) at the window centre, where the bound is ~4x
                # (variance) smaller than at either end; referred to t = 0 in ``fit``
                'window_centre_phase_rad': win.centre_phase.tolist(),
                'window_centre_phase_sigma_rad': win.centre_phase_sigma.tolist()})
        return self._win_diag[1]

    @staticmethod
    def _window_row(win, ekf_row: np.ndarray, ekf_sigma: np.ndarray):
        """The Table 1 row from the window fit, T_A (and, without F_N in the window, phi_F
        and F_A) from the EKF, in the canonical form."""
        # the EKF row is canonical: undo a sign flip of F_A so that T_A refers to F_N's phase
        flip = ekf_row[6] < 0
        ta = -ekf_row[7] if flip else ekf_row[7]
        row = win.row.tolist() + [float(ta)]
        sigma = np.array(win.sigma.tolist() + [float(ekf_sigma[7])])
        if not win.channels[2]:
            row[3] = ekf_row[3] + (math.pi if flip else 0.0)
            row[6] = abs(ekf_row[6])
            sigma[3], sigma[6] = ekf_sigma[3], ekf_sigma[6]
        return canonical_row(row), sigma

    @property
    def n_state(self) -> int:
        return N_STATE

    def replace_params(self, **overrides: Any) -> None:
        """New parameters (validated), then :meth:`reset`."""
        self.params = from_mapping(OnlineParams, {**dataclasses.asdict(self.params),
                                                  **overrides}, 'OnlineEstimator')
        self.roles = tuple(self.params.marker_roles)
        self.ekf = BoardEKF(self.board, self.params)
        self.window = self._new_window()
        self.marker_fit = self._new_marker_fit()
        self.reset()
