"""Latency from a mocap frame to the rider warning, beside the middleware's own floor.

The real chain over real DDS: NatNet simulator (loopback UDP) -> mocap bridge -> estimator ->
wobble monitor, in one process as `./skate demo --layout one-process` runs them or, with
`--processes`, each node in a process of its own (as deployed). The warning's rate limit is
lifted so every frame yields one (`--warning-rate HZ` keeps a deployed limit instead: the
warnings are then a sample of the frames, and a frame is lost if the estimator or the monitor
never received it, from their own counts), and the simulator's exposure-to-transmit delay is
zero, so the figure is this package's part of the budget: frame on the wire -> warning on the
topic, on the monitor's clock (stamps are mapped through NatNet's transmit stamp,
core/estimation/clock.py). `lost` counts the frames the estimator never ran on (the bridge's
count minus the estimator's) and the warning level changes the monitor published that never
arrived; each level change's lateness is the widest stamp gap between the odometry that caused
it and the one before (`level_change_max_frames`: 1 when the monitor heard every frame).

The cost: CPU ms per frame of each process (its own user + system time from /proc/<pid>/stat,
from the first frame served to the end of the run, over the frames the bridge published):
bridge, estimator and monitor, and this process (simulator and observer). A loaded machine
stretches latency far more than a process's own CPU time, so this is the budget's figure.

The floor, measured in the same run with the same executor and QoS: a two-process ping-pong
(this process publishes a Float64MultiArray[24], an echo process republishes it, this process
receives it), i.e. two hops, as bridge -> estimator -> monitor is, paced at 120 Hz and at each
rate run. The ratio graph p50 / floor p50 is the figure that survives a loaded machine; the
load average is printed with it.

`--viewer` runs each rate twice in the same run, without and then with `skate-ros view` (the
live viewer, recording to a temporary .rrd) subscribed to the graph's topics in a process of
its own: the warning's latency with a viewer attached beside the figure without.

`--load` adds a CPU-bound process pinned to the last core; `--pin CPU` pins every node (and
the echo) to that core, `--fifo PRIO` asks for SCHED_FIFO (config/executor.yaml).

Prints figures; asserts nothing about time (the machine is shared and noisy).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

PING, PONG = '/skate_bench/ping', '/skate_bench/pong'
QOS_DEPTH = 100            # the graph's publishers and subscriptions: reliable, keep last 100
PAYLOAD = 24               # doubles per ping (the order of a PointCloud2 of three markers)
STALE_LEVEL = 3            # diagnostic_msgs/DiagnosticStatus.STALE (docs/WEARABLE.md)


def load_average() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


_TICK_S = 1.0 / os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int | None = None) -> float:
    """User + system CPU time of process ``pid`` (default: this one) from /proc/<pid>/stat:
    the process's own cost, which a loaded machine stretches far less than its latency."""
    if pid is None:
        t = os.times()
        return t.user + t.system
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) * _TICK_S   # utime, stime (fields 14, 15)


def scheduling_params(args) -> dict:
    """The nodes' executor and scheduling parameters (config/executor.yaml keys)."""
    out = {'executor': args.executor}
    if args.pin is not None:
        out['cpu_affinity'] = [args.pin]
    if args.fifo:
        out['fifo_priority'] = args.fifo
    return out


def ros_args(params: dict) -> list[str]:
    from skate_ros.nodes.launch import ros_value
    out = ['--ros-args']
    for key, value in params.items():
        out += ['-p', f'{key}:={ros_value(value)}']
    return out


# ---- the floor: ping-pong between two processes ----------------------------------------------
def run_echo(argv: list[str]) -> int:
    """The echo process: republish every ping as a pong, spun by the configured executor."""
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from skate_ros.nodes.runner import run_nodes

    class Echo(Node):
        def __init__(self):
            super().__init__('skate_bench_echo')
            pub = self.create_publisher(Float64MultiArray, PONG, QOS_DEPTH)
            self.create_subscription(Float64MultiArray, PING, pub.publish, QOS_DEPTH)

    run_nodes(argv, [Echo])
    return 0


