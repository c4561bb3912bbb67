"""Recorder node: writes every topic of the graph to a rosbag2-compatible MCAP bag.

It subscribes with ``raw=True`` and writes the serialized bytes it received (re-serialising can
add bytes that strict CDR readers reject), with log_time = receive time and publish_time = the
publisher's source time, as rosbag2 does. The writer flushes every chunk to disk, so a SIGINT or
a crash loses at most the last chunk.
"""
from __future__ import annotations

import importlib
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from ..formats import BagWriter, qos_profile_yaml
from . import convert
from .node_params import declare_from_config

IGNORED = ('/parameter_events', '/rosout')


def message_class(msg_type: str):
    """'sensor_msgs/msg/PointCloud2' -> the rclpy message class."""
    pkg, _, name = msg_type.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def latched_topics(p: dict) -> set[str]:
    return {p['topics']['marker_labels']}


class Recorder(Node):
    def __init__(self, **node_kwargs):
        super().__init__('recorder', **node_kwargs)
        p = self.p = declare_from_config(self, 'recorder.yaml')
        name = p['bag_name'] or datetime.now(timezone.utc).strftime('skate_%Y%m%dT%H%M%SZ')
        self.bag_path = Path(p['output_dir']) / name
        self.writer = BagWriter(self.bag_path, custom_data={'recorded_by': 'skate_ros recorder'})
        self._lock = threading.Lock()
        self.subscribed: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        for key, topic in p['topics'].items():  # the graph's own topics: no discovery needed
            if key != 'clock':
                self.subscribe(topic, convert.TOPIC_TYPES[key])
        self.create_timer(float(p['discovery_period_s']), self.discover)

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
        self.writer.add_topic(topic, msg_type, qos_profile_yaml(
            durability='transient_local' if latched else 'volatile', depth=qos.depth))
        self.counts[topic] = 0

        def on_message(data: bytes, info, topic=topic) -> None:
            receive = info.get('received_timestamp') or time.time_ns()
            source = info.get('source_timestamp') or receive
            with self._lock:  # close() takes the same lock: nothing is written after it
                if self.writer.closed:
                    return
                self.writer.write(topic, data, int(receive), int(source))
            self.counts[topic] += 1

        self.create_subscription(cls, topic, on_message, qos, raw=True)
        self.subscribed[topic] = msg_type

    def close(self) -> None:
        with self._lock:
            if not self.writer.closed:
                self.writer.close()

    def destroy_node(self):
        self.close()
        return super().destroy_node()


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [Recorder])


if __name__ == '__main__':
    main()
