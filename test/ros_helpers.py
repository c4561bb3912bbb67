"""Helpers for tests over real DDS: collect what nodes publish, wait without hanging."""
from __future__ import annotations

import threading
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy


class Collector(Node):
    """Subscribes to topics and keeps every message with its receive time."""

    def __init__(self, context, topics: dict, latched=()):
        super().__init__('test_collector', context=context)
        self.messages = {name: [] for name in topics}
        self.receive_times = {name: [] for name in topics}
        self._lock = threading.Lock()
        for name, msg_type in topics.items():
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if name in latched
                             else DurabilityPolicy.VOLATILE)
            self.create_subscription(msg_type, name, self._make_cb(name), qos)

    def _make_cb(self, name):
        def cb(msg):
            with self._lock:
                self.messages[name].append(msg)
                self.receive_times[name].append(time.monotonic())
        return cb

    def count(self, name):
        with self._lock:
            return len(self.messages[name])


def wait_for(condition, timeout_s: float, step_s: float = 0.02) -> bool:
    """Poll ``condition`` until true or ``timeout_s`` passes (never hangs a test)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(step_s)
    return condition()


def rider_config(tmp_path, **overrides):
    """A rider YAML (short session) written for a test, from the shipped one plus overrides."""
    import yaml
    from skate_ros.core.params import config_path
    doc = yaml.safe_load(config_path('rider.yaml').read_text())
    doc['/**']['ros__parameters'].update(overrides)
    path = tmp_path / 'rider.yaml'
    path.write_text(yaml.safe_dump(doc))
    return str(path)
