"""``skate-ros qtm-server``: serve a session the way Qualisys QTM's real-time interface does.

Serves a recorded or simulated session file (``--session PATH``, read with
:func:`skate_ros.formats.read_session`) over the QTM RT protocol on TCP, so that the bridge's
``qualisys`` source (or any qtm-rt client) can be tried without QTM. Defaults come from
config/qualisys.yaml's ``server`` section; the flags override them.
"""
from __future__ import annotations

import argparse
import sys

from skate_ros.core.errors import ParameterError
from .serving import serve_until_done

HELP = 'serve a session as a Qualisys QTM real-time stream on TCP (simulator)'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..qualisys.server import QtmServerParams
    try:   # the defaults shown are config/qualisys.yaml's
        d = QtmServerParams.load()
    except Exception:  # noqa: BLE001 - a broken config is reported when serving, not here
        d = None

    def default(value) -> str:
        return f' (default: {value})' if d is not None else ''

    parser.add_argument('--session', help='session file to serve: C3D, CSV or MCAP bag '
                        '(anything read_session reads); required')
    parser.add_argument('--config', help='qualisys YAML with a server section '
                        '(default: config/qualisys.yaml)')
    parser.add_argument('--rate', type=float, metavar='HZ',
                        help="frames per second, Hz (default: the session's own rate)")
    parser.add_argument('--host', help='bind address; 0.0.0.0 = every interface'
                        + default(d and d.host))
    parser.add_argument('--port', type=int, help="TCP port (QTM's little-endian RT port), 0 = "
                        'ephemeral' + default(d and d.port))
    parser.add_argument('--up-axis', choices=['y', 'z'],
                        help='axes of the stream' + default(d and d.up_axis))
    parser.add_argument('--units', choices=['m', 'mm'],
                        help='length unit of the stream' + default(d and d.length_unit))
    parser.add_argument('--linger', type=float, default=0.0, metavar='S',
                        help='keep answering commands this long after the last frame, s '
                        '(default: 0)')


def run(args: argparse.Namespace) -> int:
    if not args.session:
        raise ParameterError('qtm-server: give --session PATH')
    from ..formats import read_session   # lazily: the formats layer is heavy
    from ..process import freeze_heap
    from ..qualisys.server import QtmServer, QtmServerParams
    session = read_session(args.session)
    over = {'rate_hz': args.rate if args.rate is not None else float(session.rate_hz),
            'host': args.host, 'port': args.port, 'up_axis': args.up_axis,
            'length_unit': args.units}
    params = QtmServerParams.load(args.config, **{k: v for k, v in over.items()
                                                  if v is not None})
    server = QtmServer(session.frames(), session.labels, params)
    freeze_heap()   # no full collection walking start-up's heap between two frames
    server.start()
    print(f'qtm-server: QTM RT on {params.host}:{server.port}, {params.rate_hz:g} Hz, '
          f'{params.up_axis}-up, {params.length_unit}, labels {", ".join(session.labels)}',
          file=sys.stderr)
    return serve_until_done(server, args.linger, 'qtm-server')