def measure_floor(args, rate_hz: float, duration_s: float, warmup_s: float) -> dict:
    """Round trips ping -> echo process -> pong, paced at ``rate_hz``."""
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Float64MultiArray

    from skate_ros.nodes.runner import SpinningGraph

    params = scheduling_params(args)
    echo = subprocess.Popen([sys.executable, __file__, '--echo', *ros_args(params)])
    context = rclpy.Context()
    rclpy.init(context=context)
    rtts: list[float] = []
    try:
        node = Node('skate_bench_ping', context=context)
        pub = node.create_publisher(Float64MultiArray, PING, QOS_DEPTH)
        sent_at: dict[int, float] = {}

        def on_pong(msg) -> None:
            t = time.perf_counter()
            seq = int(msg.data[0])
            if seq in sent_at:
                rtts.append(t - sent_at.pop(seq))

        node.create_subscription(Float64MultiArray, PONG, on_pong, QOS_DEPTH)
        with SpinningGraph(context, executor=args.executor) as graph:
            graph.add(node)
            deadline = time.monotonic() + 60.0
            while time.monotonic() < deadline and not (
                    pub.get_subscription_count() and node.count_publishers(PONG)):
                time.sleep(0.05)
            time.sleep(0.5)                       # matched both ways: settle
            msg = Float64MultiArray(data=[0.0] * PAYLOAD)
            n = int(round(duration_s * rate_hz))
            skip = int(round(warmup_s * rate_hz))
            start = time.perf_counter()
            for k in range(n):
                due = start + k / rate_hz
                while (wait := due - time.perf_counter()) > 0:
                    time.sleep(wait)
                msg.data[0] = float(k)
                if k >= skip:
                    sent_at[k] = time.perf_counter()
                pub.publish(msg)
            time.sleep(0.5)
            lost = len(sent_at)
    finally:
        echo.send_signal(2)
        try:
            echo.wait(timeout=10)
        except subprocess.TimeoutExpired:
            echo.kill()
        context.try_shutdown()
    ms = np.array(rtts) * 1e3
    return {'rate_hz': rate_hz, 'sent': n - skip, 'lost': lost,
            'p50_ms': float(np.percentile(ms, 50)) if ms.size else float('nan'),
            'p99_ms': float(np.percentile(ms, 99)) if ms.size else float('nan')}


