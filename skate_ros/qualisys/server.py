"""A QTM real-time server simulator: serves MarkerFrames over TCP the way QTM does.

On connect it says ``QTM RT Interface connected``; it answers ``version``, ``qtmversion``,
``byteorder``, ``getparameters`` (General, The_3D labels, Analog devices as XML),
``getcurrentframe`` and ``streamframes <allframes|frequency:n|frequencydivisor:n>
<components>`` / ``streamframes stop`` for the components 3d, 3dres and analog; anything
else gets an error packet. Frames stream to every client that asked, at ``rate_hz``, then a
"no more data" packet. Positions are sent in the stream's axes and units (QTM: Z-up mm),
occluded markers as NaN with residual -1, F_N as analog device ``force_device_name``.
Layouts: :mod:`skate_ros.qualisys.rt`. Runs in a background thread; :meth:`stop` joins it.
"""
from __future__ import annotations

import math
import selectors
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from skate_ros.core.errors import DataError, ProtocolError, SkateError
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.core.params import from_mapping, spec, with_overrides
from skate_ros.natnet.client import check_axes, from_world
from skate_ros.natnet.pacing import FramePacer
from . import rt
from .client import qualisys_parameters

SELECT_CAP_S = 0.05      # longest wait in the loop, so stop() is seen promptly
MAX_LAG_PERIODS = 5      # if the thread falls this far behind, re-anchor instead of bursting
SERVED = {'3d': rt.ComponentType.MARKERS_3D, '3dres': rt.ComponentType.MARKERS_3D_RESIDUAL,
          'analog': rt.ComponentType.ANALOG}


@dataclass(frozen=True)
class QtmServerParams:
    """The ``server`` section of config/qualisys.yaml (see the comments there)."""

    host: str = field(metadata=spec('', 'any'))
    port: int = field(metadata=spec('', 'int>=0'))
    rate_hz: float = field(metadata=spec('Hz', 'positive'))
    up_axis: str = field(metadata=spec('', 'any'))
    length_unit: str = field(metadata=spec('', 'any'))
    residual_mm: float = field(metadata=spec('mm', 'nonnegative'))
    force_device_name: str = field(metadata=spec('', 'any'))
    force_device_id: int = field(metadata=spec('', 'int>0'))
    analog_samples_per_frame: int = field(metadata=spec('', 'int>0'))
    qtm_version: str = field(metadata=spec('', 'any'))

    def validate(self, where: str) -> None:
        check_axes(where, self.up_axis, self.length_unit)

    @classmethod
    def load(cls, path: str | None = None, **overrides: Any) -> QtmServerParams:
        return from_mapping(cls, {**qualisys_parameters('server', path), **overrides},
                            'qualisys.server')


@dataclass
class QtmServerStats:
    sent: int = 0            # frames sent (to at least one client)
    unsent: int = 0          # frames due while no client streamed
    commands: int = 0        # commands answered
    errors: int = 0          # commands answered with an error packet


@dataclass
class _Client:
    decoder: rt.StreamDecoder = field(default_factory=rt.StreamDecoder)
    components: tuple[str, ...] = ()      # streaming these, or () when not streaming


