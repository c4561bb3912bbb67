"""Where the mocap bridge gets its frames: NatNet, Qualisys QTM, a recorded file, or the
simulated rider.

Plain Python (no rclpy): each source has ``open()``, ``poll(timeout_s) -> list[MarkerFrame]``
(returns within the timeout, maybe empty), ``stats() -> dict``, ``close()``, ``describe()`` (for
the console), ``notes`` (things a person should read, drained by the bridge), ``labels_version``
(bumped whenever the labels are (re)learnt, so the bridge re-publishes them), and ``finished``
once a non-looping file has been served to its end.
"""
from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import numpy as np

from skate_ros.core.errors import DataError, SkateError
from skate_ros.core.interfaces import MarkerFrame, Session


class PacedSession:
    """A session's frames at their capture times (``realtime``) or as fast as polled.

    With ``loop`` the session starts over at its end: frame numbers and stamps jump back, as
    a looped bag does, and downstream must cope.
    """

    def __init__(self, session: Session, realtime: bool = True, loop: bool = False,
                 start_delay_s: float = 0.0, batch: int = 64, name: str = 'session'):
        self.frames = list(session.frames())
        self.realtime, self.loop, self.batch = realtime, loop, batch
        if not math.isfinite(start_delay_s) or start_delay_s < 0:
            raise DataError(f'start_delay_s must be a finite number >= 0, got {start_delay_s}')
        self.start_delay_s = start_delay_s
        self.name = name
        self.rate_hz = float(session.rate_hz)
        self._i, self._t0, self.loops = 0, None, 0
        self.notes: list[str] = []
        self.labels_version = 0

    @property
    def finished(self) -> bool:
        return not self.loop and self._i >= len(self.frames)

    def describe(self) -> str:
        return (f'{self.name}: {len(self.frames)} frames at {self.rate_hz:g} Hz'
                f'{", looped" if self.loop else ""}')

    def open(self) -> None:
        self._t0 = time.monotonic() + self.start_delay_s

    def poll(self, timeout_s: float) -> list[MarkerFrame]:
        timeout_s = max(0.0, timeout_s)
        if self._t0 is None:
            self.open()
        if time.monotonic() < self._t0:  # let subscribers discover us first
            time.sleep(max(0.0, min(timeout_s, self._t0 - time.monotonic())))
            return []
        if self.finished:
            time.sleep(timeout_s)
            return []
        if self._i >= len(self.frames):  # loop
            self._i, self._t0, self.loops = 0, time.monotonic(), self.loops + 1
            self.notes.append(f'{self.name}: end reached, playing it again (loop {self.loops})')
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
        if not out and not np.isfinite(due):  # a non-finite stamp in the file: serve it now,
            out.append(self.frames[self._i])  # the bridge drops and reports it
            self._i += 1
        return out

    def stats(self) -> dict[str, Any]:
        return {'served': self._i, 'of': len(self.frames), 'loops': self.loops}

    def close(self) -> None:
        pass


