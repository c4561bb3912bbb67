"""Write the committed bags (under 5 MB together): ./skate exec python bags/make_bags.py

- session_trial5/: a simulated session (trial 5, 6 s, seed 5) as the bridge publishes it
  (markers, labels, F_N), with its ground truth in session_trial5.truth.json; the replay tests
  feed it through the estimator and monitor over real DDS and compare with the truth. It is
  deterministic: test/test_bags_current.py regenerates it and compares its structure (topics,
  types, schemas, counts, stamps) exactly and its floats to 1e-9 of each series' scale (the
  last bits of a double depend on the CPU's SIMD kernels).
- graph_trial5/: what `./skate demo --duration 5` records: every topic of the live graph, with
  graph_trial5.truth.json (deterministic, compared the same way). A live run: the test checks
  its topics, types and schemas against the current graph, and that no frame was lost (record
  it on an idle machine). The demo's summary JSON is that run's measurement, not a fixture, and
  is removed.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SESSION = 'session_trial5'
GRAPH = 'graph_trial5'
GRAPH_DURATION_S = 5.0
SKATE = [sys.executable, '-m', 'skate_ros.cli.main']


def make_session(dest: Path) -> Path:
    """The simulated session bag ``dest/session_trial5`` and its truth JSON."""
    out = dest / SESSION
    subprocess.check_call(SKATE + ['simulate', '--trial', '5', '--duration', '6', '--seed', '5',
                                   '--out', str(out)], stdout=subprocess.DEVNULL)
    return out


def make_graph() -> Path:
    """Record the live demo graph into bags/graph_trial5."""
    subprocess.check_call(SKATE + ['demo', '--duration', f'{GRAPH_DURATION_S:g}', '--out',
                                   f'bags/{GRAPH}'], cwd=ROOT)
    (HERE / f'{GRAPH}.summary.json').unlink()
    return HERE / GRAPH


def main() -> int:
    for name in (SESSION, GRAPH):
        shutil.rmtree(HERE / name, ignore_errors=True)
        for suffix in ('.truth.json', '.summary.json'):
            (HERE / f'{name}{suffix}').unlink(missing_ok=True)
    make_session(HERE)
    make_graph()
    return 0


if __name__ == '__main__':
    sys.exit(main())
