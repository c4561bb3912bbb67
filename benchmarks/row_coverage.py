"""Coverage of the reported Table 1 row's sigma for riders who are not metronomes.

Trials 1-5 x riders none, mild, strong (config/rider_realism.yaml) x seeds: each session is
fitted as ``skate-ros fit --json`` fits it (core/estimation/offline.py), and every entry of the
final row (f, the absolute phases, A1, A2, F_A, T_A, and the relative phases phi2 - phi1,
phiF - phi1) is compared with the truth over the estimator's own window: the rider's true row
averaged over the last ``fit_window_s`` before the final frame (RealisticInputs.row_over: the
straight line of least squares through the stride phase for f and the phases, the mean
amplitude factor for the amplitudes; the trial's row itself for the metronome). Prints, per
rider and entry: the share of sessions within 2 of their own sigma (coverage, target 90-98 %),
the RMS error, the median sigma, the rms and the largest |error| / sigma; and the sessions' status.
Usage: python benchmarks/row_coverage.py [--short] [--seeds N] [--duration S] [--jobs N]
"""
from __future__ import annotations

import argparse
import math
import sys
from collections import Counter

from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import record  # noqa: E402

from skate_ros.core.board.rider import RiderParams, simulate_session  # noqa: E402
from skate_ros.core.estimation.offline import RELATIVE_KEYS, TABLE_KEYS, fit_online  # noqa: E402
from skate_ros.core.interfaces import SINE_FIT_KEYS  # noqa: E402
from skate_ros.core.params import load_ros_parameters  # noqa: E402

ENTRIES = TABLE_KEYS + RELATIVE_KEYS
RIDERS = ('none', 'mild', 'strong')
TARGET = (0.90, 0.98)


def truth_row(inputs, t0: float, t1: float) -> np.ndarray:
    """The true row over [t0, t1] (SI, SINE_FIT_KEYS order)."""
    if hasattr(inputs, 'row_over'):
        return inputs.row_over(t0, t1)
    return np.array([getattr(inputs, k) for k in SINE_FIT_KEYS])


def table(row: np.ndarray) -> dict[str, float]:
    """SI row -> Table 1 units, plus the relative phases (deg, wrapped)."""
    out = {k: float(math.degrees(v) if k.endswith('_deg') else v)
           for k, v in zip(TABLE_KEYS, row)}
    out['phi2_minus_phi1_deg'] = wrap_deg(out['phi2_deg'] - out['phi1_deg'])
    out['phiF_minus_phi1_deg'] = wrap_deg(out['phiF_deg'] - out['phi1_deg'])
    return out


def wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def session_errors(trial: int, rider: str, seed: int, duration: float, window_s: float):
    """(error / sigma, error) per entry, and the status, of one session."""
    sim = simulate_session(RiderParams.from_config(trial=trial, duration_s=duration,
                                                   seed=seed, rider=rider))
    out = fit_online(sim.session, 'estimator.yaml')
    t_end = float(sim.session.t[-1] - sim.session.t[0])
    truth = table(truth_row(sim.inputs, t_end - window_s, t_end))
    est = dict(out['row'])
    sig = dict(out['sigma'])
    for key in RELATIVE_KEYS:
        est[key], sig[key] = out['relative_phases'][key]
    z, err = {}, {}
    for key in ENTRIES:
        e = est[key] - truth[key]
        if key.startswith('phi'):
            e = wrap_deg(e)
        err[key], z[key] = e, e / sig[key] if sig[key] > 0 else math.inf
    return z, err, {k: sig[k] for k in ENTRIES}, out['status']


def _one(job):
    return job, session_errors(*job)


def run(trials, seeds, duration: float, jobs: int = 1) -> dict:
    window_s = float(load_ros_parameters('estimator.yaml')['online']['fit_window_s'])
    todo = [(trial, rider, seed, duration, window_s) for rider in RIDERS for trial in trials
            for seed in seeds]
    if jobs > 1:
        from multiprocessing import Pool
        with Pool(jobs) as pool:
            done = dict(pool.imap_unordered(_one, todo))
    else:
        done = dict(map(_one, todo))
    results = {}
    for rider in RIDERS:
        zs, errs, sigs, status = [], [], [], Counter()
        for job in todo:
            if job[1] == rider:
                z, e, s, st = done[job]
                zs.append(z), errs.append(e), sigs.append(s)
                status[st] += 1
        results[rider] = (zs, errs, sigs, status)
        print(f'{rider}: {len(zs)} sessions, status {dict(status)}', flush=True)
    return results


def report(results: dict, trials, seeds, duration: float) -> str:
    lines = [f'Trials {", ".join(map(str, trials))} x riders {", ".join(RIDERS)} '
             f'(config/rider_realism.yaml) x seeds {seeds[0]}-{seeds[-1]}, {duration:g} s '
             f'sessions; the row is `skate-ros fit --json`\'s at the last frame, the truth the '
             f'rider\'s row averaged over the last fit window (module docstring).', '',
             f'Target: coverage (|error| <= 2 sigma) {TARGET[0]:.0%}-{TARGET[1]:.0%} for every '
             'entry at every level. rms z is the rms of error / sigma over the sessions (1 '
             'for a calibrated sigma; below 1 the sigma is wide: docs/ESTIMATION.md says why '
             'for the amplitudes, F_A and the relative phases of a rider who is not a '
             'metronome).', '']
    for rider, (zs, errs, sigs, status) in results.items():
        lines += [f'### rider `{rider}` ({len(zs)} sessions; status '
                  f'{", ".join(f"{k} {v}" for k, v in sorted(status.items()))})', '',
                  '| entry | coverage 2 sigma | RMS error | median sigma | rms z | max abs(z) |',
                  '| --- | --- | --- | --- | --- | --- |']
        outside = []
        for key in ENTRIES:
            z = np.array([d[key] for d in zs])
            e = np.array([d[key] for d in errs])
            s = np.array([d[key] for d in sigs])
            cover, rms_z = np.mean(np.abs(z) <= 2.0), math.sqrt(np.mean(z ** 2))
            lines.append(f'| {key} | {cover:.0%} | {math.sqrt(np.mean(e ** 2)):.3g} | '
                         f'{np.median(s):.3g} | {rms_z:.2f} | {np.max(np.abs(z)):.2f} |')
            if not TARGET[0] <= cover <= TARGET[1]:
                outside.append(f'{key} {cover:.0%} (rms z {rms_z:.2f})')
        lines += ['', 'Outside the target: ' + (', '.join(outside) if outside else 'none')
                  + '.', '']
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='trial 5, one seed, 6 s')
    ap.add_argument('--seeds', type=int, default=12)
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--jobs', type=int, default=1, help='sessions run in parallel processes')
    args = ap.parse_args(argv)
    trials = (5,) if args.short else (1, 2, 3, 4, 5)
    seeds = list(range(1, 2 if args.short else args.seeds + 1))
    duration = 6.0 if args.short else args.duration
    body = report(run(trials, seeds, duration, args.jobs), trials, seeds, duration)
    print(body)
    if not args.short:
        record('row_coverage', 'Coverage of the reported row\'s sigma, riders who are not '
               'metronomes', body)
    return 0


if __name__ == '__main__':
    sys.exit(main())
