"""Example wearable client: the reference receiver for /rider/level; drives a (printed) buzzer.

The contract it relies on is docs/WEARABLE.md. A firmware port (micro-ROS on the topic, or
firmware/skate_wearable_buzz over the wearable_link's frames) keeps the same four rules: read
the level, act at once on a rise, treat level 3 (STALE: the monitor is alive but its input
stopped) as "no protection", and treat silence longer than the heartbeat timeout as "no
protection" too (the monitor or the link is gone), never as OK.
"""
from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from std_msgs.msg import Float32, UInt8

# Buzz patterns by level: (pulses, pulse length s). Firmware drives its motor with these
# (firmware/skate_wearable.c, skw_buzz). STALE (3) and silence share the long "no protection"
# pulse: neither is OK.
PATTERNS = {0: (0, 0.0), 1: (1, 0.08), 2: (3, 0.05), 3: (1, 0.5)}
STALE = 3
HEARTBEAT_TIMEOUT_S = 0.5   # the monitor publishes at 20 Hz whenever it runs


class WearableExample(Node):
    def __init__(self, **kw):
        super().__init__('wearable_example', **kw)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)  # radio-like link
        self.create_subscription(UInt8, '/rider/level', self.on_level, qos)
        self.create_subscription(Float32, '/rider/time_to_wobble', self.on_time_to_wobble, qos)
        self.create_timer(0.1, self.check_heartbeat)
        self.level, self.last_seen = None, time.monotonic()
        self.time_to_wobble_s: float | None = None   # -1 on the topic: not approaching
        self.stale = False

    def on_time_to_wobble(self, msg: Float32) -> None:
        self.time_to_wobble_s = None if msg.data < 0 else float(msg.data)

    def on_level(self, msg: UInt8) -> None:
        level = int(msg.data)
        self.last_seen, self.stale = time.monotonic(), False
        if level != self.level:
            pulses, length = PATTERNS.get(level, PATTERNS[2])
            if level == STALE:   # the monitor is alive but knows nothing
                self.get_logger().warning('protection lost: the monitor has no input '
                                          '(long buzz)')
            else:
                ttw = 'none' if self.time_to_wobble_s is None else f'{self.time_to_wobble_s:.1f}'
                self.get_logger().info(f'level {level} (time to wobble {ttw} s): buzz '
                                       f'{pulses} x {length} s')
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
