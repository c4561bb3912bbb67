"""Where the mocap bridge gets its frames: NatNet, Qualisys QTM, a recorded file, or the
simulated rider.

Plain Python (no rclpy): each source has ``open()``, ``poll(timeout_s) -> list[MarkerFrame]``
(returns within the timeout, maybe empty), ``stats() -> dict`` and ``close()``, and
``finished`` once a non-looping file has been served to its end.
"""
from __future__ import annotations

import time
from typing import Any

from skate_ros.core.interfaces import MarkerFrame, Session


class PacedSession:
    """A session's frames at their capture times (``realtime``) or as fast as polled.

    With ``loop`` the session starts over at its end: frame numbers and stamps jump back, as
    a looped bag does, and downstream must cope.
    """

    def __init__(self, session: Session, realtime: bool = True, loop: bool = False,
                 start_delay_s: float = 0.0, batch: int = 64):
        self.frames = list(session.frames())
        self.realtime, self.loop, self.batch = realtime, loop, batch
        self.start_delay_s = start_delay_s
        self._i, self._t0, self.loops = 0, None, 0

    @property
    def finished(self) -> bool:
        return not self.loop and self._i >= len(self.frames)

    def open(self) -> None:
        self._t0 = time.monotonic() + self.start_delay_s

    def poll(self, timeout_s: float) -> list[MarkerFrame]:
        if self._t0 is None:
            self.open()
        if time.monotonic() < self._t0:  # let subscribers discover us first
            time.sleep(min(timeout_s, self._t0 - time.monotonic()))
            return []
        if self.finished:
            time.sleep(timeout_s)
            return []
        if self._i >= len(self.frames):  # loop
            self._i, self._t0, self.loops = 0, time.monotonic(), self.loops + 1
        if not self.realtime:
            out = self.frames[self._i:self._i + self.batch]
            self._i += len(out)
            return out
        start = self.frames[0].stamp_s
        due = self.frames[self._i].stamp_s - start + self._t0
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(min(wait, timeout_s))
        out = []
        now = time.monotonic()
        while self._i < len(self.frames) and self.frames[self._i].stamp_s - start + self._t0 <= now:
            out.append(self.frames[self._i])
            self._i += 1
        return out

    def stats(self) -> dict[str, Any]:
        return {'served': self._i, 'of': len(self.frames), 'loops': self.loops}

    def close(self) -> None:
        pass


class NatNetSource:
    """Frames from a NatNet server (Motive, or ``skate-ros natnet-server``)."""

    finished = False

    def __init__(self, server_host: str, command_port: int, labels, **client_overrides: Any):
        from ..natnet.receiver import NatNetReceiver
        self.receiver = NatNetReceiver(server_host, command_port, labels=labels,
                                       **client_overrides)
        self.connected = False
        self.last_error = ''

    def open(self) -> None:
        pass  # connection is attempted (and retried) from poll, so start-up never blocks

    def poll(self, timeout_s: float) -> list[MarkerFrame]:
        from skate_ros.core.errors import SkateError
        if not self.connected:
            try:
                self.receiver.connect(timeout_s)
                self.connected = True
            except (SkateError, OSError) as exc:  # no server yet, or a bad model: retry
                self.last_error = str(exc)
                return []
        return self.receiver.poll(timeout_s)

    def stats(self) -> dict[str, Any]:
        s = self.receiver.stats
        out = {k: v for k, v in vars(s).items() if isinstance(v, (int, float, str))}
        out['connected'] = self.connected
        if self.last_error and not self.connected:
            out['last_error'] = self.last_error
        return out

    def close(self) -> None:
        self.receiver.close()


