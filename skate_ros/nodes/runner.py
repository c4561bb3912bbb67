"""Running nodes: as separate processes (console scripts) or several in one process."""
from __future__ import annotations

import os
import sys
import threading
import traceback

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from skate_ros.core.errors import SkateError


def make_executor(context=None):
    """A SingleThreadedExecutor: under the GIL, more threads only add the MultiThreaded
    executor's overhead per callback. (rclpy 9's experimental EventsExecutor hung here.)"""
    return SingleThreadedExecutor(context=context)


def where(exc: BaseException) -> str:
    """'file.py:123' of the line that raised ``exc`` (for a report)."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return '?'
    return f'{os.path.basename(frames[-1].filename)}:{frames[-1].lineno}'


def report_callback_error(nodes, exc: Exception) -> None:
    """An exception escaped a node's callback: say so on the console and in /diagnostics
    (ERROR, file:line), for the node whose callback it was; the node carries on."""
    owner = None
    tb = exc.__traceback__
    while tb is not None and owner is None:   # the callback's ``self``, if it is one of ours
        candidate = tb.tb_frame.f_locals.get('self')
        owner = candidate if any(candidate is n for n in nodes) else None
        tb = tb.tb_next
    text = f'callback failed: {type(exc).__name__}: {exc} ({where(exc)})'
    for node in [owner] if owner is not None else nodes:
        node.get_logger().error(f'{text}; the node carries on. If it repeats, report it with '
                                'this line', throttle_duration_sec=5.0)
        hook = getattr(node, 'note_internal_error', None)
        if hook is not None:
            hook(text)   # counted and reported by the node's own diagnostics (ERROR)
        elif hasattr(node, 'pub_diag'):
            from . import convert
            node.pub_diag.publish(convert.diagnostic_array(
                node.get_clock().now().nanoseconds * 1e-9,
                [(2, f'skate_ros: {node.get_name()}', node.get_name(), text, {})]))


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
            try:
                executor.spin_once(timeout_sec=0.1)
            except (KeyboardInterrupt, ExternalShutdownException):
                raise
            except Exception as exc:  # noqa: BLE001 - a bug in one callback: report, go on
                if not rclpy.ok():
                    break
                report_callback_error(nodes, exc)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # Ctrl-C, also during start-up: a clean exit
    finally:
        for node in nodes:
            node.destroy_node()
        if rclpy.ok():
            try:  # also destroys a node whose construction failed half-way
                rclpy.try_shutdown()
            except Exception as exc:  # noqa: BLE001 - its destroy_node met a half-built node
                print(f'(while shutting down: {type(exc).__name__}: {exc} ({where(exc)}))',
                      file=sys.stderr)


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
            except Exception as exc:  # noqa: BLE001 - never a dead spinner under live nodes
                if self._stop.is_set():
                    break
                report_callback_error(self.nodes, exc)

    def __exit__(self, *exc):
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        for node in reversed(self.nodes):
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown(timeout_sec=1.0)
        self.nodes.clear()
