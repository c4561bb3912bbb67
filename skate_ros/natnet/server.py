"""A NatNet server simulator: serves MarkerFrames over UDP the way Motive does, plus faults.

It answers CONNECT with SERVERINFO, REQUEST_MODELDEF with MODELDEF (one marker set whose
marker names are the labels, one device carrying F_N), REQUEST_FRAMEOFDATA with the last frame,
KEEPALIVE by refreshing the client, and unknown requests with UNRECOGNIZED_REQUEST. Frames go
to every unicast client that spoke recently (to the address it spoke from), or to the
multicast group. Runs in a background thread; :meth:`NatNetServer.stop` joins it.
"""
from __future__ import annotations

import itertools
import math
import selectors
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from skate_ros.core.errors import DataError, ParameterError, ProtocolError, SkateError
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.core.params import from_mapping, spec, with_overrides
from . import codec
from .client import check_axes, from_world, natnet_parameters
from .packets import (HEADER, MARKER_HAS_MODEL, MARKER_MODEL_SOLVED, MARKER_OCCLUDED,
                      AnalogData, DeviceDescription, FrameOfData, LabeledMarker, MarkerSet,
                      MarkerSetDescription, MessageId, ModelDef, Request, ServerInfo, Version,
                      labeled_marker_id, version_supported)

MAX_LAG_PERIODS = 5     # if the thread falls this far behind, re-anchor instead of bursting
SELECT_CAP_S = 0.05     # longest wait in the loop, so stop() is seen promptly
START_TRIGGERS = ('immediate', 'connect', 'modeldef')
INT32_MAX = 0x7FFFFFFF


@dataclass(frozen=True)
class ServerParams:
    """The ``server`` section of config/natnet.yaml (see the comments there)."""

    app_name: str = field(metadata=spec('', 'any'))
    app_version: tuple = field(metadata=spec('', 'list:int>=0'))
    natnet_major: int = field(metadata=spec('', 'int>=0'))
    natnet_minor: int = field(metadata=spec('', 'int>=0'))
    clock_frequency_hz: int = field(metadata=spec('Hz', 'int>0'))
    host: str = field(metadata=spec('', 'any'))
    command_port: int = field(metadata=spec('', 'int>=0'))
    data_port: int = field(metadata=spec('', 'int>=0'))
    multicast: bool = field(metadata=spec('', 'any'))
    multicast_address: str = field(metadata=spec('', 'any'))
    multicast_interface: str = field(metadata=spec('', 'any'))
    rate_hz: float = field(metadata=spec('Hz', 'positive'))
    up_axis: str = field(metadata=spec('', 'any'))
    length_unit: str = field(metadata=spec('', 'any'))
    marker_set: str = field(metadata=spec('', 'any'))
    model_id: int = field(metadata=spec('', 'int>=0'))
    marker_size_m: float = field(metadata=spec('m', 'nonnegative'))
    force_device_name: str = field(metadata=spec('', 'any'))
    force_device_id: int = field(metadata=spec('', 'int>=0'))
    latency_s: float = field(metadata=spec('s', 'nonnegative'))
    transmit_delay_s: float = field(metadata=spec('s', 'nonnegative'))
    clock_epoch_s: float = field(metadata=spec('s', 'nonnegative'))
    start_trigger: str = field(metadata=spec('', 'any'))
    client_timeout_s: float = field(metadata=spec('s', 'positive'))

    @property
    def version(self) -> Version:
        return (self.natnet_major, self.natnet_minor)

    def validate(self, where: str) -> None:
        check_axes(where, self.up_axis, self.length_unit)
        if not version_supported(self.version):
            raise ParameterError(f'{where}: natnet_major.natnet_minor {self.version} is not '
                                 'one of 3.0, 3.1, 4.0, 4.1')
        if len(self.app_version) != 4 or max(self.app_version) > 255:
            raise ParameterError(f'{where}: app_version must be 4 numbers 0-255')
        if self.start_trigger not in START_TRIGGERS:
            raise ParameterError(f'{where}: start_trigger must be one of {START_TRIGGERS}')
        if not isinstance(self.multicast, bool):
            raise ParameterError(f'{where}: multicast must be true or false')
        if self.command_port > 0xFFFF or self.data_port > 0xFFFF:
            raise ParameterError(f'{where}: ports must be 0-65535')

    @classmethod
    def load(cls, path: str | None = None, **overrides: Any) -> ServerParams:
        return from_mapping(cls, {**natnet_parameters('server', path), **overrides},
                            'natnet.server')


