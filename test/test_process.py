"""Process-wide settings (skate_ros/process.py): the frozen heap."""
from __future__ import annotations

import gc

from skate_ros.process import freeze_heap, frozen_heap


class _Cycle:
    def __init__(self):
        self.me = self


def test_a_frozen_heap_is_not_walked_and_is_given_back_afterwards():
    alive = [_Cycle() for _ in range(1000)]
    with frozen_heap() as frozen:
        assert frozen >= len(alive) and gc.get_freeze_count() >= len(alive)
        # what start-up built is out of every generation a collection walks
        walked = {id(o) for o in gc.get_objects()}
        assert not any(id(c) in walked for c in alive)
    assert gc.get_freeze_count() == 0
    del alive     # unfrozen, their cycles are garbage the collector finds again
    assert gc.collect() >= 1000


def test_frozen_heap_off_leaves_the_collector_alone():
    with frozen_heap(enabled=False) as frozen:
        assert frozen == 0 and gc.get_freeze_count() == 0


def test_freeze_heap_collects_first_so_garbage_is_not_frozen():
    garbage = [_Cycle() for _ in range(1000)]
    del garbage      # 1000 unreachable cycles (2000 objects with their dicts)
    count = freeze_heap()
    gc.unfreeze()    # what was frozen goes back to the collector: the cycles, had they been
    assert count > 0 and gc.collect() < 1000   # frozen, would be found now
