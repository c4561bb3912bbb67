"""Reading the board state and the wheel angles off the three markers (batch, whole session).

With no lateral slip, the point above caster joint ``i`` moves along wheel ``i``'s rolling
direction, so ``alpha_i`` is the direction of that point's velocity in the board frame. The board
heading is the direction from the rear to the front toe marker: a common toe-marker offset moves
both markers alike, so the heading is unaffected; the joints themselves are the toe markers minus
the (rotated) offset. All of this is singular at rest: where the joint speed is below
``min_speed_mps`` the angle is NaN (unknown), never a guess.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from skate_ros.core.errors import DataError
from skate_ros.core.interfaces import Session
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

OBSERVE_CONFIG = 'observe.yaml'


@dataclass(frozen=True)
class ObserveParams:
    derivative_window_s: float = field(metadata=spec('s', 'positive'))
    derivative_order: int = field(metadata=spec('', 'int>0'))
    min_speed_mps: float = field(metadata=spec('m/s', 'nonnegative'))

    @classmethod
    def from_config(cls, path: str = OBSERVE_CONFIG, **overrides) -> 'ObserveParams':
        return from_mapping(cls, {**load_ros_parameters(path), **overrides}, path)


@dataclass
class Observation:
    """Per-frame quantities read off the markers (NaN where unknown).

    Attributes:
        t: (N,) s. x, y: centre position, m. theta: heading, rad (unwrapped).
        u, v: centre velocity in the board frame, m/s. omega: yaw rate, rad/s.
        alpha1, alpha2: wheel rolling directions, rad. force: F_N channel, N.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    u: np.ndarray
    v: np.ndarray
    omega: np.ndarray
    alpha1: np.ndarray
    alpha2: np.ndarray
    force: np.ndarray


def _segments(valid: np.ndarray):
    """(start, stop) index pairs of the runs of True in ``valid``."""
    edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
    return zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1))


def derivative(values: np.ndarray, dt: float, params: ObserveParams) -> np.ndarray:
    """Savitzky-Golay derivative along axis 0, run separately on each gap-free segment.

    Segments shorter than the window get NaN (too short to differentiate reliably).
    """
    values = np.asarray(values, dtype=float)
    out = np.full(values.shape, np.nan)
    window = max(params.derivative_order + 2, int(round(params.derivative_window_s / dt)) | 1)
    valid = np.all(np.isfinite(values.reshape(len(values), -1)), axis=1)
    for start, stop in _segments(valid):
        if stop - start >= window:
            out[start:stop] = savgol_filter(values[start:stop], window, params.derivative_order,
                                            deriv=1, delta=dt, axis=0)
    return out


def resample_to_grid(session: Session) -> Session:
    """Put dropped frames back as NaN rows so the frame grid is uniform (frame_number based)."""
    n0 = int(session.frame_numbers[0])
    span = int(session.frame_numbers[-1]) - n0 + 1
    if span == len(session):
        return session
    idx = session.frame_numbers - n0
    if np.any(np.diff(idx) <= 0):
        raise DataError('frame numbers are not strictly increasing: sort or de-duplicate first')
    markers = np.full((span, len(session.labels), 3), np.nan)
    force = np.full(span, np.nan)
    markers[idx], force[idx] = session.markers, session.force_n
    return Session(session.rate_hz, session.labels, n0 / session.rate_hz * 0
                   + np.arange(span) / session.rate_hz + session.t[0], np.arange(span) + n0,
                   markers, force, session.force_label, dict(session.meta))


def observe(session: Session, half_wheelbase_m: float, toe_offset_m=(0.0, 0.0),
            params: ObserveParams | None = None, roles=('board', 'front', 'rear')) -> Observation:
    """Board state and wheel angles from a session's markers.

    Args:
        session: the recorded markers (world frame, m). Dropped frames are restored as gaps.
        half_wheelbase_m: d, to place the joints relative to the centre (unused for heading).
        toe_offset_m: the toe markers' offset from their joints, board frame (x, y), m.
        params: derivative window and low-speed threshold.
        roles: the labels of the centre, front-toe and rear-toe markers in ``session``.

    Raises:
        DataError: a role is missing from the session, or fewer valid frames than one window.
    """
    params = params or ObserveParams.from_config()
    missing = [r for r in roles if r not in session.labels]
    if missing:
        raise DataError(f'session has no marker(s) {missing} (labels: {list(session.labels)})')
    session = resample_to_grid(session)
    dt = 1.0 / session.rate_hz
    centre = session.marker(roles[0])[:, :2]
    front, rear = session.marker(roles[1])[:, :2], session.marker(roles[2])[:, :2]
    axis = front - rear
    theta = np.arctan2(axis[:, 1], axis[:, 0])
    ok = np.isfinite(theta)
    if ok.sum() < 2:
        raise DataError('fewer than two frames with both toe markers visible')
    theta[ok] = np.unwrap(theta[ok])
    c, s = np.cos(theta), np.sin(theta)

    def to_board(vec):
        return vec[:, 0] * c + vec[:, 1] * s, -vec[:, 0] * s + vec[:, 1] * c

    ox, oy = toe_offset_m
    shift = np.stack([c * ox - s * oy, s * ox + c * oy], axis=-1)
    angles = []
    for toe in (front, rear):
        vel = derivative(toe - shift, dt, params)
        bx, by = to_board(vel)
        speed = np.hypot(bx, by)
        direction = np.sign(bx)  # a wheel rolling backwards still points along +-x
        alpha = np.arctan2(by * direction, np.abs(bx))
        alpha[~(speed >= params.min_speed_mps)] = np.nan
        angles.append(alpha)
    u, v = to_board(derivative(centre, dt, params))
    omega = derivative(theta, dt, params)
    return Observation(t=session.t, x=centre[:, 0], y=centre[:, 1], theta=theta, u=u, v=v,
                       omega=omega, alpha1=angles[0], alpha2=angles[1], force=session.force_n)
