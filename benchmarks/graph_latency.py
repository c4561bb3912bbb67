"""Latency from a mocap frame to the rider warning, and the highest input rate sustained.

The real chain over real DDS: NatNet simulator (loopback UDP) -> mocap bridge -> estimator ->
wobble monitor, all in one process as `./skate demo` runs them. The warning's rate limit is
lifted so every frame yields one, and the simulator's own exposure-to-transmit delay is set to
zero, so the figure is this package's part of the budget: frame on the wire -> warning on the
topic (stamps are mapped through NatNet's transmit stamp, see core/estimation/clock.py).

Prints figures; asserts nothing about time (the machine is shared and noisy).
"""
from __future__ import annotations

import argparse
import sys

import numpy as np


def run_rate(rate_hz: float, duration_s: float, processes: bool = False,
             warmup_s: float = 1.0) -> dict:
    import rclpy

    from skate_ros.core.board.rider import RiderParams, simulate_session
    from skate_ros.natnet.server import NatNetServer
    from skate_ros.nodes.estimator import Estimator
    from skate_ros.nodes.graph import run_graph, wait_for_discovery
    from skate_ros.nodes.mocap_bridge import MocapBridge
    from skate_ros.nodes.node_params import graph_topics
    from skate_ros.nodes.wobble_monitor import WobbleMonitor

    sim = simulate_session(RiderParams.from_config(duration_s=duration_s, rate_hz=rate_hz))
    server = NatNetServer(sim.session.frames(), sim.session.labels, rate_hz=rate_hz,
                          host='127.0.0.1', command_port=0, data_port=0,
                          latency_s=0.0, transmit_delay_s=0.0)
    topics = graph_topics()
    bridge = {'source': 'natnet', 'natnet.command_port': server.ports[0], 'natnet.up_axis': 'y'}
    procs = []
    if processes:  # bridge, estimator and monitor each in a process of its own
        from skate_ros.nodes.launch import start_node, stop_nodes
        procs = [start_node('estimator'),
                 start_node('wobble_monitor', {'warning.max_rate_hz': 1e6})]
        specs = []
    else:
        specs = [(Estimator, {}), (WobbleMonitor, {'warning.max_rate_hz': 1e6})]
    context = rclpy.Context()
    rclpy.init(context=context)
    def start_when_discovered(observer) -> None:
        # Discovery between processes takes up to ~2.7 s (REFERENCE.md): serve frames only
        # once the chain is matched (markers -> estimator, odometry -> monitor).
        wait_for_discovery(observer, topics, 15.0, readers=1)
        server.start()

    try:
        if processes:
            procs.append(start_node('mocap_bridge', bridge, log_path='/tmp/bridge.log'))
        else:
            specs.append((MocapBridge, bridge))
        result = run_graph(context, specs, topics, done=lambda nodes: server.done.is_set(),
                           timeout_s=duration_s + 30.0, started=start_when_discovered,
                           observe=('rider_warning', 'diagnostics'), settle_s=1.2)
    finally:
        server.stop()
        if procs:
            stop_nodes(procs)
        context.try_shutdown()
    obs = result.observer
    t0 = min((w['stamp'] for w in obs.warnings), default=0.0)
    # frames after the warm-up (discovery, the estimator's first frames) are the measurement
    warn = [w for w in obs.warnings if w['stamp'] - t0 >= warmup_s]
    # published: the monitor's own clock at publish (the budget's "warning on the topic");
    # received: this process's subscriber, which adds its own executor's delay
    lat = np.array([float(w['latency_ms']) for w in warn])
    rec = np.array([w['latency_s'] for w in warn]) * 1e3
    # frames expected between the first and the last warning measured: holes in between are
    # lost; an observer whose subscription matched late (discovery, up to ~1 s more between
    # processes) must not count as loss in the chain (it did: 84-93 at 120 Hz, with the
    # estimator's own count at 1200 of 1201)
    expected = int(round((duration_s - warmup_s) * rate_hz)) + 1
    if warn:   # (an overloaded bridge's clock resets stretch the stamps: never above that)
        span = max(w['stamp'] for w in warn) - min(w['stamp'] for w in warn)
        expected = min(expected, int(round(span * rate_hz)) + 1)
    est = obs.diagnostics.get('skate_ros: estimator', {})
    estimated = int(est.get('estimates', 0))  # the estimator's own count, whole run
    bridge = obs.diagnostics.get('skate_ros: mocap_bridge', {})
    return {'rate_hz': rate_hz, 'served': expected, 'bridged': int(bridge.get('published', 0)),
            'estimated': estimated,
            'warnings': len(warn),
            'p50_ms': float(np.percentile(lat, 50)) if lat.size else float('nan'),
            'p99_ms': float(np.percentile(lat, 99)) if lat.size else float('nan'),
            'max_ms': float(lat.max()) if lat.size else float('nan'),
            'received_p99_ms': float(np.percentile(rec, 99)) if rec.size else float('nan')}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='a quick run (the test command)')
    ap.add_argument('--processes', action='store_true',
                    help='bridge, estimator and monitor in separate processes')
    args = ap.parse_args(argv)
    duration = 3.0 if args.short else 10.0
    rates = [120.0, 250.0, 500.0] if args.short else [120.0, 200.0, 250.0, 300.0, 400.0,
                                                        500.0, 750.0, 1000.0]
    where = 'separate processes' if args.processes else 'one process'
    print(f'graph latency: NatNet frame -> rider warning published ({where}, real DDS); '
          'rcv = as received by a subscriber in another process')
    print(f"{'rate Hz':>8} {'served':>7} {'bridged':>8} {'estim.':>7} {'warned':>7} {'lost':>5} "
          f"{'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'rcv p99':>8}")
    sustained = None
    for rate in rates:
        r = run_rate(rate, duration, args.processes)
        lost = r['served'] - r['warnings']
        print(f"{rate:8.0f} {r['served']:7d} {r['bridged']:8d} {r['estimated']:7d} "
              f"{r['warnings']:7d} {lost:5d} "
              f"{r['p50_ms']:7.2f} {r['p99_ms']:7.2f} {r['max_ms']:7.2f} "
              f"{r['received_p99_ms']:8.2f}", flush=True)
        # "sustained": (almost) every frame became a warning (the first frames after the warm-up
        # boundary may straddle it) and no queue built up: p99 within 20 ms, far below the
        # 100-frame queues (>= 100 ms at these rates) that form when a node falls behind
        if lost <= max(2, 0.002 * r['served']) and r['p99_ms'] < 20.0:
            sustained = rate
    print(f'highest rate sustained without loss: {sustained} Hz')
    return 0


if __name__ == '__main__':
    sys.exit(main())
