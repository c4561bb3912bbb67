"""How long a full garbage collection stops a node process, with and without the frozen heap.

    python benchmarks/gc_pauses.py [--short]

For each process on the warning's path, a fresh interpreter builds what that process builds
at start-up (the estimator node, the wobble-monitor node, the demo's main process with its
simulated session and NatNet simulator), then times a full collection (``gc.collect()``, the
median of several) over the objects start-up left, and again once they are frozen
(skate_ros/process.py ``freeze_heap``, what every node process does before its first frame:
``gc_freeze`` in config/executor.yaml). A collection holds the GIL for its whole walk, so a
full one mid-session delays every callback of that process by this much. A full run writes
docs/benchmarks/gc_pauses.md.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import record  # noqa: E402  (benchmarks/record.py, beside this script)

# What each process builds before its first frame (run in a fresh interpreter).
SETUPS = {
    'estimator node': '''
import rclpy
from skate_ros.nodes.estimator import Estimator
rclpy.init(); keep = Estimator()''',
    'wobble-monitor node': '''
import rclpy
from skate_ros.nodes.wobble_monitor import WobbleMonitor
rclpy.init(); keep = WobbleMonitor()''',
    'demo main process (simulator + observer)': '''
import rclpy
import skate_ros.cli.demo
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.natnet.server import NatNetServer
from skate_ros.nodes.graph import Observer
from skate_ros.nodes.node_params import graph_topics
rclpy.init()
sim = simulate_session(RiderParams.from_config(trial=5, duration_s=10.0))
server = NatNetServer(sim.session.frames(), sim.session.labels, rate_hz=120.0,
                      host='127.0.0.1', command_port=0, data_port=0)
keep = (sim, server, Observer(graph_topics()))''',
}

MEASURE = '''
import gc, json, statistics, time
def full_ms(repeats):
    out = []
    for _ in range(repeats):
        t = time.perf_counter(); gc.collect(); out.append((time.perf_counter() - t) * 1e3)
    return statistics.median(out)
gc.collect()
tracked = len(gc.get_objects())
before = full_ms(REPEATS)
from skate_ros.process import freeze_heap
frozen = freeze_heap()
after = full_ms(REPEATS)
print(json.dumps({'tracked': tracked, 'frozen': frozen, 'before_ms': before,
                  'after_ms': after}))
'''


def measure(setup: str, repeats: int) -> dict:
    code = setup + '\n' + MEASURE.replace('REPEATS', str(repeats))
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=300)
    if out.returncode != 0:
        raise SystemExit(f'gc_pauses: the set-up failed:\n{out.stderr[-2000:]}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--short', action='store_true', help='fewer repeats (CI)')
    args = parser.parse_args()
    repeats = 3 if args.short else 15
    rows = []
    print('full garbage collection (median of %d), before and after freeze_heap():' % repeats)
    for name, setup in SETUPS.items():
        r = measure(setup, repeats)
        rows.append((name, r))
        print(f"  {name:44s} {r['tracked']:7d} objects: {r['before_ms']:7.2f} ms; frozen "
              f"({r['frozen']} objects): {r['after_ms']:6.3f} ms")
    if not args.short:
        body = ['A full collection (gc.collect()) in a fresh process after the set-up of the '
                'process named, the median of %d, then after `freeze_heap()` '
                '(skate_ros/process.py), which every node process runs before its first '
                'frame (`gc_freeze`, config/executor.yaml).' % repeats, '',
                '| process | objects tracked | full collection ms | frozen: objects | '
                'full collection ms |', '|---|---|---|---|---|']
        for name, r in rows:
            body.append(f"| {name} | {r['tracked']} | {r['before_ms']:.2f} | {r['frozen']} | "
                        f"{r['after_ms']:.3f} |")
        print(f"recorded {record('gc_pauses', 'Garbage-collection pauses', chr(10).join(body))}")


if __name__ == '__main__':
    main()
