"""skate-ros demo: the main job. Simulated rider -> NatNet (loopback) -> bridge -> estimator ->
wobble monitor, all recorded to an MCAP bag; prints a summary of what was measured."""
from __future__ import annotations

import argparse
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from .jsonout import print_json, write_json

HELP = ('run the whole graph on the simulated rider (served over NatNet on loopback) and record '
        'it to bags/')


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--config', default='demo.yaml', help='demo parameters (config/demo.yaml)')
    p.add_argument('--trial', type=int, help='Table 1 trial (1-5)')
    p.add_argument('--duration', type=float, help='session length, s')
    p.add_argument('--rider', help='a rider of config/rider_realism.yaml (none, mild, '
                                   'realistic, strong); default none, the paper\'s sinusoids')
    p.add_argument('--out', help='bag directory (default bags/demo_<UTC time>)')
    p.add_argument('--layout', choices=['processes', 'one-process'],
                   help='nodes as separate processes (as deployed) or all in this one')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.add_argument('--wearable', metavar='serial:PORT|udp:HOST:PORT',
                   help='also forward the warning to a wearable over this link (wearable_link; '
                        'docs/WEARABLE.md)')


def run(args: argparse.Namespace) -> int:
    import rclpy

    from skate_ros.core.params import load_ros_parameters
    from skate_ros.core.board.rider import RiderParams, simulate_session
    from ..natnet.server import NatNetServer
    from ..nodes.estimator import Estimator
    from ..nodes.graph import run_graph, wait_for_discovery
    from ..nodes.launch import start_node, stop_nodes
    from ..nodes.mocap_bridge import MocapBridge
    from ..nodes.node_params import graph_topics
    from ..nodes.recorder import Recorder
    from ..nodes.wobble_monitor import WobbleMonitor

    from skate_ros.wearable.link import parse_target
    # checked before anything starts: a typo is one line, no session
    wearable = parse_target(args.wearable) if args.wearable else None
    p = load_ros_parameters(args.config, 'demo')
    trial = args.trial or p['trial']
    duration = args.duration or p['duration_s']
    rider = {'rider': args.rider} if args.rider else {}
    sim = simulate_session(RiderParams.from_config(p['rider_config'], trial=trial,
                                                   duration_s=duration, **rider))
    out = Path(args.out) if args.out else Path(p['output_dir']) / datetime.now(
        timezone.utc).strftime('demo_%Y%m%dT%H%M%SZ')
    out.parent.mkdir(parents=True, exist_ok=True)
    topics = graph_topics()
    log = (lambda *a: None) if args.json else (lambda *a: print(*a, file=sys.stderr))

    layout = args.layout or p['layout']
    server = NatNetServer(sim.session.frames(), sim.session.labels, rate_hz=sim.session.rate_hz,
                          host='127.0.0.1', command_port=0, data_port=0,
                          version=str(p['natnet_version']), up_axis=p['stream_up_axis'],
                          length_unit=p['stream_length_unit'])
    log(f'demo: trial {trial}, {duration:g} s at {sim.session.rate_hz:g} Hz, NatNet '
        f'{p["natnet_version"]} on 127.0.0.1:{server.ports[0]}, nodes as {layout}, '
        f'recording to {out}')
    nodes = [('recorder', Recorder, {'output_dir': str(out.parent), 'bag_name': out.name}),
             ('estimator', Estimator, {}),
             ('wobble_monitor', WobbleMonitor,
              {'somatosensory_weight': float(p['somatosensory_weight'])}),
             ('mocap_bridge', MocapBridge,
              {'source': 'natnet', 'natnet.command_port': server.ports[0],
               'wait_for_subscribers': 3,  # estimator, recorder and this process's observer
               'natnet.up_axis': p['stream_up_axis'],
               'natnet.length_unit': p['stream_length_unit']})]
    if wearable is not None:   # before the bridge: subscribed when the first warning comes
        from ..nodes.wearable_link import WearableLink
        nodes.insert(3, ('wearable_link', WearableLink, wearable))
    procs, specs = [], []
    if layout == 'processes':
        procs = [start_node(name, params) for name, _, params in nodes]
    else:
        specs = [(cls, params) for _, cls, params in nodes]

    discovery_timeout = float(p['discovery_timeout_s'])
    session = {'served_from': None, 'discovered': None, 'observer': None,
               'progress': (-1, time.monotonic())}

    def start_when_discovered(observer) -> None:
        # The session's clock starts only once every node is up and matched (discovery between
        # processes took 14-16 s on a loaded machine); the bridge also holds its first frame
        # until its three readers match. Nodes that never appear: no session at all.
        session['observer'] = observer
        session['discovered'] = wait_for_discovery(
            observer, topics, discovery_timeout,
            connected=('estimator', 'wobble_monitor', 'recorder'))
        if session['discovered']:
            session['served_from'] = time.monotonic()
            server.start()

    def drained() -> bool:
        """Every frame served has come out of the estimator, or it has stopped making any
        for ``drain_timeout_s`` (a loaded machine queues them: stopping at the last frame
        served cut a run to 74 estimates of 241)."""
        obs = session['observer']
        with obs.lock:
            estimated = frames_estimated(obs)
        if estimated >= server.stats.sent - 1:
            return True
        if estimated != session['progress'][0]:
            session['progress'] = (estimated, time.monotonic())
        return time.monotonic() - session['progress'][1] > float(p['drain_timeout_s'])

    def done(nodes) -> bool:
        if session['discovered'] is False:
            return True
        start = session['served_from']
        if start is not None and time.monotonic() - start > duration + margin:
            return True
        return server.done.is_set() and drained()

    margin = float(p['timeout_margin_s'])
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        result = run_graph(context, specs, topics, done=done,
                           timeout_s=discovery_timeout + duration + 2 * margin,
                           progress=lambda t: log(f'  {t:4.0f} s: {server.stats.sent} frames '
                                                  'served'),
                           started=start_when_discovered)
    finally:
        server.stop()
        codes = stop_nodes(procs)
        context.try_shutdown()
    result.bag_path = result.bag_path or str(out)
    truth = sim.truth_dict()
    write_json(str(out) + '.truth.json', truth, indent=None)
    summary = summarize(result, truth, server, sim)
    if args.wearable:   # the link's own /diagnostics values (None: never heard)
        summary['wearable_link'] = result.observer.diagnostics.get('skate_ros: wearable_link')
    summary['problems'] = problems(summary, session['discovered'], discovery_timeout, codes,
                                   expected_levels(sim, float(p['somatosensory_weight'])))
    write_json(str(out) + '.summary.json', summary)
    if args.json:
        print_json(summary)
    else:
        print_summary(summary)
    if args.wearable and not args.json:
        link = summary['wearable_link']
        print(f"wearable link {args.wearable}: " + (
            f"{link['state']}, {link['frames_sent']} frames sent, {link['frames_dropped']} "
            f"dropped, last error {link['last_error'] or 'none'}" if link else 'no status heard'))
    for problem in summary['problems']:
        print(f'INCOMPLETE RUN: {problem}', file=sys.stderr)
    return 1 if summary['problems'] else 0


