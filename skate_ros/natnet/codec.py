"""Sans-IO NatNet codec: ``encode_*`` functions build packets, :func:`decode` reads them.

The decoder checks every length before it slices: counts are bounded by the bytes left, each
4.1 byte count must match the block it announces, strings must end inside the packet, and the
header's ``n_bytes`` must equal the payload size. Any violation raises exactly one
:class:`~skate_ros.core.errors.ProtocolError` with the byte ``offset`` (from the start of the
packet, header included) and the ``field`` being read; nothing else escapes.
"""
from __future__ import annotations

import struct
from typing import Sequence

from skate_ros.core.errors import ProtocolError
from .packets import (ASSETS_SINCE, BYTE_COUNTS_SINCE, CONNECT_PAYLOAD_BYTES,
                      CONNECT_SENDER_BYTES, CONNECT_VERSION_AT, HEADER, MAX_PAYLOAD_BYTES,
                      MAX_STRING_BYTES, NEWEST_VERSION, PRECISION_STAMP_SINCE,
                      RB_DESC_ORIENTATION_SINCE, RB_MARKER_NAMES_SINCE, SERVER_NAME_BYTES,
                      SUPPORTED_TEXT, AnalogData, Asset, AssetDescription, AssetMarker,
                      CameraDescription, DescriptionType, DeviceDescription,
                      ForcePlateDescription, FrameOfData, LabeledMarker, MarkerDescription,
                      MarkerSet, MarkerSetDescription, MessageId, MessageString, ModelDef,
                      Request, Response, RigidBody, RigidBodyDescription, RigidBodyMarker,
                      ServerInfo, Skeleton, SkeletonDescription, Version, version_supported,
                      version_text)

_I32 = struct.Struct('<i')
_U16 = struct.Struct('<H')
_VEC3 = struct.Struct('<3f')
_QUAT = struct.Struct('<4f')
_F32 = struct.Struct('<f')
_RIGID = struct.Struct('<i3f4ffH')          # id, xyz, qxqyqzqw, mean error, params
_LABELED = struct.Struct('<i3ffHf')         # id, xyz, size, params, residual
_SUFFIX = struct.Struct('<IId3Q')           # timecode, sub, timestamp, 3 tick stamps
_PRECISION = struct.Struct('<II')
_TAIL = struct.Struct('<Hi')                # params, end of data
_SERVER_TAIL = struct.Struct('<4B4BQHB4B')  # versions, clock, data port, multicast, address
_SERVER_VERSIONS = struct.Struct('<4B4B')   # app version, NatNet version (all SERVERINFOs)
_RB_DESC = struct.Struct('<ii3f')           # id, parent, offset
_CAMERA = struct.Struct('<3f4f')
_PLATE_GEOMETRY = struct.Struct('<2f3f144f12f')  # width, length, origin, 12x12 cal, 4 corners
_PLATE_TYPES = struct.Struct('<ii')         # plate type, channel data type
_MARKER_DESC = struct.Struct('<i3ffh')      # id, initial position, size, params

REQUEST_IDS = frozenset({MessageId.CONNECT, MessageId.REQUEST, MessageId.REQUEST_MODELDEF,
                         MessageId.REQUEST_FRAMEOFDATA, MessageId.KEEPALIVE,
                         MessageId.DISCONNECT})


# ================================================================== encoding

def _packet(message_id: int, payload: bytes | bytearray) -> bytes:
    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ProtocolError(f'payload of {len(payload)} bytes does not fit one packet '
                            f'(max {MAX_PAYLOAD_BYTES})', offset=2, field='n_bytes')
    return HEADER.pack(int(message_id), len(payload)) + bytes(payload)


def _cstr(text: str) -> bytes:
    raw = text.encode('utf-8')
    if b'\0' in raw or len(raw) >= MAX_STRING_BYTES:
        raise ProtocolError(f'name {text[:40]!r} has a NUL or is >= {MAX_STRING_BYTES} bytes',
                            field='string')
    return raw + b'\0'


