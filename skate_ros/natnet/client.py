"""Sans-IO NatNet client: a state machine that turns packets into MarkerFrames.

``ClientProtocol`` never touches a socket: it hands out request bytes
(:meth:`~ClientProtocol.connect_request`, :meth:`~ClientProtocol.modeldef_request`,
:meth:`~ClientProtocol.keepalive_request`) and takes received datagrams in
:meth:`~ClientProtocol.feed`. SERVERINFO teaches it the layout version and the tick frequency;
MODELDEF gives the marker names (the labels); each FRAMEOFDATA becomes a
:class:`~skate_ros.core.interfaces.MarkerFrame` in REP-103 Z-up metres, occluded markers as NaN.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any, Mapping, Sequence

import numpy as np

from skate_ros.core.errors import DataError, ParameterError, ProtocolError, SkateError
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.core.params import from_mapping, load_ros_parameters, spec
from . import decoder, encoder
from .packets import (SUPPORTED_TEXT, FrameOfData, MessageId, ModelDef, ServerInfo, Version,
                      labeled_marker_id, version_supported, version_text)

CONFIG_FILE = 'natnet.yaml'
UP_AXES = ('y', 'z')
LENGTH_UNITS = {'m': 1.0, 'mm': 1e-3}  # metres per stream unit


def natnet_parameters(section: str, path: str | None = None) -> dict[str, Any]:
    """The ``server``, ``client`` or ``faults`` section of config/natnet.yaml (or ``path``)."""
    params = load_ros_parameters(path or CONFIG_FILE)
    if section not in params or not isinstance(params[section], Mapping):
        raise ParameterError(f'{path or CONFIG_FILE}: no mapping {section!r} '
                             f'(has {sorted(params)})')
    return dict(params[section])


class NatNetVersionError(SkateError):
    """The server streams a NatNet version this codec cannot decode."""


def unsupported_version_message(info: ServerInfo) -> str:
    """What the user reads when the server's stream version cannot be decoded."""
    app = '.'.join(str(v) for v in info.app_version)
    return (f'{info.app_name or "server"} {app} streams NatNet {version_text(info.version)}, '
            f'which this client cannot decode (it decodes {SUPPORTED_TEXT}): in Motive, '
            'Settings > Streaming > Advanced, set Bitstream Version to 4.2 (or 3.1), or set '
            'natnet.natnet_major/natnet_minor to the version Motive lists')


def check_version(where: str, major: int, minor: int) -> None:
    if not version_supported((major, minor)):
        raise ParameterError(f'{where}: natnet_major.natnet_minor {major}.{minor} is not one '
                             f'of {SUPPORTED_TEXT}')


def check_axes(where: str, up_axis: str, length_unit: str) -> None:
    """Raise ParameterError unless ``up_axis`` is y|z and ``length_unit`` is m|mm."""
    if up_axis not in UP_AXES:
        raise ParameterError(f'{where}: up_axis must be one of {UP_AXES}, got {up_axis!r}')
    if length_unit not in LENGTH_UNITS:
        raise ParameterError(f'{where}: length_unit must be one of {sorted(LENGTH_UNITS)}, '
                             f'got {length_unit!r}')


def to_world(xyz: np.ndarray, up_axis: str, length_unit: str) -> np.ndarray:
    """Stream coordinates (N, 3) -> REP-103 Z-up metres. Y-up (x, y, z) -> (x, -z, y)."""
    xyz = np.asarray(xyz, dtype=float) * LENGTH_UNITS[length_unit]
    if up_axis == 'y':
        xyz = np.stack([xyz[..., 0], -xyz[..., 2], xyz[..., 1]], axis=-1)
    return xyz


def world_row(x: float, y: float, z: float, up_axis: str, length_unit: str
              ) -> tuple[float, float, float]:
    """:func:`to_world` of one position."""
    scale = LENGTH_UNITS[length_unit]
    if up_axis == 'y':
        return x * scale, -(z * scale), y * scale
    return x * scale, y * scale, z * scale