class QualisysSource:
    """Frames from Qualisys QTM (or ``skate-ros qtm-server``) through qtm-rt."""

    finished = False

    def __init__(self, labels, **client_overrides: Any):
        from ..qualisys.client import QtmReceiver
        self.receiver = QtmReceiver(labels=labels, **client_overrides)
        self.connected = False

    def open(self) -> None:
        pass  # connection is attempted (and retried) from poll, so start-up never blocks

    def poll(self, timeout_s: float) -> list[MarkerFrame]:
        from skate_ros.core.errors import SkateError
        if not self.connected or not self.receiver.stats.connected:
            try:
                self.receiver.connect()
                self.connected = True
            except (SkateError, OSError):   # no QTM yet, or a bad label: retry
                self.connected = False
                time.sleep(timeout_s)
                return []
        return self.receiver.poll(timeout_s)

    def stats(self) -> dict[str, Any]:
        return {k: v for k, v in vars(self.receiver.stats).items()
                if isinstance(v, (int, float, str))}

    def close(self) -> None:
        self.receiver.close()


# Qualisys client settings a bridge takes as ``qualisys.<key>`` node parameters (defaults
# from config/qualisys.yaml's client section).
QUALISYS_NODE_KEYS = ('host', 'port', 'up_axis', 'length_unit', 'force_device_name',
                      'force_channel')


# NatNet client settings a bridge takes as ``natnet.<key>`` node parameters, with their
# defaults from config/natnet.yaml's client section (so the bridge's own YAML stays short).
NATNET_NODE_KEYS = ('local_host', 'multicast_interface', 'natnet_major', 'natnet_minor')


def _declare(node, prefix: str, keys, defaults: dict) -> dict[str, Any]:
    from rcl_interfaces.msg import ParameterDescriptor
    out = {}
    for key in keys:
        name = f'{prefix}.{key}'
        if not node.has_parameter(name):
            node.declare_parameter(name, defaults[key], ParameterDescriptor(dynamic_typing=True))
        out[key] = node.get_parameter(name).value
    return out


def declare_source_parameters(node, params: dict) -> None:
    """Declare the live sources' client settings on the bridge ``node`` and add them to its
    nested ``params``: ``natnet.<key>`` for :data:`NATNET_NODE_KEYS` (defaults from
    config/natnet.yaml, e.g. ``-p natnet.local_host:=10.0.0.2``) and ``qualisys.<key>`` for
    :data:`QUALISYS_NODE_KEYS` (config/qualisys.yaml)."""
    from ..natnet.client import natnet_parameters
    from ..qualisys.client import qualisys_parameters
    params.setdefault('natnet', {}).update(
        _declare(node, 'natnet', NATNET_NODE_KEYS, natnet_parameters('client')))
    params.setdefault('qualisys', {}).update(
        _declare(node, 'qualisys', QUALISYS_NODE_KEYS, qualisys_parameters('client')))


def make_source(params: dict, labels) -> Any:
    """The source named by the bridge's ``source`` parameter."""
    from skate_ros.core.errors import ParameterError
    kind = params['source']
    if kind == 'natnet':
        n = params['natnet']
        extra = {k: n[k] for k in NATNET_NODE_KEYS if k in n}
        return NatNetSource(n['server_host'], int(n['command_port']), labels,
                            up_axis=n['up_axis'], length_unit=n['length_unit'],
                            multicast=bool(n['multicast']), **extra)
    if kind == 'qualisys':
        q = params['qualisys']
        return QualisysSource(labels, **{k: q[k] for k in QUALISYS_NODE_KEYS if k in q})
    if kind == 'file':
        from ..formats import read_session
        if not params['file']:
            raise ParameterError('mocap_bridge: source "file" needs the parameter file')
        session = read_session(params['file'], labels=list(labels))
        return PacedSession(session, bool(params['realtime']), bool(params['loop']),
                            float(params['start_delay_s']))
    if kind == 'simulated':
        from skate_ros.core.board.rider import RiderParams, simulate_session
        sim = simulate_session(RiderParams.from_config(params['rider_config']), labels=labels)
        return PacedSession(sim.session, bool(params['realtime']), bool(params['loop']),
                            float(params['start_delay_s']))
    raise ParameterError(f'mocap_bridge: unknown source {kind!r} (natnet, qualisys, file or '
                         'simulated)')