def encode_request(message_id: MessageId, text: str = '') -> bytes:
    """A client request: '' or a command text, NUL-terminated."""
    return _packet(message_id, _cstr(text))


def encode_connect(version: Sequence[int] | None = NEWEST_VERSION) -> bytes:
    """CONNECT as the SDK clients send it: 'Ping' in a 256-byte name, zero app and NatNet
    versions, subscribedDataOnly 0, then the bitstream version asked for (None: 0.0.0.0,
    which asks for none and takes the server's)."""
    wanted = tuple(version or ())[:4]
    wanted = wanted + (0,) * (4 - len(wanted))
    if any(not 0 <= int(v) <= 255 for v in wanted):
        raise ProtocolError(f'version {version} is not 4 bytes', field='version')
    payload = (b'Ping'.ljust(CONNECT_SENDER_BYTES, b'\0') + b'\0' + bytes(wanted))
    return _packet(MessageId.CONNECT, payload.ljust(CONNECT_PAYLOAD_BYTES, b'\0'))


def encode_request_modeldef() -> bytes:
    return encode_request(MessageId.REQUEST_MODELDEF)


def encode_request_frame() -> bytes:
    return encode_request(MessageId.REQUEST_FRAMEOFDATA)


def encode_keepalive() -> bytes:
    return encode_request(MessageId.KEEPALIVE)


def encode_disconnect() -> bytes:
    return encode_request(MessageId.DISCONNECT)


def encode_response(payload: bytes, message_id: MessageId = MessageId.RESPONSE) -> bytes:
    return _packet(message_id, payload)


def encode_message_string(text: str) -> bytes:
    return _packet(MessageId.MESSAGESTRING, _cstr(text))


def encode_server_info(info: ServerInfo) -> bytes:
    """SERVERINFO: 256-byte name, app and NatNet versions, clock frequency, connection info."""
    name = info.app_name.encode('utf-8')
    if len(name) >= SERVER_NAME_BYTES:
        raise ProtocolError(f'app name longer than {SERVER_NAME_BYTES - 1} bytes',
                            field='app_name')
    try:
        addr = bytes(int(p) for p in info.multicast_address.split('.'))
    except ValueError:
        addr = b''
    if len(addr) != 4:
        raise ProtocolError(f'bad multicast address {info.multicast_address!r}',
                            field='multicast_address')
    payload = name.ljust(SERVER_NAME_BYTES, b'\0') + _SERVER_TAIL.pack(
        *info.app_version, *info.natnet_version, info.clock_frequency_hz, info.data_port,
        1 if info.multicast else 0, *addr)
    return _packet(MessageId.SERVERINFO, payload)


def _sized(out: bytearray, version: Version, count: int, body: bytes | bytearray) -> None:
    # count, then (4.1+) the byte count of the elements, then the elements
    out += _I32.pack(count)
    if version >= BYTE_COUNTS_SINCE:
        out += _I32.pack(len(body))
    out += body


def _rigid(rb: RigidBody) -> bytes:
    return _RIGID.pack(rb.id, *rb.position, *rb.orientation, rb.mean_error, rb.params)


def _rb_description(desc: RigidBodyDescription, version: Version) -> bytes:
    out = bytearray(_cstr(desc.name))
    out += _RB_DESC.pack(desc.id, desc.parent_id, *desc.offset)
    if version >= RB_DESC_ORIENTATION_SINCE:
        out += _QUAT.pack(*desc.orientation)
    out += _I32.pack(len(desc.markers))
    for m in desc.markers:
        out += _VEC3.pack(*m.offset)
    for m in desc.markers:
        out += _I32.pack(m.active_label)
    if version >= RB_MARKER_NAMES_SINCE:
        for m in desc.markers:
            out += _cstr(m.name)
    return bytes(out)


