"""Wearable-link node: forwards the rider warning to a device that does not run ROS.

Subscribes to /rider/warning and writes one 14-byte frame per warning (docs/WEARABLE.md) to a
serial port (COBS-framed) or a UDP address, with a heartbeat repeat at ``heartbeat_hz`` and
STALE once no warning has come for ``upstream_timeout_s``. A port that fails while running is
reopened with backoff; the link's state, counts and last error are on /diagnostics
(``skate_ros: wearable_link``). The work is done by skate_ros/wearable/ (no ROS there).
"""
from __future__ import annotations

import math
import time

from rclpy.node import Node

from diagnostic_msgs.msg import DiagnosticArray

from skate_ros.core.errors import ParameterError
from skate_ros.wearable.link import Forwarder, Link, SerialTransport, UdpTransport
from . import convert
from .node_params import declare_from_config
from .runner import inputs_waiting, matched_publishers

STATUS_NAME = 'skate_ros: wearable_link'


def _validate(values: dict) -> None:
    if values['reopen_min_s'] > values['reopen_max_s']:
        raise ParameterError('wearable_link: reopen_min_s must be at most reopen_max_s')


def _number(text: str) -> float | None:
    """A warning value (a string, 'none' where undefined) as a finite number or None."""
    try:
        x = float(text)
    except ValueError:
        return None
    return x if math.isfinite(x) else None


class WearableLink(Node):
    def __init__(self, **node_kwargs):
        super().__init__('wearable_link', **node_kwargs)
        p = self.p = declare_from_config(self, 'wearable_link.yaml', _validate)
        if p['transport'] == 'serial':
            transport = SerialTransport(p['serial']['port'], int(p['serial']['baud']))
        else:
            u = p['udp']
            transport = UdpTransport(u['host'], int(u['port']), bool(u['broadcast']),
                                     u['interface'])
        self.link = Link(transport, float(p['reopen_min_s']), float(p['reopen_max_s']))
        self.link.start()        # a port that does not exist: one line naming it, no node
        self.forwarder = Forwarder(float(p['heartbeat_hz']), float(p['upstream_timeout_s']))
        self.warnings = 0
        self.heartbeats = 0
        topics = p['topics']
        self.pub_diag = self.create_publisher(DiagnosticArray, topics['diagnostics'], 10)
        self.inputs = (self.create_subscription(DiagnosticArray, topics['rider_warning'],
                                                self.on_warning, int(p['queue_depth'])),)
        self.create_timer(float(p['check_period_s']), self.tick)
        self.create_timer(float(p['diagnostics_period_s']), self.publish_diagnostics)
        self.get_logger().info(f"forwarding {topics['rider_warning']} to {transport.name}")

    def _ros_now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_warning(self, msg: DiagnosticArray) -> None:
        if not msg.status:
            return
        status = msg.status[0]
        level = int.from_bytes(status.level, 'little')
        if level > 3:
            return   # not a warning level: never forwarded as one
        values = {kv.key: kv.value for kv in status.values}
        self.warnings += 1
        frame = self.forwarder.warning(level, values.get('state', ''),
                                       _number(values.get('time_to_wobble_s', 'none')),
                                       convert.to_seconds(msg.header.stamp), self._ros_now(),
                                       time.monotonic())
        self.link.send(frame)

    def tick(self) -> None:
        frame = self.forwarder.tick(self._ros_now(), time.monotonic())
        if frame is not None:
            self.heartbeats += 1
            self.link.send(frame)
        else:
            self.link.poll()

    def publish_diagnostics(self) -> None:
        s, link = self.link.stats, self.link
        values = {'transport': link.transport.name, 'state': link.state,
                  'warnings_received': self.warnings, 'heartbeat_frames': self.heartbeats,
                  'frames_sent': s.frames_sent, 'frames_dropped': s.frames_dropped,
                  'buffer_full': s.buffer_full, 'failures': s.failures, 'reopens': s.reopens,
                  'reopen_attempts': s.attempts,
                  'last_error': s.last_error, 'sequence': self.forwarder.seq,
                  'last_level': 'none' if self.forwarder.last_level is None
                  else self.forwarder.last_level,
                  'inputs_waiting': inputs_waiting(self, self.inputs),
                  'matched_publishers': matched_publishers(self.inputs)}
        if link.state == 'up':
            level, message = 0, f'up: {link.transport.name}'
        else:   # the device hears nothing: it is unprotected, and says so itself
            level, message = 2, (f'link down: {s.last_error} (next attempt in '
                                 f'{link.retry_in_s():.1f} s)')
        self.pub_diag.publish(convert.diagnostic_array(
            self._ros_now(), [(level, STATUS_NAME, 'wearable_link', message, values)]))

    def destroy_node(self):
        if hasattr(self, 'link'):   # not if its port failed at start
            self.link.close()
        return super().destroy_node()


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [WearableLink])


if __name__ == '__main__':
    main()