class NatNetSource:
    """Frames from a NatNet server (Motive, or ``skate-ros natnet-server``).

    Connection is attempted, and retried, from ``poll``, so start-up never blocks. A model
    that no longer holds the marker set or a label (renamed in Motive) is reported in
    ``last_error``; the model is asked for again until one fits (renamed back, or
    :meth:`set_marker_set` with the new name), and the labels are then re-published. Frames
    that come meanwhile are handed on without markers (the stream goes on, carrying nothing),
    and :meth:`content_problem` says why. A stream whose marker set has vanished from every
    frame for ``recheck_model_after_s`` asks for the model again (Motive does not always flag
    a rename in the frames).
    """

    finished = False

    def __init__(self, server_host: str, command_port: int, labels,
                 recheck_model_after_s: float = 1.0, **client_overrides: Any):
        from ..natnet.receiver import NatNetReceiver
        self.server = (server_host, int(command_port))
        self.receiver = NatNetReceiver(server_host, command_port, labels=labels,
                                       **client_overrides)
        self.recheck_model_after_s = recheck_model_after_s
        self.connected = False
        self.model_ok = False
        self.last_error = ''
        self.attempts = 0
        self.frames_without_model = 0
        self._refused = 0              # MODELDEFs refused so far (the protocol's count)
        self.notes: list[str] = []
        self.labels_version = 0
        self._last_visible = time.monotonic()

    def describe(self) -> str:
        host, port = self.server
        return f'NatNet server {host}:{port} (marker set {self.marker_set!r})'

    @property
    def marker_set(self) -> str:
        return self.receiver.protocol.params.marker_set

    def set_marker_set(self, name: str) -> None:
        """Follow a marker set renamed in Motive: ask for the model again under ``name``."""
        protocol = self.receiver.protocol
        protocol.params = dataclasses.replace(protocol.params, marker_set=name)
        protocol.needs_modeldef = True
        self.model_ok = False
        self.notes.append(f'marker set is now {name!r}: asking the server for its model')

    def open(self) -> None:
        pass

    def poll(self, timeout_s: float) -> list[MarkerFrame]:
        from ..natnet.client import State
        timeout_s = max(0.0, timeout_s)
        if not self.connected:
            self.attempts += 1
            try:
                self.receiver.connect(timeout_s)
            except (SkateError, OSError) as exc:  # no server yet, or a bad model: retry
                self.last_error = str(exc) + (MODEL_HINT if isinstance(exc, DataError) else '')
                return []
            self.connected = self.model_ok = True
            self.last_error = ''
            self._refused = self.receiver.protocol.stats.model_errors   # (before this model)
            self.labels_version += 1
            info = self.receiver.server_info
            host, port = self.server
            self.notes.append(
                f'connected to {info.app_name} {".".join(map(str, info.app_version))} at '
                f'{host}:{port}, NatNet {info.version[0]}.{info.version[1]}; marker set '
                f'{self.marker_set!r} with labels {list(self.receiver.labels)}')
            self._last_visible = time.monotonic()
        protocol = self.receiver.protocol
        was_ready = self.model_ok
        frames = self.receiver.poll(timeout_s)
        refused = protocol.stats.model_errors
        if refused != self._refused:   # a MODELDEF without the set or a label: the model
            self._refused = refused    # changed under us; say so, keep asking
            if protocol.needs_modeldef:   # (and no later one in the batch fitted)
                self.last_error = f'{protocol.stats.last_error}{MODEL_HINT}'
                if self.model_ok:
                    self.notes.append(self.last_error)
                self.model_ok = False
        if not was_ready and protocol.state is State.READY and not protocol.needs_modeldef:
            self.model_ok = True
            self.labels_version += 1
            self.notes.append(f'model has marker set {self.marker_set!r} again: labels '
                              f'{list(self.receiver.labels)} re-published')
            self.last_error = ''
        if not self.model_ok:  # frames under a model that no longer fits carry no markers
            self.frames_without_model += len(frames)
            for frame in frames:
                frame.positions = np.full(np.shape(frame.positions), np.nan)
                frame.force_n = math.nan
            return frames
        now = time.monotonic()
        for frame in frames:
            if np.isfinite(frame.positions).any():
                self._last_visible = now
        if frames and now - self._last_visible > self.recheck_model_after_s:
            protocol.needs_modeldef = True  # the receiver asks for MODELDEF on its next poll
            self._last_visible = now
        return frames

    def content_problem(self) -> str:
        """Why the frames carry none of the labels ('' when the source knows no reason): the
        marker set is not in them (naming the sets and labels they hold, and what to set), or
        the model no longer fits."""
        protocol = self.receiver.protocol
        seen = protocol.marker_sets_seen
        if seen and self.marker_set not in seen:
            offered = protocol.offered
            held = [f'{name!r} {list(desc.marker_names)}' if desc is not None else repr(name)
                    for name in seen
                    for desc in [offered.marker_set(name) if offered is not None else None]]
            others = [name for name in seen if name != 'all']   # Motive's set of every marker
            to_set = (f'natnet.marker_set:={others[0]}' if len(others) == 1
                      else 'natnet.marker_set to its new name')
            return (f'the frames hold no marker set {self.marker_set!r} (they hold '
                    f'{", ".join(held)}): renamed in Motive? rename it back, or set {to_set}')
        if self.connected and not self.model_ok:
            return self.last_error
        return ''

    def stats(self) -> dict[str, Any]:
        s = self.receiver.stats
        out = {k: v for k, v in vars(s).items() if isinstance(v, (int, float, str))}
        out['connected'] = self.connected
        out['marker_set'] = self.marker_set
        out['frames_without_model'] = self.frames_without_model
        out['marker_sets_seen'] = ','.join(self.receiver.protocol.marker_sets_seen)
        if self.last_error:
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
        self.notes: list[str] = []   # drained by the bridge to its console
        self.labels_version = 0      # QTM's labels are the configured ones: never relearnt

    def describe(self) -> str:
        params = self.receiver.params
        return f'Qualisys QTM at {params.host}:{params.port}'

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


