"""The rider warning: when to buzz, with hysteresis, a hold, a rate limit and a stale state.

A speed wobble at 4-9 Hz has a half-period of 56-125 ms, shorter than a tactile reaction plus the
rider's ~0.1 s neural delay, so the warning must anticipate: it looks at the speed margin to
Model 2's critical wobble speed, the time to reach it at the current acceleration, and the real
part of the tracked wobble mode (docs/WOBBLE.md), not at wobble onset alone. A real pole is never
a wobble: below Model 2's self-stable speed the board and rider diverge slowly without
oscillating, which every rider balances when starting off; that is a state of its own
(``below self-stable speed``), reported, and a WARN only if ``warn_below_self_stable_speed``.

Levels (diagnostic_msgs/DiagnosticStatus): OK 0, WARN 1, ERROR 2 (wobble mode growing now),
STALE 3 (no frame for ``stale_after_s``: the warning knows nothing). A level rises at once; it
falls only after the condition has stayed clear, by the hysteresis band, for ``hold_s``. Messages
go out at most ``max_rate_hz``, except that a level change goes out at once.

The rules, in order (the first that holds decides; docs/WEARABLE.md):

==============================  ========  =====================================================
state                           level     when
==============================  ========  =====================================================
``wobble growing``              ERROR     the wobble mode's real part > 0
``near wobble speed``           WARN      wobble speed - speed < ``warn_speed_margin_mps``
``wobble speed ahead``          WARN      at the smoothed acceleration, the wobble speed is
                                          reached within ``lookahead_s``
``wobble lightly damped``       WARN      the wobble mode's real part > ``warn_real_part_per_s``
``below self-stable speed``     OK/WARN   speed < Model 2's self-stable speed (WARN only if
                                          ``warn_below_self_stable_speed``)
``ok``                          OK        none of these
``stale``                       STALE     no frame received for ``stale_after_s``
==============================  ========  =====================================================

While a level is raised, the margin threshold widens by ``hysteresis_mps`` and the real-part
threshold by ``hysteresis_real_part_per_s``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from skate_ros.core.params import from_mapping, load_ros_parameters, spec
from skate_ros.core.wobble.wobble_table import Margins

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}

GROWING = 'wobble growing'
NEAR = 'near wobble speed'
AHEAD = 'wobble speed ahead'
LIGHTLY_DAMPED = 'wobble lightly damped'
BELOW_SELF_STABLE = 'below self-stable speed'
CLEAR = 'ok'
STALE_STATE = 'stale'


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
    stale_after_s: float = field(metadata=spec('s', 'positive'))
    warn_below_self_stable_speed: bool = field(metadata=spec('', 'any'))

    @classmethod
    def from_config(cls, path: str = 'wobble_monitor.yaml', **overrides) -> 'WarningParams':
        raw = load_ros_parameters(path)['warning']
        return from_mapping(cls, {**raw, **overrides}, f'{path}: warning')


@dataclass
class Assessment:
    """One evaluation of the warning: at a mocap frame, or a stale check between frames."""

    stamp_s: float
    level: int
    state: str
    message: str
    speed_mps: float | None
    accel_mps2: float | None
    wobble_speed_mps: float | None
    speed_margin_mps: float | None     # wobble speed minus speed (> 0: below it, safe side)
    time_to_wobble_s: float | None     # at the current acceleration; None if not approaching
    model1_margin_mps: float | None    # speed minus Model 1's critical speed (> 0: above it)
    self_stable_speed_mps: float | None
    divergence_rate_per_s: float | None   # Model 2's unstable real pole, None if none
    wobble_real_part_per_s: float | None  # None: no wobble mode at this speed
    wobble_freq_hz: float | None
    publish: bool = False

    @property
    def level_name(self) -> str:
        return LEVEL_NAMES[self.level]

    def values(self) -> dict:
        """The values a warning message carries (docs/WEARABLE.md), None where undefined."""
        return {'level': self.level_name, 'state': self.state, 'speed_mps': self.speed_mps,
                'accel_mps2': self.accel_mps2, 'wobble_speed_mps': self.wobble_speed_mps,
                'speed_margin_mps': self.speed_margin_mps,
                'time_to_wobble_s': self.time_to_wobble_s,
                'wobble_real_part_per_s': self.wobble_real_part_per_s,
                'wobble_freq_hz': self.wobble_freq_hz,
                'model1_speed_margin_mps': self.model1_margin_mps,
                'self_stable_speed_mps': self.self_stable_speed_mps,
                'divergence_rate_per_s': self.divergence_rate_per_s}


def _finite_or_none(x: float | None) -> float | None:
    return x if x is not None and math.isfinite(x) else None


class WarningPolicy:
    """Turns (speed, margins) per frame into warning levels with hysteresis and rate limiting.

    ``assess`` takes each frame; ``check_stale(now_s)`` is called between frames (a timer) and
    returns a STALE assessment to publish while frames have stopped. Times are seconds on one
    clock: a frame's ``received_s`` (its stamp when not given) and ``now_s`` must share it.
    """

    def __init__(self, params: WarningParams):
        self.p = params
        self.level = OK
        self._clear_since: float | None = None
        self._last_publish: float | None = None
        self._last: tuple[float, float] | None = None  # (stamp, speed) for the trend
        self._accel = 0.0
        self._last_received: float | None = None
        self._last_stamp: float | None = None
        self._stale_published: float | None = None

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

    def _raw_level(self, a: Assessment, current: int) -> tuple[int, str, str]:
        p = self.p
        raised = current in (WARN, ERROR)
        # thresholds widen by the hysteresis band while the level is already raised
        band_u = p.hysteresis_mps if raised else 0.0
        band_re = p.hysteresis_real_part_per_s if raised else 0.0
        real = a.wobble_real_part_per_s
        if real is not None and real > 0.0:
            return ERROR, GROWING, f'speed wobble growing ({a.wobble_freq_hz:.1f} Hz)'
        if a.speed_margin_mps is not None and a.speed_margin_mps < p.warn_speed_margin_mps + band_u:
            return WARN, NEAR, f'near wobble speed ({a.speed_margin_mps:+.2f} m/s)'
        if a.time_to_wobble_s is not None and a.time_to_wobble_s < p.lookahead_s:
            return WARN, AHEAD, f'wobble speed in {a.time_to_wobble_s:.1f} s'
        if real is not None and real > p.warn_real_part_per_s - band_re:
            return WARN, LIGHTLY_DAMPED, f'wobble lightly damped ({real:.2f} 1/s)'
        if a.self_stable_speed_mps is not None and a.speed_mps < a.self_stable_speed_mps:
            level = WARN if p.warn_below_self_stable_speed else OK
            return level, BELOW_SELF_STABLE, (f'below self-stable speed '
                                              f'({a.self_stable_speed_mps:.2f} m/s)')
        return OK, CLEAR, 'ok'

    def _due(self, stamp_s: float) -> bool:
        return (self._last_publish is None or stamp_s < self._last_publish
                or stamp_s - self._last_publish >= 1.0 / self.p.max_rate_hz)

    def assess(self, stamp_s: float, margins: Margins,
               received_s: float | None = None) -> Assessment:
        """Evaluate one frame at ``margins.speed_mps``. ``publish`` says whether it should go
        out now. ``received_s``: when the frame arrived (for the stale check; default its
        stamp)."""
        self._last_received = stamp_s if received_s is None else received_s
        if self._last_stamp is not None and stamp_s < self._last_stamp:
            self._clear_since = None   # time went back: the hold starts over, never carries
        self._last_stamp = stamp_s
        m = margins
        speed = abs(m.speed_mps)
        accel = self._trend(stamp_s, speed)
        margin = m.model2_speed_margin_mps
        ttw = margin / accel if margin is not None and margin > 0 and accel > 0 else None
        a = Assessment(stamp_s, OK, CLEAR, 'ok', speed, accel, m.model2_critical_speed_mps,
                       margin, ttw, m.model1_speed_margin_mps, m.self_stable_speed_mps,
                       m.divergence_rate_per_s, m.wobble_real_part_per_s, m.wobble_freq_hz)
        previous = self.level
        if previous == STALE:
            self.level, self._clear_since = OK, None   # fresh frames: judged afresh
        raw, state, message = self._raw_level(a, self.level)
        if raw >= self.level:
            self.level, self._clear_since = raw, None
        else:  # stepping down waits for the condition to stay clear for hold_s
            if self._clear_since is None:
                self._clear_since = stamp_s
            if stamp_s - self._clear_since >= self.p.hold_s:
                self.level, self._clear_since = raw, None
        a.level, a.state = self.level, state
        a.message = message if self.level == raw else f'{LEVEL_NAMES[self.level]} held: {message}'
        a.publish = self._due(stamp_s) or self.level != previous
        if a.publish:
            self._last_publish = stamp_s
        for name in ('accel_mps2', 'wobble_real_part_per_s', 'wobble_freq_hz',
                     'divergence_rate_per_s'):
            setattr(a, name, _finite_or_none(getattr(a, name)))   # never a NaN on the wire
        return a

    def check_stale(self, now_s: float) -> Assessment | None:
        """A STALE assessment to publish at ``now_s`` if no frame has arrived for
        ``stale_after_s`` (rate-limited to ``max_rate_hz``); None otherwise. Before the first
        frame there is nothing to go stale."""
        if self._last_received is None:
            return None
        silent = now_s - self._last_received
        if not silent > self.p.stale_after_s:
            return None
        changed = self.level != STALE
        if not changed and self._stale_published is not None \
                and 0.0 <= now_s - self._stale_published < 1.0 / self.p.max_rate_hz:
            return None
        self.level, self._clear_since = STALE, None
        self._stale_published = now_s
        return Assessment(self._last_stamp, STALE, STALE_STATE,
                          f'stale: no odometry for {silent:.2f} s (estimator or mocap stopped)',
                          None, None, None, None, None, None, None, None, None, None,
                          publish=True)
