"""The ``skate-ros`` command: one subcommand per module in :mod:`skate_ros.cli`.

Each subcommand module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int`` (an exit code). A caught :class:`SkateError` prints ``ERROR: ...`` and
exits 2; nothing else is swallowed.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from skate_ros.core.errors import SkateError

# subcommand name -> module under skate_ros.cli
COMMANDS = {
    'demo': 'demo',
    'simulate': 'simulate',
    'wobble': 'wobble',
    'fit': 'fit',
    'analyze': 'analyze',
    'replay': 'replay',
    'natnet-server': 'natnet_server',
    'qtm-server': 'qtm_server',
    'bag-info': 'bag_info',
    'bag-repair': 'bag_repair',
    'warn-eval': 'warn_eval',
    'mujoco-session': 'mujoco_session',
    'top': 'top',
    'archive': 'archive',
    'view': 'view',
    'wearable-sim': 'wearable_sim',
}


def _load(module: str):
    return importlib.import_module(f'{__package__}.{module}')


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='skate-ros', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name, module in COMMANDS.items():
        mod = _load(module)
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args._run(args) or 0)
    except SkateError as exc:
        print(f'ERROR: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