def _description(desc, version: Version) -> tuple[int, bytes]:
    if isinstance(desc, MarkerSetDescription):
        body = _cstr(desc.name) + _I32.pack(len(desc.marker_names))
        return DescriptionType.MARKER_SET, body + b''.join(map(_cstr, desc.marker_names))
    if isinstance(desc, RigidBodyDescription):
        return DescriptionType.RIGID_BODY, _rb_description(desc, version)
    if isinstance(desc, SkeletonDescription):
        body = _cstr(desc.name) + _I32.pack(desc.id) + _I32.pack(len(desc.rigid_bodies))
        return DescriptionType.SKELETON, body + b''.join(
            _rb_description(rb, version) for rb in desc.rigid_bodies)
    if isinstance(desc, DeviceDescription):
        body = (_cstr(desc.name) + _cstr(desc.serial)
                + struct.pack('<iii', desc.device_type, desc.channel_data_type,
                              len(desc.channel_names)))
        return DescriptionType.DEVICE, (_I32.pack(desc.id) + body
                                        + b''.join(map(_cstr, desc.channel_names)))
    if isinstance(desc, CameraDescription):
        return DescriptionType.CAMERA, (_cstr(desc.name)
                                        + _CAMERA.pack(*desc.position, *desc.orientation))
    if isinstance(desc, ForcePlateDescription):
        body = bytearray(_I32.pack(desc.id) + _cstr(desc.serial))
        cal = [float(v) for row in desc.cal_matrix for v in row]
        corners = [float(v) for corner in desc.corners for v in corner]
        if len(cal) != 144 or len(corners) != 12:
            raise ProtocolError('force plate needs a 12x12 calibration matrix and 4 corners',
                                field='descriptions')
        body += _PLATE_GEOMETRY.pack(desc.width, desc.length, *desc.origin, *cal, *corners)
        body += _PLATE_TYPES.pack(desc.plate_type, desc.channel_data_type)
        body += _I32.pack(len(desc.channel_names)) + b''.join(map(_cstr, desc.channel_names))
        return DescriptionType.FORCE_PLATE, bytes(body)
    if isinstance(desc, AssetDescription):
        if version < ASSETS_SINCE:
            raise ProtocolError(f'asset descriptions need NatNet {version_text(ASSETS_SINCE)}+',
                                field='descriptions')
        body = bytearray(_cstr(desc.name) + struct.pack('<iii', desc.asset_type, desc.id,
                                                        len(desc.rigid_bodies)))
        body += b''.join(_rb_description(rb, version) for rb in desc.rigid_bodies)
        body += _I32.pack(len(desc.markers))
        for m in desc.markers:
            body += _cstr(m.name) + _MARKER_DESC.pack(m.id, *m.position, m.size, m.params)
        return DescriptionType.ASSET, bytes(body)
    raise ProtocolError(f'cannot encode a {type(desc).__name__} description',
                        field='descriptions')


def encode_modeldef(model: ModelDef, version: Version) -> bytes:
    """MODELDEF: description count, then per description its type, (4.1+) size, body."""
    out = bytearray(_I32.pack(len(model.descriptions)))
    for desc in model.descriptions:
        kind, body = _description(desc, version)
        out += _I32.pack(kind)
        if version >= BYTE_COUNTS_SINCE:
            out += _I32.pack(len(body))
        out += body
    return _packet(MessageId.MODELDEF, out)


def _analog(items: Sequence[AnalogData]) -> bytes:
    out = bytearray()
    for item in items:
        out += _I32.pack(item.id) + _I32.pack(len(item.channels))
        for samples in item.channels:
            out += _I32.pack(len(samples)) + struct.pack(f'<{len(samples)}f', *samples)
    return bytes(out)


