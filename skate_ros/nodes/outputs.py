"""Publications bounded in rate: what a person (or a plot, a recorder) reads needs a few hundred
messages a second at most, whatever the capture rate.

:class:`RateBound` says whether a message stamped ``stamp_s`` may go out, at most ``rate_hz``
on the stamps' axis (a token bucket holding ``BURST`` messages: a source at or below the rate,
its stamps jittering, has every message through; above it, every message that goes out is
the newest). Stamps, not arrival times: a replayed bag is bounded as its capture was, and a
burst of queued frames costs one message.

:class:`BoundedOutputs` is the set of a node's rest-of-frame publications: each registered
once, ``add(publisher, fill)``, and all sent together from one source object when the bound
allows (``fill(source)`` returns the message, or None to send nothing on that topic).
"""
from __future__ import annotations

import math
from typing import Any, Callable

BURST = 2.0   # messages: the jitter of a source at the bound's rate, absorbed


class RateBound:
    """At most ``rate_hz`` messages per second of stamps (``math.inf``: every message)."""

    def __init__(self, rate_hz: float):
        self.rate_hz = float(rate_hz)
        self.tokens = BURST
        self.last_s: float | None = None

    def due(self, stamp_s: float) -> bool:
        """Whether a message stamped ``stamp_s`` goes out (counted against the bound if so).
        A stamp behind the last one (a new session, a looped file) starts the bound over."""
        if math.isinf(self.rate_hz):
            return True
        if self.last_s is not None and stamp_s >= self.last_s:
            self.tokens = min(BURST, self.tokens + (stamp_s - self.last_s) * self.rate_hz)
        else:
            self.tokens = BURST
        self.last_s = stamp_s
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class BoundedOutputs:
    """A node's rest-of-frame publications, sent together at most ``rate_hz``.

    Args:
        rate_hz: the bound (``publish_max_rate_hz`` of the node's config).
    """

    def __init__(self, rate_hz: float):
        self.bound = RateBound(rate_hz)
        self.outputs: list[tuple[Any, Callable[[Any], Any]]] = []
        self.published = 0      # sets of messages sent
        self.skipped = 0        # sources not sent (the bound)

    def add(self, publisher, fill: Callable[[Any], Any]):
        """Register ``publisher`` with ``fill(source) -> message or None``; the publisher."""
        self.outputs.append((publisher, fill))
        return publisher

    def due(self, stamp_s: float) -> bool:
        """Whether the source stamped ``stamp_s`` goes out (counted if not)."""
        if self.bound.due(stamp_s):
            return True
        self.skipped += 1
        return False

    def publish(self, source) -> None:
        """Fill and publish every registered output from ``source`` (after :meth:`due`)."""
        for publisher, fill in self.outputs:
            msg = fill(source)
            if msg is not None:
                publisher.publish(msg)
        self.published += 1
