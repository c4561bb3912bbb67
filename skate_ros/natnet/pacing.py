"""The frame clock of the simulated mocap servers (NatNet, Qualisys): frames due at a fixed
period on the monotonic clock, re-anchored rather than sent in a burst when the sending thread
falls more than ``max_lag_periods`` behind."""
from __future__ import annotations


class FramePacer:
    def __init__(self, rate_hz: float, max_lag_periods: int = 5):
        self.period = 1.0 / rate_hz
        self.max_lag = max_lag_periods * self.period
        self.due: float | None = None     # monotonic time of the next frame; None: not started

    def anchor(self, now: float) -> None:
        """The first frame is due now (a no-op once started)."""
        if self.due is None:
            self.due = now

    def wait_s(self, now: float) -> float:
        return max(0.0, self.due - now)

    def ready(self, now: float) -> bool:
        return self.due is not None and now >= self.due

    def advance(self, now: float) -> None:
        """A frame was sent: the next is one period later, or one period from now if behind."""
        self.due += self.period
        if now - self.due > self.max_lag:
            self.due = now + self.period
