"""Mapping a capture system's clock onto the ROS clock.

A mocap frame is stamped on the server's clock (camera mid-exposure); the ROS graph runs on the
host's clock. The offset between them is ``receive_time - reference_time - latency`` where the
reference is the server's transmit stamp when it sends one (NatNet 3+ does: the latency is then
the network's alone) or the mid-exposure stamp itself. The latency is never negative and usually
near its minimum, so a running minimum over a window tracks the offset while ignoring network and
scheduling jitter (the usual NTP-style lower envelope). A jump larger
than ``reset_jump_s`` (server restarted, a looped file) resets the estimate.

The applied offset falls towards that minimum by at most ``max_slew`` times the source time
since the previous frame (NTP's slewing rather than stepping): a first frame received late (a
busy host at start-up, measured above 0.5 ms under load) would otherwise make the next stamp
jump back by the improvement, and a stamp earlier than its predecessor is a dropped frame
downstream. Stamps therefore advance by at least ``(1 - max_slew)`` of the source interval.
"""
from __future__ import annotations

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
        if self._applied is None or target >= self._applied:
            self._applied = target
        else:
            step = self.params.max_slew * max(source_s - self._last_source, 0.0)
            self._applied = max(target, self._applied - step)
        self._last_source = source_s
        return source_s + self._applied



class SessionOrigin:
    """Where a session's t = 0 lies on the stamps' clock, from the frame numbers.

    The first frame's stamp went through :class:`ClockMapper` before its offset estimate had
    seen any other frame: it carries that frame's own latency, while later frames carry the
    least latency seen, and that least latency itself wanders as the host's load changes
    (0.2-0.6 ms over a 10 s ``skate-ros demo`` on a loaded host). Phases referred to frame
    0's stamp are all off by ``2 pi f`` times the difference. Every frame ``k`` gives a
    candidate for the origin, ``stamp_k - (n_k - n_0) T`` with ``T`` the median stamp interval
    per frame number over spans of half the frames kept; the lowest candidate is the origin on
    the lower envelope of the mapping (the ClockMapper's own principle, over the whole
    session). Frames are kept at a spacing that doubles whenever ``SAMPLES`` are kept, so the
    cost stays bounded over an hour-long session. Frames without a number (negative) give
    none: the origin is then the first frame's stamp.
    """

    SAMPLES = 512   # frames kept for the envelope (decimated by 2 each time it fills)

    def __init__(self):
        self.start(-1, float('nan'))

    def start(self, frame_number: int, stamp_s: float) -> None:
        """A new session whose first frame is ``frame_number`` at ``stamp_s``."""
        self._first = (int(frame_number), float(stamp_s))
        self._numbers: list[int] = [int(frame_number)]
        self._stamps: list[float] = [float(stamp_s)]
        self._spacing = 1          # keep frames whose number is a multiple of this from n_0
        self.origin_s = float(stamp_s)

    @property
    def correction_s(self) -> float:
        """The origin minus the first frame's stamp (s, <= 0)."""
        return self.origin_s - self._first[1]

    def update(self, frame_number: int, stamp_s: float) -> float:
        """Take frame ``frame_number`` stamped ``stamp_s``; returns :attr:`correction_s`."""
        n0, _ = self._first
        number = int(frame_number)
        if n0 < 0 or number <= self._numbers[-1] or (number - n0) % self._spacing:
            return self.correction_s
        self._numbers.append(number)
        self._stamps.append(float(stamp_s))
        if len(self._numbers) > self.SAMPLES:    # keep every other one: bounded cost
            self._spacing *= 2
            keep = [k for k, m in enumerate(self._numbers) if (m - n0) % self._spacing == 0]
            self._numbers = [self._numbers[k] for k in keep]
            self._stamps = [self._stamps[k] for k in keep]
        n, s = np.asarray(self._numbers, dtype=float), np.asarray(self._stamps)
        # the period over spans of half the frames kept: a stamp near 1.7e9 s resolves only
        # 0.24 us, which one frame interval would multiply by the frame count
        m = max(1, (len(n) - 1) // 2)
        period = float(np.median((s[m:] - s[:-m]) / (n[m:] - n[:-m])))
        self.origin_s = float(np.min(s - (n - n0) * period))   # frame 0's own is s0
        return self.correction_s
