"""Shared records passed between layers. Imports nothing from skate_ros.

Conventions (see docs/MODEL.md): SI units, REP-103 frames (world ``x`` = goal direction,
``z`` up), radians inside. A missing value (occluded marker, missing force sample) is NaN in
arrays, never zero.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np


@dataclass
class MarkerFrame:
    """One motion-capture frame, already in the world frame (Z-up, metres).

    Attributes:
        frame_number: the capture system's own frame counter (gaps mean dropped frames).
        stamp_s: camera mid-exposure time on the session clock, s.
        labels: marker names, in the order of ``positions`` rows.
        positions: (K, 3) float array, m; a row of NaN is an occluded marker.
        force_n: lateral force channel F_N at this frame, N (NaN if absent).
        transmit_s: when the frame left the capture system, on the same clock as ``stamp_s``
            (NatNet's transmit stamp), s; NaN if the source does not say.
    """

    frame_number: int
    stamp_s: float
    labels: tuple[str, ...]
    positions: np.ndarray
    force_n: float = float('nan')
    transmit_s: float = float('nan')

    def marker(self, label: str) -> np.ndarray:
        """Position (3,) of ``label``; NaNs if occluded. Raises KeyError if unknown."""
        return self.positions[self.labels.index(label)]


@dataclass
class Session:
    """A recorded or simulated session: N frames of K markers and the force channel.

    Attributes:
        rate_hz: nominal capture rate.
        labels: marker names (K,).
        t: (N,) frame times, s, from the session's first frame.
        frame_numbers: (N,) int capture frame counters.
        markers: (N, K, 3) positions in the world frame, m; NaN where occluded.
        force_n: (N,) lateral force F_N, N; NaN where missing (all NaN if not recorded).
        force_label: name of the force channel.
        meta: free-form provenance (source file, trial, units converted from...).
    """

    rate_hz: float
    labels: tuple[str, ...]
    t: np.ndarray
    frame_numbers: np.ndarray
    markers: np.ndarray
    force_n: np.ndarray
    force_label: str = 'FN'
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.frame_numbers = np.asarray(self.frame_numbers, dtype=np.int64)
        self.markers = np.asarray(self.markers, dtype=float)
        self.force_n = np.asarray(self.force_n, dtype=float)
        self.labels = tuple(self.labels)
        n = self.t.shape[0]
        if self.markers.shape != (n, len(self.labels), 3):
            raise ValueError(f'markers shape {self.markers.shape} != ({n}, {len(self.labels)}, 3)')
        if self.frame_numbers.shape != (n,) or self.force_n.shape != (n,):
            raise ValueError('frame_numbers and force_n must have one entry per frame')

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def marker(self, label: str) -> np.ndarray:
        """(N, 3) trajectory of ``label``."""
        return self.markers[:, self.labels.index(label), :]

    def frames(self):
        """Iterate the session as :class:`MarkerFrame` records."""
        for i in range(len(self)):
            yield MarkerFrame(int(self.frame_numbers[i]), float(self.t[i]), self.labels,
                              self.markers[i], float(self.force_n[i]))

    @property
    def has_force(self) -> bool:
        return bool(np.isfinite(self.force_n).any())


# Order of the sinusoid-fit parameters (Ito's Table 1) wherever they travel as a vector.
SINE_FIT_KEYS = ('f_hz', 'phi1_rad', 'phi2_rad', 'phiF_rad', 'A1_rad', 'A2_rad', 'FA_N', 'TA_Nm')


class StateEstimate(NamedTuple):
    """The board state after one mocap frame: the part of a :class:`BoardEstimate` the rider
    warning needs (``stamp_s``, ``frame_number``, ``state``, ``state_cov`` as there)."""

    stamp_s: float
    frame_number: int
    state: np.ndarray
    state_cov: np.ndarray


@dataclass
class BoardEstimate:
    """What the online estimator knows after one mocap frame. Every float is finite.

    Attributes:
        stamp_s: stamp of the mocap frame behind this estimate (session/ROS clock), s.
        frame_number: that frame's number.
        state: (6,) ``[x, y, theta, u, v, omega]`` (m, m, rad, m/s, m/s, rad/s), world pose and
            board-frame velocity.
        state_cov: (6, 6) covariance of ``state``.
        wheel_angles: (2,) ``alpha_1, alpha_2``, rad; ``wheel_rates`` (2,) rad/s;
            ``wheel_angle_sigma`` (2,) 1-sigma, rad.
        force_n, force_sigma_n: lateral force F_N estimate and 1-sigma, N.
        force_measured: False when the force channel is missing and F_N is inferred.
        torque_nm, torque_sigma_nm: the unmeasured yaw moment T and its 1-sigma, N m.
        fit: (8,) sinusoid-fit parameters in the order of SINE_FIT_KEYS (SI: Hz, rad, N, N m);
            ``fit_sigma`` (8,) their 1-sigma. ``fit_valid`` False until the window is full.
        status: 'ok' | 'converging' | 'coasting' (no usable markers) | 'restarted'.
        diagnostics: extra key values for /diagnostics (innovation gating counts etc.).
        denoised: (3,) alpha_1 (rad), alpha_2 (rad), F_N (N) band-passed around the tracked
            frequency (core/estimation/tracking_bandpass.py); NaN until the filters have data.
    """

    stamp_s: float
    frame_number: int
    state: np.ndarray
    state_cov: np.ndarray
    wheel_angles: np.ndarray
    wheel_rates: np.ndarray
    wheel_angle_sigma: np.ndarray
    force_n: float
    force_sigma_n: float
    force_measured: bool
    torque_nm: float
    torque_sigma_nm: float
    fit: np.ndarray
    fit_sigma: np.ndarray
    fit_valid: bool
    status: str
    diagnostics: dict[str, Any] = field(default_factory=dict)
    denoised: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
