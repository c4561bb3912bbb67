"""Regenerate the committed bags (small: under 5 MB together). Run: ./skate exec python bags/make_bags.py

- session_trial5/: a simulated session (trial 5, 6 s) as the bridge publishes it (markers, labels,
  F_N), with its ground truth in session_trial5.truth.json; the replay tests feed it through the
  estimator and monitor over real DDS and compare with the truth.
- graph_trial5/: what `./skate demo --duration 5` records: every topic of the live graph, with
  graph_trial5.truth.json and graph_trial5.summary.json.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    for name in ('session_trial5', 'graph_trial5'):
        shutil.rmtree(HERE / name, ignore_errors=True)
        for suffix in ('.truth.json', '.summary.json'):
            (HERE / f'{name}{suffix}').unlink(missing_ok=True)
    skate = [sys.executable, '-m', 'skate_ros.cli.main']
    subprocess.check_call(skate + ['simulate', '--trial', '5', '--duration', '6', '--seed', '5',
                                   '--out', str(HERE / 'session_trial5')])
    subprocess.check_call(skate + ['demo', '--duration', '5', '--out', str(HERE / 'graph_trial5')])
    return 0


if __name__ == '__main__':
    sys.exit(main())
