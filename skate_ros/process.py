"""Process-wide settings for a process on the warning's path: CPU pinning and a real-time
priority, and the garbage collector's heap frozen once start-up is over (no rclpy here: the
protocol simulators use it too).

Why the heap: CPython's full (generation 2) collection walks every tracked object, and start-up
leaves 50 000-90 000 (rclpy, numpy, scipy, the models). A full collection in the middle of a
session holds the GIL for as long as that walk takes: 29-51 ms per process in
benchmarks/gc_pauses.py, 15-151 ms seen in demo runs, where the cache is cold. :func:`freeze_heap`
moves what start-up built to the permanent generation (``gc.freeze``), so that a collection
walks only what the session itself allocates (under 1 us right after freezing).
"""
from __future__ import annotations

import contextlib
import gc
import os


def apply_scheduling(cpus, fifo_priority: int, log=print) -> dict:
    """Pin this process to ``cpus`` and set SCHED_FIFO at ``fifo_priority`` (0: leave the
    scheduler alone). What could not be applied is logged, not raised (an unprivileged
    process may not raise its priority). Returns what is in effect."""
    cpus = [int(c) for c in cpus]
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
        except (OSError, ValueError) as exc:
            log(f'cpu_affinity {cpus} not applied: {exc}')
    if fifo_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(fifo_priority)))
        except (OSError, ValueError) as exc:
            log(f'fifo_priority {fifo_priority} not applied ({exc}): normal scheduler')
    return {'cpus': sorted(os.sched_getaffinity(0)),
            'fifo': os.sched_getscheduler(0) == os.SCHED_FIFO}


def freeze_heap() -> int:
    """Collect once, then move every object still alive to the permanent generation, which
    no collection walks. Call it when start-up is over and before the first frame (the
    collection itself may take a hundred milliseconds). Returns the objects frozen.

    What start-up built stays allocated for the process's life (it would anyway: nodes,
    models, modules); :func:`frozen_heap` gives it back to the collector afterwards.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


@contextlib.contextmanager
def frozen_heap(enabled: bool = True):
    """:func:`freeze_heap` for the duration of a block (a graph run inside a longer process:
    a test session, a benchmark), then ``gc.unfreeze()`` so that what was frozen and has
    since become garbage is collected again."""
    if not enabled:
        yield 0
        return
    count = freeze_heap()
    try:
        yield count
    finally:
        gc.unfreeze()
