"""The live viewer's node: the graph's topics into a :class:`~skate_ros.view.feed.Feed`.

A thin subscriber in a process of its own (``skate-ros view``): best-effort readers of the
per-frame topics, so that a slow viewer drops frames of its own and never holds back a
publisher; the latched labels as the bridge offers them. Everything else is in skate_ros/view.
"""
from __future__ import annotations

import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from .recorder import message_class
from .convert import TOPIC_TYPES
from .runner import make_executor


class ViewerNode(Node):
    def __init__(self, feed, **node_kwargs):
        super().__init__('skate_view', **node_kwargs)
        self.feed = feed
        by_name = {name: key for key, name in feed_topics(feed).items()}
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        for topic, key in by_name.items():
            qos = latched if key == 'marker_labels' else qos_profile_sensor_data
            self.create_subscription(message_class(TOPIC_TYPES[key]), topic,
                                     self._callback(topic), qos)

    def _callback(self, topic: str):
        def on_message(msg) -> None:
            self.feed.message(topic, msg, time.time_ns())
        return on_message


def feed_topics(feed) -> dict[str, str]:
    """key -> topic name of every topic the feed draws."""
    from .node_params import graph_topics

    return {k: n for k, n in graph_topics().items() if n in feed.handlers}


def spin_live(feed, duration_s: float | None, subscribed=None) -> None:
    """Subscribe and draw until Ctrl-C (or ``duration_s``); ``subscribed()`` once the
    subscriptions exist."""
    rclpy.init(args=[])
    node = ViewerNode(feed)
    executor = make_executor()
    executor.add_node(node)
    if subscribed is not None:
        subscribed()
    end = time.monotonic() + duration_s if duration_s else None
    try:
        while rclpy.ok() and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
