"""The online estimator: one mocap frame in, one :class:`BoardEstimate` (or None) out.

It screens the frame stream (out-of-order, duplicate and backwards frames, gaps, occlusions,
implausible coordinates, a missing force channel), runs the board EKF
(:mod:`skate_ros.core.estimation.ekf`) on every frame, and feeds two sliding-window fits in
stages: the output-error fit to the raw markers (:mod:`.marker_fit`) and the shared-frequency
fit of the EKF's wheel angles (:mod:`.window_fit`). The reported Table 1 row comes from the
most accurate source that is valid (:mod:`.row_arbiter`: markers, window, EKF). The filter
and the fits run on the session's own time axis, the frame numbers at the source's period
(:class:`.clock.SessionClock`), not on the stamps, whose clock mapping wanders; phases are
referred to the session's first frame (t = 0). A stamp that goes back by more than
``reorder_tolerance_s`` starts a new session.

Without usable markers the EKF coasts on its model for at most ``max_coast_s``, and only while
its position sigma stays below ``max_coast_position_sigma_m``; then there is no fix: no
estimate is returned (``status`` says ``no_fix``) until two complete frames start the filter
again.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from skate_ros.core.board.caster import BoardParams
from skate_ros.core.estimation.clock import SessionClock
from skate_ros.core.estimation.ekf import (IA1, IA2, IDT, IF, IOX, IOY, IR1, IR2, IT, ITH, IU,
                                           IW, IWD, IX, IY, N_STATE, BoardEKF)
from skate_ros.core.estimation.marker_fit import MarkerFit, MarkerFitParams
from skate_ros.core.estimation.online_params import OnlineParams
from skate_ros.core.estimation.row_arbiter import choose_row
from skate_ros.core.estimation.sinefit import row_from_oscillators
from skate_ros.core.estimation.tracking_bandpass import BandpassParams, TrackingBandpass
from skate_ros.core.estimation.window_fit import WindowFit, WindowFitParams
from skate_ros.core.errors import ParameterError
from skate_ros.core.interfaces import BoardEstimate, MarkerFrame, StateEstimate
from skate_ros.core.params import from_mapping, load_ros_parameters

ESTIMATOR_CONFIG = 'estimator.yaml'
FIT_STATES = list(range(IA1, IDT + 1)) + [IW]   # a1 r1 a2 r2 F dF T dT omega_f
FIT_SLICE = slice(IA1, IW + 1)                   # the same states, contiguous: a view
assert FIT_STATES == list(range(N_STATE))[FIT_SLICE]
TWO_PI = 2.0 * math.pi
UNIFORM_PHASE_SIGMA = math.pi / math.sqrt(3.0)   # sd of a phase uniform on (-pi, pi]


class OnlineEstimator:
    """Frame-by-frame estimator of the board state, wheel angles, F_N, T and the Table 1 row.

    Attributes:
        status: the last frame's outcome: ``waiting`` (no complete frame yet), ``ok``,
            ``converging`` (less than ``fit_window_s`` since the start), ``coasting`` (no
            usable marker this frame), ``restarted``, ``no_fix`` (coasted too long: no
            estimates until the filter has started again).
        counts: frames seen, dropped (by reason), restarts, coasted and no-fix frames.

    Args:
        params: the ``online`` section of config/estimator.yaml.
        board: board parameters (config/ito_board.yaml by default).
        window: the ``window_fit`` section (default: the package's config/estimator.yaml).
        marker_fit: the ``marker_fit`` section (default: likewise).
        bandpass: the ``bandpass`` section (default: likewise).
    """

    def __init__(self, params: OnlineParams, board: BoardParams | None = None,
                 window: WindowFitParams | None = None,
                 marker_fit: MarkerFitParams | None = None,
                 bandpass: BandpassParams | None = None):
        self.params = params
        self.board = board or BoardParams.from_config()
        self.roles = tuple(params.marker_roles)
        self.ekf = BoardEKF(self.board, params)
        self.window_params = window or WindowFitParams.from_config()
        self.marker_fit_params = marker_fit or MarkerFitParams.from_config()
        self.window = WindowFit(self.window_params, params.fit_window_s,
                                params.frequency_min_hz, params.frequency_max_hz)
        self.marker_fit = MarkerFit(self.marker_fit_params, self.board, params.fit_window_s,
                                    params.marker_noise_m, params.force_noise_n,
                                    params.frequency_min_hz, params.frequency_max_hz,
                                    fit_offset=params.toe_marker_offset_sigma_m > 0)
        self.bandpass = TrackingBandpass(bandpass or BandpassParams.from_config())
        self.bandpass_row = None              # (row, sigma) from the band-pass, or None
        self._defer_fits = False
        self.counts = {'frames': 0, 'dropped_out_of_order': 0, 'dropped_duplicate': 0,
                       'dropped_invalid': 0, 'implausible_markers': 0, 'restarts': 0,
                       'coasted': 0, 'no_fix': 0, 'rejected': 0, 'singular_updates': 0,
                       'implausible_states': 0}
        self.reset()

    @classmethod
    def from_config(cls, path: str = ESTIMATOR_CONFIG, board: BoardParams | None = None,
                    **overrides: Any) -> 'OnlineEstimator':
        """Build from ``path`` (sections ``online``, ``window_fit``, ``marker_fit`` and
        ``bandpass``; a file without the last three takes the package's) with keyword
        overrides of their keys: a key goes to the first section that has it (window_fit,
        marker_fit, bandpass, online), and ``window_fit={...}`` (etc.) addresses one section
        explicitly."""
        raw = load_ros_parameters(path)
        if 'online' not in raw:
            raise ParameterError(f'{path}: no section online')
        sections = []
        for name, kind in (('window_fit', WindowFitParams), ('marker_fit', MarkerFitParams),
                           ('bandpass', BandpassParams)):
            keys = {f.name for f in dataclasses.fields(kind)}
            mine = {k: v for k, v in overrides.items() if k in keys}
            mine.update(overrides.pop(name, {}))
            overrides = {k: v for k, v in overrides.items() if k not in keys}
            sections.append(from_mapping(kind, {**raw[name], **mine}, f'{path}: {name}')
                            if name in raw else kind.from_config(**mine))
        return cls(from_mapping(OnlineParams, {**raw['online'], **overrides},
                                f'{path}: online'), board, *sections)

    def reset(self) -> None:
        """Forget everything: the next usable frame starts a new session."""
        self.t0: float | None = None          # session's first frame stamp
        self.clock = SessionClock(self.params.frame_clock_tolerance_s)   # t of the dynamics
        self.last_t: float | None = None      # session time of the last frame fused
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
        self.bandpass.clear()
        self.bandpass_row = None
        self._win_diag = None                 # (solution, its diagnostics)
        self._markers_now = None              # this frame's (3, 2) markers
        self._frame_done = None               # what feed() needs of the frame fused
        self._fed = None                      # what assemble() needs of the frame fed
        self._lost_board = False              # too many rejections: restart at the next frame
        self.status = 'waiting'

    # ---- frame screening ---------------------------------------------------------------------
    def _markers(self, frame: MarkerFrame) -> np.ndarray:
        """(3, 2) centre, front, rear positions; a row of NaN if absent, not finite or
        farther than ``max_coordinate_m`` from the origin on any axis (counted)."""
        labels = frame.labels
        if labels is not self._labels_seen:            # the role -> row map, once per labels
            self._labels_seen = labels
            self._rows = [labels.index(r) if r in labels else -1 for r in self.roles]
        pos = np.asarray(frame.positions, dtype=float)
        nan2 = [math.nan, math.nan]
        if pos.ndim != 2 or pos.shape[1] < 2:
            return np.array([nan2] * 3)
        cols = min(pos.shape[1], 3)
        limit = self.params.max_coordinate_m
        allrows = pos.tolist()
        out = []
        for i in self._rows:
            row = allrows[i][:cols] if 0 <= i < len(allrows) else None
            if row is None or not math.isfinite(sum(row)):
                out.append(nan2)
            elif max(row) > limit or min(row) < -limit:
                self.counts['implausible_markers'] += 1
                out.append(nan2)
            else:
                out.append(row[:2])
        return np.array(out)

    def _restart(self, stamp: float, new_session: bool) -> None:
        if new_session:
            self.t0 = None                    # set by the first frame of the next start
        self._fed = None
        self.window.clear()                   # the EKF's series restarts: so does the window
        self.marker_fit.clear()
        self.bandpass.clear()
        self.started_at = None
        self.last_fix = None
        self._pending = None
        self._restarted = True
        self.counts['restarts'] += 1

    def _lose_fix(self, stamp: float) -> None:
        """Coasted too long: no estimates until two complete frames start the filter."""
        self._restart(stamp, new_session=False)
        self.status = 'no_fix'

    def update(self, frame: MarkerFrame, defer_fits: bool = False) -> BoardEstimate | None:
        """Fuse one frame. None until two consecutive frames with all three markers, for a
        dropped frame, and while there is no fix.

        Out-of-order and duplicate frames are dropped (counted); a stamp more than
        ``reorder_tolerance_s`` behind the newest restarts the estimator as a new session.

        ``defer_fits``: leave this frame's stage of the window and marker fits to
        :meth:`advance_fits` (the row adopts a new solution one frame later). With False the
        stage runs here.
        """
        if self.update_state(frame) is None:
            return None
        return self.complete(defer_fits)

    def update_state(self, frame: MarkerFrame) -> StateEstimate | None:
        """The EKF's part of :meth:`update`: screen and fuse one frame; the board state (what
        the warning needs), or None as :meth:`update`. A live node publishes it, then calls
        :meth:`complete` for the rest of the frame's estimate (fits, row, diagnostics) and
        :meth:`advance_fits`, so that only the EKF is on the latency path to the warning."""
        self._frame_done = None
        if self._lost_board:                          # the last frame's rejections
            self._lost_board = False
            self._restart(float(self.last_stamp), new_session=False)
        p = self.params
        stamp = float(frame.stamp_s)
        self.counts['frames'] += 1
        if not math.isfinite(stamp):
            self.counts['dropped_invalid'] += 1
            return None
        if self.last_stamp is not None:
            if stamp < self.last_stamp - p.reorder_tolerance_s:
                self._restart(stamp, new_session=True)
                self.last_stamp = None
            elif stamp == self.last_stamp or (frame.frame_number >= 0
                                              and frame.frame_number == self.last_frame):
                # (a frame number < 0 is unknown: a cloud with no visible marker has none)
                self.counts['dropped_duplicate'] += 1
                return None
            elif stamp < self.last_stamp:
                self.counts['dropped_out_of_order'] += 1
                return None
        self._fed = None                  # (a frame dropped above left the last one's valid)
        markers = self._markers(frame)
        self._markers_now = markers
        force = float(frame.force_n)
        force = force if math.isfinite(force) and abs(force) <= p.max_force_n else math.nan
        if math.isfinite(force):
            self.last_force = stamp
        complete = bool(np.isfinite(markers).all())
        if self.t0 is not None and stamp - self.t0 > p.max_session_s:
            self._restart(stamp, new_session=True)    # a stamp jumped far ahead: t = 0 moves
            self.t0 = None
        elif self.started_at is not None and stamp - self.last_fix > p.restart_gap_s \
                and complete:
            self._restart(stamp, new_session=False)   # a long gap: clean restart, same t = 0
        if self.started_at is None:
            if self.status == 'no_fix' and not complete:
                self.counts['no_fix'] += 1
            return self._start(frame, stamp, markers, force) if complete else None
        if stamp - self.last_fix > p.max_coast_s:
            # the model alone would carry the state across this gap: no fix (a gap this long
            # ending in a complete frame restarted above)
            self._lose_fix(stamp)
            self.counts['no_fix'] += 1
            return None
        t = self.clock.time(frame.frame_number, stamp)
        self.ekf.predict(t - self.last_t)
        self.last_stamp, self.last_frame, self.last_t = stamp, frame.frame_number, t
        info = self.ekf.update(markers, force, same_phase=not math.isfinite(force))
        self.counts['rejected'] += info['rejected']
        if info['markers_used']:
            self.last_fix = stamp
        coasting = info['markers_used'] == 0
        if info.get('singular'):
            self.counts['singular_updates'] += 1
            self._restart(stamp, new_session=False)   # a degenerate covariance: start over
            return None
        if not self.ekf.finite() or not self.ekf.plausible():
            # diverged (e.g. integrated across a time jump): start over from the next frames
            self.counts['implausible_states'] += 1
            self._restart(stamp, new_session=False)
            return None
        if coasting and self.ekf.position_sigma() > p.max_coast_position_sigma_m:
            self._lose_fix(stamp)
            self.counts['no_fix'] += 1
            return None
        self.counts['coasted'] += int(coasting)
        # the filter lost the board: start over at the next frame (after this one's estimate)
        self._lost_board = self.ekf.consecutive_rejections >= p.max_consecutive_rejections
        return self._state_estimate(frame, force, info, coasting)

    def _start(self, frame: MarkerFrame, stamp: float, markers: np.ndarray,
               force: float) -> BoardEstimate | None:
        """(Re)start the filter from two complete frames at most ``max_step_s`` apart: the
        second one's pose and the centre's displacement between them (the speed)."""
        p = self.params
        pending, self._pending = self._pending, (stamp, markers, frame.frame_number)
        if pending is None or not 0 < stamp - pending[0] <= p.max_step_s:
            return None
        if self.t0 is None:
            self.t0 = pending[0]                      # t = 0: the session's first frame used
            self.clock.start(pending[2], pending[0])
        t_pending = self.clock.time(pending[2], pending[0])
        t = self.clock.time(frame.frame_number, stamp)
        dt = t - t_pending
        axis = markers[1] - markers[2]
        heading = axis / max(float(np.hypot(*axis)), 1e-9)
        # u: the centre's displacement along the heading; sigma from the marker noise
        speed = float(np.dot(markers[0] - pending[1][0], heading)) / dt
        speed_sigma = 2.0 * math.sqrt(2.0) * p.marker_noise_m / dt
        self.ekf.initialise(markers[0], markers[1], markers[2], force, speed, speed_sigma)
        if not self.ekf.finite() or not self.ekf.plausible():
            self.counts['implausible_states'] += 1    # e.g. two frames giving 1e6 m/s
            self._pending = None
            return None
        self.started_at = self.last_fix = self.last_stamp = stamp
        self.last_frame, self.last_t = frame.frame_number, t
        self._pending = None
        return self._state_estimate(frame, force, {'markers_used': 3, 'rejected': 0}, False)

    def _state_estimate(self, frame: MarkerFrame, force: float, info: dict,
                        coasting: bool) -> StateEstimate:
        state, state_cov = self.ekf.board_state()
        self._frame_done = (frame, force, info, coasting, state, state_cov)
        return StateEstimate(float(frame.stamp_s), int(frame.frame_number), state, state_cov)

    # ---- output ------------------------------------------------------------------------------
    def complete(self, defer_fits: bool = True) -> BoardEstimate:
        """The whole estimate of the frame :meth:`update_state` just fused (call once, right
        after it returned a state): :meth:`feed` then :meth:`assemble`."""
        self.feed(defer_fits)
        return self.assemble()

    def feed(self, defer_fits: bool = True) -> None:
        """The part of every frame that the next frames need: the frame :meth:`update_state`
        just fused pushed into the fits and the band-passes (their stage left to
        :meth:`advance_fits` unless ``defer_fits`` is False), and ``status``. A live node
        feeds every frame and :meth:`assemble` s only the estimates it publishes."""
        if self._frame_done is None:
            raise RuntimeError('feed() needs a frame fused by update_state() first')
        frame, force, info, coasting, state, state_cov = self._frame_done
        self._frame_done = None
        self._defer_fits = defer_fits
        x, P, p = self.ekf.kf.x, self.ekf.kf.P, self.params
        stamp = float(frame.stamp_s)
        t = self.last_t
        win = self._window_step(t, x, P, force, coasting)
        nan = math.nan
        self.bandpass.step(t, x[IW] / TWO_PI, nan if coasting else x[IA1],
                           nan if coasting else x[IA2], force)

        def guess_row():   # a marker fit due: from the row the other sources give now
            ekf_row, ekf_sigma = row_from_oscillators(x[FIT_SLICE], P[FIT_SLICE, FIT_SLICE], t)
            return choose_row(ekf_row, ekf_sigma, win, None, x, P, t,
                              self.marker_fit_params).row
        mfit = self._marker_fit_step(t, x, force, guess_row)
        if self._restarted:
            status, self._restarted = 'restarted', False
        elif coasting:
            status = 'coasting'
        else:
            status = 'ok' if stamp - self.started_at >= p.fit_window_s else 'converging'
        self.status = status
        self._fed = (frame, force, info, coasting, state, state_cov, win, mfit)

    @property
    def assemblable(self) -> bool:
        """Whether :meth:`assemble` has a frame fed to assemble."""
        return self._fed is not None

    def assemble(self) -> BoardEstimate:
        """The :class:`BoardEstimate` of the frame fed last (its row, sigmas, diagnostics);
        valid until the next :meth:`update_state` that gets past the screening (a duplicate,
        out-of-order or unstamped frame, dropped, leaves it valid)."""
        if self._fed is None:
            raise RuntimeError('assemble() needs a frame fed by feed() first')
        frame, force, info, coasting, state, state_cov, win, mfit = self._fed
        ekf, p = self.ekf, self.params
        x, P = ekf.kf.x, ekf.kf.P
        stamp = float(frame.stamp_s)
        t = self.last_t
        ekf_row, ekf_sigma = row_from_oscillators(x[FIT_SLICE], P[FIT_SLICE, FIT_SLICE], t)
        sd = np.sqrt(np.maximum(P.diagonal(), 0.0))
        self.bandpass_row = self.bandpass.row(t, x[IW] / TWO_PI, ekf_row, ekf_sigma)
        fit, fit_sigma, row_source = choose_row(ekf_row, ekf_sigma, win, mfit, x, P, t,
                                                self.marker_fit_params)
        force_sigma, torque_sigma = float(sd[IF]), float(sd[IT])
        # Without F_N for a whole fit window, F_A (and with it T_A) is not observed: the same-
        # phase model leaves a F_N + b T with little to separate them (its CRB from the markers
        # alone is tens of N, benchmarks/accuracy.py 'CRB noF'), and the EKF's linearised
        # sigma then claims far more than it knows. The prior sigma is reported instead.
        force_observed = self.last_force is not None and stamp - self.last_force <= p.fit_window_s
        if not force_observed:
            fit_sigma = fit_sigma.copy()
            fit_sigma[3] = max(fit_sigma[3], UNIFORM_PHASE_SIGMA)   # phi_F: unknown too
            fit_sigma[6] = max(fit_sigma[6], p.initial_force_sigma_n)
            fit_sigma[7] = max(fit_sigma[7], p.initial_torque_sigma_nm)
            force_sigma = max(force_sigma, p.initial_force_sigma_n)
            torque_sigma = max(torque_sigma, p.initial_torque_sigma_nm)
        valid = stamp - self.started_at >= p.fit_window_s
        diagnostics = {**self.counts, 'markers_used': info['markers_used'],
                       'nis': info.get('nis', math.nan),
                       'rejected_this_frame': info['rejected'],
                       'toe_offset_x_m': float(x[IOX]), 'toe_offset_y_m': float(x[IOY]),
                       'frequency_hz': float(x[IW] / TWO_PI),
                       'frequency_rate_hz_per_s': float(x[IWD] / TWO_PI),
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
            stamp_s=stamp, frame_number=int(frame.frame_number),
            state=state, state_cov=state_cov,
            wheel_angles=np.array([x[IA1], x[IA2]]),
            wheel_rates=np.array([x[IR1], x[IR2]]),
            wheel_angle_sigma=np.array([sd[IA1], sd[IA2]]),
            force_n=float(x[IF]), force_sigma_n=force_sigma,
            force_measured=math.isfinite(force),
            torque_nm=float(x[IT]), torque_sigma_nm=torque_sigma,
            fit=fit, fit_sigma=fit_sigma, fit_valid=bool(valid), status=self.status,
            diagnostics=diagnostics, denoised=self.bandpass.output.copy())

    def _window_step(self, t: float, x: np.ndarray, P: np.ndarray, force: float,
                     coasting: bool):
        """Push this frame into the window fit; start a fit when due. Its latest solution (or
        None).

        The wheel-angle samples are the EKF's a-posteriori angles with their posterior
        variance as reference (left out while coasting: then they are predictions only); the
        force sample is the measured F_N with ``force_noise_n^2``.
        """
        nan = math.nan
        a1, a2 = (nan, nan) if coasting else (float(x[IA1]), float(x[IA2]))
        due = self.window.push(t, a1, a2, force, float(P[IA1, IA1]), float(P[IA2, IA2]),
                               self.params.force_noise_n ** 2, float(x[IW]) / TWO_PI)
        if not self._defer_fits:
            self.window.advance()              # one stage of a running fit per frame
        if due:
            self.window.start(float(x[IW]))
        return self.window.solution

    def _marker_fit_step(self, t: float, x: np.ndarray, force: float, guess_row):
        """Push this frame's raw markers into the output-error fit (:mod:`.marker_fit`);
        start a fit when due, from ``guess_row()`` (the row the other sources give now).
        Its latest solution (or None)."""
        mf = self.marker_fit
        due = mf.push(t, self._markers_now, force, (x[IX], x[IY], x[ITH], x[IU]),
                      (x[IOX], x[IOY]))
        if not self._defer_fits:
            mf.advance()
        if due:
            mf.start(guess_row())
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
