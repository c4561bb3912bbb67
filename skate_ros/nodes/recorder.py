"""Recorder node: writes every topic of the graph to a rosbag2-compatible MCAP bag.

It subscribes with ``raw=True`` and writes the serialized bytes it received (re-serialising can
add bytes that strict CDR readers reject), with publish_time = the publisher's source time and
log_time = receive time, or, with ``use_sim_time``, the /clock value in force when the message
was received (by DDS receive stamps), so that a replayed bag is logged at its original time.
A topic's channel is stored at its first message with the QoS its publishers offer
(``offered_qos_profiles``, as rosbag2 stores them).

The writer hands every chunk to the OS; every ``metadata_period_s`` the open chunk is closed and
metadata.yaml rewritten with the counts on disk, so a crash loses at most that period and the
bag still says what it holds (``skate-ros bag-repair`` rebuilds its index). A write error (a
full disk) stops the recording, is reported on the console and in /diagnostics (ERROR), and
leaves the node and the graph running.
"""
from __future__ import annotations

import bisect
import importlib
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import yaml
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock

from skate_ros.core.errors import SkateError
from ..formats import BagWriter, qos_profile_yaml
from . import convert
from .node_params import declare_from_config
from .runner import inputs_waiting, matched_publishers

IGNORED = ('/parameter_events', '/rosout')
OK, WARN, ERROR = 0, 1, 2
# rmw's "infinite" duration as rosbag2 writes it in QoS YAML
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}
_INFINITE_NS = 2**63 - 1
CLOCK_POINTS = 4096  # /clock points kept to date messages by (40 s at the 10 ms clock period)


def message_class(msg_type: str):
    """'sensor_msgs/msg/PointCloud2' -> the rclpy message class."""
    pkg, _, name = msg_type.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def latched_topics(p: dict) -> set[str]:
    return {p['topics']['marker_labels']}


