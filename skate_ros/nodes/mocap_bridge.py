"""Mocap bridge node: publishes labelled markers, board pose and F_N from a mocap source.

Topics (docs/TOPICS.md): markers (PointCloud2, visible markers only), marker_labels (latched
JSON), board_pose, force, and /diagnostics with rate, drops, latency and occlusions. Stamps are
camera mid-exposure on the source clock, mapped onto the ROS clock (core.clock), never receive
time.
"""
from __future__ import annotations

import threading
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from geometry_msgs.msg import PoseStamped, WrenchStamped
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import PointCloud2
from std_msgs.msg import String

from skate_ros.core.estimation.clock import ClockMapper, ClockParams
from skate_ros.core.estimation.frame_gate import DROP, RESTART, FrameGate
from skate_ros.core.stats import RunningStats
from . import convert
from .node_params import declare_from_config
from .sources import declare_source_parameters, make_source

OK, WARN, ERROR = 0, 1, 2


class MocapBridge(Node):
    def __init__(self, **node_kwargs):
        super().__init__('mocap_bridge', **node_kwargs)
        p = self.p = declare_from_config(self, 'mocap_bridge.yaml')
        declare_source_parameters(self, p)
        self.labels = tuple(p['marker_labels'])
        topics = p['topics']
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.pub_markers = self.create_publisher(PointCloud2, topics['markers'], 100)
        self.pub_labels = self.create_publisher(String, topics['marker_labels'], latched)
        self.pub_pose = self.create_publisher(PoseStamped, topics['board_pose'], 100)
        self.pub_force = self.create_publisher(WrenchStamped, topics['force'], 100)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics['diagnostics'], 10)
        self.pub_labels.publish(convert.labels_msg(self.labels, p['force_label'],
                                                   p['world_frame']))
        self.clock_map = ClockMapper(ClockParams.from_mapping(p['clock'], 'mocap_bridge.clock'))
        self.gate = FrameGate(int(p['restart_after_frames']))
        self.latency = RunningStats()
        self.published = 0
        self._rate_mark = (time.monotonic(), 0)
        self.source = make_source(p, self.labels)
        self.create_timer(float(p['diagnostics_period_s']), self.publish_diagnostics)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='mocap_source', daemon=True)
        self._thread.start()

    @property
    def finished(self) -> bool:
        return bool(getattr(self.source, 'finished', False))

    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _wait_for_subscribers(self) -> None:
        """Hold the source until the markers have ``wait_for_subscribers`` matched readers (or
        the wait times out), so a recording or a test holds the session from its first frame."""
        wanted = int(self.p['wait_for_subscribers'])
        deadline = time.monotonic() + float(self.p['wait_for_subscribers_timeout_s'])
        while (wanted and self.pub_markers.get_subscription_count() < wanted
               and time.monotonic() < deadline and not self._stop.is_set()):
            time.sleep(0.02)

    def _run(self) -> None:
        timeout = float(self.p['poll_timeout_s'])
        self._wait_for_subscribers()
        self.source.open()
        while not self._stop.is_set():
            try:
                frames = self.source.poll(timeout)
            except Exception as exc:  # a source must never take the node down
                self.get_logger().error(f'mocap source failed: {exc}', throttle_duration_sec=5.0)
                time.sleep(timeout)
                continue
            for frame in frames:
                self.process_frame(frame, self._now_s())

    def process_frame(self, frame, receive_s: float) -> None:
        verdict = self.gate.screen(frame)
        if verdict == DROP:
            return
        stamp = self.clock_map.map(frame.stamp_s, receive_s, frame.transmit_s)
        if verdict == RESTART:
            self.get_logger().warning(f'stream restarted at frame {frame.frame_number} '
                                   '(time went backwards)')
        self.latency.add(receive_s - stamp)  # mid-exposure to here, on the ROS clock
        # Force first: the estimator pairs it with the markers of the same stamp.
        force = convert.force_msg(frame.force_n, stamp, self.p['board_frame'])
        if force is not None:
            self.pub_force.publish(force)
        self.pub_markers.publish(convert.marker_cloud_msg(frame, stamp, self.p['world_frame']))
        pose = convert.board_pose_msg(frame, stamp, self.p['world_frame'], self.labels)
        if pose is not None:
            self.pub_pose.publish(pose)
        self.published += 1

    def status(self) -> tuple[int, str, dict]:
        now = time.monotonic()
        t0, n0 = self._rate_mark
        rate = (self.published - n0) / max(now - t0, 1e-9)
        self._rate_mark = (now, self.published)
        values = {'source': self.p['source'], 'rate_hz': rate, 'published': self.published,
                  **self.gate.stats.as_dict(), **self.latency.summary('latency_ms', 1e3),
                  'clock_offset_s': self.clock_map.offset_s, 'clock_resets': self.clock_map.resets}
        values.update({f'source_{k}': v for k, v in self.source.stats().items()})
        level, message = OK, 'streaming'
        if self.published == 0:
            level, message = WARN, 'no frames yet'
        elif self.gate.stats.dropped_frames or values.get('source_malformed'):
            level, message = WARN, 'frames dropped or malformed'
        return level, message, values

    def publish_diagnostics(self) -> None:
        level, message, values = self.status()
        self.pub_diag.publish(convert.diagnostic_array(
            self._now_s(), [(level, 'skate_ros: mocap_bridge', self.p['source'], message,
                             values)]))

    def destroy_node(self):
        if hasattr(self, '_thread'):  # construction may have failed half-way
            self._stop.set()
            self._thread.join(timeout=2.0)
            self.source.close()
        return super().destroy_node()


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [MocapBridge])


if __name__ == '__main__':
    main()