def expected_levels(sim, somatosensory_weight: float) -> list[str]:
    """The levels the monitor's policy reaches on the simulated rider's true speed."""
    from skate_ros.core.wobble.evaluate import MonitorModels, levels_reached
    monitor = MonitorModels.from_config(somatosensory_weight)
    return sorted(levels_reached(monitor.run(sim.truth.t, sim.truth.u)))


def problems(summary: dict, discovered: bool | None, discovery_timeout_s: float,
             codes: list[int], expected: list[str]) -> list[str]:
    """Why this run is not a whole run (empty if it is)."""
    f = summary['frames']
    out = []
    if not discovered:
        out.append(f'the nodes did not discover each other within {discovery_timeout_s:g} s: '
                   'nothing was served')
    if f['served'] < f['simulated']:
        out.append(f"{f['served']} of {f['simulated']} simulated frames served")
    if f['published_by_bridge'] < f['served']:
        out.append(f"the bridge published {f['published_by_bridge']} of {f['served']} frames "
                   'served (as seen here)')
    if f['estimated'] < f['published_by_bridge'] - 1:   # it speaks from its second frame
        out.append(f"{f['estimated']} estimates from {f['published_by_bridge']} frames")
    dropped = float(f['dropped'] or 0)   # diagnostics values arrive as strings
    if dropped:
        out.append(f"the bridge counted {dropped:g} dropped frames")
    reached = set(summary['warnings']['levels_reached'])
    missing = [level for level in expected if level not in reached]
    if missing:
        out.append(f'warning levels {missing} not reached (the true speed reaches {expected})')
    if any(codes):
        out.append(f'node processes exited with {codes}')
    return out


def frames_estimated(obs) -> int:
    """Frames the estimator ran on: its own count (``fused`` in its /diagnostics, every
    ``diagnostics_period_s``), or the odometry heard if more. Odometry alone undercounts: a
    burst of queued frames is estimated frame by frame and published once (docs/TOPICS.md)."""
    fused = obs.diagnostics.get('skate_ros: estimator', {}).get('fused')
    return max(len(obs.odometry), int(float(fused)) if fused not in (None, 'none') else 0)


def _number(text: str) -> float | None:
    """A diagnostic value (a string; 'none' where undefined) as a number."""
    return None if text == 'none' else float(text)


