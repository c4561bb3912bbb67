"""skate-ros mujoco-session: the MuJoCo caster board recorded as a mocap session, with its truth,
compared with Ito's reduced model (docs/MUJOCO.md)."""
from __future__ import annotations

import argparse

from .jsonout import print_json

from skate_ros.core.errors import SkateError

HELP = ('simulate the caster board in MuJoCo, write the session (C3D, CSV or MCAP by extension) '
        'and its truth JSON, compare with the reduced model')


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--trial', type=int, help='Table 1 trial (1-5); default from the config')
    p.add_argument('--duration', type=float, help='session length with the inputs on, s')
    p.add_argument('--coast', type=float,
                   help='then let go for this long (casters straight, no F_N, T), s')
    p.add_argument('--out', help='session file: .c3d, .csv, .mcap or a bag directory name')
    p.add_argument('--config', default='mujoco_board.yaml',
                   help='MuJoCo board parameters (config/mujoco_board.yaml)')
    p.add_argument('--ablations', action='store_true',
                   help='also run the ablations that switch the extra effects off one by one')
    p.add_argument('--json', action='store_true', help='print the comparison as JSON')


def run(args: argparse.Namespace) -> int:
    try:
        import mujoco  # noqa: F401  (an optional dependency: the `mujoco` extra)
    except ModuleNotFoundError:
        raise SkateError("mujoco-session needs MuJoCo: pip install '.[mujoco]' "
                         '(or pip install -r requirements.txt)') from None
    from skate_ros.core.board.caster import BoardParams, SineInputs
    from ..mujoco_board.compare import ablations, compare
    from ..mujoco_board.model import MujocoBoardParams
    from ..mujoco_board.record import contact_summary, write_outputs
    from ..mujoco_board.run import session_inputs, simulate

    overrides = {k: v for k, v in (('trial', args.trial), ('duration_s', args.duration),
                                   ('coast_s', args.coast)) if v is not None}
    params = MujocoBoardParams.from_config(args.config, **overrides)
    board = BoardParams.from_config()
    table_row = SineInputs.from_trial(params.trial)
    inputs, duration = session_inputs(params, table_row)
    result = simulate(board, params, inputs, duration)
    report = {'trial': params.trial, 'comparison': compare(result, board, params, inputs).table(),
              'contact_summary': contact_summary(result), 'energy_J': result.ledger}
    if args.out:
        session_path, truth_path = write_outputs(result, board, params, args.out, table_row,
                                                 params.trial)
        report['written'] = [str(session_path), str(truth_path)]
    if args.ablations:
        report['ablations'] = ablations(board, params, inputs, duration)
    if args.json:
        print_json(report)
        return 0
    print(f"trial {params.trial}: MuJoCo vs reduced model (dx, dy: m; dtheta: deg)")
    for row in report['comparison']:
        print(f"  t={row['t_s']:.2f}  x {row['x_mujoco_m']:.3f} vs {row['x_reduced_m']:.3f}  "
              f"dx {row['dx_m']:+.3f}  dy {row['dy_m']:+.4f}  dtheta {row['dtheta_deg']:+.2f}")
    for name, item in report.get('ablations', {}).items():
        print(f"  {name:<24s} dx_end {item['end']['dx_m']:+.3f} m  "
              f"slip rms {item['slip_lat_rms_mps'] * 1e3:.1f} mm/s")
    for path in report.get('written', []):
        print(f'wrote {path}')
    return 0
