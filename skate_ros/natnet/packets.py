"""NatNet message ids, protocol versions and the typed records the codec reads and writes.

Implemented from the public packet layout (docs/NATNET.md cites the SDK file each layout fact
was checked against), not from vendor code. Every
packet is ``uint16 message_id, uint16 n_bytes`` followed by ``n_bytes`` of payload, little-endian.
Records are plain frozen dataclasses; positions are tuples in the stream's own axes and units
(conversion to REP-103 Z-up metres happens in :mod:`skate_ros.natnet.client`).
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

Version = tuple[int, int]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

# Versions whose layout this codec knows; gates below are (major, minor) comparisons.
SUPPORTED_VERSIONS: tuple[Version, ...] = ((3, 0), (3, 1), (4, 0), (4, 1), (4, 2))
NEWEST_VERSION: Version = SUPPORTED_VERSIONS[-1]
BYTE_COUNTS_SINCE: Version = (4, 1)     # int32 byte count after each block's element count
ASSETS_SINCE: Version = (4, 1)
PRECISION_STAMP_SINCE: Version = (4, 1)
RB_MARKER_NAMES_SINCE: Version = (4, 0)  # rigid-body description carries marker names
RB_DESC_ORIENTATION_SINCE: Version = (4, 2)  # rigid-body description carries a quaternion

# CONNECT payload (sSender then sConnectionOptions, as the SDK clients send it): a 256-byte
# name ('Ping'), 4 + 4 version bytes, a subscribedDataOnly byte, then the 4 bytes of the
# bitstream version the client asks for. Shorter CONNECTs (a bare 'Ping') ask for none.
CONNECT_SENDER_BYTES = 256 + 4 + 4
CONNECT_VERSION_AT = CONNECT_SENDER_BYTES + 1
CONNECT_PAYLOAD_BYTES = CONNECT_SENDER_BYTES + 5 + 4   # the C++ sample's size (3 pad bytes)

SERVER_NAME_BYTES = 256   # fixed-size, NUL-padded application name in SERVERINFO
MAX_STRING_BYTES = 256    # longest NUL-terminated name accepted inside a packet
MAX_PAYLOAD_BYTES = 0xFFFF  # n_bytes is a uint16

HEADER = struct.Struct('<HH')


class MessageId(IntEnum):
    """NatNet message ids (the first uint16 of every packet)."""

    CONNECT = 0
    SERVERINFO = 1
    REQUEST = 2
    RESPONSE = 3
    REQUEST_MODELDEF = 4
    MODELDEF = 5
    REQUEST_FRAMEOFDATA = 6
    FRAMEOFDATA = 7
    MESSAGESTRING = 8
    DISCONNECT = 9
    KEEPALIVE = 10
    UNRECOGNIZED_REQUEST = 100


class DescriptionType(IntEnum):
    """Data-description kinds inside MODELDEF."""

    MARKER_SET = 0
    RIGID_BODY = 1
    SKELETON = 2
    FORCE_PLATE = 3
    DEVICE = 4
    CAMERA = 5
    ASSET = 6


# Labeled-marker params bits.
MARKER_OCCLUDED = 0x01
MARKER_PC_SOLVED = 0x02
MARKER_MODEL_SOLVED = 0x04
MARKER_HAS_MODEL = 0x08
MARKER_UNLABELED = 0x10
MARKER_ACTIVE = 0x20
# Rigid-body params bit.
RB_TRACKING_VALID = 0x01
# Frame-suffix params bits.
FRAME_RECORDING = 0x01
FRAME_MODELS_CHANGED = 0x02


def version_supported(version: Version) -> bool:
    """True if ``(major, minor)`` is one of :data:`SUPPORTED_VERSIONS`."""
    return tuple(version[:2]) in SUPPORTED_VERSIONS


def version_text(version) -> str:
    """'4.2' for (4, 2) or (4, 2, 0, 0)."""
    return '.'.join(str(int(v)) for v in tuple(version)[:2])


SUPPORTED_TEXT = ', '.join(version_text(v) for v in SUPPORTED_VERSIONS)


def labeled_marker_id(model_id: int, member: int) -> int:
    """Labeled-marker id: model (asset) id in the high 16 bits, member id in the low 16."""
    return (model_id << 16) | (member & 0xFFFF)


# ---------------------------------------------------------------- command records

@dataclass(frozen=True, slots=True)
class Request:
    """A client-to-server packet: CONNECT, REQUEST, REQUEST_MODELDEF, REQUEST_FRAMEOFDATA,
    KEEPALIVE or DISCONNECT. ``text`` is the NUL-terminated payload ('' when empty);
    ``version`` is the bitstream version a CONNECT asks for (None: none asked, or 0.0)."""

    message_id: MessageId
    text: str = ''
    version: tuple[int, int, int, int] | None = None


@dataclass(frozen=True, slots=True)
class Response:
    """RESPONSE (3) or UNRECOGNIZED_REQUEST (100): the raw payload."""

    message_id: MessageId
    payload: bytes = b''


@dataclass(frozen=True, slots=True)
class MessageString:
    """MESSAGESTRING (8): a text message from the server."""

    text: str


@dataclass(frozen=True, slots=True)
class ServerInfo:
    """SERVERINFO (1), the answer to CONNECT.

    Attributes:
        app_name: server application name (at most 255 bytes of UTF-8).
        app_version: 4 bytes, e.g. (3, 1, 0, 0).
        natnet_version: 4 bytes, e.g. (4, 1, 0, 0); the stream's layout version.
        clock_frequency_hz: host high-resolution clock ticks per second (frame stamps are ticks).
        data_port: UDP port frames are sent from / to.
        multicast: True if frames go to ``multicast_address``.
        multicast_address: dotted quad.
    """

    app_name: str
    app_version: tuple[int, int, int, int]
    natnet_version: tuple[int, int, int, int]
    clock_frequency_hz: int = 0       # 0: a pre-3.0 SERVERINFO without connection info
    data_port: int = 0
    multicast: bool = False
    multicast_address: str = '239.255.42.99'

    @property
    def version(self) -> Version:
        return (self.natnet_version[0], self.natnet_version[1])


# ---------------------------------------------------------------- model definitions

@dataclass(frozen=True, slots=True)
class MarkerSetDescription:
    """A marker set: its name and the names of its markers (the labels), in stream order."""

    name: str
    marker_names: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class RigidBodyMarker:
    """A marker of a rigid-body description: offset from the body, active label, name (4.0+)."""

    offset: Vec3
    active_label: int = 0
    name: str = ''


@dataclass(frozen=True, slots=True)
class RigidBodyDescription:
    """A rigid body: name, id, parent id, offset from parent, (4.2+) orientation offset
    quaternion (qx, qy, qz, qw), and its markers."""

    name: str
    id: int
    parent_id: int = -1
    offset: Vec3 = (0.0, 0.0, 0.0)
    markers: tuple[RigidBodyMarker, ...] = ()
    orientation: Quat = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True, slots=True)
class SkeletonDescription:
    """A skeleton: name, id and its segments as rigid-body descriptions."""

    name: str
    id: int
    rigid_bodies: tuple[RigidBodyDescription, ...] = ()


@dataclass(frozen=True, slots=True)
class DeviceDescription:
    """A peripheral (analog) device: the F_N channel travels in one (see docs/NATNET.md)."""

    id: int
    name: str
    serial: str = ''
    device_type: int = 0
    channel_data_type: int = 0
    channel_names: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class ForcePlateDescription:
    """A force plate (3.0+): id, serial, width and length, origin, the 12x12 calibration
    matrix (row-major), four corners (x, y, z), plate type, channel data type, channel names."""

    id: int
    serial: str = ''
    width: float = 0.0
    length: float = 0.0
    origin: Vec3 = (0.0, 0.0, 0.0)
    cal_matrix: tuple[tuple[float, ...], ...] = tuple((0.0,) * 12 for _ in range(12))
    corners: tuple[Vec3, ...] = ((0.0, 0.0, 0.0),) * 4
    plate_type: int = 0
    channel_data_type: int = 0
    channel_names: tuple[str, ...] = ()


@dataclass(frozen=True, slots=True)
class MarkerDescription:
    """A marker of an asset description: name, id, initial position, size, params."""

    name: str
    id: int
    position: Vec3 = (0.0, 0.0, 0.0)
    size: float = 0.0
    params: int = 0


@dataclass(frozen=True, slots=True)
class AssetDescription:
    """An asset (4.1+): name, type, id, its rigid bodies and its markers."""

    name: str
    asset_type: int
    id: int
    rigid_bodies: tuple[RigidBodyDescription, ...] = ()
    markers: tuple[MarkerDescription, ...] = ()


@dataclass(frozen=True, slots=True)
class CameraDescription:
    """A camera: name, position and orientation quaternion (qx, qy, qz, qw)."""

    name: str
    position: Vec3
    orientation: Quat


Description = (MarkerSetDescription | RigidBodyDescription | SkeletonDescription
               | ForcePlateDescription | DeviceDescription | CameraDescription
               | AssetDescription)


@dataclass(frozen=True, slots=True)
class ModelDef:
    """MODELDEF (5): the data descriptions. ``skipped`` lists (type, n_bytes) of descriptions
    of a kind the codec does not know (4.1+ streams carry their size, so they can be stepped
    over; every kind the SDK samples parse, 0-6, is decoded)."""

    descriptions: tuple[Description, ...]
    skipped: tuple[tuple[int, int], ...] = ()

    def marker_set(self, name: str) -> MarkerSetDescription | None:
        """The marker-set description called ``name``, or None."""
        for desc in self.descriptions:
            if isinstance(desc, MarkerSetDescription) and desc.name == name:
                return desc
        return None

    def device(self, name: str) -> DeviceDescription | None:
        """The device description called ``name``, or None."""
        for desc in self.descriptions:
            if isinstance(desc, DeviceDescription) and desc.name == name:
                return desc
        return None


# ---------------------------------------------------------------- frame of data

@dataclass(frozen=True, slots=True)
class MarkerSet:
    """A marker set in a frame: name and one (x, y, z) per marker, in description order."""

    name: str
    positions: tuple[Vec3, ...]


@dataclass(frozen=True, slots=True)
class RigidBody:
    """A rigid body in a frame (3.0+ layout: no per-body marker list)."""

    id: int
    position: Vec3
    orientation: Quat            # (qx, qy, qz, qw)
    mean_error: float = 0.0
    params: int = RB_TRACKING_VALID

    @property
    def tracking_valid(self) -> bool:
        return bool(self.params & RB_TRACKING_VALID)


@dataclass(frozen=True, slots=True)
class Skeleton:
    id: int
    rigid_bodies: tuple[RigidBody, ...] = ()


@dataclass(frozen=True, slots=True)
class AssetMarker:
    id: int
    position: Vec3
    size: float = 0.0
    params: int = 0
    residual: float = 0.0


@dataclass(frozen=True, slots=True)
class Asset:
    """A 4.1 asset: id, its rigid bodies and its markers."""

    id: int
    rigid_bodies: tuple[RigidBody, ...] = ()
    markers: tuple[AssetMarker, ...] = ()


@dataclass(frozen=True, slots=True)
class LabeledMarker:
    """A labeled marker: id (model << 16 | member), position, size, params bits, residual."""

    id: int
    position: Vec3
    size: float = 0.0
    params: int = 0
    residual: float = 0.0

    @property
    def occluded(self) -> bool:
        return bool(self.params & MARKER_OCCLUDED)

    @property
    def model_id(self) -> int:
        return self.id >> 16

    @property
    def member_id(self) -> int:
        return self.id & 0xFFFF


@dataclass(frozen=True, slots=True)
class AnalogData:
    """A force plate or device in a frame: id and, per channel, its samples in this frame."""

    id: int
    channels: tuple[tuple[float, ...], ...] = ()


@dataclass(frozen=True, slots=True)
class FrameOfData:
    """FRAMEOFDATA (7). Stamps ``stamp_*`` are host clock ticks (see ServerInfo)."""

    frame_number: int
    marker_sets: tuple[MarkerSet, ...] = ()
    unlabeled_markers: tuple[Vec3, ...] = ()
    rigid_bodies: tuple[RigidBody, ...] = ()
    skeletons: tuple[Skeleton, ...] = ()
    assets: tuple[Asset, ...] = ()          # 4.1+; empty below
    labeled_markers: tuple[LabeledMarker, ...] = ()
    force_plates: tuple[AnalogData, ...] = ()
    devices: tuple[AnalogData, ...] = ()
    timecode: int = 0
    timecode_sub: int = 0
    timestamp: float = 0.0                  # s since the server started
    stamp_mid_exposure: int = 0
    stamp_data_received: int = 0
    stamp_transmit: int = 0
    precision_secs: int = 0                 # 4.1+; 0 below
    precision_fraction: int = 0             # 4.1+; fraction of a second in 1/2**32
    params: int = 0

    @property
    def models_changed(self) -> bool:
        return bool(self.params & FRAME_MODELS_CHANGED)
