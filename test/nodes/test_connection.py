"""A session starts once every input is matched on the reader's side too.

The graph view shows a publisher before the reader has matched its writer; frames sent in
between come late (reliable repair) or, to a recorder, not at all. The nodes say which inputs
are still connecting (/diagnostics ``inputs_waiting``, runner.inputs_waiting) and the demo's
and the benchmark's start (graph.wait_for_discovery) waits for it.
"""
from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import Float64

from skate_ros.nodes import convert
from skate_ros.nodes.graph import Observer, wait_for_discovery
from skate_ros.nodes.node_params import graph_topics
from skate_ros.nodes.runner import SpinningGraph, inputs_waiting
from skate_ros.nodes.wobble_monitor import WobbleMonitor

from ros_helpers import wait_for

DISCOVERY_S = 30.0   # discovery on loopback takes up to ~3 s here, more on a loaded machine


def test_inputs_waiting_names_an_input_until_its_publisher_is_matched(ros):
    topic = '/connection_probe'
    with SpinningGraph(ros) as graph:
        reader = graph.add(Node('connection_reader', context=ros))
        sub = reader.create_subscription(Float64, topic, lambda msg: None, 10)
        assert inputs_waiting(reader, [sub]) == topic          # no publisher at all
        assert inputs_waiting(reader, [sub], need_publisher=False) == ''   # (a recorder's view)
        writer = graph.add(Node('connection_writer', context=ros))
        writer.create_publisher(Float64, topic, 10)
        assert wait_for(lambda: inputs_waiting(reader, [sub]) == '', DISCOVERY_S)
        assert sub.get_publisher_count() == 1
        # a second publisher the reader can never match (best effort offered to a reliable
        # reader): in the graph view, not matched, so the input stays waiting and says so
        stray = graph.add(Node('connection_stray', context=ros))
        stray.create_publisher(Float64, topic, QoSProfile(
            depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
        assert wait_for(lambda: reader.count_publishers(topic) == 2, DISCOVERY_S)
        assert inputs_waiting(reader, [sub]) == topic and sub.get_publisher_count() == 1


def test_the_monitor_reports_its_odometry_input_in_diagnostics(ros):
    topics = graph_topics()
    with SpinningGraph(ros) as graph:
        observer = graph.add(Observer(topics, ('diagnostics',), context=ros))
        graph.add(WobbleMonitor(context=ros))
        name = 'skate_ros: wobble_monitor'

        def report():
            with observer.lock:
                return observer.diagnostics.get(name, {}).get('inputs_waiting')
        assert wait_for(lambda: report() is not None, DISCOVERY_S)
        assert report() == topics['odometry']                   # nobody publishes it yet
        odometry = graph.add(Node('odometry_source', context=ros))
        odometry.create_publisher(Odometry, topics['odometry'], 10)
        assert wait_for(lambda: report() == '', DISCOVERY_S)


class _Chain(Node):
    """Stands in for the graph's ends (the chain's topics published and read) and for an
    estimator whose diagnostics say ``inputs_waiting`` = ``self.waiting``."""

    def __init__(self, context, topics):
        super().__init__('fake_chain', context=context)
        for key in ('markers', 'odometry', 'rider_warning'):
            msg_type = {'markers': PointCloud2, 'odometry': Odometry}.get(key, DiagnosticArray)
            self.create_publisher(msg_type, topics[key], 10)
        for key, msg_type in (('markers', PointCloud2), ('odometry', Odometry)):
            self.create_subscription(msg_type, topics[key], lambda msg: None, 10)
        self.waiting = topics['markers']
        self.matched = ''      # matched_publishers: none reported
        diag = self.create_publisher(DiagnosticArray, topics['diagnostics'], 10)
        self.create_timer(0.1, lambda: diag.publish(convert.diagnostic_array(
            time.time(), [(0, 'skate_ros: estimator', 'estimator', 'ok',
                           {'inputs_waiting': self.waiting,
                            'matched_publishers': self.matched})])))


def test_the_session_waits_for_the_estimators_inputs_not_the_graph_view(ros):
    topics = graph_topics()
    with SpinningGraph(ros) as graph:
        observer = graph.add(Observer(topics, ('rider_warning', 'diagnostics'), context=ros))
        chain = graph.add(_Chain(ros, topics))
        # everything the graph view can show is there; the estimator still waits for markers
        assert wait_for(lambda: observer.count_subscribers(topics['markers']) >= 1
                        and observer.matched(('rider_warning',)), DISCOVERY_S)
        assert not wait_for_discovery(observer, topics, 2.0, readers=1,
                                      connected=('estimator',))
        assert wait_for_discovery(observer, topics, 2.0, readers=1)   # the graph view alone
        chain.waiting = ''
        assert wait_for_discovery(observer, topics, DISCOVERY_S, readers=1,
                                  connected=('estimator',))
        with observer.lock:
            assert observer.diagnostics['skate_ros: estimator']['inputs_waiting'] == ''


def test_the_session_waits_until_a_node_has_matched_every_publisher_this_view_shows(ros):
    """A node whose own graph view has not shown a publisher yet says nothing is waiting (a
    recorder's inputs need none) while its first messages would be lost: its matched counts
    are held against the session's own view."""
    topics = graph_topics()
    with SpinningGraph(ros) as graph:
        observer = graph.add(Observer(topics, ('rider_warning', 'diagnostics'), context=ros))
        chain = graph.add(_Chain(ros, topics))
        chain.waiting, chain.matched = '', f"{topics['rider_warning']}=0"
        assert wait_for(lambda: observer.count_publishers(topics['rider_warning']) == 1
                        and observer.matched(('rider_warning',)), DISCOVERY_S)
        assert not wait_for_discovery(observer, topics, 2.0, readers=1,
                                      connected=('estimator',))
        chain.matched = f"{topics['rider_warning']}=1,{topics['markers']}=1"
        assert wait_for_discovery(observer, topics, DISCOVERY_S, readers=1,
                                  connected=('estimator',))
