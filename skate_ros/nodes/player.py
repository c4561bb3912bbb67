"""Player node: republishes a bag's serialized messages, paced on log time, with /clock."""
from __future__ import annotations

import threading
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from builtin_interfaces.msg import Time
from rosgraph_msgs.msg import Clock

from ..formats import BagReader
from .node_params import declare_from_config
from .recorder import message_class


class Player(Node):
    def __init__(self, **node_kwargs):
        super().__init__('player', **node_kwargs)
        p = self.p = declare_from_config(self, 'player.yaml')
        self.reader = BagReader(p['bag'])
        if self.reader.damage:
            self.get_logger().warning(f'bag is damaged, playing up to the damage: '
                                   f'{self.reader.damage}')
        wanted = set(p['only_topics'] or self.reader.topics)
        self.publishers_by_topic = {}
        for name, info in self.reader.topics.items():
            if name not in wanted:
                continue
            latched = 'transient_local' in info.qos_profile_yaml
            qos = QoSProfile(depth=int(p['queue_depth']), reliability=ReliabilityPolicy.RELIABLE,
                             durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                                         else DurabilityPolicy.VOLATILE))
            self.publishers_by_topic[name] = self.create_publisher(
                message_class(info.msg_type), name, qos)
        self.pub_clock = self.create_publisher(Clock, p['topics']['clock'], int(p['queue_depth']))
        self.played = 0
        self.played_by_topic: dict[str, int] = {}
        self.done = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name='player', daemon=True)
        self._thread.start()

    def _all_matched(self) -> bool:
        """Someone subscribes, and every subscription the graph knows of on each topic is
        matched: a message published before a subscriber matched would be lost to it."""
        pubs = dict(self.publishers_by_topic)
        if self.p['publish_clock']:  # a node on sim time must see /clock from the first message
            pubs[self.p['topics']['clock']] = self.pub_clock
        matched = [pub.get_subscription_count() for pub in pubs.values()]
        known = [self.count_subscribers(name) for name in pubs]
        return any(matched) and all(m >= k for m, k in zip(matched, known))

    def _wait_for_subscribers(self) -> None:
        deadline = time.monotonic() + float(self.p['wait_for_subscribers_s'])
        while time.monotonic() < deadline and not self._stop.is_set():
            if self._all_matched():
                time.sleep(float(self.p['discovery_settle_s']))
                if self._all_matched():  # no late subscriber appeared meanwhile
                    return
            time.sleep(0.02)
        if not self._stop.is_set():
            self.get_logger().warning(
                f'playing after {self.p["wait_for_subscribers_s"]} s without every subscriber '
                'matched: the unmatched ones miss the first messages')

    def _play(self) -> None:
        self._wait_for_subscribers()
        rate = float(self.p['rate'])
        clock_period_ns = int(float(self.p['clock_period_s']) * 1e9)
        t0_bag = t0_wall = None
        last_clock = None
        for msg in self.reader.messages(list(self.publishers_by_topic)):
            if self._stop.is_set():
                break
            if t0_bag is None:
                t0_bag, t0_wall = msg.log_time_ns, time.monotonic()
            if rate > 0:
                due = t0_wall + (msg.log_time_ns - t0_bag) * 1e-9 / rate
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            if self.p['publish_clock'] and (last_clock is None
                                            or msg.log_time_ns - last_clock >= clock_period_ns):
                sec, nsec = divmod(msg.log_time_ns, 1_000_000_000)  # exact: no float seconds
                self.pub_clock.publish(Clock(clock=Time(sec=sec, nanosec=nsec)))
                last_clock = msg.log_time_ns
            self.publishers_by_topic[msg.topic].publish(msg.data)
            self.played += 1
            self.played_by_topic[msg.topic] = self.played_by_topic.get(msg.topic, 0) + 1
        self.done.set()

    def destroy_node(self):
        self._stop.set()
        self._thread.join(timeout=2.0)
        return super().destroy_node()


def main(args=None):
    from .runner import run_nodes
    run_nodes(args, [Player], until=lambda nodes: nodes[0].done.is_set())


if __name__ == '__main__':
    main()
