"""Running nodes: as separate processes (console scripts) or several in one process.

The executor is rclpy's EventsExecutor by default (``config/executor.yaml``: ``executor``;
``single_threaded`` falls back to the SingleThreadedExecutor). A process may also pin itself to
CPUs and ask for a real-time priority (``cpu_affinity``, ``fifo_priority``), e.g.
``--ros-args -p cpu_affinity:=[1] -p fifo_priority:=10``. Once its nodes are built, a process
freezes its heap (``gc_freeze``, skate_ros/process.py), so that a full garbage collection in the
middle of a session does not stop its callbacks for tens of milliseconds.
"""
from __future__ import annotations

import faulthandler
import os
import sys
import threading
import traceback

import rclpy
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

from skate_ros.core.errors import ParameterError, SkateError
from skate_ros.core.params import load_ros_parameters
from skate_ros.process import apply_scheduling, freeze_heap

EXECUTOR_CONFIG = 'executor.yaml'
EXECUTORS = ('events', 'single_threaded')


def executor_defaults(node_name: str | None = None) -> dict:
    """``config/executor.yaml`` for a node: executor, cpu_affinity, fifo_priority, gc_freeze (the
    section ``/**``, then the node's own section on top)."""
    values = dict(load_ros_parameters(EXECUTOR_CONFIG, '/**'))
    try:
        values.update(load_ros_parameters(EXECUTOR_CONFIG, node_name) if node_name else {})
    except ParameterError:      # no section of its own
        pass
    return values


def make_executor(context=None, kind: str | None = None):
    """The executor named ``kind`` (default: config/executor.yaml).

    Raises:
        ParameterError: an unknown kind.
    """
    kind = kind or executor_defaults()['executor']
    if kind == 'events':
        return _events_executor(context)
    if kind == 'single_threaded':
        return SingleThreadedExecutor(context=context)
    raise ParameterError(f'executor must be one of {list(EXECUTORS)}, got {kind!r}')


def _events_executor(context):
    """rclpy's EventsExecutor. Its factory calls ``faulthandler.enable()``, which raises
    ``io.UnsupportedOperation`` when ``sys.stderr`` has no file descriptor (a captured or
    redirected stream: pytest, a GUI); then the executor is built as the factory builds it,
    with the fault handler on the process's own stderr."""
    from rclpy.experimental import EventsExecutor
    try:
        sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):   # io.UnsupportedOperation is an OSError
        pass
    else:
        return EventsExecutor(context=context)
    from rclpy.impl.implementation_singleton import rclpy_implementation
    context = context or rclpy.get_default_context()
    try:
        faulthandler.enable(file=sys.__stderr__)
    except (AttributeError, OSError, ValueError):
        pass
    executor = rclpy_implementation.EventsExecutor(context)
    context.on_shutdown(executor.wake)
    return executor


def _process_settings(node) -> dict:
    """The executor parameters of this process, declared on its first node (defaults from
    config/executor.yaml, overridden by ``--ros-args -p``)."""
    values = {}
    for name, default in executor_defaults(node.get_name()).items():
        if not node.has_parameter(name):
            if isinstance(default, list) and not default:
                node.declare_parameter(name, Parameter.Type.INTEGER_ARRAY)
            else:
                node.declare_parameter(name, default)
        try:
            value = node.get_parameter(name).value
        except ParameterUninitializedException:   # an empty list nobody has set
            value = None
        values[name] = default if value is None else value
    return values


def inputs_waiting(node, subscriptions, need_publisher: bool = True) -> str:
    """The topics of ``subscriptions`` not yet connected, comma-separated ('' once all are):
    matched to fewer publishers than ``node``'s graph view shows, or (``need_publisher``) to
    none. The graph view runs ahead of the matching, and a message sent before its reader has
    matched the writer arrives late, by reliable repair (frames 140 ms late at the start of a
    demo whose estimator matched the bridge 65 ms after the first frame); so a session waits
    for this, not for the graph view, in /diagnostics ``inputs_waiting``."""
    waiting = []
    for sub in subscriptions:
        matched = sub.get_publisher_count()
        if (need_publisher and matched == 0) or matched < node.count_publishers(sub.topic_name):
            waiting.append(sub.topic_name)
    return ','.join(waiting)


def matched_publishers(subscriptions) -> str:
    """'topic=n,...': the publishers each of ``subscriptions`` has matched. Beside
    ``inputs_waiting``, which judges by the node's own graph view, this lets a session's start
    judge by its own view too: a node whose view has not yet shown a publisher reports nothing
    waiting for it (a recorder's inputs need no publisher), and its first messages are lost."""
    return ','.join(f'{sub.topic_name}={sub.get_publisher_count()}' for sub in subscriptions)