def encode_frame(frame: FrameOfData, version: Version) -> bytes:
    """FRAMEOFDATA in the ``version`` layout (assets and precision stamp only in 4.1+)."""
    out = bytearray(_I32.pack(frame.frame_number))
    body = bytearray()
    for ms in frame.marker_sets:
        body += _cstr(ms.name) + _I32.pack(len(ms.positions))
        for p in ms.positions:
            body += _VEC3.pack(*p)
    _sized(out, version, len(frame.marker_sets), body)
    _sized(out, version, len(frame.unlabeled_markers),
           b''.join(_VEC3.pack(*p) for p in frame.unlabeled_markers))
    _sized(out, version, len(frame.rigid_bodies), b''.join(map(_rigid, frame.rigid_bodies)))
    _sized(out, version, len(frame.skeletons), b''.join(
        _I32.pack(sk.id) + _I32.pack(len(sk.rigid_bodies)) + b''.join(map(_rigid, sk.rigid_bodies))
        for sk in frame.skeletons))
    if version >= ASSETS_SINCE:
        body = bytearray()
        for asset in frame.assets:
            body += _I32.pack(asset.id) + _I32.pack(len(asset.rigid_bodies))
            body += b''.join(map(_rigid, asset.rigid_bodies))
            body += _I32.pack(len(asset.markers))
            body += b''.join(_LABELED.pack(m.id, *m.position, m.size, m.params, m.residual)
                             for m in asset.markers)
        _sized(out, version, len(frame.assets), body)
    _sized(out, version, len(frame.labeled_markers), b''.join(
        _LABELED.pack(m.id, *m.position, m.size, m.params, m.residual)
        for m in frame.labeled_markers))
    _sized(out, version, len(frame.force_plates), _analog(frame.force_plates))
    _sized(out, version, len(frame.devices), _analog(frame.devices))
    out += _SUFFIX.pack(frame.timecode, frame.timecode_sub, frame.timestamp,
                        frame.stamp_mid_exposure, frame.stamp_data_received, frame.stamp_transmit)
    if version >= PRECISION_STAMP_SINCE:
        out += _PRECISION.pack(frame.precision_secs, frame.precision_fraction)
    out += _TAIL.pack(frame.params, 0)
    return _packet(MessageId.FRAMEOFDATA, out)


# ================================================================== decoding

class _Reader:
    """A bounded cursor over one packet; every read checks the bytes left first."""

    __slots__ = ('buf', 'pos', 'end')

    def __init__(self, buf: bytes, pos: int, end: int):
        self.buf, self.pos, self.end = buf, pos, end

    def fail(self, message: str, field: str, offset: int | None = None):
        raise ProtocolError(message, offset=self.pos if offset is None else offset, field=field)

    def take(self, st: struct.Struct, field: str) -> tuple:
        pos = self.pos
        if pos + st.size > self.end:
            self.fail(f'truncated: needs {st.size} bytes, {self.end - pos} left', field)
        self.pos = pos + st.size
        return st.unpack_from(self.buf, pos)

    def i32(self, field: str) -> int:
        return self.take(_I32, field)[0]

    def count(self, field: str, item_bytes: int) -> int:
        """An element count, refused if negative or if its elements cannot fit what is left."""
        at = self.pos
        n = self.i32(field)
        if n < 0:
            self.fail(f'negative count {n}', field, at)
        if n * item_bytes > self.end - self.pos:
            self.fail(f'count {n} needs at least {n * item_bytes} bytes, '
                      f'{self.end - self.pos} left', field, at)
        return n

    def block(self, version: Version, field: str) -> int | None:
        """(4.1+) the byte count before a block; returns where the block must end."""
        if version < BYTE_COUNTS_SINCE:
            return None
        at = self.pos
        n = self.i32(field)
        if n < 0 or n > self.end - self.pos:
            self.fail(f'byte count {n} outside the {self.end - self.pos} bytes left', field, at)
        return self.pos + n

    def close_block(self, end: int | None, start: int, field: str) -> None:
        if end is not None and self.pos != end:
            self.fail(f'byte count says {end - start} bytes, block used {self.pos - start}',
                      field, start - 4)

    def array(self, st: struct.Struct, n: int, field: str) -> tuple:
        size = st.size * n
        pos = self.pos
        if pos + size > self.end:
            self.fail(f'truncated: {n} x {st.size} bytes, {self.end - pos} left', field)
        self.pos = pos + size
        return tuple(st.iter_unpack(self.buf[pos:pos + size])) if n else ()

    def string(self, field: str) -> str:
        pos = self.pos
        nul = self.buf.find(b'\0', pos, min(self.end, pos + MAX_STRING_BYTES))
        if nul < 0:
            self.fail(f'string not NUL-terminated within {min(self.end - pos, MAX_STRING_BYTES)}'
                      ' bytes', field)
        try:
            text = self.buf[pos:nul].decode('utf-8')
        except UnicodeDecodeError as exc:
            self.fail(f'string is not UTF-8 ({exc.reason})', field)
        self.pos = nul + 1
        return text


