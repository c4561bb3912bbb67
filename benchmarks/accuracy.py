"""Accuracy of the online estimator and of Ito's method on simulated sessions (all 5 trials).

Prints, per parameter: RMS error over seeds for both methods, the online RMS over the Cramer-
Rao bound of the last ``fit_window_s`` window (full information: the three markers at 0.5 mm
and F_N at 1 N, nuisance = the board state at the window start), convergence times from cold
start and after a 0.3 Hz step, and the frequency lag under a 0.05 Hz/s drift.
Usage: python benchmarks/accuracy.py [--short] [--seeds N] [--duration S]
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from skate_ros.core.caster import BoardParams, CasterBoard, SineInputs
from skate_ros.core.chirp import ChirpInputs
from skate_ros.core.estimator import OnlineEstimator
from skate_ros.core.interfaces import SINE_FIT_KEYS
from skate_ros.core.paper_fit import paper_fit
from skate_ros.core.rider import RiderParams, joint_positions, simulate_session
from skate_ros.core.sinefit import fisher_crb, row_error

SCALE = np.array([1, *(180 / math.pi,) * 5, 1, 1])   # SI -> Table 1 units
NAMES = ('f_hz', 'phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm')
# convergence: |error| below these (Table 1 units) from then on; phases (referred to t = 0,
# so they carry t times the frequency error) are not part of it
CONVERGED = np.array([0.02, 5.0, 5.0, 5.0, 1.0, 1.0, 2.0, 0.5])


def truth_row(inputs: SineInputs) -> np.ndarray:
    return np.array([getattr(inputs, k) for k in SINE_FIT_KEYS])


def window_crb(sim, window_s: float) -> np.ndarray:
    """1-sigma CRB (SI) of the Table 1 row from the markers and F_N of the last window."""
    board = sim.board
    model = CasterBoard(board)
    rp = sim.params
    dt = 1.0 / rp.rate_hz
    n = int(round(window_s * rp.rate_hz))
    i0 = len(sim.truth.t) - 1 - n
    t0 = sim.truth.t[i0]
    tr = sim.truth
    p0 = np.r_[truth_row(sim.inputs), tr.x[i0], tr.y[i0], tr.theta[i0], tr.u[i0]]

    def measure(p):
        row = SineInputs(*p[:8])
        traj = model.simulate(lambda tau: row(t0 + tau), n * dt, dt, p[8:])
        front, rear = joint_positions(traj.x, traj.y, traj.theta, board.half_wheelbase_m)
        return np.concatenate([traj.x, traj.y, front.ravel(), rear.ravel(),
                               np.asarray(traj.inputs.force)])

    steps = np.array([1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-6])
    J = np.stack([(measure(p0 + h * e) - measure(p0 - h * e)) / (2 * h)
                  for h, e in zip(steps, np.eye(len(p0)))], axis=1)
    m = n + 1
    sig = np.r_[np.full(6 * m, rp.marker_noise_m), np.full(m, rp.force_noise_n)]
    return np.sqrt(np.diag(fisher_crb(J, sig))[:8])


def run_online(session, truth_fn=None):
    est = OnlineEstimator.from_config()
    outs = [(f.stamp_s, est.update(f)) for f in session.frames()]
    return [(t, o) for t, o in outs if o is not None]


def converged_after(times, errors, start, stop, cols) -> float:
    """Seconds after ``start`` from which |error| stays below CONVERGED (nan: never)."""
    sel = (times >= start) & (times < stop)
    bad = np.any(np.abs(errors[sel][:, cols]) > CONVERGED[cols], axis=1)
    if bad[-1]:
        return float('nan')
    idx = np.flatnonzero(bad)
    return float(times[sel][idx[-1] + 1] - start) if idx.size else 0.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='1 seed (about a minute)')
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--duration', type=float, default=10.0)
    args = ap.parse_args(argv)
    seeds = 1 if args.short else args.seeds
    window = OnlineEstimator.from_config().params.fit_window_s
    print(f'# accuracy: 5 trials x {seeds} seed(s), {args.duration:.0f} s sessions, '
          f'0.5 mm markers, 1 N force; CRB of the last {window:.0f} s window')
    summary = []
    for trial in range(1, 6):
        base = SineInputs.from_trial(trial)
        truth = truth_row(base)
        e_on, e_pa = [], []
        conv0 = []
        for seed in range(1, seeds + 1):
            rp = RiderParams.from_config(trial=trial, seed=seed, duration_s=args.duration)
            sim = simulate_session(rp)
            outs = run_online(sim.session)
            times = np.array([t for t, _ in outs])
            errs = np.array([row_error(o.fit, truth) for _, o in outs]) * SCALE
            e_on.append(errs[-1])
            conv0.append(converged_after(times, errs, 0.0, times[-1] + 1, [0, 4, 5, 6, 7]))
            e_pa.append(row_error(paper_fit(sim.session).row, truth) * SCALE)
        crb = window_crb(sim, window) * SCALE
        rms_on = np.sqrt(np.mean(np.square(e_on), axis=0))
        rms_pa = np.sqrt(np.mean(np.square(e_pa), axis=0))
        # step and drift (seed 1)
        rp = RiderParams.from_config(trial=trial, seed=1, duration_s=args.duration)
        step_t = 0.5 * args.duration
        stepped = ChirpInputs(base, step_time_s=step_t, step_hz=0.3)
        outs = run_online(simulate_session(rp, inputs=stepped).session)
        times = np.array([t for t, _ in outs])
        errs = np.array([row_error(o.fit, stepped.row_at(t)) for t, o in outs]) * SCALE
        conv_step = converged_after(times, errs, step_t, times[-1] + 1, [0, 4, 5, 6, 7])
        drift = ChirpInputs(base, drift_hz_per_s=0.05)
        outs = run_online(simulate_session(rp, inputs=drift).session)
        lag = np.mean([drift.frequency(t) - o.fit[0] for t, o in outs if t > 0.5 * args.duration])
        print(f'\n## trial {trial}: cold-start convergence {np.nanmax(conv0):.2f} s (worst seed), '
              f'after +0.3 Hz step {conv_step:.2f} s, drift lag {lag * 1e3:.1f} mHz '
              f'({lag / 0.05:.2f} s)')
        print(f"{'param':9s} {'truth':>9s} {'online':>9s} {'paper':>9s} {'CRB':>9s} "
              f"{'on/CRB':>7s} {'on<=pa':>6s}")
        for k, name in enumerate(NAMES):
            ok = 'yes' if rms_on[k] <= rms_pa[k] else 'NO'
            ratio = rms_on[k] / crb[k] if k < 6 else float('nan')
            print(f'{name:9s} {truth[k] * SCALE[k]:9.3f} {rms_on[k]:9.3f} {rms_pa[k]:9.3f} '
                  f'{crb[k]:9.4f} {ratio:7.2f} {ok:>6s}')
        ta_rel = rms_on[7] / abs(truth[7])
        summary.append((trial, ta_rel, rms_pa[7] / abs(truth[7]), np.nanmax(conv0), conv_step))
    print('\n## T_A relative error (online, paper) and convergence (cold, step), s')
    for trial, on, pa, c0, cs in summary:
        print(f'trial {trial}: T_A {on * 100:5.1f} % {pa * 100:5.1f} %   converge {c0:.2f} '
              f'{cs:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
