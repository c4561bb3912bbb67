"""skate-ros wearable-sim: play the wearable. The host-built receiver (firmware/, compiled with
the system C compiler) reads a wearable_link over a pseudo-terminal it makes, a serial port or
UDP, and prints what the motor would do."""
from __future__ import annotations

import argparse
import sys
import time

HELP = ('play the wearable: decode a wearable_link (serial or UDP) with the firmware decoder '
        'built from firmware/ and print what the motor would do')


def add_arguments(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument('--pty', action='store_true',
                       help='make a pseudo-terminal pair and print its port for the link '
                            '(./skate demo --wearable serial:PORT)')
    where.add_argument('--tty', metavar='PORT', help='a serial port to read, set raw at --baud')
    where.add_argument('--udp', type=int, metavar='PORT', help='a UDP port to listen on')
    p.add_argument('--baud', type=int, default=115200, help='serial rate (--pty, --tty)')
    p.add_argument('--bind', default='0.0.0.0', help='the address to listen on (--udp)')
    p.add_argument('--link', metavar='PATH',
                   help='--pty: also make PATH a symlink to the port (a stable name)')
    p.add_argument('--duration', type=float, help='stop after this many seconds')
    p.add_argument('--frames', action='store_true', help='print every frame, not only changes')


def _say(line: str, every_frame: bool) -> None:
    from skate_ros.wearable.host import parse_line
    kind, f = parse_line(line)
    if kind == 'motor':
        buzz = 'no buzz' if not f['pulses'] else f"buzz {f['pulses']} x {f['pulse_ms']} ms"
        names = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE: no protection'}
        print(f"level {f['level']} ({names.get(f['level'], '?')}): {buzz}", flush=True)
    elif kind == 'silence':
        print(f"silence for {f['ms']} ms: no protection, buzz 1 x {f['pulse_ms']} ms",
              flush=True)
    elif kind in ('drop', 'stats') or (kind == 'frame' and every_frame):
        print(line, flush=True)


def run(args: argparse.Namespace) -> int:
    from skate_ros.wearable.host import Receiver, build_host
    exe = build_host()
    say = (lambda line: _say(line, args.frames))
    if args.pty:
        r = Receiver.pty(exe, args.baud, args.link, on_line=say)
        print(f'wearable-sim: device port {args.link or r.path} (./skate demo --wearable '
              f'serial:{args.link or r.path})', file=sys.stderr, flush=True)
    elif args.tty:
        r = Receiver([str(exe), 'tty', args.tty, str(args.baud)], on_line=say)
    else:
        r = Receiver.udp(exe, args.udp, args.bind, on_line=say)
        print(f'wearable-sim: listening on UDP {args.bind}:{r.port}', file=sys.stderr,
              flush=True)
    start = time.monotonic()
    try:
        while r.proc.poll() is None and (args.duration is None
                                         or time.monotonic() - start < args.duration):
            time.sleep(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        code = r.proc.poll()
        r.close()
    return 0 if code in (None, 0) else 1
