"""Pairing each mocap frame with the F_N sample of the same stamp.

The bridge publishes a frame's F_N and its markers as two messages with one header stamp, F_N
first. They may arrive in either order, and F_N may be missing (no force channel, a dropped
sample). :class:`ForcePairing` holds F_N samples a few frames deep, keyed by stamp, and
returns each frame as soon as it can be estimated:

- its F_N has arrived: the frame goes out at once with it;
- no F_N has arrived for ``force_absent_after_s``: the force channel is absent, the frame goes
  out at once without F_N (never wait for a channel that does not exist);
- else the frame waits for its F_N (one frame at most): it goes out when that F_N arrives, or
  without it when the next frame arrives (counted in ``force_missing``).
"""
from __future__ import annotations

import math
from collections import OrderedDict

from skate_ros.core.interfaces import MarkerFrame


class ForcePairing:
    """F_N samples by stamp and the one frame waiting for its F_N.

    Args:
        force_absent_after_s: with no F_N for this long (receive time), frames go out without.
        depth: F_N samples kept (the oldest are dropped).
    """

    def __init__(self, force_absent_after_s: float, depth: int):
        self.force_absent_after_s = float(force_absent_after_s)
        self.depth = int(depth)
        self.forces: OrderedDict[int, float] = OrderedDict()   # stamp (ns) -> F_N
        self.pending: tuple[int, MarkerFrame] | None = None
        self.last_force_arrival = -math.inf
        self.force_missing = 0

    def add_force(self, stamp_ns: int, force_n: float, now_s: float) -> list[MarkerFrame]:
        """Store an F_N sample received at ``now_s``; the frames now ready (0 or 1)."""
        self.forces[stamp_ns] = float(force_n)
        self.last_force_arrival = now_s
        while len(self.forces) > self.depth:
            self.forces.popitem(last=False)
        if self.pending is not None and self.pending[0] == stamp_ns:
            _, frame = self.pending
            self.pending = None
            frame.force_n = self.forces.pop(stamp_ns)
            return [frame]
        return []

    def add_frame(self, frame: MarkerFrame, stamp_ns: int, now_s: float) -> list[MarkerFrame]:
        """A frame received at ``now_s``; the frames now ready, oldest first (0, 1 or 2)."""
        ready = []
        if self.pending is not None:          # the previous frame's F_N never came
            ready.append(self.pending[1])
            self.pending = None
            self.force_missing += 1
        if stamp_ns in self.forces:
            frame.force_n = self.forces.pop(stamp_ns)
            ready.append(frame)
        elif now_s - self.last_force_arrival > self.force_absent_after_s:
            ready.append(frame)               # no force channel: F_N stays NaN
        else:
            self.pending = (stamp_ns, frame)
        return ready

    def clear(self) -> None:
        self.forces.clear()
        self.pending = None
