"""The online estimator's configuration: ``config/estimator.yaml`` section ``online``."""
from __future__ import annotations

from dataclasses import dataclass, field

from skate_ros.core.errors import ParameterError
from skate_ros.core.params import spec


@dataclass(frozen=True)
class OnlineParams:
    """``config/estimator.yaml`` section ``online`` (see the comments there)."""

    marker_roles: tuple = field(metadata=spec('', 'list'))
    marker_noise_m: float = field(metadata=spec('m', 'positive'))
    force_noise_n: float = field(metadata=spec('N', 'positive'))
    toe_marker_offset_m: tuple = field(metadata=spec('m', 'list:finite'))
    toe_marker_offset_sigma_m: float = field(metadata=spec('m', 'nonnegative'))
    initial_speed_sigma_mps: float = field(metadata=spec('m/s', 'positive'))
    initial_frequency_hz: float = field(metadata=spec('Hz', 'positive'))
    initial_frequency_sigma_hz: float = field(metadata=spec('Hz', 'positive'))
    initial_frequency_rate_sigma_hz_per_s: float = field(metadata=spec('Hz/s', 'positive'))
    initial_wheel_angle_sigma_rad: float = field(metadata=spec('rad', 'positive'))
    initial_force_sigma_n: float = field(metadata=spec('N', 'positive'))
    initial_torque_sigma_nm: float = field(metadata=spec('N m', 'positive'))
    q_position_m: float = field(metadata=spec('m/sqrt(s)', 'nonnegative'))
    q_heading_rad: float = field(metadata=spec('rad/sqrt(s)', 'nonnegative'))
    q_speed_mps: float = field(metadata=spec('m/s/sqrt(s)', 'nonnegative'))
    q_wheel_angle_rad: float = field(metadata=spec('rad/sqrt(s)', 'nonnegative'))
    q_force_n: float = field(metadata=spec('N/sqrt(s)', 'nonnegative'))
    q_torque_nm: float = field(metadata=spec('N m/sqrt(s)', 'nonnegative'))
    q_frequency_hz: float = field(metadata=spec('Hz/sqrt(s)', 'nonnegative'))
    q_frequency_rate_hz_per_s: float = field(metadata=spec('Hz/s/sqrt(s)', 'nonnegative'))
    frequency_min_hz: float = field(metadata=spec('Hz', 'positive'))
    frequency_max_hz: float = field(metadata=spec('Hz', 'positive'))
    frequency_rate_max_hz_per_s: float = field(metadata=spec('Hz/s', 'positive'))
    nis_time_constant_s: float = field(metadata=spec('s', 'positive'))
    nis_threshold: float = field(metadata=spec('', 'positive'))
    nis_max_q_scale: float = field(metadata=spec('', 'positive'))
    same_phase_sigma: float = field(metadata=spec('', 'positive'))
    gate_chi2_marker: float = field(metadata=spec('', 'positive'))
    gate_chi2_force: float = field(metadata=spec('', 'positive'))
    max_consecutive_rejections: int = field(metadata=spec('', 'int>0'))
    max_plausible_speed_mps: float = field(metadata=spec('m/s', 'positive'))
    restart_gap_s: float = field(metadata=spec('s', 'positive'))
    reorder_tolerance_s: float = field(metadata=spec('s', 'nonnegative'))
    frame_clock_tolerance_s: float = field(metadata=spec('s', 'positive'))
    max_step_s: float = field(metadata=spec('s', 'positive'))
    fit_window_s: float = field(metadata=spec('s', 'positive'))
    max_coast_s: float = field(metadata=spec('s', 'positive'))
    max_coast_position_sigma_m: float = field(metadata=spec('m', 'positive'))
    max_coordinate_m: float = field(metadata=spec('m', 'positive'))
    max_force_n: float = field(metadata=spec('N', 'positive'))
    max_session_s: float = field(metadata=spec('s', 'positive'))

    def validate(self, where: str) -> None:
        if len(self.marker_roles) != 3 or not all(isinstance(r, str) for r in self.marker_roles):
            raise ParameterError(f'{where}: marker_roles must be 3 labels [board, front, rear], '
                                 f'got {list(self.marker_roles)}')
        if len(self.toe_marker_offset_m) != 2:
            raise ParameterError(f'{where}: toe_marker_offset_m must be [x, y]')
        if not self.frequency_min_hz < self.initial_frequency_hz < self.frequency_max_hz:
            raise ParameterError(f'{where}: initial_frequency_hz must lie inside '
                                 f'(frequency_min_hz, frequency_max_hz)')
        if self.nis_max_q_scale < 1.0:
            raise ParameterError(f'{where}: nis_max_q_scale must be >= 1, got '
                                 f'{self.nis_max_q_scale}')