def _rigid_bodies(r: _Reader, n: int, field: str) -> tuple[RigidBody, ...]:
    return tuple(RigidBody(v[0], v[1:4], v[4:8], v[8], v[9])
                 for v in r.array(_RIGID, n, field))


def _labeled(r: _Reader, n: int, field: str, cls=LabeledMarker) -> tuple:
    return tuple(cls(v[0], v[1:4], v[4], v[5], v[6]) for v in r.array(_LABELED, n, field))


def _analog_block(r: _Reader, n: int, field: str) -> tuple[AnalogData, ...]:
    items = []
    for _ in range(n):
        ident = r.i32(f'{field}.id')
        channels = []
        for _ in range(r.count(f'{field}.n_channels', 4)):
            k = r.count(f'{field}.n_frames', 4)
            channels.append(tuple(v[0] for v in r.array(_F32, k, f'{field}.samples')))
        items.append(AnalogData(ident, tuple(channels)))
    return tuple(items)


def _section(r: _Reader, version: Version, field: str, item_bytes: int, parse):
    n = r.count(f'{field}.count', item_bytes)
    end = r.block(version, f'{field}.n_bytes')
    start = r.pos
    items = parse(r, n, field)
    r.close_block(end, start, f'{field}.n_bytes')
    return items


def _marker_sets(r: _Reader, n: int, field: str) -> tuple[MarkerSet, ...]:
    sets = []
    for _ in range(n):
        name = r.string(f'{field}.name')
        k = r.count(f'{field}.n_markers', _VEC3.size)
        sets.append(MarkerSet(name, r.array(_VEC3, k, f'{field}.positions')))
    return tuple(sets)


def _skeletons(r: _Reader, n: int, field: str) -> tuple[Skeleton, ...]:
    out = []
    for _ in range(n):
        ident = r.i32(f'{field}.id')
        k = r.count(f'{field}.n_rigid_bodies', _RIGID.size)
        out.append(Skeleton(ident, _rigid_bodies(r, k, f'{field}.rigid_bodies')))
    return tuple(out)


def _assets(r: _Reader, n: int, field: str) -> tuple[Asset, ...]:
    out = []
    for _ in range(n):
        ident = r.i32(f'{field}.id')
        k = r.count(f'{field}.n_rigid_bodies', _RIGID.size)
        bodies = _rigid_bodies(r, k, f'{field}.rigid_bodies')
        k = r.count(f'{field}.n_markers', _LABELED.size)
        out.append(Asset(ident, bodies, _labeled(r, k, f'{field}.markers', AssetMarker)))
    return tuple(out)