def from_world(xyz: np.ndarray, up_axis: str, length_unit: str) -> np.ndarray:
    """Inverse of :func:`to_world`: Z-up metres -> stream axes and units."""
    xyz = np.asarray(xyz, dtype=float)
    if up_axis == 'y':
        xyz = np.stack([xyz[..., 0], xyz[..., 2], -xyz[..., 1]], axis=-1)
    return xyz / LENGTH_UNITS[length_unit]


@dataclass(frozen=True)
class ClientParams:
    """The ``client`` section of config/natnet.yaml (see the comments there)."""

    marker_set: str = field(metadata=spec('', 'any'))
    up_axis: str = field(metadata=spec('', 'any'))
    length_unit: str = field(metadata=spec('', 'any'))
    model_id: int = field(metadata=spec('', 'int>=0'))
    zero_is_occluded: bool = field(metadata=spec('', 'any'))
    force_device_name: str = field(metadata=spec('', 'any'))
    force_channel: int = field(metadata=spec('', 'int>=0'))
    keepalive_interval_s: float = field(metadata=spec('s', 'positive'))
    modeldef_retry_s: float = field(metadata=spec('s', 'positive'))
    connect_timeout_s: float = field(metadata=spec('s', 'positive'))
    receive_buffer_bytes: int = field(metadata=spec('B', 'int>0'))
    natnet_major: int = field(metadata=spec('', 'int>=0'))
    natnet_minor: int = field(metadata=spec('', 'int>=0'))
    local_host: str = field(metadata=spec('', 'any'))
    multicast: bool = field(metadata=spec('', 'any'))
    multicast_address: str = field(metadata=spec('', 'any'))
    multicast_interface: str = field(metadata=spec('', 'any'))
    data_port: int = field(metadata=spec('', 'int>=0'))

    @property
    def version(self) -> Version:
        """The bitstream version the CONNECT request asks for."""
        return (self.natnet_major, self.natnet_minor)

    def validate(self, where: str) -> None:
        check_axes(where, self.up_axis, self.length_unit)
        check_version(where, self.natnet_major, self.natnet_minor)
        for name in ('zero_is_occluded', 'multicast'):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f'{where}: {name} must be true or false')
        for name in ('marker_set', 'force_device_name', 'local_host', 'multicast_address',
                     'multicast_interface'):
            if not isinstance(getattr(self, name), str):
                raise ParameterError(f'{where}: {name} must be a string')

    @classmethod
    def load(cls, path: str | None = None, **overrides: Any) -> ClientParams:
        """From config/natnet.yaml ``client`` (or ``path``), with ``overrides`` applied."""
        return from_mapping(cls, {**natnet_parameters('client', path), **overrides},
                            'natnet.client')


@dataclass
class ClientStats:
    """Counters a bridge reports. ``drops`` counts missing frame numbers (gaps)."""

    frames: int = 0            # frames handed out
    drops: int = 0             # frame numbers skipped between consecutive frames
    malformed: int = 0         # packets that raised ProtocolError
    occlusions: int = 0        # occluded marker rows handed out (NaN rows)
    duplicates: int = 0        # repeated frame numbers, discarded
    resets: int = 0            # frame number went backwards (server restart), accepted
    before_model: int = 0      # frames discarded because MODELDEF was not known yet
    stamp_fallbacks: int = 0   # frames without camera ticks, stamped from the suffix timestamp
    bad_stamps: int = 0        # frames with neither camera ticks nor a finite timestamp, dropped
    model_errors: int = 0      # MODELDEFs refused (marker set or label missing); asked again
    unsupported: int = 0       # SERVERINFOs with a NatNet version this client cannot decode
    foreign: int = 0           # datagrams from other senders than the server, discarded
    other: int = 0             # packets that are neither SERVERINFO, MODELDEF nor frames
    server_version: str = ''   # NatNet version the server streams, from SERVERINFO
    last_error: str = ''


class State(Enum):
    IDLE = 'idle'              # nothing received yet
    CONNECTED = 'connected'    # SERVERINFO known, waiting for MODELDEF
    READY = 'ready'            # labels known, frames convert


