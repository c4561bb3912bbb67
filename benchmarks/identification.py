"""Residual analysis at the detection limit: false effects, detection thresholds, wheel inertia,
slopes, held-out sessions and runtime of `skate-ros analyze`'s whole-session likelihood.

Sections (docs/ANALYSIS.md quotes the recorded figures):

- clean: sessions of trials 1-5 without effects (the simulated rider): effects found (must be 0).
- thresholds: per (trial, effect), the 50 % detection threshold predicted by the Fisher information
  at a clean session (``detectable``), then the likelihood-ratio test of that candidate run on
  sessions with the effect at exactly that size: the detection rate (0.5 if the bound is
  right) and the measured threshold from the mean LR (noncentral chi2: lambda = E[LR] - k,
  threshold = size * sqrt(lambda_50 / lambda)).
- wheel inertia: the unbounded m_w on clean sessions; m_w = J / r^2 with J = 4e-4 kg m^2 on trial 2.
- uphill: 2 deg slopes against the travel on trials 4 and 5, through the whole selection loop.
- held-out: sessions from :func:`held_out_session`, a generator written here and not used to
  tune anything (scipy's adaptive DOP853 on the model's equations, its own marker and noise
  code, random start pose and speed), through the whole selection loop.
- from rest: the same generator with the board started at u0 = 0, Coulomb resistance or none.
- runtime: CPU time of `analyze_session` on a 10 s session (one thread).
- sessions: CPU time of `analyze_session` on every shipped case (test/data/analysis) and MuJoCo
  session (test/data/mujoco), per 10 s of session (the target: at most 60 s).
"""
from __future__ import annotations

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')  # one core, as the runtime target says
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from skate_ros.core.board.caster import BoardParams, SineInputs  # noqa: E402
from skate_ros.core.board.effects import GRAVITY_MPS2, effect_from_dict  # noqa: E402
from skate_ros.core.board.inertial import InertialCasterBoard  # noqa: E402
from skate_ros.core.board.rider import RiderParams, simulate_session  # noqa: E402
from skate_ros.core.identification import likelihood as lk  # noqa: E402
from skate_ros.core.identification.analysis import (CANDIDATE_KINDS, SelectionParams,  # noqa: E402
                                                    WholeSession, analyze_session,
                                                    select_effects)
from skate_ros.core.identification.identify import Identifier  # noqa: E402
from skate_ros.core.interfaces import Session  # noqa: E402

WHEEL_RADIUS_M = 0.035  # the MuJoCo board's caster wheel (docs/MUJOCO.md): m_w = J / r^2


def rider_session(trial: int, duration: float, seed: int, effects=()) -> Session:
    params = RiderParams.from_config(trial=trial, duration_s=duration, seed=seed,
                                     effects=[json.dumps(e) for e in effects])
    return simulate_session(params).session


def held_out_session(trial: int, duration: float, seed: int, effects=(), noise_m: float = 5e-4,
                     noise_f: float = 1.0, rate_hz: float = 120.0,
                     start_speed_mps: float | None = None) -> Session:
    """A session from an independent generator: DOP853 (rtol 1e-10) on InertialCasterBoard's
    equations, random start pose and speed (``start_speed_mps`` if given: 0 starts the board
    from rest), markers at the joints (plus a marker_offset effect's offset), the force delayed
    by a force_time_offset effect, Gaussian noise."""
    rng = np.random.default_rng(1000 + seed)
    board = BoardParams.from_config()
    objs = [effect_from_dict(e) for e in effects]
    model = InertialCasterBoard(board, objs, 0.3)
    inputs = SineInputs.from_trial(trial)
    start = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-0.5, 0.5), rng.uniform(0.5, 1.0))
    if start_speed_mps is not None:
        start = start[:3] + (start_speed_mps,)
    t = np.arange(int(round(duration * rate_hz)) + 1) / rate_hz
    sol = solve_ivp(lambda tt, s: model.derivative(s, inputs(tt)), (0.0, t[-1]), start,
                    method='DOP853', t_eval=t, rtol=1e-10, atol=1e-12)
    x, y, th = sol.y[0], sol.y[1], sol.y[2]
    offset = next((e.offset_m for e in objs if e.kind == 'marker_offset'), (0.0, 0.0))
    dt = next((e.dt_s for e in objs if e.kind == 'force_time_offset'), 0.0)
    markers = np.zeros((len(t), 3, 3))
    markers[:, 0, 0], markers[:, 0, 1] = x, y
    d = board.half_wheelbase_m
    for i, sign in ((1, 1.0), (2, -1.0)):
        bx, by = sign * d + offset[0], offset[1]
        markers[:, i, 0] = x + np.cos(th) * bx - np.sin(th) * by
        markers[:, i, 1] = y + np.sin(th) * bx + np.cos(th) * by
    markers[:, :, 2] = 0.15
    markers += rng.normal(0.0, noise_m, markers.shape)
    force = np.asarray(inputs(t - dt).force) + rng.normal(0.0, noise_f, len(t))
    return Session(rate_hz=rate_hz, labels=('board', 'front', 'rear'), t=t,
                   frame_numbers=np.arange(len(t)), markers=markers, force_n=force,
                   force_label='FN', meta={'source': 'held-out generator'})