@dataclass(frozen=True)
class FaultParams:
    """The ``faults`` section of config/natnet.yaml: what the simulator breaks on purpose."""

    seed: int = field(metadata=spec('', 'int>=0'))
    drop_probability: float = field(metadata=spec('', 'nonnegative'))
    skip_frames: tuple = field(metadata=spec('', 'list:int>=0'))
    occlusion_probability: float = field(metadata=spec('', 'nonnegative'))
    truncate_frames: tuple = field(metadata=spec('', 'list:int>=0'))
    bad_count_frames: tuple = field(metadata=spec('', 'list:int>=0'))
    garbage_frames: tuple = field(metadata=spec('', 'list:int>=0'))

    def validate(self, where: str) -> None:
        for name in ('drop_probability', 'occlusion_probability'):
            if getattr(self, name) > 1.0:
                raise ParameterError(f'{where}: {name} must be <= 1, got {getattr(self, name)}')

    @classmethod
    def load(cls, path: str | None = None, **overrides: Any) -> FaultParams:
        return from_mapping(cls, {**natnet_parameters('faults', path), **overrides},
                            'natnet.faults')

    @classmethod
    def none(cls) -> FaultParams:
        return cls(0, 0.0, (), 0.0, (), (), ())


@dataclass
class ServerStats:
    sent: int = 0            # good frames sent (to at least the group or one client)
    skipped: int = 0         # frames in skip_frames
    dropped: int = 0         # frames dropped by drop_probability
    malformed: int = 0       # malformed packets sent instead of a frame
    occluded: int = 0        # marker rows sent as occluded
    unsent: int = 0          # frames due while nobody listened (unicast, no client)
    requests: int = 0        # command packets handled
    bad_requests: int = 0    # command packets that did not decode


def _version(value: Version | str | None) -> Version | None:
    if value is None or isinstance(value, tuple):
        return value
    try:
        major, minor = (int(p) for p in str(value).split('.')[:2])
    except ValueError:
        raise ParameterError(f'version must look like "4.1", got {value!r}') from None
    return (major, minor)