class ClientProtocol:
    """NatNet client state machine (no I/O).

    Args:
        params: client parameters (axes, units, marker set, force device...).
        labels: marker names wanted, in output order; None takes the marker set's own order.

    Attributes:
        state: IDLE -> CONNECTED (SERVERINFO) -> READY (MODELDEF).
        server_info: the last SERVERINFO, or None.
        model: the last MODELDEF learnt, or None.
        offered: the last MODELDEF received (learnt or refused), or None.
        marker_sets_seen: the names of the marker sets in the last frame (a set renamed in
            Motive shows here under its new name before any MODELDEF says so).
        labels: output labels once READY.
        stats: :class:`ClientStats`.
        needs_modeldef: True until a MODELDEF arrives, and again when a frame says models
            changed or lacks the marker set; the transport should then send
            :meth:`modeldef_request`.
    """

    def __init__(self, params: ClientParams, labels: Sequence[str] | None = None):
        self.params = params
        self.wanted = tuple(labels) if labels is not None else None
        self.state = State.IDLE
        self.server_info: ServerInfo | None = None
        self.model: ModelDef | None = None
        self.offered: ModelDef | None = None
        self.marker_sets_seen: tuple[str, ...] = ()
        self.labels: tuple[str, ...] = ()
        self.stats = ClientStats()
        self.needs_modeldef = True
        self.last_frame_number: int | None = None
        self._index = np.zeros(0, dtype=int)
        self._ids: tuple[int, ...] = ()
        self._device_id: int | None = None

    # -- requests
    def connect_request(self) -> bytes:
        """CONNECT asking for the configured bitstream version; SERVERINFO's answer decides."""
        return encoder.encode_connect((*self.params.version, 0, 0))

    @staticmethod
    def modeldef_request() -> bytes:
        return encoder.encode_request_modeldef()

    @staticmethod
    def keepalive_request() -> bytes:
        return encoder.encode_keepalive()

    @staticmethod
    def disconnect_request() -> bytes:
        return encoder.encode_disconnect()

    @property
    def version(self) -> Version | None:
        return self.server_info.version if self.server_info else None

    @property
    def clock_frequency_hz(self) -> int | None:
        return self.server_info.clock_frequency_hz if self.server_info else None

    # -- input
    def feed(self, packet: bytes) -> list[MarkerFrame]:
        """Take one datagram; returns the frames it yields (zero or one).

        Raises:
            ProtocolError: the packet is malformed (counted in ``stats.malformed`` first).
            NatNetVersionError: SERVERINFO names a version this client cannot decode
                (counted in ``stats.unsupported``; the state stays IDLE).
            DataError: MODELDEF lacks the configured marker set or a wanted label
                (counted in ``stats.model_errors``; the model is asked for again).
        """
        try:
            message_id, _ = decoder.split_header(packet)
            if message_id == MessageId.FRAMEOFDATA and self.state is not State.READY:
                self.stats.before_model += 1
                return []
            record = decoder.decode(packet, self.version)
        except ProtocolError as exc:
            self.stats.malformed += 1
            self.stats.last_error = str(exc)
            raise
        if isinstance(record, FrameOfData):
            frame = self._convert(record)
            return [] if frame is None else [frame]
        if isinstance(record, ServerInfo):
            self.stats.server_version = version_text(record.version)
            if not version_supported(record.version):
                self.stats.unsupported += 1
                self.stats.last_error = unsupported_version_message(record)
                self.server_info, self.state = None, State.IDLE
                raise NatNetVersionError(self.stats.last_error)
            if self.server_info is not None and record.version != self.version:
                self.needs_modeldef = True   # a new layout: learn the model in it again
            self.server_info = record
            if self.state is State.IDLE:
                self.state = State.CONNECTED
        elif isinstance(record, ModelDef):
            self.offered = record
            try:
                self._learn(record)
            except DataError as exc:
                self.stats.model_errors += 1
                self.stats.last_error = str(exc)
                self.needs_modeldef = True   # the receiver asks again (a set renamed back)
                raise
        else:
            self.stats.other += 1
        return []

    def _learn(self, model: ModelDef) -> None:
        p = self.params
        desc = model.marker_set(p.marker_set)
        if desc is None:
            names = [getattr(d, 'name', '?') for d in model.descriptions]
            raise DataError(f'MODELDEF has no marker set {p.marker_set!r} (has {names})')
        labels = self.wanted if self.wanted is not None else desc.marker_names
        missing = [name for name in labels if name not in desc.marker_names]
        if missing:
            raise DataError(f'marker set {p.marker_set!r} has no marker(s) {missing} '
                            f'(has {list(desc.marker_names)})')
        self.model = model
        self.labels = tuple(labels)
        self._index = np.array([desc.marker_names.index(n) for n in labels], dtype=int)
        self._n_members = len(desc.marker_names)
        # labeled-marker ids: model id high, 1-based member index low
        self._ids = tuple(labeled_marker_id(p.model_id, int(i) + 1) for i in self._index)
        device = model.device(p.force_device_name)
        self._device_id = None if device is None else device.id
        self.state = State.READY
        self.needs_modeldef = False

    def _convert(self, frame: FrameOfData) -> MarkerFrame | None:
        p, stats = self.params, self.stats
        number = frame.frame_number
        last = self.last_frame_number
        if last is not None:
            if number == last:
                stats.duplicates += 1
                return None
            if number < last:
                stats.resets += 1
            elif number > last + 1:
                stats.drops += number - last - 1
        self.last_frame_number = number
        if frame.models_changed:
            self.needs_modeldef = True

        k = len(self.labels)
        raw = None
        names = tuple(ms.name for ms in frame.marker_sets)
        if names != self.marker_sets_seen:
            self.marker_sets_seen = names
        for ms in frame.marker_sets:
            if ms.name == p.marker_set:
                if len(ms.positions) != self._n_members:
                    raise self._fail(f'marker set {ms.name!r} has {len(ms.positions)} markers, '
                                     f'MODELDEF says {self._n_members}', 'marker_sets')
                raw = [ms.positions[i] for i in self._index.tolist()]
                break
        else:   # the set is gone from the frames (renamed in Motive): learn the model again
            self.needs_modeldef = True
        flagged = {m.id for m in frame.labeled_markers if m.occluded}
        # row by row in Python: a board has a few markers, and numpy's cost per call (tens of
        # microseconds on a core idle since the last frame) would be most of the frame's
        nan = math.nan
        rows = []
        for i in range(k):
            x, y, z = (float(v) for v in raw[i]) if raw is not None else (nan, nan, nan)
            if (not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z))
                    or (p.zero_is_occluded and x == 0.0 and y == 0.0 and z == 0.0)
                    or self._ids[i] in flagged):
                rows.append((nan, nan, nan))
                stats.occlusions += 1
            else:
                rows.append(world_row(x, y, z, p.up_axis, p.length_unit))
        positions = np.array(rows, dtype=float).reshape(k, 3)

        freq = self.clock_frequency_hz
        transmit = float('nan')
        if frame.stamp_mid_exposure and freq:
            stamp = frame.stamp_mid_exposure / freq
            if frame.stamp_transmit:  # same host clock: lets the bridge map stamps exactly
                transmit = frame.stamp_transmit / freq
        else:
            stamp = float(frame.timestamp)
            if not math.isfinite(stamp):
                stats.bad_stamps += 1
                stats.last_error = (f'frame {number}: no camera ticks and timestamp {stamp}: '
                                    'dropped')
                return None
            stats.stamp_fallbacks += 1
        stats.frames += 1
        return MarkerFrame(number, stamp, self.labels, positions, self._force(frame), transmit)

    def _force(self, frame: FrameOfData) -> float:
        if self._device_id is None:
            return math.nan
        for dev in frame.devices:
            if dev.id == self._device_id:
                if self.params.force_channel >= len(dev.channels):
                    return math.nan
                samples = [s for s in dev.channels[self.params.force_channel]
                           if math.isfinite(s)]
                # several analog samples per mocap frame: their mean is the frame's value
                return float(sum(samples) / len(samples)) if samples else math.nan
        return math.nan

    def _fail(self, message: str, field_name: str) -> ProtocolError:
        self.stats.malformed += 1
        self.stats.last_error = message
        return ProtocolError(message, field=field_name)
