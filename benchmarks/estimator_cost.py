"""Per-frame cost of the online estimator on a simulated trial-5 session (p50/p99/max, us).

Measured as the live node runs it: ``update_state`` (the EKF: the warning's path, before the
odometry is published), ``complete`` (the rest of the estimate: the fits fed, the row, the
diagnostics), ``advance_fits`` (the frame's stage of the marker and window fits), and the whole
frame. Each as wall time and as the thread's CPU time (``time.thread_time``): on a shared
machine the wall-time tail is other processes holding the core, the CPU time is this code's
own cost. Then the EKF alone (no fits) for reference, and the configured estimator paced as
the live node is fed, one frame every 1/120 s: code that runs once per frame finds its caches
cold and costs several times what it costs back to back, and that is the cost on the
warning's path. The load average is printed with them.

Figures only; nothing is asserted (wall-clock timing depends on the machine and its load).
Usage: python benchmarks/estimator_cost.py [--short]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.estimation.estimator import OnlineEstimator

PARTS = ('update_state', 'complete', 'advance_fits', 'whole frame')
PACED_RATE_HZ = 120.0    # the simulated session's frame rate, as a live 120 Hz stream


def run_session(est: OnlineEstimator, frames, rate_hz: float | None = None
                ) -> dict[str, dict[str, np.ndarray]]:
    """Per-frame wall and CPU seconds of each part, as the node calls them; back to back, or
    with ``rate_hz`` one frame per period (the time between frames is not counted)."""
    wall = {k: [] for k in PARTS}
    cpu = {k: [] for k in PARTS}
    start = time.perf_counter()
    for i, f in enumerate(frames):
        if rate_hz:
            while (wait := start + i / rate_hz - time.perf_counter()) > 0:
                time.sleep(wait)
        w0, c0 = time.perf_counter(), time.thread_time()
        state = est.update_state(f)
        w1, c1 = time.perf_counter(), time.thread_time()
        if state is not None:
            est.complete()
        w2, c2 = time.perf_counter(), time.thread_time()
        est.advance_fits()
        w3, c3 = time.perf_counter(), time.thread_time()
        for k, (a, b, ca, cb) in zip(PARTS, ((w0, w1, c0, c1), (w1, w2, c1, c2),
                                             (w2, w3, c2, c3), (w0, w3, c0, c3))):
            wall[k].append(b - a)
            cpu[k].append(cb - ca)
    return {'wall': {k: np.array(v) * 1e6 for k, v in wall.items()},
            'cpu': {k: np.array(v) * 1e6 for k, v in cpu.items()}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='one 10 s session')
    args = ap.parse_args(argv)
    repeats = 1 if args.short else 5
    frames = list(simulate_session(RiderParams.from_config(duration_s=10.0)).session.frames())
    never = len(frames) + 1          # fit_every_frames beyond the session: no window fit
    off = {'fit_every_frames': never}
    load_start = [round(x, 2) for x in os.getloadavg()]
    lines = []
    paced = frames[:240] if args.short else frames      # 2 s or the whole 10 s, one run
    for label, over, rate, n in (
            ('as configured', {}, None, repeats),
            ('EKF only (no fits)', {'marker_fit': off, 'window_fit': off}, None, repeats),
            ('as configured, paced at 120 Hz', {}, PACED_RATE_HZ, 1)):
        runs = [run_session(OnlineEstimator.from_config(**over), paced if rate else frames,
                            rate) for _ in range(n)]
        for clock in ('cpu', 'wall'):
            for part in PARTS:
                us = np.concatenate([r[clock][part] for r in runs])
                lines.append((label, clock, part, len(us), np.percentile(us, 50),
                              np.percentile(us, 99), us.max()))
    load_end = [round(x, 2) for x in os.getloadavg()]
    print(f'# online estimator per-frame cost, {len(frames)} frames x {repeats}, '
          f'{os.cpu_count()} cores, load average {load_start} -> {load_end}')
    print(f"{'setup':30s} {'clock':5s} {'part':13s} {'p50 us':>7s} {'p99 us':>7s} {'max us':>7s}")
    for label, clock, part, n, p50, p99, mx in lines:
        print(f'{label:30s} {clock:5s} {part:13s} {p50:7.0f} {p99:7.0f} {mx:7.0f}')
    if not args.short:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from record import record
        body = [f'{len(frames)} frames (simulated trial 5, 120 Hz) x {repeats} runs. Load '
                f'average (1, 5, 15 min) {load_start} at the start, {load_end} at the end, '
                f'{os.cpu_count()} cores. `cpu` is the thread\'s CPU time (this code\'s own '
                'cost), `wall` adds the time other processes held the core. The live node '
                'publishes the odometry after `update_state` (the warning\'s path); '
                '`complete` and `advance_fits` follow it. "paced": one run with one frame '
                'every 1/120 s, as the live node is fed (caches cold at every frame).', '',
                '| setup | clock | part | p50 us | p99 us | max us |', '|---|---|---|---|---|---|']
        body += [f'| {a} | {b} | {c} | {p50:.0f} | {p99:.0f} | {mx:.0f} |'
                 for a, b, c, n, p50, p99, mx in lines]
        record('estimator_cost', 'Online estimator: per-frame cost', '\n'.join(body))
    return 0


if __name__ == '__main__':
    sys.exit(main())