def selection(session: Session, **overrides):
    """The decision path of analyze (rounds until nothing is significant), no floor."""
    sel = SelectionParams.from_config(floor_replicates=0, **overrides)
    idf = Identifier(session)
    ws = WholeSession(idf, sel, lambda _m: None)
    final, rounds, ambiguous = select_effects(ws, sel)
    return final, rounds, ambiguous, ws


def single_test(session: Session, kind: str, sel: SelectionParams):
    """The round-1 likelihood-ratio test of one candidate: (LR, null fit, alternative fit)."""
    idf = Identifier(session)
    ws = WholeSession(idf, sel, lambda _m: None)
    null = ws.polish(ws(()))
    alt = ws((kind,), null)
    return lk.likelihood_ratio(null, alt), null, alt


def slope_effect(angle: float, direction: float) -> dict:
    return {'kind': 'ground_slope', 'parameters': {'angle_rad': angle, 'direction_rad': direction}}


THRESHOLDS = [  # (trial, label, kind, detectable key, effect maker from the size)
    (3, 'slope along x', 'ground_slope', 'angle_x_rad', lambda s: slope_effect(s, 0.0)),
    (3, 'slope across (y)', 'ground_slope', 'angle_y_rad', lambda s: slope_effect(s, 0.5 * math.pi)),
    (5, 'slope along x', 'ground_slope', 'angle_x_rad', lambda s: slope_effect(s, 0.0)),
    (5, 'slope across (y)', 'ground_slope', 'angle_y_rad', lambda s: slope_effect(s, 0.5 * math.pi)),
    (3, 'viscous c_v', 'rolling_resistance_viscous', 'c_v',
     lambda s: {'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': s}}),
    (3, 'yaw damping c_yaw', 'yaw_damping', 'c_yaw',
     lambda s: {'kind': 'yaw_damping', 'parameters': {'c_yaw': s}}),
]


def run_thresholds(duration: float, seeds: int, lines: list[str]) -> None:
    sel = SelectionParams.from_config(floor_replicates=0)
    level = sel.significance_level / len(CANDIDATE_KINDS)
    lines += ['| trial | effect | Fisher 50 % threshold | detected at it | measured 50 % '
              'threshold | ratio |', '|---|---|---|---|---|---|']
    for trial, label, kind, key, make in THRESHOLDS:
        # the Fisher bound at a clean session of this trial
        _, null, _ = single_test(rider_session(trial, duration, 900), kind, sel)
        info = lk.score_tests(null, [kind]).information[kind]
        size = lk.detectable(kind, info, level, null.data.board)[key]
        dof = len(lk.kind_names(kind))
        crit = stats.chi2.isf(level, dof)
        lam50 = lk.detection_noncentrality(dof, level)
        lrs = []
        for seed in range(seeds):
            lr, _, _ = single_test(rider_session(trial, duration, seed, [make(size)]), kind, sel)
            lrs.append(lr)
        lrs = np.array(lrs)
        lam = max(float(np.mean(lrs)) - dof, 1e-9)
        measured = size * math.sqrt(lam50 / lam)
        unit = ' deg' if 'angle' in key else ''
        show = (lambda v: f'{math.degrees(v):.4f}{unit}') if unit else (lambda v: f'{v:.4g}')
        lines.append(f'| {trial} | {label} | {show(size)} | {np.mean(lrs > crit) * 100:.0f} % '
                     f'of {seeds} | {show(measured)} | {measured / size:.2f} |')
        print(lines[-1], flush=True)


def run_clean(duration: float, seeds: int, trials, lines: list[str]) -> None:
    lines += ['| trial | seeds | effects found | largest round-1 LR (candidate) |', '|---|---|---|---|']
    for trial in trials:
        found, worst = [], (0.0, '')
        for seed in range(seeds):
            final, rounds, _, _ = selection(rider_session(trial, duration, 100 + seed))
            found += list(final.kinds)
            for kind, sc in rounds[0]['candidates'].items():
                worst = max(worst, (sc['lr'], kind))
        lines.append(f'| {trial} | {seeds} | {", ".join(found) or "none"} | '
                     f'{worst[0]:.1f} ({worst[1]}) |')
        print(lines[-1], flush=True)


