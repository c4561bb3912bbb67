"""skate-ros top: a terminal view of the live graph (the ROS 2 CLI tools are not on PyPI).

Every topic with its type, rate, age of the last message and count; the last rider warning;
each node's latest /diagnostics status. It listens on the current ROS_DOMAIN_ID like any node
(raw subscriptions: messages are counted, not decoded, except diagnostics and the warning).
"""
from __future__ import annotations

import argparse
import collections
import os
import sys
import time

HELP = 'live view of the graph: topics with rate and age, the rider warning, node diagnostics'
LEVELS = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
IGNORED = ('/parameter_events', '/rosout')


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument('--once', action='store_true',
                   help='listen for --duration seconds, print one view and exit')
    p.add_argument('--duration', type=float, default=None, metavar='S',
                   help='stop after S seconds (with --once: how long to listen; default 3 s)')
    p.add_argument('--period', type=float, default=1.0, metavar='S',
                   help='refresh every S seconds (default 1 s)')
    p.add_argument('--window', type=float, default=5.0, metavar='S',
                   help='rates are over the last S seconds of messages (default 5 s)')


def make_top_node(window_s: float, **node_kwargs):
    """The listening node (a function so rclpy is imported only when the command runs)."""
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.serialization import deserialize_message

    from diagnostic_msgs.msg import DiagnosticArray

    from ..nodes.node_params import graph_topics
    from ..nodes.recorder import message_class

    topics = graph_topics()

    class GraphTop(Node):
        def __init__(self):
            super().__init__('skate_top', **node_kwargs)
            self.window_s = window_s
            self.arrivals: dict[str, collections.deque] = {}
            self.counts: dict[str, int] = {}
            self.types: dict[str, str] = {}
            self.diagnostics: dict[str, tuple[int, str, float, dict]] = {}
            self.warning: tuple[int, str, float, dict] | None = None
            self.discover()
            self.create_timer(0.5, self.discover)

        def discover(self) -> None:
            for topic, types in self.get_topic_names_and_types():
                if topic in self.types or topic in IGNORED or not types:
                    continue
                self.types[topic] = types[0]
                self.counts[topic] = 0
                self.arrivals[topic] = collections.deque(maxlen=5000)
                try:
                    cls = message_class(types[0])
                except (ImportError, AttributeError, ValueError):
                    continue  # listed, never counted: a type this environment lacks
                decode = cls if topic in (topics['diagnostics'], topics['rider_warning']) \
                    else None
                self.create_subscription(cls, topic, self._callback(topic, decode),
                                         qos_profile_sensor_data, raw=True)

        def _callback(self, topic, decode):
            def on_message(data: bytes) -> None:
                now = time.monotonic()
                self.counts[topic] += 1
                self.arrivals[topic].append(now)
                if decode is None:
                    return
                msg = deserialize_message(data, DiagnosticArray)
                for status in msg.status:
                    entry = (int.from_bytes(status.level, 'little'), status.message, now,
                             {kv.key: kv.value for kv in status.values})
                    if topic == topics['rider_warning']:
                        self.warning = entry
                    else:
                        self.diagnostics[status.name] = entry
            return on_message

        def render(self) -> str:
            now = time.monotonic()
            lines = [f'skate-ros top  (ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}, '
                     f'{len(self.types)} topics)',
                     f'{"TOPIC":30s} {"TYPE":36s} {"RATE_HZ":>8s} {"AGE_S":>7s} {"COUNT":>7s}']
            for topic in sorted(self.types):
                times = [t for t in self.arrivals[topic] if now - t <= self.window_s]
                rate = ((len(times) - 1) / (times[-1] - times[0])
                        if len(times) > 1 and times[-1] > times[0] else 0.0)
                age = f'{now - self.arrivals[topic][-1]:7.1f}' if self.arrivals[topic] \
                    else f'{"-":>7s}'
                lines.append(f'{topic:30s} {self.types[topic]:36s} {rate:8.1f} {age} '
                             f'{self.counts[topic]:7d}')
            if self.warning is None:
                lines.append('rider warning: none received')
            else:
                level, message, t, values = self.warning
                lines.append(f'rider warning: {LEVELS.get(level, level)} {message!r} at '
                             f'{values.get("speed_mps", "?")} m/s ({now - t:.1f} s ago)')
            lines.append('diagnostics:')
            if not self.diagnostics:
                lines.append('  none received')
            for name in sorted(self.diagnostics):
                level, message, t, _ = self.diagnostics[name]
                lines.append(f'  {LEVELS.get(level, level):5s} {name:30s} {message} '
                             f'({now - t:.1f} s ago)')
            return '\n'.join(lines)

    return GraphTop()


def run(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from ..core.errors import ParameterError
    from ..nodes.runner import make_executor
    if args.period <= 0 or args.window <= 0 or (args.duration is not None
                                                 and args.duration <= 0):
        raise ParameterError('--period, --window and --duration must be positive')
    duration = args.duration if args.duration is not None else (3.0 if args.once else None)
    rclpy.init(args=[])
    node = make_top_node(args.window)
    executor = make_executor()
    executor.add_node(node)
    start = time.monotonic()
    next_print = start + args.period
    live = sys.stdout.isatty() and not args.once
    try:
        while rclpy.ok():
            now = time.monotonic()
            if duration is not None and now - start >= duration:
                break
            executor.spin_once(timeout_sec=0.05)
            if not args.once and time.monotonic() >= next_print:
                next_print += args.period
                print(('\x1b[H\x1b[2J' if live else '') + node.render() + '\n', flush=True)
        if args.once:
            print(node.render(), flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