# What to do about a model that lacks the marker set or a label (after the reason).
MODEL_HINT = (': renamed in Motive? rename it back, or set natnet.marker_set to the set that '
              'holds the labels (marker_labels)')


# Qualisys client settings a bridge takes as ``qualisys.<key>`` node parameters (defaults
# from config/qualisys.yaml's client section).
QUALISYS_NODE_KEYS = ('host', 'port', 'up_axis', 'length_unit', 'force_device_name',
                      'force_channel')


# NatNet client settings a bridge takes as ``natnet.<key>`` node parameters, with their
# defaults from config/natnet.yaml's client section (so the bridge's own YAML stays short).
NATNET_NODE_KEYS = ('local_host', 'multicast_interface', 'natnet_major', 'natnet_minor')


def source_parameter_defaults() -> dict[str, Any]:
    """The live sources' client settings a bridge takes as node parameters, by dotted name
    (``natnet.<key>`` for :data:`NATNET_NODE_KEYS`, defaults from config/natnet.yaml, e.g.
    ``-p natnet.local_host:=10.0.0.2``; ``qualisys.<key>`` for :data:`QUALISYS_NODE_KEYS`,
    from config/qualisys.yaml), so that the bridge's own YAML stays short and each default
    has one home."""
    from ..natnet.client import natnet_parameters
    from ..qualisys.client import qualisys_parameters
    natnet, qualisys = natnet_parameters('client'), qualisys_parameters('client')
    return {**{f'natnet.{k}': natnet[k] for k in NATNET_NODE_KEYS},
            **{f'qualisys.{k}': qualisys[k] for k in QUALISYS_NODE_KEYS}}


def make_source(params: dict, labels) -> Any:
    """The source named by the bridge's ``source`` parameter."""
    from skate_ros.core.errors import ParameterError
    kind = params['source']
    if kind == 'natnet':
        n = params['natnet']
        overrides = {k: n[k] for k in ('up_axis', 'length_unit', 'marker_set',
                                       'recheck_model_after_s', *NATNET_NODE_KEYS) if k in n}
        return NatNetSource(n['server_host'], int(n['command_port']), labels,
                            multicast=bool(n['multicast']), **overrides)
    if kind == 'qualisys':
        q = params['qualisys']
        return QualisysSource(labels, **{k: q[k] for k in QUALISYS_NODE_KEYS if k in q})
    if kind == 'file':
        from ..formats import read_session
        if not params['file']:
            raise ParameterError('mocap_bridge: source "file" needs the parameter file')
        session = read_session(params['file'], labels=list(labels))
        return PacedSession(session, bool(params['realtime']), bool(params['loop']),
                            float(params['start_delay_s']), name=f'file {params["file"]}')
    if kind == 'simulated':
        from skate_ros.core.board.rider import RiderParams, simulate_session
        sim = simulate_session(RiderParams.from_config(params['rider_config']), labels=labels)
        return PacedSession(sim.session, bool(params['realtime']), bool(params['loop']),
                            float(params['start_delay_s']), name='simulated rider')
    raise ParameterError(f'mocap_bridge: unknown source {kind!r} (natnet, qualisys, file or '
                         'simulated)')
