"""Running nodes: as separate processes (console scripts) or several in one process."""
from __future__ import annotations

import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from skate_ros.core.errors import SkateError


def make_executor(context=None):
    """A SingleThreadedExecutor: under the GIL, more threads only add the MultiThreaded
    executor's overhead per callback. (rclpy 9's experimental EventsExecutor hung here.)"""
    return SingleThreadedExecutor(context=context)


def run_nodes(args, node_classes, until=None) -> None:
    """Init rclpy, spin the nodes until Ctrl-C (or ``until(nodes)`` is true), shut down cleanly."""
    rclpy.init(args=args)
    nodes = []
    try:
        try:
            for cls in node_classes:
                nodes.append(cls())
        except SkateError as exc:  # a bad parameter or file: say so, no traceback
            print(f'ERROR: {exc}', file=sys.stderr)
            raise SystemExit(2) from None
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok() and not (until and until(nodes)):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # Ctrl-C, also during start-up: a clean exit
    finally:
        for node in nodes:
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()


class SpinningGraph:
    """Nodes spun by one executor in a background thread (demo, replay, tests).

    Use as a context manager; nodes are destroyed and the thread joined on exit, before the
    context is shut down (otherwise the process aborts at exit).
    """

    def __init__(self, context=None):
        self.context = context
        self.executor = make_executor(context)
        self.nodes = []
        self._thread = None
        self._stop = threading.Event()

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def __enter__(self):
        self._thread = threading.Thread(target=self._spin, name='graph', daemon=True)
        self._thread.start()
        return self

    def _spin(self):
        while not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except (ExternalShutdownException, KeyboardInterrupt):
                break

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown(timeout_sec=1.0)
        self.nodes.clear()
