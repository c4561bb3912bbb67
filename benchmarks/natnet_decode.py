"""Per-frame NatNet cost: encode, decode and decode + convert to MarkerFrame, for 3.1-4.2.

    python benchmarks/natnet_decode.py [--short]

Prints microseconds per frame for the simulator's skateboard frame (3 markers in one marker
set, 3 labeled markers, the board as a rigid body, a skeleton, an asset from 4.1, a force
plate and the force device), and for a larger 40-marker frame. A full run writes
docs/benchmarks/natnet_decode.md.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from skate_ros.core.interfaces import MarkerFrame
from skate_ros.natnet import decoder, encoder
from skate_ros.natnet.client import ClientParams, ClientProtocol
from skate_ros.natnet.server import NatNetServer

sys.path.insert(0, str(Path(__file__).resolve().parent))
from record import record  # noqa: E402  (benchmarks/record.py, beside this script)


def _case(n_markers: int, version: str, repeats: int) -> dict[str, float]:
    labels = tuple(f'm{i}' for i in range(n_markers))
    rng = np.random.default_rng(0)
    frames = [MarkerFrame(i + 1, i / 120, labels, rng.normal(size=(n_markers, 3)), 1.0)
              for i in range(repeats)]
    server = NatNetServer(frames, host='127.0.0.1', command_port=0, data_port=0,
                          version=version, marker_set='skateboard')
    try:
        records = [server.frame_record(f) for f in frames]
        ver = server.version
        t0 = time.perf_counter()
        packets = [encoder.encode_frame(r, ver) for r in records]
        t1 = time.perf_counter()
        for p in packets:
            decoder.decode(p, ver)
        t2 = time.perf_counter()
        proto = ClientProtocol(ClientParams.load())
        proto.feed(encoder.encode_server_info(server.server_info()))
        proto.feed(encoder.encode_modeldef(server.model(), ver))
        t3 = time.perf_counter()
        for p in packets:
            proto.feed(p)
        t4 = time.perf_counter()
    finally:
        server.stop()
    us = 1e6 / repeats
    return {'bytes': len(packets[0]), 'encode_us': (t1 - t0) * us,
            'decode_us': (t2 - t1) * us, 'feed_us': (t4 - t3) * us}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--short', action='store_true', help='few repeats (CI)')
    args = parser.parse_args()
    repeats = 300 if args.short else 5000
    print(f'natnet_decode: {repeats} frames per case')
    rows = ['| markers | NatNet | bytes | encode, us | decode, us | decode + MarkerFrame, us |',
            '|---|---|---|---|---|---|']
    for n in (3, 40):
        for version in ('3.1', '4.1', '4.2'):
            r = _case(n, version, repeats)
            print(f'  {n:3d} markers NatNet {version}: {r["bytes"]:5d} B  encode '
                  f'{r["encode_us"]:7.1f} us  decode {r["decode_us"]:7.1f} us  '
                  f'decode+MarkerFrame {r["feed_us"]:7.1f} us')
            rows.append(f'| {n} | {version} | {r["bytes"]} | {r["encode_us"]:.1f} | '
                        f'{r["decode_us"]:.1f} | {r["feed_us"]:.1f} |')
    if not args.short:
        from record import record
        record('natnet_decode', 'NatNet per-frame cost',
               f'{repeats} frames per case, one process; the machine is shared, so read the '
               'ratios between rows rather than the absolute times.\n\n' + '\n'.join(rows))


if __name__ == '__main__':
    main()