def decode_frame(buf: bytes, version: Version, pos: int = 4, end: int | None = None
                 ) -> FrameOfData:
    """Decode a FRAMEOFDATA payload starting at ``pos`` (after the header) in ``version``."""
    r = _Reader(buf, pos, len(buf) if end is None else end)
    number = r.i32('frame_number')
    marker_sets = _section(r, version, 'marker_sets', 4 + 1, _marker_sets)
    unlabeled = _section(r, version, 'unlabeled_markers', _VEC3.size,
                         lambda rr, n, f: rr.array(_VEC3, n, f))
    bodies = _section(r, version, 'rigid_bodies', _RIGID.size, _rigid_bodies)
    skeletons = _section(r, version, 'skeletons', 8, _skeletons)
    assets = (_section(r, version, 'assets', 12, _assets)
              if version >= ASSETS_SINCE else ())
    labeled = _section(r, version, 'labeled_markers', _LABELED.size, _labeled)
    plates = _section(r, version, 'force_plates', 8, _analog_block)
    devices = _section(r, version, 'devices', 8, _analog_block)
    code, sub, stamp, mid, received, transmit = r.take(_SUFFIX, 'suffix.timestamps')
    secs = frac = 0
    if version >= PRECISION_STAMP_SINCE:
        secs, frac = r.take(_PRECISION, 'suffix.precision_timestamp')
    params, eod = r.take(_TAIL, 'suffix.params')
    if eod != 0:
        r.fail(f'end-of-data tag is {eod}, expected 0', 'suffix.end_of_data', r.pos - 4)
    if r.pos != r.end:
        r.fail(f'{r.end - r.pos} bytes after the end of data', 'suffix.end_of_data')
    return FrameOfData(number, marker_sets, unlabeled, bodies, skeletons, assets, labeled,
                       plates, devices, code, sub, stamp, mid, received, transmit, secs, frac,
                       params)


def _rb_description_read(r: _Reader, version: Version, field: str) -> RigidBodyDescription:
    name = r.string(f'{field}.name')
    ident, parent, *offset = r.take(_RB_DESC, f'{field}.id')
    orientation = ((0.0, 0.0, 0.0, 1.0) if version < RB_DESC_ORIENTATION_SINCE
                   else r.take(_QUAT, f'{field}.orientation'))
    n = r.count(f'{field}.n_markers', 16)
    offsets = r.array(_VEC3, n, f'{field}.marker_offsets')
    labels = [v[0] for v in r.array(_I32, n, f'{field}.active_labels')]
    names = ([r.string(f'{field}.marker_names') for _ in range(n)]
             if version >= RB_MARKER_NAMES_SINCE else [''] * n)
    markers = tuple(RigidBodyMarker(o, a, s) for o, a, s in zip(offsets, labels, names))
    return RigidBodyDescription(name, ident, parent, tuple(offset), markers,
                                tuple(orientation))


def _read_description(r: _Reader, kind: int, version: Version, field: str):
    if kind == DescriptionType.MARKER_SET:
        name = r.string(f'{field}.name')
        n = r.count(f'{field}.n_markers', 1)
        return MarkerSetDescription(name, tuple(r.string(f'{field}.marker_names')
                                                for _ in range(n)))
    if kind == DescriptionType.RIGID_BODY:
        return _rb_description_read(r, version, field)
    if kind == DescriptionType.SKELETON:
        name = r.string(f'{field}.name')
        ident = r.i32(f'{field}.id')
        n = r.count(f'{field}.n_rigid_bodies', 1 + _RB_DESC.size + 4)
        return SkeletonDescription(name, ident, tuple(
            _rb_description_read(r, version, f'{field}.rigid_bodies') for _ in range(n)))
    if kind == DescriptionType.DEVICE:
        ident = r.i32(f'{field}.id')
        name = r.string(f'{field}.name')
        serial = r.string(f'{field}.serial')
        dtype = r.i32(f'{field}.device_type')
        ctype = r.i32(f'{field}.channel_data_type')
        n = r.count(f'{field}.n_channels', 1)
        return DeviceDescription(ident, name, serial, dtype, ctype,
                                 tuple(r.string(f'{field}.channel_names') for _ in range(n)))
    if kind == DescriptionType.CAMERA:
        name = r.string(f'{field}.name')
        v = r.take(_CAMERA, f'{field}.pose')
        return CameraDescription(name, v[0:3], v[3:7])
    if kind == DescriptionType.FORCE_PLATE:
        ident = r.i32(f'{field}.id')
        serial = r.string(f'{field}.serial')
        g = r.take(_PLATE_GEOMETRY, f'{field}.geometry')
        cal = tuple(tuple(g[5 + 12 * i:17 + 12 * i]) for i in range(12))
        corners = tuple(tuple(g[149 + 3 * i:152 + 3 * i]) for i in range(4))
        plate_type, ctype = r.take(_PLATE_TYPES, f'{field}.plate_type')
        n = r.count(f'{field}.n_channels', 1)
        return ForcePlateDescription(ident, serial, g[0], g[1], tuple(g[2:5]), cal, corners,
                                     plate_type, ctype, tuple(
                                         r.string(f'{field}.channel_names') for _ in range(n)))
    if kind == DescriptionType.ASSET and version >= ASSETS_SINCE:
        name = r.string(f'{field}.name')
        asset_type = r.i32(f'{field}.asset_type')
        ident = r.i32(f'{field}.id')
        n = r.count(f'{field}.n_rigid_bodies', 1 + _RB_DESC.size + 4)
        bodies = tuple(_rb_description_read(r, version, f'{field}.rigid_bodies')
                       for _ in range(n))
        n = r.count(f'{field}.n_markers', 1 + _MARKER_DESC.size)
        markers = []
        for _ in range(n):
            mname = r.string(f'{field}.markers.name')
            v = r.take(_MARKER_DESC, f'{field}.markers')
            markers.append(MarkerDescription(mname, v[0], v[1:4], v[4], v[5]))
        return AssetDescription(name, asset_type, ident, bodies, tuple(markers))
    return None