def run_wheel_inertia(duration: float, seeds: int, lines: list[str]) -> None:
    sel = SelectionParams.from_config(floor_replicates=0)
    lines += ['| session | m_w truth kg | unbounded m_w (mean +- sd over seeds) | mean fit sigma | '
              'mean / sigma |', '|---|---|---|---|---|']
    for trial in (1, 3, 5):
        est, sig = [], []
        for seed in range(seeds):
            _, null, alt = single_test(rider_session(trial, duration, 200 + seed), 'wheel_inertia',
                                       sel)
            est.append(alt.values['m_w_kg'])
            sig.append(alt.sigma['m_w_kg'])
        lines.append(f'| trial {trial} clean, {duration:g} s | 0 | {np.mean(est):+.4f} +- '
                     f'{np.std(est):.4f} | {np.mean(sig):.4f} | '
                     f'{np.mean(est) / np.mean(sig):+.2f} |')
        print(lines[-1], flush=True)
    m_w = 4e-4 / WHEEL_RADIUS_M ** 2
    wheel = {'kind': 'wheel_inertia', 'parameters': {'m_w_kg': m_w}}
    for seed in range(min(seeds, 2)):
        session = held_out_session(2, 10.0, seed, [wheel])
        final, _, _, ws = selection(session)
        fit = ws(('wheel_inertia',))
        lines.append(f'| trial 2, 10 s, J = 4e-4 (held-out seed {seed}) | {m_w:.4f} | '
                     f'{fit.values["m_w_kg"]:.4f} ({(fit.values["m_w_kg"] / m_w - 1) * 100:+.1f} %) '
                     f'| {fit.sigma["m_w_kg"]:.4f} | selected: {", ".join(final.kinds) or "none"} |')
        print(lines[-1], flush=True)


def describe(final) -> str:
    from skate_ros.core.identification.analysis import as_model_fit
    fit = as_model_fit(final, final.data.board)
    parts = []
    for kind in final.kinds:
        params, _ = fit.effect_parameters(kind)
        vals = ', '.join(f'{k} {v:.4g}' if not isinstance(v, list) else
                         f'{k} [{v[0]:.4g}, {v[1]:.4g}]' for k, v in params.items())
        parts.append(f'{kind} ({vals})')
    return '; '.join(parts) or 'none'


def run_uphill(duration: float, lines: list[str]) -> None:
    lines += ['| trial | truth | found | ambiguous |', '|---|---|---|---|']
    for trial in (4, 5):
        for seed in (0, 1):
            eff = slope_effect(math.radians(2.0), math.pi)  # descends towards -x: uphill
            final, _, amb, _ = selection(held_out_session(trial, duration, 50 + seed, [eff]))
            lines.append(f'| {trial} (held-out seed {seed}) | slope 2 deg uphill (direction '
                         f'{math.pi:.4f} rad) | {describe(final)} | '
                         f'{"; ".join(a["kinds"][0] + "/" + a["kinds"][1] for a in amb) or "-"} |')
            print(lines[-1], flush=True)