def summarize(result, truth, server, sim) -> dict:
    from ..nodes.graph import compare_with_truth, percentiles_ms
    obs = result.observer
    bridge = obs.diagnostics.get('skate_ros: mocap_bridge', {})
    estimator = obs.diagnostics.get('skate_ros: estimator', {})
    monitor = obs.diagnostics.get('skate_ros: wobble_monitor', {})
    levels = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    first = {}
    fresh = [w for w in obs.warnings if w['level'] != 3]   # STALE: the last frame's age
    for w in obs.warnings:
        name = levels[w['level']]
        first.setdefault(name, {'t_s': w['stamp'] - obs.first_frame[1] if obs.first_frame
                                else None, 'speed_mps': _number(w['speed_mps']),
                                'message': w['message']})
    return {
        'bag': result.bag_path, 'wall_s': result.wall_s,
        'frames': {'simulated': len(sim.session), 'served': server.stats.sent,
                   'published_by_bridge': obs.frames, 'estimated': frames_estimated(obs),
                   'odometry_published': len(obs.odometry),
                   'dropped': bridge.get('dropped_frames'),
                   'occluded_markers': {k: v for k, v in bridge.items()
                                        if k.startswith('occluded_')}},
        'latency': {'mocap_frame_to_warning': percentiles_ms(
                        float(w['latency_ms']) * 1e-3 for w in fresh),
                    'mocap_frame_to_warning_received': percentiles_ms(w['latency_s']
                                                                      for w in fresh),
                    'bridge_mid_exposure_to_publish_p99_ms': bridge.get('latency_ms_p99'),
                    'estimator_update_cost_p99_ms': estimator.get('update_cost_ms_p99'),
                    'estimator_fit_stage_cost_p99_ms': estimator.get('fit_stage_cost_ms_p99')},
        'estimates_vs_truth': compare_with_truth(obs, truth),
        'warnings': {'count': {levels[k]: sum(1 for w in obs.warnings if w['level'] == k)
                               for k in levels},
                     'first': first,
                     'levels_reached': sorted({levels[w['level']] for w in fresh}),
                     'model2_critical_wobble_speed_mps':
                         monitor.get('model2_critical_wobble_speed_mps'),
                     'model1_critical_speed_mps': monitor.get('model1_critical_speed_mps')},
    }


def print_summary(s: dict) -> None:
    f, lat, est, w = s['frames'], s['latency'], s['estimates_vs_truth'], s['warnings']
    print(f"\nbag: {s['bag']}  ({s['wall_s']:.1f} s wall)")
    print(f"frames: {f['simulated']} simulated, {f['served']} served over NatNet, "
          f"{f['published_by_bridge']} published, {f['estimated']} estimated, "
          f"{f['dropped']} dropped")
    m2w = lat['mocap_frame_to_warning']
    if m2w:
        rec = lat['mocap_frame_to_warning_received']
        print(f"latency mocap mid-exposure -> warning published: p50 {m2w['p50_ms']:.2f} ms, "
              f"p99 {m2w['p99_ms']:.2f} ms (n = {m2w['n']}); as received here: p50 "
              f"{rec['p50_ms']:.2f} ms, p99 {rec['p99_ms']:.2f} ms")
    print(f"estimator update cost p99: {lat['estimator_update_cost_p99_ms']} ms (EKF, before "
          f"publishing; the fits' stage after it: {lat['estimator_fit_stage_cost_p99_ms']} ms)")
    if 'fit' in est:
        print('\nTable 1 row at the end      estimate    1-sigma     truth')
        for k, v in est['fit'].items():
            print(f"  {k:10s} {v['estimate']:19.3f} {v['sigma']:10.3f} {v['truth']:9.3f}")
    for k, v in est.get('relative_phases', {}).items():
        print(f"  {k:19s} {v['estimate']:11.3f} {v['sigma']:10.3f} {v['truth']:9.3f}")
    spreads = {k: v for k, v in est.get('variability', {}).items() if v is not None}
    if spreads:
        print('  variability between windows: ' + ', '.join(f'{k} {v:.3g}'
                                                         for k, v in spreads.items()))
    for k in ('speed_rms_error_mps', 'torque_rms_error_nm', 'torque_rms_true_nm'):
        if k in est:
            print(f'  {k}: {est[k]:.4f}')
    print(f"\nwarnings: {w['count']}; Model 2 wobble speed {w['model2_critical_wobble_speed_mps']}"
          f" m/s, Model 1 critical speed {w['model1_critical_speed_mps']} m/s")
    for level, info in w['first'].items():
        t = info['t_s']
        speed = 'none' if info['speed_mps'] is None else f"{info['speed_mps']:.2f} m/s"
        print(f"  first {level:5s} at t = {t:.2f} s, speed {speed}: {info['message']}"
              if t is not None else f'  first {level}: {info}')
