"""Computations run in stages, one per frame, so that no frame carries a whole fit."""
from __future__ import annotations


def drain(stages):
    """Run a staged computation (a generator) to its end; its return value."""
    while True:
        try:
            next(stages)
        except StopIteration as done:
            return done.value


class StagedFit:
    """A fit written as the generator ``_fit_steps(guess)`` (it yields between stages), run
    either at once or one stage per :meth:`advance`. Subclasses set ``_job = None`` when they
    clear."""

    _job = None
    # stages run per advance(): a fit on a short window (after a start or a change) may run
    # several, since a stage's cost scales with the window's length
    _stages_per_advance = 1

    def _fit_due(self, t: float) -> bool:
        """Whether the frame at ``t`` (just pushed, counted in ``_frames``) starts a fit:
        ``fit_every_frames`` frames, and at most ``fit_max_rate_hz`` fits a second (above the
        frame rate fit_every_frames is meant for, frames come faster than fits are worth: a
        fit's cost grows with its window's samples), half a frame's tolerance so that the
        frame count decides below that rate. Subclasses keep ``_frames``, ``_fit_t`` (the
        newest sample's t when the last fit started), ``_t_newest`` and ``p``."""
        dt, self._t_newest = t - (self._t_newest if self._t_newest is not None else t), t
        return self._frames >= self.p.fit_every_frames and (
            self._fit_t is None or t - self._fit_t >= 1.0 / self.p.fit_max_rate_hz - 0.5 * dt)

    def start(self, guess) -> None:
        """Begin a fit of the current window, run in stages by :meth:`advance` (one stage per
        frame keeps every frame's cost low; the solution lags by a few frames). A fit still
        running is left to finish (a later due frame starts the next one)."""
        if self._job is None:
            self._job = self._fit_steps(guess)

    def advance(self) -> None:
        """Run the next ``_stages_per_advance`` stages of a started fit (nothing if none is
        running)."""
        for _ in range(self._stages_per_advance):
            if self._job is None:
                return
            try:
                next(self._job)
            except StopIteration:
                self._job = None

    def _run_now(self, guess) -> None:
        """Drop a running fit and run a new one to its end."""
        self._job = None
        drain(self._fit_steps(guess))

    def _fit_steps(self, guess):
        raise NotImplementedError
