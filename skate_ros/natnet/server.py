"""A NatNet server simulator: serves MarkerFrames over UDP the way Motive does, plus faults.

It answers CONNECT with SERVERINFO, in the bitstream version the CONNECT asks for when it is
one of 3.0-4.2 (else in the configured one); REQUEST_MODELDEF with MODELDEF (the marker set
whose marker names are the labels, the board as a rigid body, a skeleton and (4.1+) an asset
made of it, a force plate, the device carrying F_N and a camera); REQUEST_FRAMEOFDATA with the
last frame; REQUEST ``Bitstream`` / ``Bitstream,X.Y`` (the SDK's version query and change);
KEEPALIVE by refreshing the client; unknown requests with UNRECOGNIZED_REQUEST. Requests are
accepted in every form the SDK clients send (the bare 4-byte header, or ``n_bytes = 0`` and one
NUL byte). Frames go to every unicast client that spoke recently (to the address it spoke
from, in that client's version), or to the multicast group (in the configured version). Runs
in a background thread; :meth:`NatNetServer.stop` joins it.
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
from . import decoder, encoder
from .pacing import FramePacer
from .client import check_axes, check_version, from_world, natnet_parameters
from .packets import (ASSETS_SINCE, HEADER, MARKER_HAS_MODEL, MARKER_MODEL_SOLVED,
                      MARKER_OCCLUDED, RB_TRACKING_VALID, AnalogData, Asset,
                      AssetDescription, AssetMarker, CameraDescription, DeviceDescription,
                      ForcePlateDescription, FrameOfData, LabeledMarker, MarkerDescription,
                      MarkerSet, MarkerSetDescription, MessageId, ModelDef, Request,
                      RigidBody, RigidBodyDescription, RigidBodyMarker, ServerInfo, Skeleton,
                      SkeletonDescription, Version, labeled_marker_id, version_supported,
                      version_text)

MAX_LAG_PERIODS = 5     # if the thread falls this far behind, re-anchor instead of bursting
SELECT_CAP_S = 0.05     # longest wait in the loop, so stop() is seen promptly
START_TRIGGERS = ('immediate', 'connect', 'modeldef')
INT32_MAX = 0x7FFFFFFF
BITSTREAM_COMMAND = 'Bitstream'   # the SDK's REQUEST text to query or change the version
IDENTITY = (0.0, 0.0, 0.0, 1.0)
PLATE_CHANNELS = ('Fx', 'Fy', 'Fz', 'Mx', 'My', 'Mz')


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
    analog_samples_per_frame: int = field(metadata=spec('', 'int>0'))
    rigid_body_name: str = field(metadata=spec('', 'any'))
    rigid_body_id: int = field(metadata=spec('', 'int>=0'))
    skeleton_name: str = field(metadata=spec('', 'any'))
    skeleton_id: int = field(metadata=spec('', 'int>=0'))
    asset_name: str = field(metadata=spec('', 'any'))
    asset_id: int = field(metadata=spec('', 'int>=0'))
    force_plate_id: int = field(metadata=spec('', 'int>=0'))
    force_plate_serial: str = field(metadata=spec('', 'any'))
    camera_name: str = field(metadata=spec('', 'any'))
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
        check_version(where, self.natnet_major, self.natnet_minor)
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
    versions_asked: dict = field(default_factory=dict)  # 'X.Y' -> CONNECTs asking for it


@dataclass
class _Client:
    seen: float                 # time.monotonic() of its last packet
    version: Version            # the layout its frames are sent in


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
        self._clients: dict[tuple[str, int], _Client] = {}
        self._streaming = self.params.start_trigger == 'immediate'
        self._last_record: FrameOfData | None = None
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
    def server_info(self, version: Version | None = None) -> ServerInfo:
        """SERVERINFO naming ``version`` (default: the configured one) as the stream's."""
        p = self.params
        version = self.version if version is None else version
        return ServerInfo(p.app_name, tuple(p.app_version), (*version, 0, 0),
                          p.clock_frequency_hz, self.ports[1], p.multicast, p.multicast_address)

    def _ids(self) -> list[int]:
        return [labeled_marker_id(self.params.model_id, i + 1) for i in range(len(self.labels))]

    def model(self, version: Version | None = None) -> ModelDef:
        """MODELDEF: every description kind the SDK parses (assets from 4.1). The board's
        rigid body has no marker offsets to report (the simulator does not know the board's
        geometry in its own frame), so its markers sit at its origin."""
        p = self.params
        version = self.version if version is None else version
        board = RigidBodyDescription(p.rigid_body_name, p.rigid_body_id, -1, (0.0, 0.0, 0.0),
                                     tuple(RigidBodyMarker((0.0, 0.0, 0.0), 0, name)
                                           for name in self.labels), IDENTITY)
        descriptions = [
            MarkerSetDescription(p.marker_set, self.labels), board,
            SkeletonDescription(p.skeleton_name, p.skeleton_id, (board,)),
            ForcePlateDescription(p.force_plate_id, p.force_plate_serial, 0.4, 0.6,
                                  channel_names=PLATE_CHANNELS),
            DeviceDescription(p.force_device_id, p.force_device_name,
                              channel_names=(p.force_device_name,)),
            CameraDescription(p.camera_name, (0.0, 0.0, 0.0), IDENTITY)]
        if version >= ASSETS_SINCE:
            descriptions.append(AssetDescription(
                p.asset_name, 1, p.asset_id, (board,),
                tuple(MarkerDescription(name, ident, (0.0, 0.0, 0.0), p.marker_size_m)
                      for name, ident in zip(self.labels, self._ids()))))
        return ModelDef(tuple(descriptions))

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
        ids = self._ids()
        flags = [MARKER_OCCLUDED if occluded[i] else MARKER_MODEL_SOLVED | MARKER_HAS_MODEL
                 for i in range(len(xyz))]
        labeled = tuple(LabeledMarker(ids[i], xyz[i], p.marker_size_m, flags[i], 0.0)
                        for i in range(len(xyz)))
        # the board as a rigid body: the visible markers' centroid, axes of the stream
        seen = out[~occluded]
        body = RigidBody(p.rigid_body_id, tuple(seen.mean(axis=0).tolist()) if len(seen)
                         else (0.0, 0.0, 0.0), IDENTITY, 0.0,
                         RB_TRACKING_VALID if not occluded.any() else 0)
        asset = Asset(p.asset_id, (body,), tuple(
            AssetMarker(ids[i], xyz[i], p.marker_size_m, flags[i], 0.0) for i in range(len(xyz))))
        k = p.analog_samples_per_frame
        plate = AnalogData(p.force_plate_id, tuple((0.0,) * k for _ in PLATE_CHANNELS))
        t = p.clock_epoch_s + float(frame.stamp_s)
        if not math.isfinite(t) or t < 0:
            raise DataError(f'frame {frame.frame_number}: stamp {frame.stamp_s} s is before the '
                            f'host clock epoch (clock_epoch_s = {p.clock_epoch_s})')
        freq = p.clock_frequency_hz
        mid = round(t * freq)
        received = mid + round(p.latency_s * freq)
        whole = math.floor(t)
        return FrameOfData(
            int(frame.frame_number), (MarkerSet(p.marker_set, tuple(xyz)),), (), (body,),
            (Skeleton(p.skeleton_id, (body,)),), (asset,), labeled, (plate,),
            (AnalogData(p.force_device_id, ((float(frame.force_n),) * k,)),),
            0, 0, float(frame.stamp_s), mid, received,
            received + round(p.transmit_delay_s * freq),
            whole, min(int((t - whole) * 2**32), 0xFFFFFFFF), 0)

    def _packets(self, frame: MarkerFrame, versions: Iterable[Version]
                 ) -> dict[Version, bytes] | None:
        """Bytes to send for ``frame`` in each of ``versions`` after the faults, or None if
        it is not sent."""
        number = int(frame.frame_number)
        if number in self._skip:
            self.stats.skipped += 1
            return None
        if self.faults.drop_probability > 0 and self._rng.random() < self.faults.drop_probability:
            self.stats.dropped += 1
            return None
        record = self.frame_record(frame)
        packets = {v: encoder.encode_frame(record, v) for v in versions}
        damaged = number in self._truncate or number in self._bad_count or number in self._garbage
        if not damaged:
            self._last_record = record
            return packets
        for v, packet in packets.items():
            if number in self._truncate:
                cut = int(self._rng.integers(HEADER.size + 1, len(packet) - 1))
                packet = HEADER.pack(MessageId.FRAMEOFDATA, cut - HEADER.size) + packet[4:cut]
            elif number in self._bad_count:
                # the marker-set count (right after the frame number) far beyond the packet
                packet = packet[:8] + INT32_MAX.to_bytes(4, 'little') + packet[12:]
            else:
                packet = packet[:4] + self._rng.bytes(len(packet) - 4)
            packets[v] = packet
        self.stats.malformed += 1
        return packets

    # -- thread
    def _run(self) -> None:
        pacer = FramePacer(self.params.rate_hz, MAX_LAG_PERIODS)
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if self._streaming and not self.done.is_set():
                    pacer.anchor(now)
                    wait = pacer.wait_s(now)
                else:
                    wait = SELECT_CAP_S
                for key, _ in self._selector.select(min(wait, SELECT_CAP_S)):
                    self._serve_commands()
                now = time.monotonic()
                if self._streaming and not self.done.is_set() and pacer.ready(now):
                    self._send_next()
                    pacer.advance(now)
        except (SkateError, OSError) as exc:
            if not self._stop.is_set():
                self.error = exc
            self.done.set()

    def _send_next(self) -> None:
        frame = next(self._frames, None)
        if frame is None:
            self.done.set()
            return
        p = self.params
        if p.multicast:
            targets = {(p.multicast_address, p.data_port): self.version}
        else:
            now = time.monotonic()
            self._clients = {a: c for a, c in self._clients.items()
                             if now - c.seen <= p.client_timeout_s}
            targets = {a: c.version for a, c in self._clients.items()}
        packets = self._packets(frame, set(targets.values()) or {self.version})
        if packets is None:
            return
        if not targets:
            self.stats.unsent += 1
            return
        for target, version in targets.items():
            try:
                self._data.sendto(packets[version], target)
            except OSError:
                pass  # a client that vanished; it times out of the list
        if self._last_record is not None and self._last_record.frame_number == frame.frame_number:
            self.stats.sent += 1

    def _serve_commands(self) -> None:
        while True:
            try:
                data, addr = self._command.recvfrom(65535)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return
            self.stats.requests += 1
            try:
                request = decoder.decode(data)
            except ProtocolError:
                self.stats.bad_requests += 1
                continue
            self._answer(request, addr)

    def _client_version(self, asked: tuple | None) -> Version:
        """The layout a client gets: the one it asks for if served (unicast only: the
        multicast stream has one layout for everybody), else the configured one."""
        if asked is not None and not self.params.multicast and version_supported(asked[:2]):
            return (int(asked[0]), int(asked[1]))
        return self.version

    def _bitstream(self, text: str, client: _Client) -> bytes:
        """RESPONSE to ``Bitstream`` (the version, as 'Bitstream,X.Y') or ``Bitstream,X.Y``
        (int32 0 if changed, -1 if that version is not served)."""
        _, _, wanted = text.partition(',')
        if not wanted:
            return encoder.encode_response(f'{BITSTREAM_COMMAND},{version_text(client.version)}'
                                         .encode() + b'\0')
        try:
            version = tuple(int(v) for v in wanted.split('.')[:2])
        except ValueError:
            version = ()
        ok = len(version) == 2 and version_supported(version) and not self.params.multicast
        if ok:
            client.version = version
        return encoder.encode_response((0 if ok else -1).to_bytes(4, 'little', signed=True))

    def _answer(self, request, addr) -> None:
        p = self.params
        mid = request.message_id if isinstance(request, Request) else None
        client = self._clients.get(addr) or _Client(time.monotonic(), self.version)
        client.seen = time.monotonic()
        reply: bytes | None = None
        if mid == MessageId.CONNECT:
            asked = request.version
            key = version_text(asked) if asked else 'none'
            self.stats.versions_asked[key] = self.stats.versions_asked.get(key, 0) + 1
            client.version = self._client_version(asked)
            reply = encoder.encode_server_info(self.server_info(client.version))
            self._streaming |= p.start_trigger == 'connect'
        elif mid == MessageId.REQUEST_MODELDEF:
            reply = encoder.encode_modeldef(self.model(client.version), client.version)
            self._streaming |= p.start_trigger != 'immediate'
        elif mid == MessageId.REQUEST_FRAMEOFDATA:
            if self._last_record is not None:
                reply = encoder.encode_frame(self._last_record, client.version)
        elif mid == MessageId.REQUEST and request.text.split(',')[0] == BITSTREAM_COMMAND:
            reply = self._bitstream(request.text, client)
        elif mid == MessageId.DISCONNECT:
            self._clients.pop(addr, None)
            return
        elif mid != MessageId.KEEPALIVE:
            reply = encoder.encode_response(b'', MessageId.UNRECOGNIZED_REQUEST)
        self._clients[addr] = client
        if reply is not None:
            try:
                self._command.sendto(reply, addr)
            except OSError:
                pass