class NatNetServer:
    """Serve ``frames`` over NatNet at ``rate_hz``.

    Args:
        frames: any iterable of MarkerFrame (Z-up metres, NaN rows occluded); consumed once.
        labels: marker names served, in order; None takes the first frame's labels. A frame
            lacking a label serves it as occluded.
        rate_hz, host, command_port, data_port, version: override config/natnet.yaml
            ``server`` (ports 0 = ephemeral; read :attr:`ports` after construction).
        faults: what to break; None = no faults.
        params: server parameters; None loads the config.
        **overrides: any other ServerParams field (up_axis='z', length_unit='mm', ...).

    Raises:
        TransportError-like SkateError: the sockets cannot be bound.
    """

    def __init__(self, frames: Iterable[MarkerFrame], labels: Sequence[str] | None = None,
                 rate_hz: float | None = None, host: str | None = None,
                 command_port: int | None = None, data_port: int | None = None,
                 version: Version | str | None = None, faults: FaultParams | None = None,
                 params: ServerParams | None = None, **overrides: Any):
        version = _version(version)
        given = {'rate_hz': rate_hz, 'host': host, 'command_port': command_port,
                 'data_port': data_port, **overrides}
        if version is not None:
            given.update(natnet_major=version[0], natnet_minor=version[1])
        given = {k: v for k, v in given.items() if v is not None}
        base = params if params is not None else ServerParams.load()
        self.params = with_overrides(base, 'natnet.server', **given) if given else base
        self.faults = faults if faults is not None else FaultParams.none()
        self.version = self.params.version
        self._frames = iter(frames)
        if labels is None:
            first = next(self._frames, None)
            if first is None:
                raise DataError('NatNetServer: no frames and no labels given')
            labels = first.labels
            self._frames = itertools.chain([first], self._frames)
        self.labels = tuple(labels)
        if not self.labels:
            raise DataError('NatNetServer: labels must not be empty')
        self.stats = ServerStats()
        self.error: BaseException | None = None
        self.done = threading.Event()       # set when the frames ran out (or failed)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._clients: dict[tuple[str, int], float] = {}
        self._streaming = self.params.start_trigger == 'immediate'
        self._last_packet: bytes | None = None
        self._rng = np.random.default_rng(self.faults.seed)
        self._skip = set(self.faults.skip_frames)
        self._truncate = set(self.faults.truncate_frames)
        self._bad_count = set(self.faults.bad_count_frames)
        self._garbage = set(self.faults.garbage_frames)
        self._open_sockets()

    # -- sockets
    def _open_sockets(self) -> None:
        p = self.params
        self._command = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._command.bind((p.host, p.command_port))
            self._data.bind((p.host, p.data_port if not p.multicast else 0))
            if p.multicast:
                self._data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                                      socket.inet_aton(p.multicast_interface))
                self._data.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        except OSError as exc:
            self._command.close()
            self._data.close()
            raise SkateError(f'NatNetServer: cannot bind {p.host} ports {p.command_port}/'
                             f'{p.data_port}: {exc}') from None
        self._command.setblocking(False)
        self._selector = selectors.DefaultSelector()
        self._selector.register(self._command, selectors.EVENT_READ)

    @property
    def ports(self) -> tuple[int, int]:
        """(command port, data port) actually bound; in multicast mode the data port is the
        group's port from the parameters."""
        data = self.params.data_port if self.params.multicast else self._data.getsockname()[1]
        return self._command.getsockname()[1], data

    @property
    def clients(self) -> list[tuple[str, int]]:
        return list(self._clients)

    # -- life cycle
    def start(self) -> NatNetServer:
        if self._thread is not None:
            raise SkateError('NatNetServer already started')
        self._thread = threading.Thread(target=self._run, name='natnet-server', daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop the thread, join it and close the sockets (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
        for sock in (self._command, self._data):
            sock.close()
        self._selector.close()

    def __enter__(self) -> NatNetServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- model
    def server_info(self) -> ServerInfo:
        p = self.params
        return ServerInfo(p.app_name, tuple(p.app_version), (*self.version, 0, 0),
                          p.clock_frequency_hz, self.ports[1], p.multicast, p.multicast_address)

    def model(self) -> ModelDef:
        p = self.params
        return ModelDef((MarkerSetDescription(p.marker_set, self.labels),
                         DeviceDescription(p.force_device_id, p.force_device_name,
                                           channel_names=(p.force_device_name,))))

    def frame_record(self, frame: MarkerFrame) -> FrameOfData:
        """The FRAMEOFDATA record Motive would send for ``frame`` (occlusion faults applied)."""
        p = self.params
        pos = np.asarray(frame.positions, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] != len(frame.labels):
            raise DataError(f'frame {frame.frame_number}: positions shape {pos.shape} does not '
                            f'match {len(frame.labels)} labels')
        if tuple(frame.labels) != self.labels:
            rows = {name: i for i, name in enumerate(frame.labels)}
            pos = np.array([pos[rows[n]] if n in rows else (np.nan,) * 3 for n in self.labels])
        if self.faults.occlusion_probability > 0:
            hide = self._rng.random(len(self.labels)) < self.faults.occlusion_probability
            pos = pos.copy()
            pos[hide] = np.nan
        out = from_world(pos, p.up_axis, p.length_unit)
        occluded = ~np.isfinite(out).all(axis=1)
        out[occluded] = 0.0   # Motive's convention for a marker-set marker it cannot see
        self.stats.occluded += int(occluded.sum())
        xyz = [tuple(row) for row in out.tolist()]
        labeled = tuple(
            LabeledMarker(labeled_marker_id(p.model_id, i + 1), xyz[i], p.marker_size_m,
                          MARKER_OCCLUDED if occluded[i] else MARKER_MODEL_SOLVED
                          | MARKER_HAS_MODEL, 0.0)
            for i in range(len(xyz)))
        t = p.clock_epoch_s + float(frame.stamp_s)
        if not math.isfinite(t) or t < 0:
            raise DataError(f'frame {frame.frame_number}: stamp {frame.stamp_s} s is before the '
                            f'host clock epoch (clock_epoch_s = {p.clock_epoch_s})')
        freq = p.clock_frequency_hz
        mid = round(t * freq)
        received = mid + round(p.latency_s * freq)
        whole = math.floor(t)
        return FrameOfData(
            int(frame.frame_number), (MarkerSet(p.marker_set, tuple(xyz)),), (), (), (), (),
            labeled, (), (AnalogData(p.force_device_id, ((float(frame.force_n),),)),),
            0, 0, float(frame.stamp_s), mid, received,
            received + round(p.transmit_delay_s * freq),
            whole, min(int((t - whole) * 2**32), 0xFFFFFFFF), 0)

    def _packet(self, frame: MarkerFrame) -> bytes | None:
        """Bytes to send for ``frame`` after the faults, or None if it is not sent."""
        number = int(frame.frame_number)
        if number in self._skip:
            self.stats.skipped += 1
            return None
        if self.faults.drop_probability > 0 and self._rng.random() < self.faults.drop_probability:
            self.stats.dropped += 1
            return None
        packet = codec.encode_frame(self.frame_record(frame), self.version)
        if number in self._truncate:
            cut = int(self._rng.integers(HEADER.size + 1, len(packet) - 1))
            packet = HEADER.pack(MessageId.FRAMEOFDATA, cut - HEADER.size) + packet[4:cut]
        elif number in self._bad_count:
            # the marker-set count (right after the frame number) far beyond the packet
            packet = packet[:8] + INT32_MAX.to_bytes(4, 'little') + packet[12:]
        elif number in self._garbage:
            packet = packet[:4] + self._rng.bytes(len(packet) - 4)
        else:
            self._last_packet = packet
            return packet
        self.stats.malformed += 1
        return packet

    # -- thread
    def _run(self) -> None:
        period = 1.0 / self.params.rate_hz
        due: float | None = None
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if self._streaming and not self.done.is_set():
                    if due is None:
                        due = now
                    wait = max(0.0, due - now)
                else:
                    wait = SELECT_CAP_S
                for key, _ in self._selector.select(min(wait, SELECT_CAP_S)):
                    self._serve_commands()
                now = time.monotonic()
                if self._streaming and not self.done.is_set() and due is not None \
                        and now >= due:
                    self._send_next()
                    due += period
                    if now - due > MAX_LAG_PERIODS * period:
                        due = now + period
        except (SkateError, OSError) as exc:
            if not self._stop.is_set():
                self.error = exc
            self.done.set()

    def _send_next(self) -> None:
        frame = next(self._frames, None)
        if frame is None:
            self.done.set()
            return
        packet = self._packet(frame)
        if packet is None:
            return
        p = self.params
        if p.multicast:
            targets = [(p.multicast_address, p.data_port)]
        else:
            now = time.monotonic()
            self._clients = {a: t for a, t in self._clients.items()
                             if now - t <= p.client_timeout_s}
            targets = list(self._clients)
        if not targets:
            self.stats.unsent += 1
            return
        for target in targets:
            try:
                self._data.sendto(packet, target)
            except OSError:
                pass  # a client that vanished; it times out of the list
        if packet is self._last_packet:
            self.stats.sent += 1

    def _serve_commands(self) -> None:
        while True:
            try:
                data, addr = self._command.recvfrom(65535)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return
            self.stats.requests += 1
            try:
                request = codec.decode(data)
            except ProtocolError:
                self.stats.bad_requests += 1
                continue
            self._answer(request, addr)

    def _answer(self, request, addr) -> None:
        p = self.params
        mid = request.message_id if isinstance(request, Request) else None
        reply: bytes | None = None
        if mid == MessageId.CONNECT:
            reply = codec.encode_server_info(self.server_info())
            self._streaming |= p.start_trigger == 'connect'
        elif mid == MessageId.REQUEST_MODELDEF:
            reply = codec.encode_modeldef(self.model(), self.version)
            self._streaming |= p.start_trigger != 'immediate'
        elif mid == MessageId.REQUEST_FRAMEOFDATA:
            reply = self._last_packet
        elif mid == MessageId.DISCONNECT:
            self._clients.pop(addr, None)
            return
        elif mid != MessageId.KEEPALIVE:
            reply = codec.encode_response(b'', MessageId.UNRECOGNIZED_REQUEST)
        self._clients[addr] = time.monotonic()
        if reply is not None:
            try:
                self._command.sendto(reply, addr)
            except OSError:
                pass
