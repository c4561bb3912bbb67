"""Mapping a capture system's clock onto the ROS clock.

A mocap frame is stamped on the server's clock (camera mid-exposure); the ROS graph runs on the
host's clock. The offset between them is ``receive_time - reference_time - latency`` where the
reference is the server's transmit stamp when it sends one (NatNet 3+ does: the latency is then
the network's alone) or the mid-exposure stamp itself. The latency is never negative and usually
near its minimum, so a running minimum over a window tracks the offset while ignoring network and
scheduling jitter (the usual NTP-style lower envelope). A jump larger
than ``reset_jump_s`` (server restarted, a looped file) resets the estimate.

The applied offset moves towards that minimum by at most ``max_slew`` times the source time
since the previous frame, either way (NTP's slewing rather than stepping). Falling: a first
frame received late (a busy host at start-up, measured above 0.5 ms under load) would
otherwise make the next stamp jump back by the improvement, and a stamp earlier than its
predecessor is a dropped frame downstream. Rising: a sample earlier than all that follow (a
sender that stalled after its first frame, then served everything late) holds the minimum for
a window and, as it ages out, would make one stamp jump by the whole difference. Stamps
therefore advance by ``(1 -+ max_slew)`` of the source interval; a jump beyond
``reset_jump_s`` resets instead.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from skate_ros.core.errors import ParameterError
from skate_ros.core.params import from_mapping, spec


@dataclass(frozen=True)
class ClockParams:
    window: int = field(metadata=spec('frames', 'int>0', 'running-minimum window'))
    reset_jump_s: float = field(metadata=spec('s', 'positive', 'offset jump that resets'))
    max_slew: float = field(metadata=spec('', 'positive', 'offset fall per source second'))

    @classmethod
    def from_mapping(cls, mapping, where: str = 'clock') -> 'ClockParams':
        return from_mapping(cls, mapping, where)


class ClockMapper:
    """Source-clock stamps -> host-clock stamps via a running-minimum offset estimate."""

    def __init__(self, params: ClockParams):
        self.params = params
        self._offsets: deque[float] = deque(maxlen=params.window)
        self.resets = 0
        self._applied: float | None = None       # the offset applied to the last stamp
        self._last_source: float | None = None
        if not 0.0 < params.max_slew < 1.0:
            raise ParameterError(f'clock.max_slew must be in (0, 1), got {params.max_slew}')

    @property
    def offset_s(self) -> float | None:
        return min(self._offsets) if self._offsets else None

    def map(self, source_s: float, receive_s: float, reference_s: float = float('nan')) -> float:
        """Host-clock time of the source instant ``source_s``, seen arriving at ``receive_s``.

        ``reference_s``: the source-clock time the frame was sent, if known (NaN otherwise).
        """
        sample = receive_s - (reference_s if reference_s == reference_s else source_s)
        current = self.offset_s
        if current is not None and abs(sample - current) > self.params.reset_jump_s:
            self._offsets.clear()
            self._applied = None
            self.resets += 1
        self._offsets.append(sample)
        target = self.offset_s
        if self._applied is None:
            self._applied = target
        else:   # towards the minimum by at most max_slew of the source interval, either way
            step = self.params.max_slew * max(source_s - self._last_source, 0.0)
            self._applied = min(max(target, self._applied - step), self._applied + step)
        self._last_source = source_s
        return source_s + self._applied



class SessionClock:
    """A session's own time axis: frame ``k``'s time is ``(n_k - n_0) T``, its frame number
    since the session's first frame times the source's period, on the source's clock.

    The stamps are the source's (camera) times plus the offset :class:`ClockMapper` applied
    to each, and that offset is not constant: frame 0 carries its own latency, later frames
    the least latency seen in the mapper's window, and that least latency wanders with the
    host's load (on one 10 s ``skate-ros demo`` bag, relative to frame 0: -1.31 ms at frame
    60, -1.55 ms at frame 600, -1.21 ms at frame 1200). On the stamps' axis that wander is a
    stretch of time: over a 2 s fit window, 0.2 ms of it biases the fitted frequency by
    1e-4, and the phase carried back to t = 0 from 10 s by 2 pi f 10 s 1e-4 = 1.1 deg at
    3.1 Hz (8 sigma of the demo's phases). The frame numbers carry no such wander.

    ``T`` is the stamp interval per frame number across ``SPAN`` frames, averaged over the
    session's spans near their median. The mapper's offset is constant between its steps, so
    most spans see the source's period exactly; a span across a step is an outlier (the mean
    over long spans would take the wander in). Until ``MIN_SAMPLES`` spans have been seen,
    and for frames without a number (negative), the time is the stamp minus the first
    frame's, less the last offset measured (so that time stays continuous). So it is too for
    a frame whose number disagrees with its stamp by more than ``tolerance_s`` (a counter
    that restarted, a source that does not count frames), and a frame numbered at or behind
    the last one is put half a period after it: time always advances. Both are counted in
    :attr:`mismatches`.
    Period samples are kept at a spacing that doubles whenever ``SAMPLES`` are kept, so the
    cost stays bounded over an hour-long session.
    """

    SPAN = 16       # frames per period sample: a stamp near 1.7e9 s resolves 0.24 us, 15 ns
                    # per frame over 16; few spans straddle a step of the mapper (s between)
    SAMPLES = 512   # period samples kept (decimated by 2 each time it fills)
    MIN_SAMPLES = 8 # before this many, the stamps time the frames (a median of 8 ignores 3
                    # outliers: frame 0's own latency is in the first 16 spans)
    CENTRAL_MADS = 4.0   # samples this many median deviations from the median are outliers

    def __init__(self, tolerance_s: float):
        if not tolerance_s > 0:
            raise ParameterError(f'frame clock tolerance must be positive, got {tolerance_s}')
        self.tolerance_s = float(tolerance_s)
        self.mismatches = 0
        self.start(-1, float('nan'))

    def start(self, frame_number: int, stamp_s: float) -> None:
        """A new session whose first frame (time 0) is ``frame_number`` at ``stamp_s``."""
        self._n0, self._s0 = int(frame_number), float(stamp_s)
        self._periods: list[float] = []
        self._spacing = 1          # keep every this-many-th period sample
        self._seen = 0             # period samples seen
        self._ring: deque[tuple[int, float]] = deque(maxlen=4 * self.SPAN)
        self.period_s = math.nan
        self.offset_s = 0.0        # the last frame's stamp - first stamp - its time
        self._last_t = -math.inf   # the last time returned, and its frame's stamp - first
        self._last_since = 0.0

    def time(self, frame_number: int, stamp_s: float) -> float:
        """Frame ``frame_number``'s time since the first frame (s), on the source's clock."""
        since_stamp = float(stamp_s) - self._s0          # a difference: exact in float
        n = int(frame_number) - self._n0
        if self._n0 < 0 or int(frame_number) < 0:
            return self._stamp_time(since_stamp)
        if n < 0:
            self.mismatches += 1
            return self._stamp_time(since_stamp)
        self._add_period_sample(n, since_stamp)
        if self.period_s != self.period_s:
            return self._stamp_time(since_stamp)
        t = n * self.period_s
        if abs(since_stamp - t) > self.tolerance_s:
            self.mismatches += 1
            return self._stamp_time(since_stamp)
        if t <= self._last_t:
            # a number at or just behind the last one's on a stamp that advanced (numbered
            # out of order): half a period on, so that the frames after it keep their times
            self.mismatches += 1
            self._last_t += 0.5 * min(self.period_s, since_stamp - self._last_since)
            self._last_since = since_stamp
            return self._last_t
        self.offset_s = since_stamp - t
        self._last_t, self._last_since = t, since_stamp
        return t

    def _stamp_time(self, since_stamp: float) -> float:
        self._last_t, self._last_since = since_stamp - self.offset_s, since_stamp
        return self._last_t

    def _add_period_sample(self, n: int, s: float) -> None:
        ring = self._ring
        if ring and n <= ring[-1][0]:
            if n == ring[-1][0]:
                return                            # the same frame again
            ring.clear()                          # numbers went back: spans start again
        while len(ring) > 1 and n - ring[1][0] >= self.SPAN:
            ring.popleft()                        # keep the latest frame at least SPAN back
        if ring and n - ring[0][0] >= self.SPAN:
            self._seen += 1
            if self._seen % self._spacing == 0:
                self._periods.append((s - ring[0][1]) / (n - ring[0][0]))
                if len(self._periods) > self.SAMPLES:
                    self._spacing *= 2
                    self._periods = self._periods[1::2]
            if len(self._periods) >= self.MIN_SAMPLES and (
                    len(self._periods) < 64 or self._seen % self.SPAN == 0):
                self.period_s = self._central_mean()
        ring.append((n, s))

    def _central_mean(self) -> float:
        """The mean of the period samples near their median: the median sets aside the spans
        across a step of the mapping, the mean of the rest averages the stamps' rounding (a
        median alone sits on their 2.4e-7 s / SPAN grid: 1e-6 of the period, 9 us by frame
        1200)."""
        x = np.asarray(self._periods)
        mid = float(np.median(x))
        spread = self.CENTRAL_MADS * float(np.median(np.abs(x - mid))) + 1e-12
        return float(x[np.abs(x - mid) <= spread].mean())
