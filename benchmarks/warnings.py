"""Rider warnings on simulated sessions: false alarms per hour, missed wobbles, lead time.

Trials 1-5 (their own accelerations: the Table 1 inputs pump the board steadily faster, from
0.17 m/s^2 in trial 3 to 2.4 m/s^2 in trial 1) x seeds, each simulated long enough for the
speed to ramp through the highest wobble speed of the W_s grid (plus a margin), run once
through the online estimator (`skate-ros warn-eval`'s path); then the monitor's table and
policy for each W_s in {0, 0.05, 0.1, 0.2, 0.3, 0.5} over the same estimated speeds, scored
against the true speed (skate_ros/core/wobble/evaluate.py; docs/WOBBLE.md, "Scoring a
warning"). Targets: 0 false alarms, 0 missed, lead time p5 >= 1.0 s.

Usage: python benchmarks/warnings.py [--short] [--seeds N] [--trials 1,2,...]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import record  # noqa: E402

from skate_ros.core.board.rider import RiderParams, simulate_session  # noqa: E402
from skate_ros.core.wobble.evaluate import (MonitorModels, estimated_speeds,  # noqa: E402
                                            score_session)

W_S = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)
SPEED_HEADROOM_MPS = 1.0      # ramp this far beyond the highest wobble speed
PROBE_S = 320.0               # noiseless probes (10, 20, ... s) find when a trial reaches a speed
TARGETS = {'false_alarms_per_hour': 0.0, 'missed': 0, 'lead_p5_s': 1.0}


def ramp_duration(trial: int, speed_mps: float) -> float:
    """Seconds until trial ``trial``'s true |u| first reaches ``speed_mps`` (+ 0.5 s)."""
    probe_s = 10.0
    while probe_s <= PROBE_S:
        probe = simulate_session(RiderParams.from_config(
            trial=trial, duration_s=probe_s, seed=0, marker_noise_m=0.0, force_noise_n=0.0))
        above = np.nonzero(np.abs(probe.truth.u) >= speed_mps)[0]
        if above.size:
            return float(probe.truth.t[above[0]]) + 0.5
        probe_s *= 2.0
    raise SystemExit(f'trial {trial} never reaches {speed_mps:.2f} m/s in {PROBE_S:g} s')


def estimates(trial: int, seed: int, duration: float, cache: Path | None):
    """(session, stamps, speeds) of one simulated session; the estimate cached if asked."""
    sim = simulate_session(RiderParams.from_config(trial=trial, duration_s=duration, seed=seed))
    path = None if cache is None else cache / f'trial{trial}_seed{seed}_{duration:.2f}s.npz'
    if path is not None and path.is_file():
        data = np.load(path)
        return sim, data['stamps'], data['speeds']
    stamps, speeds = estimated_speeds(sim.session)
    if path is not None:
        cache.mkdir(parents=True, exist_ok=True)
        np.savez(path, stamps=stamps, speeds=speeds)
    return sim, stamps, speeds


def run(trials, seeds, weights, top_speed: float | None,
        cache: Path | None = None) -> tuple[dict, list[dict]]:
    monitors = {w: MonitorModels.from_config(w) for w in weights}
    wobble = [m.wobble_speed_mps for m in monitors.values() if m.wobble_speed_mps is not None]
    target = (max(wobble) if wobble else 5.0) + SPEED_HEADROOM_MPS if top_speed is None \
        else top_speed
    rows = []
    for trial in trials:
        duration = ramp_duration(trial, target)
        for seed in seeds:
            start = time.perf_counter()
            sim, stamps, speeds = estimates(trial, seed, duration, cache)
            cost = time.perf_counter() - start
            truth = sim.truth_dict()
            for w, monitor in monitors.items():
                r = score_session(monitor, stamps, speeds, float(sim.session.t[0]), truth,
                                  int(sim.session.frame_numbers[0]))
                rows.append({'trial': trial, 'seed': seed, 'W_s': w, **r})
            print(f'trial {trial} seed {seed}: {duration:.1f} s to {target:.1f} m/s, '
                  f'{len(sim.session)} frames, estimated in {cost:.1f} s', flush=True)
    return {'target_speed_mps': target}, rows


