"""One progress line for an archive run: sessions done / failed, the time left, the dashboard.

Dask's own bar (``distributed.progress``) counts tasks, not which sessions failed inside them,
and gives no time left; this line does both. On a terminal it is rewritten in place, otherwise
printed every ``interval_s`` and at the end.
"""
from __future__ import annotations

import sys
import time
from typing import TextIO

BAR_WIDTH = 24


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f'{h}:{m:02d}:{s:02d}' if h else f'{m}:{s:02d}'


class Progress:
    """Counts of a run of ``total`` sessions (``skipped`` of them already in the table)."""

    def __init__(self, total: int, skipped: int = 0, stream: TextIO | None = None,
                 interval_s: float = 10.0, enabled: bool = True):
        self.total, self.skipped = total, skipped
        self.done = self.failed = 0
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self.interval_s, self.enabled = interval_s, enabled
        self.start = time.monotonic()
        self._last_print = -float('inf')
        self._printed: int | None = None   # sessions finished at the last printed line

    def eta_s(self) -> float | None:
        """Time left at the mean rate so far (None before the first session finishes)."""
        finished = self.done + self.failed
        if not finished:
            return None
        return (time.monotonic() - self.start) / finished * (self.total - finished)

    def line(self) -> str:
        finished = self.done + self.failed
        frac = finished / self.total if self.total else 1.0
        filled = int(round(frac * BAR_WIDTH))
        eta = self.eta_s()
        return (f'[{"#" * filled}{"." * (BAR_WIDTH - filled)}] {finished}/{self.total} sessions: '
                f'{self.done} done, {self.failed} failed'
                f'{f", {self.skipped} skipped" if self.skipped else ""} | '
                f'{_clock(time.monotonic() - self.start)} elapsed, '
                f'ETA {"?" if eta is None else _clock(eta)}')

    def update(self, failed: bool) -> None:
        if failed:
            self.failed += 1
        else:
            self.done += 1
        self.show()

    def show(self, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            print(f'\r\033[Karchive: {self.line()}', end='\n' if final else '',
                  file=self.stream, flush=True)
        elif (final or now - self._last_print >= self.interval_s) and \
                self._printed != self.done + self.failed:
            print(f'archive: {self.line()}', file=self.stream, flush=True)
            self._last_print, self._printed = now, self.done + self.failed