def _duration(d) -> dict[str, int]:
    ns = int(d.nanoseconds)
    if ns >= _INFINITE_NS or ns < 0:
        return dict(_INFINITE)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def offered_qos_yaml(endpoints) -> str | None:
    """The publishers' QoS (rclpy TopicEndpointInfo list) as rosbag2's offered_qos_profiles
    YAML; None when no publisher is known."""
    profiles = []
    for info in endpoints:
        q = info.qos_profile
        profiles.append({
            'history': q.history.name.lower(), 'depth': int(q.depth),
            'reliability': q.reliability.name.lower(), 'durability': q.durability.name.lower(),
            'deadline': _duration(q.deadline), 'lifespan': _duration(q.lifespan),
            'liveliness': q.liveliness.name.lower(),
            'liveliness_lease_duration': _duration(q.liveliness_lease_duration),
            'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions)})
    return yaml.safe_dump(profiles, sort_keys=False) if profiles else None


class Recorder(Node):
    def __init__(self, **node_kwargs):
        super().__init__('recorder', **node_kwargs)
        p = self.p = declare_from_config(self, 'recorder.yaml')
        name = p['bag_name'] or datetime.now(timezone.utc).strftime('skate_%Y%m%dT%H%M%SZ')
        self.bag_path = Path(p['output_dir']) / name
        self.writer = BagWriter(self.bag_path, custom_data={'recorded_by': 'skate_ros recorder'})
        self._lock = threading.Lock()
        self.subscribed: dict[str, str] = {}
        self.subscriptions_by_topic: dict[str, object] = {}   # topic -> its subscription
        self.counts: dict[str, int] = {}
        self.dropped = 0          # messages not written after a write error
        self.last_data: float | None = None   # monotonic: last message written but diagnostics
        self.error: str | None = None
        self._pending: list[tuple] = []  # sim time: held until the first /clock
        self.pub_diag = self.create_publisher(DiagnosticArray, p['topics']['diagnostics'], 10)
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self._clock_receive: list[int] = []  # /clock points: DDS receive time -> clock value
        self._clock_sim: list[int] = []
        if self.sim_time:
            # as deep as the data subscriptions: a busy executor must not drop clock points
            self.create_subscription(Clock, p['topics']['clock'], self._on_clock,
                                     QoSProfile(depth=int(p['queue_depth']),
                                                reliability=ReliabilityPolicy.RELIABLE))
        for key, topic in p['topics'].items():  # the graph's own topics: no discovery needed
            if key != 'clock':
                self.subscribe(topic, convert.TOPIC_TYPES[key])
        self.create_timer(float(p['discovery_period_s']), self.discover)
        self.create_timer(float(p['metadata_period_s']), self.update_metadata)
        self.create_timer(float(p['diagnostics_period_s']), self.publish_diagnostics)

    def discover(self) -> None:
        if self.writer.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subscribed or topic in IGNORED or not types:
                continue
            if not self.p['record_all'] and topic not in self.p['topics'].values():
                continue
            self.subscribe(topic, types[0])

    def subscribe(self, topic: str, msg_type: str) -> None:
        latched = topic in latched_topics(self.p)
        qos = QoSProfile(depth=int(self.p['queue_depth']), reliability=ReliabilityPolicy.RELIABLE,
                         durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                     else DurabilityPolicy.VOLATILE))
        try:
            cls = message_class(msg_type)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warning(f'cannot record {topic}: unknown type {msg_type}')
            self.subscribed[topic] = msg_type
            return
        fallback_qos = qos_profile_yaml(durability='transient_local' if latched else 'volatile',
                                        depth=qos.depth)
        self.counts[topic] = 0

        def on_message(data: bytes, info, topic=topic, msg_type=msg_type) -> None:
            receive = info.get('received_timestamp') or time.time_ns()
            source = info.get('source_timestamp') or receive
            if topic not in self.writer.topics and not self.writer.closed:
                # the first message: its publishers are discovered, store what they offer
                offered = offered_qos_yaml(self.get_publishers_info_by_topic(topic))
                if not self._guarded(self.writer.add_topic, topic, msg_type,
                                     offered or fallback_qos):
                    return
            self._write(topic, data, int(receive), int(source))

        self.subscriptions_by_topic[topic] = self.create_subscription(cls, topic, on_message,
                                                                      qos, raw=True)
        self.subscribed[topic] = msg_type

    def _on_clock(self, msg: Clock, info) -> None:
        receive = int(info.get('received_timestamp') or time.time_ns())
        sim = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        with self._lock:
            if self._clock_receive and receive < self._clock_receive[-1]:
                return  # out of order: the points must stay sorted by receive time
            self._clock_receive.append(receive)
            self._clock_sim.append(sim)
            if len(self._clock_receive) > 2 * CLOCK_POINTS:
                del self._clock_receive[:CLOCK_POINTS], self._clock_sim[:CLOCK_POINTS]

    def _log_time(self, receive_ns: int) -> int | None:
        """Receive time; on sim time the /clock value in force when the message was received
        (both DDS receive stamps, so a busy executor does not shift it); None before the first
        /clock."""
        if not self.sim_time:
            return receive_ns
        if not self._clock_sim:
            return None
        i = bisect.bisect_right(self._clock_receive, receive_ns) - 1
        return self._clock_sim[max(i, 0)]  # before the first /clock (latched): its first value

    def _write(self, topic: str, data: bytes, receive_ns: int, source_ns: int) -> None:
        with self._lock:  # close() takes the same lock: nothing is written after it
            if self.writer.closed:
                if self.error is not None:
                    self.dropped += 1
                return
            log_ns = self._log_time(receive_ns)
            if log_ns is None:
                self._pending.append((topic, bytes(data), receive_ns, source_ns))
                return
            for held_topic, held, held_receive, held_source in self._pending:
                if self._guarded(self.writer.write, held_topic, held,
                                 self._log_time(held_receive), held_source):
                    self.counts[held_topic] += 1
            self._pending.clear()
            if self._guarded(self.writer.write, topic, data, log_ns, source_ns):
                self.counts[topic] += 1
                if topic != self.p['topics']['diagnostics']:   # (the nodes' own reports)
                    self.last_data = time.monotonic()

    def _guarded(self, fn, *args) -> bool:
        """Run a writer call; a write error (ENOSPC...) stops the recording, the node lives."""
        if self.error is not None:
            self.dropped += 1
            return False
        try:
            fn(*args)
            return True
        except SkateError as exc:
            if self.writer.failed is None:  # not an I/O error: this message only
                self.get_logger().error(f'not recorded: {exc}')
                return False
            self.error = str(exc)
            self.dropped += 1
            self.get_logger().error(f'recording stopped: {exc}; what was written before stays '
                                    f'readable (skate-ros bag-repair {self.bag_path})')
            try:
                self.writer.close()
            except SkateError:
                pass
            self.publish_diagnostics()
            return False

    def update_metadata(self) -> None:
        with self._lock:
            if not self.writer.closed:
                self._guarded(self.writer.update_metadata)

    def publish_diagnostics(self) -> None:
        total = sum(self.counts.values())
        values = {'bag': str(self.bag_path), 'messages': total, 'topics': len(self.counts),
                  'dropped': self.dropped,  # topics whose publishers are not all matched yet:
                  'inputs_waiting': inputs_waiting(  # their messages may come late or not
                      self, self.subscriptions_by_topic.values(), need_publisher=False),
                  'matched_publishers': matched_publishers(self.subscriptions_by_topic.values())}
        if self.error is not None:
            values['error'] = self.error
            status = (ERROR, 'recorder', 'skate_ros', 'recording stopped: write error', values)
        elif self.writer.closed:
            status = (OK, 'recorder', 'skate_ros', 'closed', values)
        elif self.last_data is None:   # a bag of nothing but /diagnostics is not recording
            status = (WARN, 'recorder', 'skate_ros', 'recording: nothing written yet', values)
        elif time.monotonic() - self.last_data > float(self.p['stale_after_s']):
            idle = time.monotonic() - self.last_data
            values['idle_s'] = idle
            status = (WARN, 'recorder', 'skate_ros',
                      f'recording: nothing written for {idle:.1f} s', values)
        else:
            status = (OK, 'recorder', 'skate_ros', 'recording', values)
        self.pub_diag.publish(convert.diagnostic_array(
            self.get_clock().now().nanoseconds * 1e-9, [status]))

    def close(self) -> None:
        with self._lock:
            if not self.writer.closed:
                try:
                    self.writer.close()
                except SkateError as exc:
                    self.error = self.error or str(exc)
                    self.get_logger().error(f'closing the bag: {exc}')

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [Recorder])


if __name__ == '__main__':
    main()
