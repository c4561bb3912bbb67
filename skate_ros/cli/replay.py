"""skate-ros replay: a recorded bag through the estimator and the wobble monitor, into a new bag.

The player republishes the bag's mocap topics (markers, labels, F_N) with /clock; the estimator
and monitor run as live; the recorder writes everything to a new bag, logged on the player's
/clock (the original log times) unless ``--wall-clock``. If ``<bag>.truth.json`` lies beside
the bag (simulated sessions), the estimates are compared with it.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from .jsonout import print_json

HELP = 'replay a bag through the estimator and wobble monitor into a new bag'
QUEUE_MARGIN = 100   # the latched labels, the first /clock, a few diagnostics


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('bag', help='bag directory or .mcap file (e.g. one `skate-ros demo` wrote)')
    p.add_argument('--out', help='new bag directory (default bags/replay_<UTC time>)')
    p.add_argument('--rate', type=float, default=1.0,
                   help='1 = real time (default), 2 = twice as fast, 0 = as fast as possible')
    p.add_argument('--somatosensory-weight', type=float,
                   help="the rider's W_s for Model 2 (default: config/wobble_monitor.yaml)")
    p.add_argument('--wall-clock', action='store_true',
                   help='log the new bag at wall-clock receive time (default: the original '
                   'log times, from the /clock the player publishes)')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')


class Drained:
    """Done once the player (last node) has played everything, the recorder (first node) holds
    every message it played, and nothing but the periodic topics has been recorded for QUIET_S:
    the estimator and monitor have answered the last frame. Stopping at the player's end
    instead drops what a loaded machine still has queued.

    If the recorder still lacks some of what was played but nothing new has arrived for
    STALLED_S, those messages are not coming (a queue overflowed): the run ends and
    ``missing`` says what the new bag lacks, rather than waiting for ever."""

    QUIET_S = 1.0
    STALLED_S = 10.0

    def __init__(self, periodic: tuple[str, ...]) -> None:
        # topics published on timers: never quiet (/diagnostics; /rider/warning, /rider/level
        # and /rider/time_to_wobble repeat STALE once the frames stop)
        self.periodic = periodic
        self._last: tuple[int, float] | None = None
        self.missing: dict[str, int] = {}

    def __call__(self, nodes) -> bool:
        recorder, player = nodes[0], nodes[-1]
        if not player.done.is_set():
            return False
        if recorder.writer.closed:  # a write error: nothing more will come
            return True
        total = sum(n for t, n in recorder.counts.items() if t not in self.periodic)
        now = time.monotonic()
        if self._last is None or self._last[0] != total:
            self._last = (total, now)
            return False
        quiet = now - self._last[1]
        self.missing = {t: n - recorder.counts.get(t, 0)
                        for t, n in player.played_by_topic.items()
                        if recorder.counts.get(t, 0) < n}
        return quiet >= (self.STALLED_S if self.missing else self.QUIET_S)


def config_queue_depth() -> int:
    from ..nodes.node_params import config_defaults
    return int(config_defaults('recorder.yaml', 'recorder')['queue_depth'])


def truth_beside(bag: Path) -> dict | None:
    stem = bag.name[:-len(bag.suffix)] if bag.suffix == '.mcap' else bag.name
    path = bag.with_name(stem + '.truth.json')
    return json.loads(path.read_text()) if path.is_file() else None


def run(args: argparse.Namespace) -> int:
    import rclpy

    from skate_ros.core.errors import FormatError
    from ..formats import BagReader
    from ..nodes.estimator import Estimator
    from ..nodes.graph import compare_with_truth, fit_row_degrees, run_graph
    from ..nodes.node_params import graph_topics
    from ..nodes.player import Player
    from ..nodes.recorder import Recorder
    from ..nodes.wobble_monitor import WobbleMonitor

    bag = Path(args.bag)
    reader = BagReader(bag)  # FormatError (-> "ERROR: ...") if it is not a bag at all
    topics = graph_topics()
    inputs = [topics[k] for k in ('markers', 'marker_labels', 'force') if topics[k] in
              reader.topics]
    if topics['markers'] not in reader.topics:
        raise FormatError(f'{bag}: no {topics["markers"]} topic (has {sorted(reader.topics)})')
    if reader.damage:
        print(f'WARNING: {bag} is damaged, replaying up to the damage: {reader.damage}',
              file=sys.stderr)
    n_frames = reader.topics[topics['markers']].message_count
    out = Path(args.out) if args.out else Path('bags') / datetime.now(timezone.utc).strftime(
        'replay_%Y%m%dT%H%M%SZ')
    out.parent.mkdir(parents=True, exist_ok=True)
    monitor = {} if args.somatosensory_weight is None else {
        'somatosensory_weight': args.somatosensory_weight}
    log = (lambda *a: None) if args.json else (lambda *a: print(*a, file=sys.stderr))
    log(f'replay: {bag} ({n_frames} frames) at rate {args.rate:g} -> {out}')
    # Every queue holds the whole session: in one process the graph may digest frames slower
    # than the player sends them (rate 0 always does); the backlog waits, nothing is dropped.
    depth = {'queue_depth': max(n_frames + QUEUE_MARGIN, config_queue_depth())}
    from skate_ros.core.params import load_ros_parameters
    # the warning's compact topics repeat STALE with it (config/wobble_monitor.yaml)
    compact = tuple(load_ros_parameters('wobble_monitor.yaml')['compact_topics'].values())
    done = Drained((topics['diagnostics'], topics['rider_warning'], *compact))
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        # the recorder logs on the player's /clock: the new bag keeps the original times
        result = run_graph(context, [
            (Recorder, {'output_dir': str(out.parent), 'bag_name': out.name,
                        'use_sim_time': not args.wall_clock, **depth}),
            # each frame's estimate in turn, not the newest of a backlog: the new bag holds
            # every one (within the configured rate bounds) at any replay rate
            (Estimator, {**depth, 'drain_queue': False}), (WobbleMonitor, {**monitor, **depth}),
            (Player, {'bag': str(bag), 'rate': args.rate, 'only_topics': inputs, **depth}),
        ], topics, done=done, timeout_s=3600.0,
            progress=lambda t: log(f'  {t:4.0f} s'))
    finally:
        context.try_shutdown()
    obs = result.observer
    summary = {'bag_in': str(bag), 'bag_out': result.bag_path, 'frames_in_bag': n_frames,
               'frames_replayed': obs.frames, 'estimates': len(obs.odometry),
               'warnings': {lvl: sum(1 for w in obs.warnings if w['level'] == k)
                            for k, lvl in enumerate(('OK', 'WARN', 'ERROR', 'STALE'))},
               'damage': reader.damage}
    if obs.fit:
        row, sigma = fit_row_degrees(obs.fit[-1][1])
        summary['fit'] = row
        summary['sigma'] = sigma
    truth = truth_beside(bag)
    if truth is not None:
        summary['estimates_vs_truth'] = compare_with_truth(obs, truth)
    if done.missing:
        summary['not_recorded'] = done.missing
        print(f'WARNING: the new bag lacks messages the player sent: {done.missing}',
              file=sys.stderr)
    if obs.frames < n_frames:
        print(f'WARNING: {n_frames - obs.frames} of {n_frames} frames were not delivered at rate '
              f'{args.rate:g}: replay slower (--rate 1 is real time)', file=sys.stderr)
    if args.json:
        print_json(summary)
    else:
        for key, value in summary.items():
            print(f'{key}: {value}')
    return 0 if summary['estimates'] > 0 and not done.missing else 1