# ---- the graph ---------------------------------------------------------------------------------
def start_viewer(rrd: Path) -> subprocess.Popen:
    """`skate-ros view --save rrd` on the live graph, once it says it is subscribed."""
    env = {k: v for k, v in os.environ.items() if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
    proc = subprocess.Popen([sys.executable, '-m', 'skate_ros.cli.main', 'view', '--save',
                             str(rrd)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env)
    for line in proc.stdout:
        if line.startswith('viewing the live graph'):
            threading.Thread(target=proc.stdout.read, daemon=True).start()   # drain
            return proc
    raise RuntimeError(f'the viewer did not start (exit {proc.wait()})')


def stop_viewer(proc: subprocess.Popen) -> None:
    import signal
    proc.send_signal(signal.SIGINT)      # Ctrl-C: it closes its recording
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def run_rate(args, rate_hz: float, duration_s: float, warmup_s: float = 1.0,
             viewer: bool = False) -> dict:
    import tempfile
    if viewer:
        with tempfile.TemporaryDirectory() as tmp:
            proc = start_viewer(Path(tmp) / 'view.rrd')
            try:
                return {**run_rate(args, rate_hz, duration_s, warmup_s), 'viewer': True}
            finally:
                stop_viewer(proc)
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
    sched = scheduling_params(args)
    bridge = {'source': 'natnet', 'natnet.command_port': server.ports[0], 'natnet.up_axis': 'y'}
    # by default the rate limit is lifted above every frame rate run: one warning a frame;
    # --warning-rate keeps a deployed limit (then the loss is counted from the nodes' counts)
    # W_s = 0: a rider leaning on vision, whose Model 2 wobble speed the simulated session
    # crosses (OK -> WARN -> ERROR in 10 s), so that level changes happen and are measured
    monitor = {'warning.max_rate_hz': args.warning_rate or 1e4, 'somatosensory_weight': 0.0}
    procs = []
    if args.processes:  # bridge, estimator and monitor each in a process of its own
        from skate_ros.nodes.launch import start_node, stop_nodes
        procs = [start_node('estimator', sched),
                 start_node('wobble_monitor', {**monitor, **sched})]
        specs = []
    else:
        specs = [(Estimator, {}), (WobbleMonitor, monitor)]
    # CPU per frame: each node process's, and this one's (simulator, observer; in one
    # process, the whole graph), from the first frame served to the end of the run
    cpu_names = (['estimator', 'wobble_monitor', 'mocap_bridge'] if args.processes else [])
    cpu_start: dict[str, float] = {}

    def cpu_now() -> dict[str, float]:
        out = {name: cpu_seconds(p.pid) for name, p in zip(cpu_names, procs)}
        out['simulator_observer' if args.processes else 'graph'] = cpu_seconds()
        return out
    context = rclpy.Context()
    rclpy.init(context=context)

    def start_when_discovered(observer) -> None:
        # Discovery between processes takes up to ~2.7 s (more on a loaded machine): serve
        # frames only once the chain is matched (markers -> estimator, odometry -> monitor).
        wait_for_discovery(observer, topics, 60.0, readers=1,
                           connected=('estimator', 'wobble_monitor'))
        cpu_start.update(cpu_now())
        server.start()

    try:
        if args.processes:
            procs.append(start_node('mocap_bridge', {**bridge, **sched}))
        else:
            specs.append((MocapBridge, bridge))
        result = run_graph(context, specs, topics, done=lambda nodes: server.done.is_set(),
                           timeout_s=duration_s + 90.0, started=start_when_discovered,
                           observe=('rider_warning', 'diagnostics'), settle_s=1.2)
        cpu_end = cpu_now()
    finally:
        server.stop()
        if procs:
            stop_nodes(procs)
        context.try_shutdown()
    obs = result.observer
    # one warning per frame; STALE (level 3, once the frames stop) answers no frame: its
    # latency_ms is the last frame's age
    answers = [w for w in obs.warnings if w['level'] != STALE_LEVEL]
    t0 = min((w['stamp'] for w in answers), default=0.0)
    # frames after the warm-up (discovery, the estimator's first frames) are the measurement
    warn = [w for w in answers if w['stamp'] - t0 >= warmup_s]
    # published: the monitor's own clock at publish (the budget's "warning on the topic");
    # received: this process's subscriber, which adds its own executor's delay
    lat = np.array([float(w['latency_ms']) for w in warn])
    rec = np.array([w['latency_s'] for w in warn]) * 1e3
    # frames expected between the first and the last warning measured: holes in between are
    # lost (an observer matched late must not count as loss in the chain)
    expected = int(round((duration_s - warmup_s) * rate_hz)) + 1
    if warn:   # (an overloaded bridge's clock resets stretch the stamps: never above that)
        span = max(w['stamp'] for w in warn) - min(w['stamp'] for w in warn)
        expected = min(expected, int(round(span * rate_hz)) + 1)
    est = obs.diagnostics.get('skate_ros: estimator', {})
    bridged = obs.diagnostics.get('skate_ros: mocap_bridge', {})
    monitored = obs.diagnostics.get('skate_ros: wobble_monitor', {})
    unanswered = max(expected - len(warn), 0)   # frames without a warning of their own
    # lost: frames the estimator never ran on, and level changes never published (those the
    # monitor published that this observer, matched before the first frame, never heard)
    frames_lost = max(int(bridged.get('published', 0)) - int(est.get('frames', 0)), 0)
    levels = [w['level'] for w in obs.warnings]
    heard = sum(a != b for a, b in zip(levels, levels[1:]))
    changes_lost = max(int(monitored.get('level_changes', 0)) - heard, 0)
    lost = frames_lost + changes_lost
    if args.warning_rate:   # the warnings are a sample: frames counted by the bridge
        expected = int(bridged.get('published', 0))
    # the widest stamp gap behind a level change, in frames: 1 when the monitor heard every
    # frame's odometry
    gap = monitored.get('level_change_odometry_gap_max_s', 'none')   # 'none': no change
    change_frames = (float('nan') if gap == 'none' else float(gap)) * rate_hz

    def pct(a, q):
        return float(np.percentile(a, q)) if a.size else float('nan')
    frames = max(int(bridged.get('published', 0)), 1)
    cpu_ms = {k: (cpu_end[k] - cpu_start.get(k, cpu_end[k])) * 1e3 / frames for k in cpu_end}
    return {'rate_hz': rate_hz, 'sent': expected, 'lost': lost, 'frames_lost': frames_lost,
            'level_changes': int(monitored.get('level_changes', 0)),
            'level_changes_lost': changes_lost, 'level_change_max_frames': change_frames,
            'unanswered': unanswered if not args.warning_rate else None,
            'bridged': int(bridged.get('published', 0)),
            'estimated': int(est.get('fused', 0)), 'warnings': len(warn),
            'p50_ms': pct(lat, 50), 'p99_ms': pct(lat, 99),
            'max_ms': float(lat.max()) if lat.size else float('nan'),
            'received_p99_ms': pct(rec, 99),
            'estimator_update_p99_ms': float(est.get('update_cost_ms_p99', 'nan')),
            'cpu_ms_per_frame': cpu_ms}


def start_load(cpu: int) -> subprocess.Popen:
    """A CPU-bound process pinned to ``cpu``."""
    code = f'import os\nos.sched_setaffinity(0, [{cpu}])\nwhile True:\n    pass\n'
    return subprocess.Popen([sys.executable, '-c', code])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--short', action='store_true', help='a quick run (the test command)')
    ap.add_argument('--processes', action='store_true',
                    help='bridge, estimator and monitor in separate processes')
    ap.add_argument('--executor', choices=['events', 'single_threaded'], default='events')
    ap.add_argument('--rates', type=float, nargs='+', help='frame rates, Hz')
    ap.add_argument('--duration', type=float, help='seconds per rate')
    ap.add_argument('--load', action='store_true',
                    help='a CPU-bound process on the last core during the run')
    ap.add_argument('--pin', type=int, help='pin every node (and the echo) to this CPU')
    ap.add_argument('--fifo', type=int, default=0, help='SCHED_FIFO priority of the nodes')
    ap.add_argument('--warning-rate', type=float, metavar='HZ',
                    help='keep the rider warning\'s rate limit at HZ (as deployed; default: '
                         'lifted, one warning a frame)')
    ap.add_argument('--viewer', action='store_true',
                    help='each rate also with `skate-ros view` attached (the extra view)')
    ap.add_argument('--json', metavar='OUT', help='write the figures as JSON to OUT')
    ap.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    args, ros = ap.parse_known_args(argv)
    if args.echo:
        return run_echo(ros)
    duration = args.duration or (3.0 if args.short else 10.0)
    rates = args.rates or ([120.0, 500.0] if args.short else
                           [120.0, 250.0, 500.0, 750.0, 1000.0])
    load = start_load(os.cpu_count() - 1) if args.load else None
    where = 'separate processes' if args.processes else 'one process'
    before = load_average()
    try:
        print(f'graph latency: NatNet frame -> rider warning published ({where}, real DDS, '
              f'{args.executor} executor{", CPU load on the last core" if load else ""}'
              f'{f", nodes pinned to CPU {args.pin}" if args.pin is not None else ""}'
              f'{f", SCHED_FIFO {args.fifo}" if args.fifo else ""}); '
              f'load average {before} ({os.cpu_count()} cores)', flush=True)
        # The floor at each rate too: on a virtual machine a message's cost grows with the
        # idle time before it (caches and TLB cold), so 120 Hz costs more per hop than 1 kHz.
        floors = {}
        for rate in sorted({120.0, *rates}):
            floors[rate] = measure_floor(args, rate, min(duration, 10.0), 1.0)
            f = floors[rate]
            print(f"floor: two-process ping-pong at {rate:g} Hz, {f['sent']} round trips, "
                  f"{f['lost']} lost: p50 {f['p50_ms']:.2f} ms  p99 {f['p99_ms']:.2f} ms",
                  flush=True)
        floor = floors[120.0]
        print(f"{'rate Hz':>8} {'sent':>6} {'bridged':>8} {'estim.':>7} {'warned':>7} "
              f"{'lost':>5} {'p50 ms':>7} {'p99 ms':>7} {'max ms':>7} {'rcv p99':>8} "
              f"{'p50/floor':>9} {'p99/floor':>9}")
        rows = []
        for rate, viewer in [(r, v) for r in rates for v in ((False, True) if args.viewer
                                                           else (False,))]:
            r = {'viewer': False, **run_rate(args, rate, duration, viewer=viewer)}
            rows.append(r)
            label = f"{rate:.0f}{'+view' if viewer else ''}"
            print(f"{label:>8} {r['sent']:6d} {r['bridged']:8d} {r['estimated']:7d} "
                  f"{r['warnings']:7d} {r['lost']:5d} {r['p50_ms']:7.2f} {r['p99_ms']:7.2f} "
                  f"{r['max_ms']:7.2f} {r['received_p99_ms']:8.2f} "
                  f"{r['p50_ms'] / floor['p50_ms']:9.2f} {r['p99_ms'] / floor['p99_ms']:9.2f}",
                  flush=True)
            print(f"{'':8} CPU ms per frame: " + ', '.join(
                f'{k} {v:.3f}' for k, v in r['cpu_ms_per_frame'].items())
                + f"; frames lost {r['frames_lost']}, level changes {r['level_changes']} "
                f"({r['level_changes_lost']} lost, at most {r['level_change_max_frames']:.1f} "
                'frames late)', flush=True)
    finally:
        if load is not None:
            load.kill()
            load.wait()
    after = load_average()
    print(f'load average at the end: {after}')
    out = {'rates': [{k: r[k] for k in ('rate_hz', 'p50_ms', 'p99_ms', 'lost', 'sent',
                                         'viewer', 'cpu_ms_per_frame')}
                     for r in rows],
           'floor': {'p50_ms': floor['p50_ms'], 'p99_ms': floor['p99_ms']},
           'executor': args.executor, 'processes': args.processes,
           'cpu_load_process': bool(load), 'pin': args.pin, 'fifo': args.fifo,
           'warning_rate_hz': args.warning_rate,
           'duration_s': duration, 'load_average': {'start': before, 'end': after},
           'details': rows, 'floor_details': floor,
           'floor_by_rate': [{'rate_hz': r, 'p50_ms': f['p50_ms'], 'p99_ms': f['p99_ms'],
                              'lost': f['lost'], 'sent': f['sent']}
                             for r, f in sorted(floors.items())]}
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    silent = [r['rate_hz'] for r in rows if not r['warnings']]
    if silent:   # the graph never answered: a broken graph, not a latency figure
        print(f'graph_latency: no rider warning at {silent} Hz: the graph did not run',
              file=sys.stderr)
        return 1
    if not args.short:
        _record(out)
    return 0


def _record(out: dict) -> None:
    """Write this run's table to docs/benchmarks/graph_latency*.md (one page per setup)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from record import record
    f = out['floor']
    setup = (f"{'separate processes' if out['processes'] else 'one process'}, "
             f"{out['executor']} executor"
             f"{', CPU-bound process on the last core' if out['cpu_load_process'] else ''}"
             f"{', nodes pinned to CPU %d' % out['pin'] if out['pin'] is not None else ''}"
             f"{', SCHED_FIFO %d' % out['fifo'] if out['fifo'] else ''}"
             f"{', warnings at %g Hz' % out['warning_rate_hz'] if out['warning_rate_hz'] else ''}")
    lines = [f'Setup: {setup}; {out["duration_s"]:g} s per rate. Load average (1, 5, 15 min) '
             f'{out["load_average"]["start"]} at the start, {out["load_average"]["end"]} at '
             f'the end, {os.cpu_count()} cores.', '',
             f'Floor (two-process ping-pong, 120 Hz, same executor and QoS): p50 '
             f'{f["p50_ms"]:.2f} ms, p99 {f["p99_ms"]:.2f} ms. The ratios are to it; the '
             'floor at each rate is beside them (the same ping-pong paced at that rate).', '',
             '| rate Hz | sent | lost | p50 ms | p99 ms | p50 / floor p50 | p99 / floor p99 '
             '| floor at this rate p50 / p99 ms |',
             '|---|---|---|---|---|---|---|---|']
    by_rate = {x['rate_hz']: x for x in out['floor_by_rate']}
    for r in out['rates']:
        fr = by_rate[r['rate_hz']]
        viewed = ' with a viewer' if r['viewer'] else ''
        lines.append(f"| {r['rate_hz']:.0f}{viewed} | {r['sent']} | {r['lost']} | "
                     f"{r['p50_ms']:.2f} | {r['p99_ms']:.2f} | {r['p50_ms'] / f['p50_ms']:.2f} | "
                     f"{r['p99_ms'] / f['p99_ms']:.2f} | {fr['p50_ms']:.2f} / "
                     f"{fr['p99_ms']:.2f} |")
    nodes = [k for k in out['rates'][0]['cpu_ms_per_frame']] if out['rates'] else []
    graph = [k for k in ('mocap_bridge', 'estimator', 'wobble_monitor') if k in nodes]
    lines += ['', 'CPU ms per frame of each process (its own CPU time over the frames the bridge '
              'published); lost: frames the estimator never ran on + level changes never '
              'published; a level change at most this many frames after the one before it.', '',
              '| rate Hz | ' + ' | '.join(nodes) + (' | bridge + estimator + monitor' if graph
                                                   else '') + ' | frames lost | level changes '
              '(lost) | level change, frames |',
              '|---|' + '---|' * (len(nodes) + bool(graph) + 3)]
    for r in out['details']:
        cpu = r['cpu_ms_per_frame']
        cells = [f'{cpu[k]:.3f}' for k in nodes] + ([f'{sum(cpu[k] for k in graph):.3f}']
                                                     if graph else [])
        lines.append(f"| {r['rate_hz']:.0f} | " + ' | '.join(cells)
                     + f" | {r['frames_lost']} | {r['level_changes']} ({r['level_changes_lost']})"
                     f" | {r['level_change_max_frames']:.1f} |")
    tag = '_'.join(['processes' if out['processes'] else 'one_process', out['executor']]
                   + (['load'] if out['cpu_load_process'] else [])
                   + ([f'pin{out["pin"]}'] if out['pin'] is not None else [])
                   + ([f'fifo{out["fifo"]}'] if out['fifo'] else [])
                   + ([f'warn{out["warning_rate_hz"]:g}hz'] if out['warning_rate_hz'] else [])
                   + (['viewer'] if any(r['viewer'] for r in out['rates']) else [])
                   + ([f'{out["duration_s"]:g}s'] if out['duration_s'] != 10.0 else []))
    # the deployed setup is the headline page; the others sit beside it
    name = 'graph_latency' if tag == 'processes_events' else f'graph_latency_{tag}'
    record(name, f'Graph latency: {setup}', '\n'.join(lines))


if __name__ == '__main__':
    sys.exit(main())