HELD_OUT = [
    (1, [{'kind': 'rolling_resistance_viscous', 'parameters': {'c_v': 0.8}}]),
    (2, [slope_effect(math.radians(0.7), 2.0)]),
    (3, [{'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 0.6}}]),
    (4, [{'kind': 'marker_offset', 'parameters': {'offset_m': [0.02, -0.015]}}]),
    (5, [{'kind': 'force_time_offset', 'parameters': {'dt_s': 0.02}},
         {'kind': 'yaw_damping', 'parameters': {'c_yaw': 0.3}}]),
    (3, []),
]


def run_held_out(duration: float, lines: list[str]) -> None:
    lines += ['| trial | truth | found |', '|---|---|---|']
    for i, (trial, effects) in enumerate(HELD_OUT):
        final, _, _, _ = selection(held_out_session(trial, duration, 70 + i, effects))
        truth = '; '.join(f'{e["kind"]} {e["parameters"]}' for e in effects) or 'none'
        lines.append(f'| {trial} | {truth} | {describe(final)} |')
        print(lines[-1], flush=True)


# Boards started from rest (u0 = 0), where dry friction's sign(u) is not differentiable
# (effects.smooth_sign): Coulomb at the MuJoCo axle's size and above, and a clean session
FROM_REST = [
    (5, [{'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 0.12}}]),
    (5, [{'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 0.3}}]),
    (1, [{'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 0.4}}]),
    (4, [{'kind': 'rolling_resistance_coulomb', 'parameters': {'f_c': 0.3}}]),
    (2, []),
]


def run_from_rest(duration: float, lines: list[str]) -> None:
    from skate_ros.core.identification.analysis import detectable_effects
    sel = SelectionParams.from_config(floor_replicates=0)
    lines += ['| trial | truth | found | ambiguous | detectable f_c (50 %) |',
              '|---|---|---|---|---|']
    for i, (trial, effects) in enumerate(FROM_REST):
        final, _, amb, _ = selection(held_out_session(trial, duration, 90 + i, effects,
                                                      start_speed_mps=0.0))
        truth = '; '.join(f'{e["kind"]} {e["parameters"]}' for e in effects) or 'none'
        det = detectable_effects(final, sel)['rolling_resistance_coulomb']['f_c']
        lines.append(f'| {trial} | {truth} | {describe(final)} | '
                     f'{"; ".join(a["kinds"][0] + "/" + a["kinds"][1] for a in amb) or "-"} | '
                     f'{det:.3g} N |')
        print(lines[-1], flush=True)


def run_runtime(lines: list[str], duration: float) -> None:
    session = rider_session(5, duration, 7)
    start = time.process_time()
    wall = time.monotonic()
    result = analyze_session(session)
    cpu = time.process_time() - start
    lines.append(f'- analyze_session on a {duration:g} s trial-5 session (floor included): '
                 f'{cpu:.1f} s CPU ({cpu * 10.0 / duration:.1f} s per 10 s of session), '
                 f'{time.monotonic() - wall:.1f} s wall; effects: '
                 f'{[e["kind"] for e in result.effects] or "none"}')
    print(lines[-1], flush=True)


DATA = Path(__file__).resolve().parents[1] / 'test' / 'data'
SESSIONS = [f'analysis/case_{c}.c3d' for c in 'abcdefghij'] + [
    'mujoco/trial5.c3d', 'mujoco/trial5_10s.c3d', 'mujoco/trial5_coast.c3d']


def run_sessions(lines: list[str], names=SESSIONS) -> None:
    """One row per session: its length, analyze_session's CPU and wall time (floor included),
    the CPU time per 10 s of session, and what it found."""
    from skate_ros.formats import read_session
    lines += ['| session | length | CPU | wall | CPU per 10 s of session | effects |',
              '|---|---|---|---|---|---|']
    for name in names:
        session = read_session(DATA / name)
        length = float(session.t[-1] - session.t[0])
        start, wall = time.process_time(), time.monotonic()
        result = analyze_session(session)
        cpu, wall = time.process_time() - start, time.monotonic() - wall
        kinds = ', '.join(e['kind'] for e in result.effects) or 'none'
        lines.append(f'| {name} | {length:.1f} s | {cpu:.1f} s | {wall:.1f} s | '
                     f'{cpu * 10.0 / length:.1f} s | {kinds} |')
        print(lines[-1], flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='one clean session and the runtime')
    ap.add_argument('--seeds', type=int, default=20, help='seeds per threshold (full run)')
    ap.add_argument('--only', nargs='*', default=None,
                    help='sections: clean thresholds wheel uphill held_out from_rest runtime '
                         'sessions')
    args = ap.parse_args(argv)
    lines: list[str] = []
    if args.short:
        print('clean trial 3, 4 s, seed 100:', flush=True)
        run_clean(4.0, 1, (3,), lines)
        run_runtime(lines, 4.0)
        run_sessions(lines, ['mujoco/trial5.c3d'])
        return 0
    sections = args.only or ['clean', 'thresholds', 'wheel', 'uphill', 'held_out', 'from_rest',
                             'runtime', 'sessions']
    if 'clean' in sections:
        lines += ['## Clean sessions (simulated rider, 8 s, 0.5 mm, 1 N)', '']
        run_clean(8.0, 4, (1, 2, 3, 4, 5), lines)
    if 'thresholds' in sections:
        lines += ['', f'## Detection thresholds (8 s; {args.seeds} seeds at the Fisher threshold)',
                  '']
        run_thresholds(8.0, args.seeds, lines)
    if 'wheel' in sections:
        lines += ['', '## Wheel inertia', '']
        run_wheel_inertia(8.0, 4, lines)
    if 'uphill' in sections:
        lines += ['', '## 2 deg uphill (held-out generator, 8 s)', '']
        run_uphill(8.0, lines)
    if 'held_out' in sections:
        lines += ['', '## Held-out sessions (held-out generator, 8 s)', '']
        run_held_out(8.0, lines)
    if 'from_rest' in sections:
        lines += ['', '## From rest (held-out generator, 8 s, u0 = 0)', '']
        run_from_rest(8.0, lines)
    if 'runtime' in sections:
        lines += ['', '## Runtime', '']
        run_runtime(lines, 10.0)
    if 'sessions' in sections:
        lines += ['', '## Per session (CPU time per 10 s of session; target <= 60 s)', '']
        run_sessions(lines)
    if not args.only:
        from record import record
        path = record('identification', 'Residual analysis at the detection limit',
                      '\n'.join(lines))
        print(f'wrote {path}')
    else:
        print('\n'.join(lines))
    return 0


if __name__ == '__main__':
    sys.exit(main())
