"""Accuracy of the online estimator and of Ito's method on simulated sessions (all 5 trials).

Prints, per parameter: RMS error over seeds of the online row (the marker output-error fit
once valid, else the sliding-window fit, else the EKF's oscillators), of the EKF's own row at the same frame, and of Ito's
method, their ratio to the Cramer-Rao bound, convergence times from cold start and after a 0.3 Hz step, and the frequency lag under a
0.05 Hz/s drift. Phases are compared at the NEWEST sample (phi + 2 pi f t_N), where the online
estimate is made; the bound is the numerical Fisher matrix of the estimator's own measurement
model (the three markers at 0.5 mm and F_N at 1 N) over the WHOLE session it has seen, with
the initial board state as nuisance (the previous bound used only the last 2 s, less data
than the estimator had, so ratios fell below 1). The bound without the force channel is
printed for F_A and T_A too (the same-phase model: is F_A observable from the markers alone?).
Usage: python benchmarks/accuracy.py [--short] [--seeds N] [--duration S]
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from skate_ros.core.board.caster import BoardParams, CasterBoard, SineInputs
from skate_ros.core.board.chirp import ChirpInputs
from skate_ros.core.estimation.estimator import OnlineEstimator
from skate_ros.core.interfaces import SINE_FIT_KEYS
from skate_ros.core.identification.paper_fit import paper_fit
from skate_ros.core.board.rider import RiderParams, joint_positions, simulate_session
from skate_ros.core.estimation.estimator import FIT_SLICE
from skate_ros.core.estimation.sinefit import fisher_crb, row_error, row_from_oscillators, wrap

SCALE = np.array([1, *(180 / math.pi,) * 5, 1, 1])   # SI -> Table 1 units
NAMES = ('f_hz', 'phi1_deg', 'phi2_deg', 'phiF_deg', 'A1_deg', 'A2_deg', 'FA_N', 'TA_Nm')
# convergence: |error| below these (Table 1 units) from then on; phases (referred to t = 0,
# so they carry t times the frequency error) are not part of it
CONVERGED = np.array([0.02, 5.0, 5.0, 5.0, 1.0, 1.0, 2.0, 0.5])


def truth_row(inputs: SineInputs) -> np.ndarray:
    return np.array([getattr(inputs, k) for k in SINE_FIT_KEYS])


def session_crb(sim, window_s: float) -> dict[str, np.ndarray]:
    """Cramer-Rao covariances (SI) of the Table 1 row, phases at the newest sample.

    Keys: 'session' (all frames, markers and F_N), 'window' (the last ``window_s``),
    'session_noF' and 'window_noF' (markers only). One Jacobian serves all four: the
    window's nuisance (the board state at its start) is a smooth invertible function of the
    session's initial state given the row, so selecting rows is the same bound.
    """
    board = sim.board
    model = CasterBoard(board)
    rp = sim.params
    dt = 1.0 / rp.rate_hz
    tr = sim.truth
    n = len(tr.t) - 1
    p0 = np.r_[truth_row(sim.inputs), tr.x[0], tr.y[0], tr.theta[0], tr.u[0]]

    def measure(p):
        row = SineInputs(*p[:8])
        traj = model.simulate(row, n * dt, dt, p[8:])
        front, rear = joint_positions(traj.x, traj.y, traj.theta, board.half_wheelbase_m)
        return np.concatenate([traj.x, traj.y, front.ravel(), rear.ravel(),
                               np.asarray(traj.inputs.force)])

    # central differences; steps ~1e-6 of each parameter's scale (round-off ~1e-10 relative)
    steps = np.array([1e-6, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-4, 1e-5, 1e-6, 1e-6, 1e-6, 1e-6])
    J = np.stack([(measure(p0 + h * e) - measure(p0 - h * e)) / (2 * h)
                  for h, e in zip(steps, np.eye(len(p0)))], axis=1)
    m = n + 1
    sig = np.r_[np.full(6 * m, rp.marker_noise_m), np.full(m, rp.force_noise_n)]
    g = np.eye(8)
    g[1:4, 0] = 2 * math.pi * tr.t[-1]      # phi_N = phi + 2 pi f t_N
    k = np.arange(m)
    last = k >= m - 1 - int(round(window_s * rp.rate_hz))
    # measurement layout: x (m), y (m), front (m x 2), rear (m x 2), force (m)
    sample = np.r_[k, k, np.repeat(k, 2), np.repeat(k, 2), k]
    channel_is_force = np.r_[np.zeros(6 * m, bool), np.ones(m, bool)]
    out = {}
    for name, sel in (('session', np.ones(7 * m, bool)), ('window', last[sample])):
        for suffix, use in (('', sel), ('_noF', sel & ~channel_is_force)):
            cov = fisher_crb(J[use], sig[use])[:8, :8]
            out[name + suffix] = g @ cov @ g.T
    return out


def newest_error(estimate: np.ndarray, truth: np.ndarray, t_n: float) -> np.ndarray:
    """row_error with the phases referred to the newest sample t_n (SI)."""
    err = row_error(estimate, truth)
    err[1:4] = wrap(err[1:4] + 2 * math.pi * t_n * err[0])
    return err


def run_online(session, truth_fn=None, with_estimator=False):
    est = OnlineEstimator.from_config()
    outs = [(f.stamp_s, est.update(f)) for f in session.frames()]
    outs = [(t, o) for t, o in outs if o is not None]
    return (outs, est) if with_estimator else outs


def ekf_row(est: OnlineEstimator, t: float) -> np.ndarray:
    """The EKF oscillators' row at session time ``t`` (what the estimator reported before)."""
    x, P = est.ekf.kf.x, est.ekf.kf.P
    return row_from_oscillators(x[FIT_SLICE], P[FIT_SLICE, FIT_SLICE], t)[0]