def decode_modeldef(buf: bytes, version: Version, pos: int = 4, end: int | None = None
                    ) -> ModelDef:
    """Decode a MODELDEF payload. Unknown kinds are skipped in 4.1 (sized), refused below."""
    r = _Reader(buf, pos, len(buf) if end is None else end)
    n = r.count('descriptions.count', 4)
    descs, skipped = [], []
    for _ in range(n):
        at = r.pos
        kind = r.i32('descriptions.type')
        stop = r.block(version, 'descriptions.n_bytes')
        start = r.pos
        desc = _read_description(r, kind, version, f'descriptions[{kind}]')
        if desc is None:
            if stop is None:
                r.fail(f'description type {kind} is unknown in NatNet {version_text(version)} '
                       f'(no size to skip it by before {version_text(BYTE_COUNTS_SINCE)})',
                       'descriptions.type', at)
            skipped.append((kind, stop - start))
            r.pos = stop
        else:
            descs.append(desc)
            r.close_block(stop, start, 'descriptions.n_bytes')
    if r.pos != r.end:
        r.fail(f'{r.end - r.pos} bytes after the last description', 'descriptions')
    return ModelDef(tuple(descs), tuple(skipped))


def decode_server_info(buf: bytes, pos: int = 4, end: int | None = None) -> ServerInfo:
    """Decode a SERVERINFO payload: name and versions (any NatNet), then (3.0+) clock
    frequency and connection info. The version is not judged here: the client reports a
    version it cannot decode (see ClientProtocol), so a user learns which one the server has."""
    r = _Reader(buf, pos, len(buf) if end is None else end)
    if r.end - pos < SERVER_NAME_BYTES:
        r.fail(f'truncated: app name needs {SERVER_NAME_BYTES} bytes, {r.end - pos} left',
               'app_name')
    raw = buf[pos:pos + SERVER_NAME_BYTES].split(b'\0', 1)[0]
    try:
        name = raw.decode('utf-8')
    except UnicodeDecodeError as exc:
        r.fail(f'app name is not UTF-8 ({exc.reason})', 'app_name')
    r.pos += SERVER_NAME_BYTES
    if r.end - r.pos == _SERVER_VERSIONS.size:   # sSender only: no connection info
        v = r.take(_SERVER_VERSIONS, 'server_info')
        return ServerInfo(name, tuple(v[0:4]), tuple(v[4:8]))
    v = r.take(_SERVER_TAIL, 'server_info')
    if r.pos != r.end:
        r.fail(f'{r.end - r.pos} bytes after the connection info', 'server_info')
    return ServerInfo(name, tuple(v[0:4]), tuple(v[4:8]), v[8], v[9], bool(v[10]),
                      '.'.join(str(b) for b in v[11:15]))


