"""When a replay ends: once the recorder holds all the player sent and the answers stopped, and
also when some of it will never come (a queue overflowed), with what is missing named."""
from __future__ import annotations

import threading
import time
from types import SimpleNamespace

from skate_ros.cli.replay import Drained


def nodes(recorded: dict[str, int], played: dict[str, int]):
    done = threading.Event()
    done.set()
    recorder = SimpleNamespace(counts=recorded, writer=SimpleNamespace(closed=False))
    player = SimpleNamespace(done=done, played_by_topic=played)
    return [recorder, player]


def wait_done(drained: Drained, graph, limit_s: float) -> float:
    start = time.monotonic()
    while not drained(graph):
        assert time.monotonic() - start < limit_s, 'the replay never ends'
        time.sleep(0.05)
    return time.monotonic() - start


def test_a_complete_replay_ends_once_quiet_and_lacks_nothing():
    drained = Drained(('/diagnostics', '/rider/warning'))
    graph = nodes({'/mocap/markers': 10, '/board/odometry': 9, '/diagnostics': 3},
                  {'/mocap/markers': 10})
    took = wait_done(drained, graph, 5 * Drained.QUIET_S)
    assert took >= Drained.QUIET_S and drained.missing == {}


def test_periodic_topics_do_not_keep_a_replay_alive():
    drained = Drained(('/diagnostics', '/rider/warning'))
    counts = {'/mocap/markers': 10, '/rider/warning': 0}
    graph = nodes(counts, {'/mocap/markers': 10})
    start = time.monotonic()
    while not drained(graph):
        counts['/rider/warning'] += 1      # STALE, repeated while no frames come
        assert time.monotonic() - start < 5 * Drained.QUIET_S
        time.sleep(0.05)


def test_a_replay_whose_messages_never_arrive_ends_and_names_them(monkeypatch):
    monkeypatch.setattr(Drained, 'STALLED_S', 0.5)
    drained = Drained(('/diagnostics',))
    graph = nodes({'/mocap/markers': 7}, {'/mocap/markers': 10, '/mocap/force': 10})
    wait_done(drained, graph, 5.0)
    assert drained.missing == {'/mocap/markers': 3, '/mocap/force': 10}
