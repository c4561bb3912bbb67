"""``skate-ros natnet-server``: serve a session over NatNet (Motive-like) with optional faults.

Serves a recorded or simulated session file (``--session PATH``, read with
:func:`skate_ros.formats.read_session`), or the MarkerFrames a caller passes to :func:`serve`.
Defaults come from config/natnet.yaml; the flags below override them.
"""
from __future__ import annotations

import argparse
import sys
import time
from typing import Iterable, Sequence

from skate_ros.core.errors import ParameterError
from skate_ros.core.interfaces import MarkerFrame

HELP = 'serve a session as an OptiTrack NatNet stream on UDP (simulator, with fault injection)'
POLL_S = 0.2   # how often the foreground checks the server thread


def _ints(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(',') if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected comma-separated frame numbers: {text!r}')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--session', help='session file to serve (any format read_session reads)')
    parser.add_argument('--config', help='natnet YAML (default: config/natnet.yaml)')
    parser.add_argument('--rate', type=float, help='frames per second (default: the session\'s '
                        'own rate, else the config)')
    parser.add_argument('--host', help='bind address (default 127.0.0.1 from the config)')
    parser.add_argument('--command-port', type=int)
    parser.add_argument('--data-port', type=int)
    parser.add_argument('--natnet-version', choices=['3.0', '3.1', '4.0', '4.1'])
    parser.add_argument('--up-axis', choices=['y', 'z'])
    parser.add_argument('--units', choices=['m', 'mm'])
    parser.add_argument('--multicast', action='store_true', help='send frames to the group')
    parser.add_argument('--start', choices=['immediate', 'connect', 'modeldef'],
                        help='when streaming starts')
    parser.add_argument('--linger', type=float, default=0.0,
                        help='keep answering requests this long after the last frame, s')
    faults = parser.add_argument_group('faults')
    faults.add_argument('--seed', type=int)
    faults.add_argument('--drop-probability', type=float)
    faults.add_argument('--occlusion-probability', type=float)
    for name in ('skip', 'truncate', 'bad-count', 'garbage'):
        faults.add_argument(f'--{name}-frames', type=_ints, metavar='N,N,...')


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
    server_over, fault_over = _overrides(args)
    params = ServerParams.load(args.config, **server_over)
    faults = FaultParams.load(args.config, **fault_over)
    server = NatNetServer(frames, labels, params=params, faults=faults).start()
    command, data = server.ports
    print(f'natnet-server: NatNet {params.natnet_major}.{params.natnet_minor} on '
          f'{params.host} command {command}, data {data}'
          f'{" multicast " + params.multicast_address if params.multicast else ""}, '
          f'{params.rate_hz:g} Hz, {params.up_axis}-up, {params.length_unit}', file=sys.stderr)
    try:
        while not server.done.wait(POLL_S):
            pass
        end = time.monotonic() + args.linger
        while time.monotonic() < end:
            time.sleep(min(POLL_S, max(0.0, end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    print(f'natnet-server: {server.stats}', file=sys.stderr)
    if server.error is not None:
        raise server.error
    return 0


def run(args: argparse.Namespace) -> int:
    if not args.session:
        raise ParameterError('natnet-server: give --session PATH (or call serve() with frames)')
    from ..formats import read_session   # lazily: the formats layer is heavy
    session = read_session(args.session)
    if args.rate is None:
        args.rate = float(session.rate_hz)
    return serve(session.frames(), session.labels, args)