def summarise(rows: list[dict]) -> list[dict]:
    out = []
    for w in sorted({r['W_s'] for r in rows}):
        sel = [r for r in rows if r['W_s'] == w]
        hours = sum(r['duration_s'] for r in sel) / 3600.0
        false_alarms = sum(r['false_alarms'] for r in sel)
        reached = [r for r in sel if r['wobble_reached_s'] is not None]
        missed = sum(1 for r in reached if r['missed'])
        leads = np.array([r['lead_time_s'] for r in reached if not r['missed']])
        out.append({'W_s': w, 'wobble_speed_mps': sel[0]['wobble_speed_mps'],
                    'sessions': len(sel), 'hours': hours, 'false_alarms': false_alarms,
                    'false_alarms_per_hour': false_alarms / hours if hours else float('nan'),
                    'reached': len(reached), 'missed': missed,
                    'lead_p5_s': float(np.percentile(leads, 5)) if leads.size else None,
                    'lead_p50_s': float(np.percentile(leads, 50)) if leads.size else None,
                    'lead_min_s': float(leads.min()) if leads.size else None})
    return out


def _f(x, digits=2) -> str:
    return '-' if x is None else f'{x:.{digits}f}'


def markdown(meta: dict, summary: list[dict], rows: list[dict], trials, seeds) -> str:
    lines = [f"Trials {', '.join(map(str, trials))} x seeds {', '.join(map(str, seeds))}, "
             f"each ramped to {meta['target_speed_mps']:.2f} m/s (true speed) at its own "
             'acceleration; the estimator runs once per session, the monitor once per W_s.',
             '', f"Targets: {TARGETS['false_alarms_per_hour']:g} false alarms per hour, "
             f"{TARGETS['missed']} missed, lead time p5 >= {TARGETS['lead_p5_s']:g} s.", '',
             '| W_s | wobble speed m/s | sessions | hours | false alarms | per hour | reached '
             '| missed | lead p5 s | lead p50 s | lead min s |',
             '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    for s in summary:
        lines.append(f"| {s['W_s']:g} | {_f(s['wobble_speed_mps'])} | {s['sessions']} | "
                     f"{s['hours']:.3f} | {s['false_alarms']} | "
                     f"{s['false_alarms_per_hour']:.1f} | {s['reached']} | {s['missed']} | "
                     f"{_f(s['lead_p5_s'])} | {_f(s['lead_p50_s'])} | {_f(s['lead_min_s'])} |")
    total_h = sum(s['hours'] for s in summary)
    total_fa = sum(s['false_alarms'] for s in summary)
    leads = np.array([r['lead_time_s'] for r in rows
                      if r['wobble_reached_s'] is not None and not r['missed']])
    lines += ['', f'All: {total_fa} false alarms in {total_h:.3f} h '
              f'({total_fa / total_h if total_h else float("nan"):.1f} per hour), '
              f"{sum(s['missed'] for s in summary)} missed of "
              f"{sum(s['reached'] for s in summary)} wobbles reached, lead time p5 "
              f"{_f(float(np.percentile(leads, 5)) if leads.size else None)} s, p50 "
              f"{_f(float(np.percentile(leads, 50)) if leads.size else None)} s.",
              '', 'Per trial (lead time s, seeds pooled; W_s with a wobble speed):', '',
              '| trial | lead min | lead p50 | false alarms |', '| --- | --- | --- | --- |']
    for trial in trials:
        sel = [r for r in rows if r['trial'] == trial]
        tl = [r['lead_time_s'] for r in sel if r['lead_time_s'] is not None]
        lines.append(f"| {trial} | {_f(min(tl) if tl else None)} | "
                     f"{_f(float(np.median(tl)) if tl else None)} | "
                     f"{sum(r['false_alarms'] for r in sel)} |")
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true',
                    help='trials 2 and 5, one seed, W_s 0.05 and 0.5, to just past 6.1 m/s')
    ap.add_argument('--seeds', type=int, default=5)
    ap.add_argument('--trials', default='1,2,3,4,5')
    ap.add_argument('--cache', type=Path,
                    help='keep each session\'s estimated speeds here (re-scoring is then fast)')
    args = ap.parse_args(argv)
    if args.short:
        trials, seeds, weights, top = [2, 5], [1], (0.05, 0.5), None
    else:
        trials = [int(x) for x in args.trials.split(',')]
        seeds, weights, top = list(range(1, args.seeds + 1)), W_S, None
    start = time.perf_counter()
    meta, rows = run(trials, seeds, weights, top, args.cache)
    summary = summarise(rows)
    body = markdown(meta, summary, rows, trials, seeds)
    print(body)
    print(f'\n# {time.perf_counter() - start:.0f} s on {os.cpu_count()} cores (shared machine)')
    if not args.short:   # a subset (--trials, --seeds) is recorded as such: the body says which
        print(f"recorded {record('warnings', 'Rider warnings: false alarms, misses, lead time', body)}")
    return 0


if __name__ == '__main__':
    sys.exit(main())
