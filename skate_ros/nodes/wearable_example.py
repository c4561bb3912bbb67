"""Example wearable client: subscribes to the rider warning and drives a (printed) buzzer.

The contract it relies on is docs/WEARABLE.md. A firmware port keeps the same four rules:
read ``status[0].level``, act at once on a rise, treat level 3 (STALE: the monitor is alive but
its input stopped; ``status[0].message`` says why) as "no protection", and treat silence longer
than the heartbeat timeout as "no protection" too (the monitor or the link is gone), never as OK.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray

# Buzz patterns by level: (pulses, pulse length s). Firmware would drive its LRA with these.
# STALE (3) and silence share the long "no protection" pulse: neither is OK.
PATTERNS = {0: (0, 0.0), 1: (1, 0.08), 2: (3, 0.05), 3: (1, 0.5)}
STALE = 3
HEARTBEAT_TIMEOUT_S = 0.5   # the monitor publishes at >= 2 Hz whenever frames flow


class WearableExample(Node):
    def __init__(self, **kw):
        super().__init__('wearable_example', **kw)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)  # radio-like link
        self.create_subscription(DiagnosticArray, '/rider/warning', self.on_warning, qos)
        self.create_timer(0.1, self.check_heartbeat)
        self.level, self.last_seen = None, time.monotonic()
        self.stale = False

    def on_warning(self, msg: DiagnosticArray) -> None:
        if not msg.status:
            return
        status = msg.status[0]
        level = int.from_bytes(status.level, 'little')
        values = {kv.key: kv.value for kv in status.values}
        self.last_seen, self.stale = time.monotonic(), False
        if level != self.level:
            pulses, length = PATTERNS.get(level, PATTERNS[2])
            if level == STALE:   # the monitor is alive but knows nothing: say why
                self.get_logger().warning(f'protection lost: {status.message} (long buzz)')
            else:
                self.get_logger().info(f'level {level} ({status.message}); speed '
                                       f"{values.get('speed_mps')} m/s: buzz {pulses} x "
                                       f'{length} s')
            self.level = level

    def check_heartbeat(self) -> None:
        if not self.stale and time.monotonic() - self.last_seen > HEARTBEAT_TIMEOUT_S:
            self.stale = True
            self.get_logger().warning('no warning messages: protection lost (long buzz)')


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [WearableExample])


if __name__ == '__main__':
    main()
