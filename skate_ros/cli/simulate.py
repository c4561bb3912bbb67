"""skate-ros simulate: a simulated session written as MCAP, C3D or CSV, with its ground truth."""
from __future__ import annotations

import argparse
from pathlib import Path

HELP = 'simulate a rider session and write it (MCAP, C3D or CSV by extension) plus truth JSON'


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--trial', type=int, help='Table 1 trial (1-5); default from the rider config')
    p.add_argument('--duration', type=float, help='session length, s')
    p.add_argument('--out', required=True,
                   help='output: .mcap, .c3d, .csv, or a directory name for a rosbag2 bag')
    p.add_argument('--config', default='rider.yaml', help='rider parameters (config/rider.yaml)')
    p.add_argument('--seed', type=int, help='noise seed')
    p.add_argument('--rider', help='how far from a metronome the rider pumps: a preset of '
                                   'config/rider_realism.yaml (none, mild, realistic, strong)')
    p.add_argument('--effect', action='append', default=[], metavar='JSON',
                   help='an effect the simulated world has, e.g. '
                        '\'{"kind": "aero_drag", "parameters": {"c_d": 0.4}}\' (repeatable)')


def truth_path(out: str | Path) -> Path:
    """Where the ground truth of session ``out`` goes: ``<name>.truth.json`` beside it."""
    out = Path(out)
    stem = out.name[:-len(out.suffix)] if out.suffix else out.name
    return out.with_name(stem + '.truth.json')


def run(args: argparse.Namespace) -> int:
    from skate_ros.core.board.rider import RiderParams, simulate_session
    from ..formats import write_session

    overrides = {k: v for k, v in (('trial', args.trial), ('duration_s', args.duration),
                                   ('seed', args.seed), ('rider', args.rider))
                 if v is not None}
    if args.effect:
        overrides['effects'] = list(args.effect)
    sim = simulate_session(RiderParams.from_config(args.config, **overrides))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_session(sim.session, args.out)
    sim.write_truth(truth_path(args.out))
    s = sim.session
    print(f'wrote {args.out}: {len(s)} frames at {s.rate_hz:g} Hz, labels {list(s.labels)}, '
          f'force {s.force_label}; truth in {truth_path(args.out)}')
    return 0
