"""The rider warning: when to buzz, with hysteresis and a rate limit.

A speed wobble at 4-9 Hz has a half-period of 56-125 ms, shorter than a tactile reaction plus the
rider's ~0.1 s neural delay, so the warning must anticipate: it looks at the speed margin to
Model 2's critical wobble speed, the time to reach it at the current acceleration, and the real
part of the least stable wobble pole, not at wobble onset alone.

Levels (diagnostic_msgs/DiagnosticStatus): OK 0, WARN 1, ERROR 2 (wobble mode growing now).
A level rises at once; it falls only after the condition has stayed clear, by the hysteresis band,
for ``hold_s``. Messages go out at most ``max_rate_hz``, except that a level change goes out at once.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from skate_ros.core.params import from_mapping, load_ros_parameters, spec

OK, WARN, ERROR = 0, 1, 2
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}


@dataclass(frozen=True)
class WarningParams:
    warn_speed_margin_mps: float = field(metadata=spec('m/s', 'nonnegative'))
    lookahead_s: float = field(metadata=spec('s', 'nonnegative'))
    warn_real_part_per_s: float = field(metadata=spec('1/s'))
    hysteresis_mps: float = field(metadata=spec('m/s', 'nonnegative'))
    hysteresis_real_part_per_s: float = field(metadata=spec('1/s', 'nonnegative'))
    hold_s: float = field(metadata=spec('s', 'nonnegative'))
    max_rate_hz: float = field(metadata=spec('Hz', 'positive'))
    accel_time_constant_s: float = field(metadata=spec('s', 'positive'))
    warn_below_model1_critical: bool = field(metadata=spec('', 'any'))

    @classmethod
    def from_config(cls, path: str = 'wobble_monitor.yaml', **overrides) -> 'WarningParams':
        raw = load_ros_parameters(path)['warning']
        return from_mapping(cls, {**raw, **overrides}, f'{path}: warning')


@dataclass
class Assessment:
    """One evaluation of the warning at a mocap frame."""

    stamp_s: float
    level: int
    message: str
    speed_mps: float
    accel_mps2: float
    wobble_speed_mps: float | None
    speed_margin_mps: float | None     # wobble speed minus speed (> 0: below it, safe side)
    time_to_wobble_s: float | None     # at the current acceleration; None if not approaching
    model1_margin_mps: float | None    # speed minus Model 1's critical speed (> 0: self-stable)
    wobble_real_part_per_s: float
    wobble_freq_hz: float
    publish: bool = False

    @property
    def level_name(self) -> str:
        return LEVEL_NAMES[self.level]


class WarningPolicy:
    """Turns (speed, margins) per frame into warning levels with hysteresis and rate limiting."""

    def __init__(self, params: WarningParams):
        self.p = params
        self.level = OK
        self._clear_since: float | None = None
        self._last_publish: float | None = None
        self._last: tuple[float, float] | None = None  # (stamp, speed) for the trend
        self._accel = 0.0

    def reset(self) -> None:
        self.__init__(self.p)

    def _trend(self, stamp_s: float, speed: float) -> float:
        if self._last is not None:
            dt = stamp_s - self._last[0]
            if dt <= 0:  # time went backwards or repeated: start the trend afresh
                self._accel = 0.0
            else:
                raw = (speed - self._last[1]) / dt
                k = min(1.0, dt / self.p.accel_time_constant_s)  # first-order low-pass
                self._accel += k * (raw - self._accel)
        self._last = (stamp_s, speed)
        return self._accel

    def _raw_level(self, a: Assessment, current: int) -> tuple[int, str]:
        p = self.p
        # thresholds widen by the hysteresis band while the level is already raised
        band_u = p.hysteresis_mps if current >= WARN else 0.0
        band_re = p.hysteresis_real_part_per_s if current >= WARN else 0.0
        if a.wobble_real_part_per_s > 0.0:
            return ERROR, f'speed wobble growing ({a.wobble_freq_hz:.1f} Hz)'
        if a.speed_margin_mps is not None and a.speed_margin_mps < p.warn_speed_margin_mps + band_u:
            return WARN, f'near wobble speed ({a.speed_margin_mps:+.2f} m/s)'
        if a.time_to_wobble_s is not None and a.time_to_wobble_s < p.lookahead_s:
            return WARN, f'wobble speed in {a.time_to_wobble_s:.1f} s'
        if a.wobble_real_part_per_s > p.warn_real_part_per_s - band_re:
            return WARN, f'wobble lightly damped ({a.wobble_real_part_per_s:.2f} 1/s)'
        if (p.warn_below_model1_critical and a.model1_margin_mps is not None
                and a.model1_margin_mps < band_u):
            return WARN, 'below self-stable speed'
        return OK, 'ok'

    def assess(self, stamp_s: float, speed_mps: float, wobble_speed_mps: float | None,
               model1_critical_mps: float | None, wobble_real_part_per_s: float,
               wobble_freq_hz: float) -> Assessment:
        """Evaluate one frame. ``publish`` says whether it should go out now."""
        speed = abs(speed_mps)
        accel = self._trend(stamp_s, speed)
        margin = None if wobble_speed_mps is None else wobble_speed_mps - speed
        ttw = margin / accel if margin is not None and margin > 0 and accel > 0 else None
        a = Assessment(stamp_s, OK, 'ok', speed, accel, wobble_speed_mps, margin, ttw,
                       None if model1_critical_mps is None else speed - model1_critical_mps,
                       wobble_real_part_per_s, wobble_freq_hz)
        raw, message = self._raw_level(a, self.level)
        previous = self.level
        if raw >= self.level:
            self.level, self._clear_since = raw, None
        else:  # stepping down waits for the condition to stay clear for hold_s
            if self._clear_since is None or stamp_s < self._clear_since:
                self._clear_since = stamp_s
            if stamp_s - self._clear_since >= self.p.hold_s:
                self.level, self._clear_since = raw, None
        a.level = self.level
        a.message = message if self.level == raw else f'{LEVEL_NAMES[self.level]} held: {message}'
        due = (self._last_publish is None or stamp_s < self._last_publish
               or stamp_s - self._last_publish >= 1.0 / self.p.max_rate_hz)
        a.publish = due or self.level != previous
        if a.publish:
            self._last_publish = stamp_s
        for name in ('accel_mps2', 'wobble_real_part_per_s', 'wobble_freq_hz'):
            if not math.isfinite(getattr(a, name)):
                setattr(a, name, 0.0)  # never a NaN on the wire
        return a
