"""The progress line: sessions done / failed / skipped, the time left at the mean rate so far,
one line per change when stderr is not a terminal."""
from __future__ import annotations

import io
import time

import pytest

from skate_ros.archive.progress import Progress


def test_counts_eta_and_no_repeated_lines():
    out = io.StringIO()
    progress = Progress(total=4, skipped=1, stream=out, interval_s=1000.0)
    progress.show()
    assert progress.eta_s() is None
    progress.update(failed=False)        # within the interval: not printed
    progress.update(failed=False)
    progress.update(failed=True)
    progress.start = time.monotonic() - 30.0   # 3 sessions in 30 s: 10 s each, 1 left
    assert progress.eta_s() == pytest.approx(10.0, abs=0.5)
    progress.show(final=True)
    progress.show(final=True)            # nothing new: not printed again
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert '0/4 sessions: 0 done, 0 failed, 1 skipped' in lines[0] and 'ETA ?' in lines[0]
    assert '3/4 sessions: 2 done, 1 failed, 1 skipped' in lines[1]
    assert '0:30 elapsed, ETA 0:10' in lines[1]
    assert lines[1].startswith('archive: [' + '#' * 18 + '.' * 6 + ']')


def test_a_run_with_nothing_to_do_prints_one_line():
    out = io.StringIO()
    progress = Progress(total=0, skipped=9, stream=out)
    progress.show()
    progress.show(final=True)
    assert out.getvalue().count('\n') == 1 and '9 skipped' in out.getvalue()