def where(exc: BaseException) -> str:
    """'file.py:123' of the line that raised ``exc`` (for a report)."""
    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return '?'
    return f'{os.path.basename(frames[-1].filename)}:{frames[-1].lineno}'


def report_callback_error(nodes, exc: Exception) -> bool:
    """An exception escaped a node's callback: say so on the console and in /diagnostics
    (ERROR, file:line), for the node whose callback it was; the node carries on.

    Returns:
        whether the exception came from one of ``nodes``' callbacks (else it is reported for
        every node: the executor itself failed).
    """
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
    return owner is not None


def run_nodes(args, node_classes, until=None) -> None:
    """Init rclpy, spin the nodes until Ctrl-C (or ``until(nodes)`` is true), shut down cleanly."""
    rclpy.init(args=args)
    nodes = []
    executor = None
    try:
        try:
            for cls in node_classes:   # one by one: a half-built graph is still destroyed
                nodes.append(cls())
            settings = _process_settings(nodes[0])
            executor = make_executor(kind=settings['executor'])
        except SkateError as exc:  # a bad parameter or file: say so, no traceback
            print(f'ERROR: {exc}', file=sys.stderr)
            raise SystemExit(2) from None
        log = nodes[0].get_logger()
        apply_scheduling(settings['cpu_affinity'], settings['fifo_priority'], log.warning)
        for node in nodes:
            executor.add_node(node)
        if settings['gc_freeze']:   # start-up is over: a full collection walks the session only
            freeze_heap()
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
            if executor is not None:
                executor.remove_node(node)
            node.destroy_node()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if rclpy.ok():
            try:  # also destroys a node whose construction failed half-way
                rclpy.try_shutdown()
            except Exception as exc:  # noqa: BLE001 - its destroy_node met a half-built node
                print(f'(while shutting down: {type(exc).__name__}: {exc} ({where(exc)}))',
                      file=sys.stderr)


class SpinningGraph:
    """Nodes spun in background threads (demo, replay, tests): one executor and thread per
    executor kind, so a node on the single-threaded executor (the recorder) never delays
    the others' callbacks.

    Use as a context manager; nodes are destroyed and the threads joined on exit, before the
    context is shut down (otherwise the process aborts at exit). An exception escaping an
    executor stops its thread and is raised again on exit.

    Args:
        context: the rclpy context.
        executor: ``events`` or ``single_threaded`` for every node (default: each node's
            entry in config/executor.yaml).
    """

    def __init__(self, context=None, executor: str | None = None):
        self.context = context
        self.kind = executor
        self.executors: dict[str, object] = {}
        self.nodes = []
        self._threads: list[threading.Thread] = []
        self._stop = threading.Event()
        self._entered = False
        self.errors: list[BaseException] = []

    @property
    def executor(self):
        """The executor of the graph's main kind (config/executor.yaml's ``/**``)."""
        return self._executor(self.kind or executor_defaults()['executor'])

    def _executor(self, kind: str):
        if kind not in self.executors:
            self.executors[kind] = make_executor(self.context, kind)
            if self._entered:
                self._start_thread(self.executors[kind])
        return self.executors[kind]

    def add(self, node):
        kind = self.kind or executor_defaults(node.get_name())['executor']
        self.nodes.append((node, kind))
        self._executor(kind).add_node(node)
        return node

    def __enter__(self):
        for executor in self.executors.values():
            self._start_thread(executor)
        self._entered = True
        self.executor                         # the main executor spins from the start
        return self

    def _start_thread(self, executor) -> None:
        thread = threading.Thread(target=self._spin, args=(executor,), name='graph',
                                  daemon=True)
        self._threads.append(thread)
        thread.start()

    def _spin(self, executor):
        while not self._stop.is_set():
            try:
                executor.spin_once(timeout_sec=0.05)
            except (ExternalShutdownException, KeyboardInterrupt):
                break
            except Exception as exc:  # noqa: BLE001 - never a dead spinner under live nodes
                if self._stop.is_set():
                    break
                if report_callback_error([n for n, _ in self.nodes], exc):
                    continue                  # a node's callback: reported, the graph goes on
                self.errors.append(exc)       # the executor itself: raised again in __exit__
                break

    def __exit__(self, *exc):
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5.0)
        for node, kind in reversed(self.nodes):
            self.executors[kind].remove_node(node)
            node.destroy_node()
        for executor in self.executors.values():
            executor.shutdown(timeout_sec=1.0)
        self.nodes.clear()
        if self.errors and exc[0] is None:
            raise RuntimeError(f'an executor stopped: {self.errors[0]!r}') from self.errors[0]
