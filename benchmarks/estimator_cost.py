"""Per-frame cost of OnlineEstimator.update on a simulated trial-5 session (p50/p99/max, us).

Figures only; nothing is asserted (wall-clock timing depends on the machine and its load).
Usage: python benchmarks/estimator_cost.py [--short]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from skate_ros.core.estimator import OnlineEstimator
from skate_ros.core.rider import RiderParams, simulate_session


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='one 10 s session')
    args = ap.parse_args(argv)
    repeats = 1 if args.short else 5
    frames = list(simulate_session(RiderParams.from_config(duration_s=10.0)).session.frames())
    costs = []
    for _ in range(repeats):
        est = OnlineEstimator.from_config()
        for f in frames:
            t = time.perf_counter()
            est.update(f)
            costs.append(time.perf_counter() - t)
    us = np.array(costs) * 1e6
    load = os.getloadavg()[0]
    print(f'# OnlineEstimator.update: {len(us)} frames, {os.cpu_count()} cores, load average '
          f'{load:.2f} at the end (a p99 above ~0.5 ms means another process had the core)')
    print(f'p50 {np.percentile(us, 50):.0f} us   p99 {np.percentile(us, 99):.0f} us   '
          f'max {us.max():.0f} us   (budget: well under 1000 us at 120 Hz)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