def bandpass_against_ekf(session, row_at, times) -> np.ndarray:
    """|error| (Table 1 units) of the band-pass row and of the EKF's row at ``times`` (s since
    the first frame): (len(times), 2, 8), NaN where the band-pass has not settled. Phases at
    the newest sample; both rows share the EKF's f and T_A."""
    est = OnlineEstimator.from_config()
    out = np.full((len(times), 2, 8), np.nan)
    t0 = float(session.t[0])
    k = 0
    for f in session.frames():
        o = est.update(f)
        t = f.stamp_s - t0
        if o is None or k >= len(times) or t < times[k]:
            continue
        truth = row_at(t)
        out[k, 1] = np.abs(newest_error(ekf_row(est, t), truth, t)) * SCALE
        if est.bandpass_row is not None:
            out[k, 0] = np.abs(newest_error(est.bandpass_row[0], truth, t)) * SCALE
        k += 1
    return out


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
    ap.add_argument('--short', action='store_true',
                    help='trials 1 and 5, 1 seed, 6 s sessions (a check that it runs)')
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--duration', type=float)
    args = ap.parse_args(argv)
    seeds = 1 if args.short else args.seeds
    args.duration = args.duration or (6.0 if args.short else 10.0)
    trials = (1, 5) if args.short else range(1, 6)
    window = OnlineEstimator.from_config().params.fit_window_s
    print(f'# accuracy: {len(trials)} trials x {seeds} seed(s), {args.duration:.0f} s sessions, '
          f'0.5 mm markers, 1 N force; phases at the newest sample; CRB of the last '
          f'{window:.0f} s and of the session')
    summary, table, bandpass_rows = [], [], []
    for trial in trials:
        base = SineInputs.from_trial(trial)
        truth = truth_row(base)
        e_on, e_pa, s_on, e_ek = [], [], [], []
        conv0, sources = [], []
        for seed in range(1, seeds + 1):
            rp = RiderParams.from_config(trial=trial, seed=seed, duration_s=args.duration)
            sim = simulate_session(rp)
            t_n = float(sim.session.t[-1])
            outs, est = run_online(sim.session, with_estimator=True)
            times = np.array([t for t, _ in outs])
            errs = np.array([row_error(o.fit, truth) for _, o in outs]) * SCALE
            e_on.append(newest_error(outs[-1][1].fit, truth, t_n) * SCALE)
            e_ek.append(newest_error(ekf_row(est, outs[-1][0] - float(sim.session.t[0])),
                                     truth, t_n) * SCALE)
            sources.append(outs[-1][1].diagnostics['row_source'])
            s_on.append(outs[-1][1].fit_sigma * SCALE)
            conv0.append(converged_after(times, errs, 0.0, times[-1] + 1, [0, 4, 5, 6, 7]))
            e_pa.append(newest_error(paper_fit(sim.session).row, truth, t_n) * SCALE)
        crbs = {k: np.sqrt(np.diag(v)) * SCALE for k, v in session_crb(sim, window).items()}
        crb, crb_s = crbs['window'], crbs['session']
        rms_on = np.sqrt(np.mean(np.square(e_on), axis=0))
        rms_pa = np.sqrt(np.mean(np.square(e_pa), axis=0))
        rms_ek = np.sqrt(np.mean(np.square(e_ek), axis=0))
        sig_on = np.sqrt(np.mean(np.square(s_on), axis=0))
        # step and drift (seed 1)
        rp = RiderParams.from_config(trial=trial, seed=1, duration_s=args.duration)
        step_t = 0.5 * args.duration
        stepped = ChirpInputs(base, step_time_s=step_t, step_hz=0.3)
        outs = run_online(simulate_session(rp, inputs=stepped).session)
        times = np.array([t for t, _ in outs])
        errs = np.array([row_error(o.fit, stepped.row_at(t)) for t, o in outs]) * SCALE
        conv_step = converged_after(times, errs, step_t, times[-1] + 1, [0, 4, 5, 6, 7])
        conv_f = converged_after(times, errs, step_t, times[-1] + 1, [0])
        drift = ChirpInputs(base, drift_hz_per_s=0.05)
        outs = run_online(simulate_session(rp, inputs=drift).session)
        lags = np.array([drift.frequency(t) - o.fit[0] for t, o in outs
                         if t > 0.5 * args.duration])
        # what the tracking band-pass adds: its row against the EKF's, after a cold start and
        # after the step (seed 1); the marker fit supplies the row from ~1.2-1.5 s on
        cold_t, step_dt = (1.2, 1.6, 2.0), (0.4, 0.8, 1.2)
        bp_cold = bandpass_against_ekf(simulate_session(rp).session, lambda t: truth, cold_t)
        bp_step = bandpass_against_ekf(simulate_session(rp, inputs=stepped).session,
                                       stepped.row_at, [step_t + d for d in step_dt])
        bandpass_rows.append((trial, cold_t, bp_cold, step_dt, bp_step))
        print(f'\n## trial {trial}: cold-start convergence {np.nanmax(conv0):.2f} s (worst seed), '
              f'after +0.3 Hz step {conv_step:.2f} s (f alone {conv_f:.2f} s), drift lag mean '
              f'{lags.mean() * 1e3:.1f} mHz, max |lag| {np.abs(lags).max() * 1e3:.1f} mHz')
        print('row source of the final estimate: ' + ', '.join(
            f'{name} {sources.count(name)}' for name in sorted(set(sources))))
        print(f"{'param':9s} {'truth':>9s} {'online':>9s} {'sigma':>9s} {'EKF row':>9s} "
              f"{'ekf/win':>7s} {'paper':>9s} "
              f"{'CRBwin':>9s} {'on/win':>7s} {'pa/win':>7s} {'CRBses':>9s} {'on/ses':>7s} "
              f"{'win noF':>9s} {'ses noF':>9s}")
        for k, name in enumerate(NAMES):
            print(f'{name:9s} {truth[k] * SCALE[k]:9.3f} {rms_on[k]:9.4f} {sig_on[k]:9.4f} '
                  f'{rms_ek[k]:9.4f} {rms_ek[k] / crb[k]:7.2f} {rms_pa[k]:9.3f} {crb[k]:9.3g} {rms_on[k] / crb[k]:7.2f} '
                  f'{rms_pa[k] / crb[k]:7.1f} {crb_s[k]:9.3g} {rms_on[k] / crb_s[k]:7.0f} '
                  f"{crbs['window_noF'][k]:9.3g} {crbs['session_noF'][k]:9.3g}")
        table.append((trial, rms_on, rms_pa, rms_on / crb, rms_ek, rms_ek / crb))
        summary.append((trial, rms_on[7] / abs(truth[7]), rms_pa[7] / abs(truth[7]),
                        np.nanmax(conv0), conv_step, lags.mean(), np.abs(lags).max()))
    print('\n## T_A relative error (online, paper), convergence (cold, step) s, drift lag mHz')
    for trial, on, pa, c0, cs, lm, lx in summary:
        print(f'trial {trial}: T_A {on * 100:5.1f} % {pa * 100:5.1f} %   converge {c0:.2f} '
              f'{cs:.2f}   lag {lm * 1e3:.1f} (max {lx * 1e3:.1f})')
    print('\n## tracking band-pass row / EKF row, |error| at times after a cold start and '
          'after the +0.3 Hz step (seed 1; phases at the newest sample; amplitudes and phases '
          'only: f and T_A are the EKF\'s in both; "-" = not settled)')
    print(f"{'trial':5s} {'when':>12s} " + ' '.join(f'{n:>13s}' for n in NAMES[1:6]))
    for trial, cold_t, bp_cold, step_dt, bp_step in bandpass_rows:
        for label, ts, errs in (('start +', cold_t, bp_cold), ('step +', step_dt, bp_step)):
            for t, e in zip(ts, errs):
                cells = ' '.join('            -' if not np.isfinite(e[0, j])
                                 else f'{e[0, j]:6.2f}/{e[1, j]:6.2f}' for j in range(1, 6))
                print(f'{trial:5d} {label + f"{t:.1f} s":>12s} {cells}')
    print(f'\n## markdown: RMS online / paper (newest-sample phases), then online / CRB of the '
          f'last {window:.0f} s')
    print('| trial | ' + ' | '.join(NAMES) + ' |')
    print('|---' * (len(NAMES) + 1) + '|')
    for trial, on, pa, ratio, ek, rek in table:
        print(f'| {trial} | ' + ' | '.join(f'{a:.3g}/{c:.3g}/{b:.3g}'
                                           for a, b, c in zip(on, pa, ek)) + ' |')
    print('(entries: online / EKF row / paper)')
    for trial, on, pa, ratio, ek, rek in table:
        print(f'| {trial} | ' + ' | '.join(f'{r:.2f} ({q:.3g})' for r, q in zip(ratio, rek))
              + ' |')
    print('(CRB ratio entries: online (EKF row))')
    return 0


if __name__ == '__main__':
    sys.exit(main())
