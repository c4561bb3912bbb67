"""``skate-ros natnet-server``: serve a session over NatNet (Motive-like) with optional faults.

Serves a recorded or simulated session file (``--session PATH``, read with
:func:`skate_ros.formats.read_session`), or the MarkerFrames a caller passes to :func:`serve`.
Defaults come from config/natnet.yaml; the flags below override them.
"""
from __future__ import annotations

import argparse
import sys
from typing import Iterable, Sequence

from skate_ros.core.errors import ParameterError
from .serving import serve_until_done
from skate_ros.core.interfaces import MarkerFrame

HELP = 'serve a session as an OptiTrack NatNet stream on UDP (simulator, with fault injection)'


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(',') if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected comma-separated frame numbers: {text!r}')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..natnet.packets import SUPPORTED_VERSIONS, version_text
    from ..natnet.server import FaultParams, ServerParams
    try:   # the defaults shown are config/natnet.yaml's
        d, f = ServerParams.load(), FaultParams.load()
    except Exception:  # noqa: BLE001 - a broken config is reported when serving, not here
        d = f = None

    def default(text: str) -> str:
        return f' (default: {text})' if d is not None else ''

    versions = [version_text(v) for v in SUPPORTED_VERSIONS]
    parser.add_argument('--session', help='session file to serve: C3D, CSV or MCAP bag '
                        '(anything read_session reads); required')
    parser.add_argument('--config', help='natnet YAML with server and faults sections '
                        '(default: config/natnet.yaml)')
    parser.add_argument('--rate', type=float, metavar='HZ',
                        help='frames per second, Hz (default: the session\'s own rate)')
    parser.add_argument('--host', help='bind address of both sockets; 0.0.0.0 = every '
                        'interface' + default(d and d.host))
    parser.add_argument('--command-port', type=int, metavar='PORT',
                        help='UDP command port, 0 = ephemeral' + default(d and d.command_port))
    parser.add_argument('--data-port', type=int, metavar='PORT',
                        help='UDP data port (the group\'s port with --multicast), 0 = '
                        'ephemeral' + default(d and d.data_port))
    parser.add_argument('--natnet-version', choices=versions,
                        help='stream layout for clients that ask for none or for one not '
                        'served, and for multicast; a unicast client asking for one of '
                        f'{", ".join(versions)} gets it'
                        + default(d and version_text(d.version)))
    parser.add_argument('--up-axis', choices=['y', 'z'],
                        help='axes of the stream' + default(d and d.up_axis))
    parser.add_argument('--units', choices=['m', 'mm'],
                        help='length unit of the stream' + default(d and d.length_unit))
    parser.add_argument('--multicast', action='store_true',
                        help='send frames to the multicast group instead of to each client'
                        + default(d and f'{d.multicast_address}, '
                                  f'{"on" if d.multicast else "off"}'))
    parser.add_argument('--start', choices=['immediate', 'connect', 'modeldef'],
                        help='when streaming starts: at once, at the first CONNECT, or at the '
                        'first model request' + default(d and d.start_trigger))
    parser.add_argument('--linger', type=float, default=0.0, metavar='S',
                        help='keep answering requests this long after the last frame, s '
                        '(default: 0)')
    faults = parser.add_argument_group('faults (config/natnet.yaml faults section)')
    faults.add_argument('--seed', type=int, help='seed of the random faults'
                        + default(f and f.seed))
    faults.add_argument('--drop-probability', type=float, metavar='P',
                        help='chance 0-1 that a frame is not sent'
                        + default(f and f.drop_probability))
    faults.add_argument('--occlusion-probability', type=float, metavar='P',
                        help='chance 0-1 that a marker is sent occluded in a frame'
                        + default(f and f.occlusion_probability))
    what = {'skip': 'never sent', 'truncate': 'sent cut short (header fixed up)',
            'bad-count': 'sent with a marker-set count of 2^31-1',
            'garbage': 'sent as random bytes after the header'}
    for name, effect in what.items():
        faults.add_argument(f'--{name}-frames', type=_ints, metavar='N,N,...',
                            help=f'frame numbers {effect} (default: none)')


def _overrides(args: argparse.Namespace) -> tuple[dict, dict]:
    server = {'rate_hz': args.rate, 'host': args.host, 'command_port': args.command_port,
              'data_port': args.data_port, 'up_axis': args.up_axis,
              'length_unit': args.units, 'start_trigger': args.start,
              'multicast': True if args.multicast else None}
    if args.natnet_version:
        major, minor = args.natnet_version.split('.')
        server.update(natnet_major=int(major), natnet_minor=int(minor))
    faults = {'seed': args.seed, 'drop_probability': args.drop_probability,
              'occlusion_probability': args.occlusion_probability,
              'skip_frames': args.skip_frames, 'truncate_frames': args.truncate_frames,
              'bad_count_frames': args.bad_count_frames, 'garbage_frames': args.garbage_frames}
    drop_none = lambda d: {k: v for k, v in d.items() if v is not None}  # noqa: E731
    return drop_none(server), drop_none(faults)


def serve(frames: Iterable[MarkerFrame], labels: Sequence[str] | None,
          args: argparse.Namespace) -> int:
    """Serve ``frames`` with the settings in ``args`` until they run out (or Ctrl-C)."""
    from ..natnet.server import FaultParams, NatNetServer, ServerParams
    from ..process import freeze_heap
    server_over, fault_over = _overrides(args)
    params = ServerParams.load(args.config, **server_over)
    faults = FaultParams.load(args.config, **fault_over)
    server = NatNetServer(frames, labels, params=params, faults=faults)
    freeze_heap()   # no full collection walking start-up's heap between two frames
    server.start()
    command, data = server.ports
    print(f'natnet-server: NatNet {params.natnet_major}.{params.natnet_minor} on '
          f'{params.host} command {command}, data {data}'
          f'{" multicast " + params.multicast_address if params.multicast else ""}, '
          f'{params.rate_hz:g} Hz, {params.up_axis}-up, {params.length_unit}', file=sys.stderr)
    return serve_until_done(server, args.linger, 'natnet-server')


def run(args: argparse.Namespace) -> int:
    if not args.session:
        raise ParameterError('natnet-server: give --session PATH (or call serve() with frames)')
    from ..formats import read_session   # lazily: the formats layer is heavy
    session = read_session(args.session)
    if args.rate is None:
        args.rate = float(session.rate_hz)
    return serve(session.frames(), session.labels, args)
