"""Per-frame cost of OnlineEstimator.update on a simulated trial-5 session (p50/p99/max, us).

Printed three times: as configured (the marker fit and the sliding-window fit run in stages,
one per frame, every ``fit_every_frames``), without the marker fit, and the EKF alone; then the
cost of the marker fit's stages on their own (the frames that run one).

Figures only; nothing is asserted (wall-clock timing depends on the machine and its load).
Usage: python benchmarks/estimator_cost.py [--short]
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.board.rider import RiderParams, simulate_session


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='one 10 s session')
    args = ap.parse_args(argv)
    repeats = 1 if args.short else 5
    frames = list(simulate_session(RiderParams.from_config(duration_s=10.0)).session.frames())
    never = len(frames) + 1          # fit_every_frames beyond the session: no window fit
    off = {'fit_every_frames': never}
    stages = []
    for label, over in (('as configured', {}), ('no marker fit', {'marker_fit': off}),
                        ('EKF only', {'marker_fit': off, 'window_fit': off})):
        costs = []
        for _ in range(repeats):
            est = OnlineEstimator.from_config(**over)
            if not over:
                _time_stages(est.marker_fit, stages)
            for f in frames:
                t = time.perf_counter()
                est.update(f)
                costs.append(time.perf_counter() - t)
        us = np.array(costs) * 1e6
        load = os.getloadavg()[0]
        print(f'# OnlineEstimator.update ({label}): {len(us)} frames, {os.cpu_count()} cores, '
              f'load average {load:.2f} at the end (a p99 above ~0.6 ms means another process '
              f'had the core)')
        print(f'p50 {np.percentile(us, 50):.0f} us   p99 {np.percentile(us, 99):.0f} us   '
              f'mean {us.mean():.0f} us   max {us.max():.0f} us   (budget: well under 1000 us '
              f'at 120 Hz)')
    us = np.array(stages) * 1e6
    busy = us[us > 20.0]                 # an advance() with no fit running costs ~1 us
    print(f'# marker fit stages: {len(busy)} of {len(us)} frames ran one; p50 '
          f'{np.percentile(busy, 50):.0f} us   p99 {np.percentile(busy, 99):.0f} us   max '
          f'{busy.max():.0f} us')
    return 0


def _time_stages(marker_fit, out: list) -> None:
    """Wrap ``marker_fit.advance`` to record each stage's wall time into ``out``."""
    advance = marker_fit.advance

    def timed():
        t = time.perf_counter()
        advance()
        out.append(time.perf_counter() - t)
    marker_fit.advance = timed


if __name__ == '__main__':
    sys.exit(main())