class QtmServer:
    """Serve ``frames`` (consumed once) as QTM does; ``port`` 0 = ephemeral (see :attr:`port`)."""

    def __init__(self, frames: Iterable[MarkerFrame], labels: Sequence[str],
                 params: QtmServerParams | None = None, **overrides: Any):
        base = params or QtmServerParams.load()
        self.params = with_overrides(base, 'qualisys.server', **overrides) if overrides \
            else base
        self.labels = tuple(labels)
        if not self.labels:
            raise DataError('QtmServer: labels must not be empty')
        self._frames = iter(frames)
        self._last: MarkerFrame | None = None
        self.stats = QtmServerStats()
        self.error: BaseException | None = None
        self.done = threading.Event()
        self._stop = threading.Event()
        self._clients: dict[socket.socket, _Client] = {}
        self._selector = selectors.DefaultSelector()
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((self.params.host, self.params.port))
            self._listener.listen()
        except OSError as exc:
            self._listener.close()
            raise SkateError(f'QtmServer: cannot listen on {self.params.host}:'
                             f'{self.params.port}: {exc}') from None
        self._listener.setblocking(False)
        self._selector.register(self._listener, selectors.EVENT_READ)
        self._thread: threading.Thread | None = None

    @property
    def port(self) -> int:
        return self._listener.getsockname()[1]

    def parameters(self) -> rt.Parameters:
        p = self.params
        axis = '+Z' if p.up_axis == 'z' else '+Y'
        return rt.Parameters(p.rate_hz, axis, self.labels, (rt.AnalogDevice(
            p.force_device_id, p.force_device_name, (p.force_device_name,),
            p.rate_hz * p.analog_samples_per_frame),))

    # -- life cycle
    def start(self) -> QtmServer:
        self._thread = threading.Thread(target=self._run, name='qtm-server', daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        for sock in list(self._clients):
            sock.close()
        self._listener.close()
        self._selector.close()

    def __enter__(self) -> QtmServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- encoding
    def data_packet(self, frame: MarkerFrame, components: Sequence[str]) -> bytes:
        """The data packet QTM would send for ``frame`` with ``components``."""
        p = self.params
        pos = np.asarray(frame.positions, dtype=float)
        if tuple(frame.labels) != self.labels:
            rows = {name: i for i, name in enumerate(frame.labels)}
            pos = np.array([pos[rows[n]] if n in rows else (np.nan,) * 3 for n in self.labels])
        out = from_world(pos, p.up_axis, p.length_unit)
        occluded = ~np.isfinite(out).all(axis=1)
        out[occluded] = np.nan
        residuals = np.where(occluded, -1.0, p.residual_mm)
        parts = []
        for name in components:
            if name == '3dres':
                parts.append(rt.encode_markers(out.tolist(), residuals.tolist()))
            elif name == '3d':
                parts.append(rt.encode_markers(out.tolist()))
            elif name == 'analog':
                k = p.analog_samples_per_frame
                parts.append(rt.encode_analog([rt.AnalogBlock(
                    p.force_device_id, int(frame.frame_number) * k,
                    ((float(frame.force_n),) * k,))]))
        stamp = float(frame.stamp_s)
        if not math.isfinite(stamp):
            raise DataError(f'frame {frame.frame_number}: stamp {stamp} is not finite')
        return rt.encode_data(frame.frame_number, round(stamp * 1e6), parts)

    # -- thread
    def _run(self) -> None:
        pacer = FramePacer(self.params.rate_hz, MAX_LAG_PERIODS)
        try:
            while not self._stop.is_set():
                streaming = any(c.components for c in self._clients.values())
                now = time.monotonic()
                wait = SELECT_CAP_S if not streaming or pacer.due is None else pacer.wait_s(now)
                for key, _ in self._selector.select(min(wait, SELECT_CAP_S)):
                    if key.fileobj is self._listener:
                        self._accept()
                    else:
                        self._read(key.fileobj)
                streaming = any(c.components for c in self._clients.values())
                if streaming and not self.done.is_set():
                    now = time.monotonic()
                    pacer.anchor(now)
                    if pacer.ready(now):
                        self._send_next()
                        pacer.advance(now)
        except (SkateError, OSError) as exc:
            if not self._stop.is_set():
                self.error = exc
            self.done.set()

    def _accept(self) -> None:
        try:
            sock, _ = self._listener.accept()
        except BlockingIOError:
            return
        sock.setblocking(True)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._clients[sock] = _Client()
        self._selector.register(sock, selectors.EVENT_READ)
        self._send(sock, rt.encode_text(rt.PacketType.COMMAND, rt.CONNECTED_TEXT))

    def _drop(self, sock) -> None:
        self._clients.pop(sock, None)
        try:
            self._selector.unregister(sock)
        except (KeyError, ValueError):
            pass
        sock.close()

    def _send(self, sock, data: bytes) -> None:
        try:
            sock.sendall(data)
        except OSError:
            self._drop(sock)

    def _read(self, sock) -> None:
        try:
            data = sock.recv(65536)
        except OSError:
            data = b''
        if not data:
            self._drop(sock)
            return
        client = self._clients[sock]
        try:
            packets = client.decoder.feed(data)
        except ProtocolError:
            self._drop(sock)      # a stream cannot be resynchronised
            return
        for kind, payload in packets:
            if kind == rt.PacketType.COMMAND:
                self._command(sock, client, payload.decode('utf-8', 'replace').strip())

    def _error(self, sock, text: str) -> None:
        self.stats.errors += 1
        self._send(sock, rt.encode_text(rt.PacketType.ERROR, text))

    def _command(self, sock, client: _Client, text: str) -> None:
        self.stats.commands += 1
        words = text.split()
        verb = words[0].lower() if words else ''
        reply = None
        if verb == 'version' and len(words) == 2:
            reply = f'Version set to {words[1]}'
        elif verb == 'qtmversion':
            reply = f'QTM Version is {self.params.qtm_version}'
        elif verb == 'byteorder':
            reply = 'Byte order is little endian'
        elif verb == 'getparameters':
            self._send(sock, rt.encode_text(rt.PacketType.XML,
                                            rt.parameters_xml(self.parameters())))
            return
        elif verb in ('getcurrentframe', 'streamframes'):
            self._frames_command(sock, client, verb, [w.lower() for w in words[1:]])
            return
        if reply is None:
            self._error(sock, f'Parse error: {text!r} is not served by the simulator')
            return
        self._send(sock, rt.encode_text(rt.PacketType.COMMAND, reply))

    def _frames_command(self, sock, client: _Client, verb: str, args: list[str]) -> None:
        if verb == 'streamframes' and args[:1] == ['stop']:
            client.components = ()
            return
        if verb == 'streamframes':
            if not args or not (args[0] == 'allframes' or args[0].startswith('frequency')):
                self._error(sock, 'streamframes needs allframes, frequency:n or '
                            'frequencydivisor:n')
                return
            args = args[1:]
        unknown = [c for c in args if c not in SERVED]
        if not args or unknown:
            self._error(sock, f'components {unknown or args} not served (serves '
                        f'{", ".join(SERVED)})')
            return
        if verb == 'getcurrentframe':
            if self._last is None:
                self._send(sock, rt.encode_packet(rt.PacketType.NO_MORE_DATA))
            else:
                self._send(sock, self.data_packet(self._last, args))
            return
        client.components = tuple(args)   # the first data packet is the answer

    def _send_next(self) -> None:
        frame = next(self._frames, None)
        streaming = [(s, c) for s, c in self._clients.items() if c.components]
        if frame is None:
            for sock, _ in streaming:
                self._send(sock, rt.encode_packet(rt.PacketType.NO_MORE_DATA))
            self.done.set()
            return
        self._last = frame
        if not streaming:
            self.stats.unsent += 1
            return
        cache: dict[tuple[str, ...], bytes] = {}
        for sock, client in streaming:
            packet = cache.get(client.components)
            if packet is None:
                packet = cache[client.components] = self.data_packet(frame, client.components)
            self._send(sock, packet)
        self.stats.sent += 1