def split_header(data: bytes) -> tuple[MessageId | int, int]:
    """Check the 4-byte header against the packet; returns (message id, payload end).

    A request (client to server) may carry NUL padding after the ``n_bytes`` its header
    announces: the SDK's Python sample sends REQUEST_MODELDEF, REQUEST_FRAMEOFDATA and
    KEEPALIVE as ``n_bytes = 0`` followed by one NUL byte. Every other packet must match its
    header exactly.
    """
    if len(data) < HEADER.size:
        raise ProtocolError(f'packet of {len(data)} bytes is shorter than the 4-byte header',
                            offset=0, field='header')
    message_id, n_bytes = HEADER.unpack_from(data, 0)
    try:
        message_id = MessageId(message_id)
    except ValueError:
        pass
    end = HEADER.size + n_bytes
    if end != len(data):
        padded = (end < len(data) and message_id in REQUEST_IDS
                  and not data[end:].strip(b'\0'))
        if not padded:
            raise ProtocolError(f'header says {n_bytes} payload bytes, packet has '
                                f'{len(data) - HEADER.size}', offset=2, field='n_bytes')
    return message_id, end


def _decode_connect(data: bytes, end: int) -> Request:
    """CONNECT: a name ('Ping'), and, when the payload holds a whole sSender plus connection
    options, the bitstream version asked for (0.0.0.0 asks for none)."""
    r = _Reader(data, HEADER.size, end)
    text = ''
    if end > HEADER.size and data[HEADER.size]:
        text = r.string('text')
    version = None
    at = HEADER.size + CONNECT_VERSION_AT
    if end >= at + 4:
        asked = tuple(data[at:at + 4])
        version = asked if any(asked) else None
    return Request(MessageId.CONNECT, text, version)


def decode(data: bytes, version: Version | None = None):
    """Decode one packet into its record.

    Args:
        data: one UDP datagram.
        version: the stream's (major, minor), learnt from SERVERINFO; needed for MODELDEF and
            FRAMEOFDATA only.

    Returns:
        Request, Response, MessageString, ServerInfo, ModelDef or FrameOfData.

    Raises:
        ProtocolError: malformed packet, unknown message id or an unsupported version.
    """
    data = bytes(data)
    message_id, end = split_header(data)
    if message_id == MessageId.FRAMEOFDATA or message_id == MessageId.MODELDEF:
        if version is None or not version_supported(version):
            raise ProtocolError(f'cannot decode {message_id.name} without a supported NatNet '
                                f'version (got {version}; supported {SUPPORTED_TEXT}); '
                                'feed SERVERINFO first', offset=0, field='version')
        version = (version[0], version[1])
        if message_id == MessageId.FRAMEOFDATA:
            return decode_frame(data, version, HEADER.size, end)
        return decode_modeldef(data, version, HEADER.size, end)
    if message_id == MessageId.SERVERINFO:
        return decode_server_info(data, HEADER.size, end)
    if message_id == MessageId.CONNECT:
        return _decode_connect(data, end)
    if message_id in REQUEST_IDS or message_id == MessageId.MESSAGESTRING:
        r = _Reader(data, HEADER.size, end)
        text = r.string('text') if end > HEADER.size else ''
        if r.pos != end:
            r.fail(f'{end - r.pos} bytes after the text', 'text')
        if message_id == MessageId.MESSAGESTRING:
            return MessageString(text)
        return Request(message_id, text)
    if message_id in (MessageId.RESPONSE, MessageId.UNRECOGNIZED_REQUEST):
        return Response(message_id, data[HEADER.size:end])
    raise ProtocolError(f'unknown message id {message_id}', offset=0, field='message_id')
