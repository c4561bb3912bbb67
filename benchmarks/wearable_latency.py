"""Latency from camera mid-exposure to the level decoded by the wearable's C receiver, over a
pseudo-terminal (the serial link) and over UDP on loopback, beside the topic's own latency in
the same run.

The real chain over real DDS in one process (as `./skate demo --layout one-process` runs it):
NatNet simulator (loopback UDP, exposure-to-transmit delay zero) -> mocap bridge -> estimator
-> wobble monitor -> wearable_link -> the receiver built from firmware/ (a process of its own,
reading the pty's other side or a UDP socket). The warning's rate limit is lifted so every
frame yields a warning and a link frame. Per frame: the topic's latency (the monitor's
`latency_ms`, on its clock at publish), the link's (the receiver's CLOCK_REALTIME when it
decoded the frame minus the frame's mid-exposure stamp; the ROS clock is the system clock
here) and the link's share (their difference, frame by frame).

Prints figures; asserts nothing about time (the machine is shared and noisy).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

STALE_LEVEL = 3


def run_transport(transport: str, rate_hz: float, duration_s: float, warmup_s: float) -> dict:
    import rclpy

    from skate_ros.core.board.rider import RiderParams, simulate_session
    from skate_ros.natnet.server import NatNetServer
    from skate_ros.nodes.estimator import Estimator
    from skate_ros.nodes.graph import run_graph, wait_for_discovery
    from skate_ros.nodes.mocap_bridge import MocapBridge
    from skate_ros.nodes.node_params import graph_topics
    from skate_ros.nodes.wearable_link import WearableLink
    from skate_ros.nodes.wobble_monitor import WobbleMonitor
    from skate_ros.wearable.host import Receiver, build_host

    exe = build_host()
    receiver = Receiver.pty(exe) if transport == 'pty' else Receiver.udp(exe)
    link = ({'transport': 'serial', 'serial.port': receiver.path} if transport == 'pty' else
            {'transport': 'udp', 'udp.host': '127.0.0.1', 'udp.port': receiver.port})
    sim = simulate_session(RiderParams.from_config(duration_s=duration_s, rate_hz=rate_hz))
    server = NatNetServer(sim.session.frames(), sim.session.labels, rate_hz=rate_hz,
                          host='127.0.0.1', command_port=0, data_port=0,
                          latency_s=0.0, transmit_delay_s=0.0)
    topics = graph_topics()
    specs = [(Estimator, {}), (WobbleMonitor, {'warning.max_rate_hz': 1e4}),
             (WearableLink, link),
             (MocapBridge, {'source': 'natnet', 'natnet.command_port': server.ports[0],
                            'natnet.up_axis': 'y'})]
    logs = {}

    progress = {'n': -1, 'since': 0.0}

    def done(nodes) -> bool:
        logs['link'] = nodes[2]   # its forwarder's (seq, stamp) record, read at the end
        if not server.done.is_set():
            return False
        # drained: the link has every warning the monitor published, or none came for 2 s
        # (a loaded machine queues them; stopping at the last frame served cuts the run)
        logs['said'] = said = sum(nodes[1].counts.values())
        heard = nodes[2].warnings
        if heard != progress['n']:
            progress.update(n=heard, since=time.monotonic())
        return heard >= said or time.monotonic() - progress['since'] > 2.0

    def start_when_discovered(observer) -> None:
        wait_for_discovery(observer, topics, 60.0, readers=1,
                           connected=('estimator', 'wobble_monitor'))
        server.start()

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        result = run_graph(context, specs, topics, done=done, timeout_s=duration_s + 90.0,
                           started=start_when_discovered,
                           observe=('rider_warning', 'diagnostics'), settle_s=1.2)
    finally:
        server.stop()
        context.try_shutdown()
        _wait_decoded(receiver, logs['link'].link.stats.frames_sent if 'link' in logs else 0)
        stats = receiver.close()
    obs = result.observer
    answers = [w for w in obs.warnings if w['level'] != STALE_LEVEL]
    t0 = min((w['stamp'] for w in answers), default=0.0)
    topic = {round(w['stamp'], 6): float(w['latency_ms']) for w in answers
             if w['stamp'] - t0 >= warmup_s}
    stamp_of = dict(logs['link'].forwarder.log) if 'link' in logs else {}
    link_ms, share_ms, topic_ms = [], [], []
    decoded = [f for f in receiver.of_kind('frame') if not f['flags'] and f['level'] != 3]
    for f in decoded:
        stamp = stamp_of.get(f['seq'])
        if stamp is None or round(stamp, 6) not in topic:
            continue
        lat = (f['t_ns'] * 1e-9 - stamp) * 1e3
        link_ms.append(lat)
        topic_ms.append(topic[round(stamp, 6)])
        share_ms.append(lat - topic[round(stamp, 6)])
    s = logs['link'].link.stats if 'link' in logs else None
    def pct(a, q):
        return float(np.percentile(a, q)) if len(a) else float('nan')
    return {'transport': transport, 'rate_hz': rate_hz, 'warnings': len(topic),
            'decoded': len(link_ms), 'lost': max(len(topic) - len(link_ms), 0),
            'topic_p50_ms': pct(topic_ms, 50), 'topic_p99_ms': pct(topic_ms, 99),
            'link_p50_ms': pct(link_ms, 50), 'link_p99_ms': pct(link_ms, 99),
            'share_p50_ms': pct(share_ms, 50), 'share_p99_ms': pct(share_ms, 99),
            'crc_errors': stats.get('crc_errors', -1),
            'dropped': s.frames_dropped if s else -1,
            # warnings (STALE included) the monitor published that the link never received
            # (its subscription keeps the last queue_depth: a backlog beyond it is cut)
            'not_received': max(logs.get('said', 0) - (logs['link'].warnings if s else 0), 0)}


def _wait_decoded(receiver, sent: int) -> None:
    """Until the receiver has decoded every frame written, or none more for 2 s (it reads
    behind the link on a loaded machine: stopping it at once would cut the last ones)."""
    n, since = -1, time.monotonic()
    while time.monotonic() - since < 2.0:
        got = len(receiver.of_kind('frame'))
        if got >= sent:
            return
        if got != n:
            n, since = got, time.monotonic()
        time.sleep(0.05)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='a quick run (the test command)')
    ap.add_argument('--rate', type=float, default=120.0, help='frame rate, Hz')
    ap.add_argument('--duration', type=float, help='seconds per transport')
    args = ap.parse_args(argv)
    duration = args.duration or (3.0 if args.short else 20.0)
    before = [round(x, 2) for x in os.getloadavg()]
    print(f'wearable latency: camera mid-exposure -> level decoded by the C receiver, '
          f'{args.rate:g} Hz, {duration:g} s per transport; load average {before} '
          f'({os.cpu_count()} cores)', flush=True)
    print(f"{'link':>5} {'warned':>7} {'decoded':>8} {'lost':>5} {'unrecv':>7} {'dropped':>8} {'topic p50':>10} "
          f"{'topic p99':>10} {'link p50':>9} {'link p99':>9} {'share p50':>10} "
          f"{'share p99':>10}")
    rows = []
    for transport in ('pty', 'udp'):
        r = run_transport(transport, args.rate, duration, warmup_s=1.0)
        rows.append(r)
        print(f"{transport:>5} {r['warnings']:7d} {r['decoded']:8d} {r['lost']:5d} {r['not_received']:7d} {r['dropped']:8d} "
              f"{r['topic_p50_ms']:10.2f} {r['topic_p99_ms']:10.2f} {r['link_p50_ms']:9.2f} "
              f"{r['link_p99_ms']:9.2f} {r['share_p50_ms']:10.2f} {r['share_p99_ms']:10.2f}",
              flush=True)
    after = [round(x, 2) for x in os.getloadavg()]
    print(f'load average at the end: {after}')
    silent = [r['transport'] for r in rows if not r['decoded']]
    if silent:   # nothing decoded: a broken chain, not a latency figure
        print(f'wearable_latency: nothing decoded over {silent}', file=sys.stderr)
        return 1
    if not args.short:
        _record(rows, args.rate, duration, before, after)
    return 0


def _record(rows, rate, duration, before, after) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from record import record
    lines = [f'Setup: one process (bridge, estimator, monitor, wearable_link), EventsExecutor, '
             f'NatNet simulator on loopback at {rate:g} Hz with no exposure-to-transmit delay, '
             f'the warning\'s rate limit lifted (a link frame per mocap frame); the C receiver '
             f'(firmware/, built with the system compiler) in a process of its own; '
             f'{duration:g} s per link, the first second left out. Load average (1, 5, 15 '
             f'min) {before} at the start, {after} at the end, {os.cpu_count()} cores.', '',
             'Topic: mid-exposure to /rider/warning published (the monitor\'s clock). Link: '
             'mid-exposure to the level decoded by the receiver (its CLOCK_REALTIME). Share: '
             'the link\'s part, frame by frame (link minus topic).', '',
             'Lost: warnings measured that the receiver never decoded. Of the warnings the '
             'monitor published, "not received" never reached the link (its subscription keeps '
             'the last `queue_depth`, 100: a longer backlog is cut), "dropped" the link could '
             'not write (the port\'s buffer full, or the link down).',
             '',
             '| link | warnings | decoded | lost | not received | dropped | topic p50 / p99 ms '
             '| link p50 / p99 ms | share p50 / p99 ms | CRC errors |',
             '|---|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        name = 'pty (serial, COBS)' if r['transport'] == 'pty' else 'UDP loopback'
        lines.append(f"| {name} | {r['warnings']} | {r['decoded']} | {r['lost']} | "
                     f"{r['not_received']} | {r['dropped']} | "
                     f"{r['topic_p50_ms']:.2f} / {r['topic_p99_ms']:.2f} | "
                     f"{r['link_p50_ms']:.2f} / {r['link_p99_ms']:.2f} | "
                     f"{r['share_p50_ms']:.2f} / {r['share_p99_ms']:.2f} | {r['crc_errors']} |")
    record('wearable_latency', 'Wearable latency: camera mid-exposure to the level decoded on '
           'the device side', '\n'.join(lines))


if __name__ == '__main__':
    sys.exit(main())
