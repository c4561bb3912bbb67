"""The executors every process spins (skate_ros/nodes/runner.py), and the two places where
rclpy 9.1.2's EventsExecutor stops a graph, each pinned and worked around."""
from __future__ import annotations

import io
import sys

import pytest
from rclpy.node import Node
from std_msgs.msg import Float64

from skate_ros.core.errors import ParameterError
from skate_ros.nodes.runner import SpinningGraph, executor_defaults, make_executor

from ros_helpers import wait_for


def _loopback(context, callback):
    """A node publishing Float64 every 10 ms to itself through ``callback``."""
    node = Node('executor_probe', context=context)
    pub = node.create_publisher(Float64, '/executor_probe', 10)
    node.create_subscription(Float64, '/executor_probe', callback, 10)
    node.create_timer(0.01, lambda: pub.publish(Float64(data=1.0)))
    return node


def _spin_for(executor, seconds: float) -> None:
    import time
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def test_the_events_executor_is_the_default_and_single_threaded_the_fallback(ros):
    assert executor_defaults()['executor'] == 'events'
    assert type(make_executor(ros)).__name__ == 'EventsExecutor'
    assert type(make_executor(ros, 'single_threaded')).__name__ == 'SingleThreadedExecutor'
    with pytest.raises(ParameterError, match='executor must be one of'):
        make_executor(ros, 'multi')


def test_events_executor_cannot_deliver_message_info(ros):
    """The cause of the graph stopping ("hanging") under the EventsExecutor: a subscription
    whose callback takes (msg, info), as the recorder's does, makes spin_once raise. If a
    future rclpy delivers it, this test fails: then the recorder's single_threaded entry in
    config/executor.yaml can go."""
    executor = make_executor(ros, 'events')
    node = _loopback(ros, lambda msg, info: None)
    executor.add_node(node)
    try:
        with pytest.raises(SystemError, match='null argument'):
            _spin_for(executor, 3.0)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()


def test_message_info_nodes_get_the_single_threaded_executor_in_a_graph(ros):
    """Workaround: the recorder (config/executor.yaml section ``recorder``) is spun by a
    single-threaded executor on its own thread; the other nodes by the EventsExecutor, and
    both deliver."""
    assert executor_defaults('recorder')['executor'] == 'single_threaded'
    got_info, got_plain = [], []

    class Recorder(Node):          # the recorder's node name selects its executor entry
        def __init__(self):
            super().__init__('recorder', context=ros)
            self.create_subscription(Float64, '/executor_probe',
                                     lambda msg, info: got_info.append(info), 10)

    with SpinningGraph(ros) as graph:
        graph.add(Recorder())
        graph.add(_loopback(ros, got_plain.append))
        assert set(graph.executors) == {'events', 'single_threaded'}
        assert wait_for(lambda: len(got_info) >= 5 and len(got_plain) >= 5, 20.0)
    assert 'received_timestamp' in got_info[0]


def test_an_executor_failure_is_raised_not_a_silent_stop(ros):
    with pytest.raises(RuntimeError, match='an executor stopped'):
        with SpinningGraph(ros, executor='events') as graph:
            graph.add(_loopback(ros, lambda msg, info: None))
            assert wait_for(lambda: bool(graph.errors), 20.0)


def test_events_executor_builds_with_a_stderr_without_a_descriptor(ros, monkeypatch):
    """The EventsExecutor factory calls faulthandler.enable(), which raises on a stderr with
    no file descriptor (pytest's capture, a GUI): the demo under capsys died there."""
    from rclpy.experimental import EventsExecutor
    monkeypatch.setattr(sys, 'stderr', io.StringIO())
    with pytest.raises(io.UnsupportedOperation):
        EventsExecutor(context=ros)
    executor = make_executor(ros, 'events')
    got = []
    node = _loopback(ros, got.append)
    executor.add_node(node)
    try:
        _spin_for(executor, 1.0)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
    assert got
