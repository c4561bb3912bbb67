"""Sans-IO NatNet decoding: :func:`decode` reads one packet into its record.

The decoder checks every length before it slices: counts are bounded by the bytes left, each
4.1 byte count must match the block it announces, strings must end inside the packet, and the
header's ``n_bytes`` must equal the payload size. Any violation raises exactly one
:class:`~skate_ros.core.errors.ProtocolError` with the byte ``offset`` (from the start of the
packet, header included) and the ``field`` being read; nothing else escapes.
"""
from __future__ import annotations

import struct

from skate_ros.core.errors import ProtocolError
from .packets import (ASSETS_SINCE, BYTE_COUNTS_SINCE, CONNECT_VERSION_AT, HEADER,
                      MAX_STRING_BYTES, PRECISION_STAMP_SINCE, RB_DESC_ORIENTATION_SINCE,
                      RB_MARKER_NAMES_SINCE, SERVER_NAME_BYTES, SUPPORTED_TEXT, AnalogData, Asset,
                      AssetDescription, AssetMarker, CameraDescription, DescriptionType,
                      DeviceDescription, ForcePlateDescription, FrameOfData, LabeledMarker,
                      MarkerDescription, MarkerSet, MarkerSetDescription, MessageId, MessageString,
                      ModelDef, Request, Response, RigidBody, RigidBodyDescription,
                      RigidBodyMarker, ServerInfo, Skeleton, SkeletonDescription, Version,
                      version_supported, version_text)
from .wire import (CAMERA, F32, I32, LABELED, MARKER_DESC, PLATE_GEOMETRY, PLATE_TYPES, PRECISION,
                   QUAT, RB_DESC, REQUEST_IDS, RIGID, SERVER_TAIL, SERVER_VERSIONS, SUFFIX, TAIL,
                   VEC3)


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
        return self.take(I32, field)[0]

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
                 for v in r.array(RIGID, n, field))


def _labeled(r: _Reader, n: int, field: str, cls=LabeledMarker) -> tuple:
    return tuple(cls(v[0], v[1:4], v[4], v[5], v[6]) for v in r.array(LABELED, n, field))


def _analog_block(r: _Reader, n: int, field: str) -> tuple[AnalogData, ...]:
    items = []
    for _ in range(n):
        ident = r.i32(f'{field}.id')
        channels = []
        for _ in range(r.count(f'{field}.n_channels', 4)):
            k = r.count(f'{field}.n_frames', 4)
            channels.append(tuple(v[0] for v in r.array(F32, k, f'{field}.samples')))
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
        k = r.count(f'{field}.n_markers', VEC3.size)
        sets.append(MarkerSet(name, r.array(VEC3, k, f'{field}.positions')))
    return tuple(sets)


def _skeletons(r: _Reader, n: int, field: str) -> tuple[Skeleton, ...]:
    out = []
    for _ in range(n):
        ident = r.i32(f'{field}.id')
        k = r.count(f'{field}.n_rigid_bodies', RIGID.size)
        out.append(Skeleton(ident, _rigid_bodies(r, k, f'{field}.rigid_bodies')))
    return tuple(out)


def _assets(r: _Reader, n: int, field: str) -> tuple[Asset, ...]:
    out = []
    for _ in range(n):
        ident = r.i32(f'{field}.id')
        k = r.count(f'{field}.n_rigid_bodies', RIGID.size)
        bodies = _rigid_bodies(r, k, f'{field}.rigid_bodies')
        k = r.count(f'{field}.n_markers', LABELED.size)
        out.append(Asset(ident, bodies, _labeled(r, k, f'{field}.markers', AssetMarker)))
    return tuple(out)


def decode_frame(buf: bytes, version: Version, pos: int = 4, end: int | None = None
                 ) -> FrameOfData:
    """Decode a FRAMEOFDATA payload starting at ``pos`` (after the header) in ``version``."""
    r = _Reader(buf, pos, len(buf) if end is None else end)
    number = r.i32('frame_number')
    marker_sets = _section(r, version, 'marker_sets', 4 + 1, _marker_sets)
    unlabeled = _section(r, version, 'unlabeled_markers', VEC3.size,
                         lambda rr, n, f: rr.array(VEC3, n, f))
    bodies = _section(r, version, 'rigid_bodies', RIGID.size, _rigid_bodies)
    skeletons = _section(r, version, 'skeletons', 8, _skeletons)
    assets = (_section(r, version, 'assets', 12, _assets)
              if version >= ASSETS_SINCE else ())
    labeled = _section(r, version, 'labeled_markers', LABELED.size, _labeled)
    plates = _section(r, version, 'force_plates', 8, _analog_block)
    devices = _section(r, version, 'devices', 8, _analog_block)
    code, sub, stamp, mid, received, transmit = r.take(SUFFIX, 'suffix.timestamps')
    secs = frac = 0
    if version >= PRECISION_STAMP_SINCE:
        secs, frac = r.take(PRECISION, 'suffix.precision_timestamp')
    params, eod = r.take(TAIL, 'suffix.params')
    if eod != 0:
        r.fail(f'end-of-data tag is {eod}, expected 0', 'suffix.end_of_data', r.pos - 4)
    if r.pos != r.end:
        r.fail(f'{r.end - r.pos} bytes after the end of data', 'suffix.end_of_data')
    return FrameOfData(number, marker_sets, unlabeled, bodies, skeletons, assets, labeled,
                       plates, devices, code, sub, stamp, mid, received, transmit, secs, frac,
                       params)


def _rb_description_read(r: _Reader, version: Version, field: str) -> RigidBodyDescription:
    name = r.string(f'{field}.name')
    ident, parent, *offset = r.take(RB_DESC, f'{field}.id')
    orientation = ((0.0, 0.0, 0.0, 1.0) if version < RB_DESC_ORIENTATION_SINCE
                   else r.take(QUAT, f'{field}.orientation'))
    n = r.count(f'{field}.n_markers', 16)
    offsets = r.array(VEC3, n, f'{field}.marker_offsets')
    labels = [v[0] for v in r.array(I32, n, f'{field}.active_labels')]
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
        n = r.count(f'{field}.n_rigid_bodies', 1 + RB_DESC.size + 4)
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
        v = r.take(CAMERA, f'{field}.pose')
        return CameraDescription(name, v[0:3], v[3:7])
    if kind == DescriptionType.FORCE_PLATE:
        ident = r.i32(f'{field}.id')
        serial = r.string(f'{field}.serial')
        g = r.take(PLATE_GEOMETRY, f'{field}.geometry')
        cal = tuple(tuple(g[5 + 12 * i:17 + 12 * i]) for i in range(12))
        corners = tuple(tuple(g[149 + 3 * i:152 + 3 * i]) for i in range(4))
        plate_type, ctype = r.take(PLATE_TYPES, f'{field}.plate_type')
        n = r.count(f'{field}.n_channels', 1)
        return ForcePlateDescription(ident, serial, g[0], g[1], tuple(g[2:5]), cal, corners,
                                     plate_type, ctype, tuple(
                                         r.string(f'{field}.channel_names') for _ in range(n)))
    if kind == DescriptionType.ASSET and version >= ASSETS_SINCE:
        name = r.string(f'{field}.name')
        asset_type = r.i32(f'{field}.asset_type')
        ident = r.i32(f'{field}.id')
        n = r.count(f'{field}.n_rigid_bodies', 1 + RB_DESC.size + 4)
        bodies = tuple(_rb_description_read(r, version, f'{field}.rigid_bodies')
                       for _ in range(n))
        n = r.count(f'{field}.n_markers', 1 + MARKER_DESC.size)
        markers = []
        for _ in range(n):
            mname = r.string(f'{field}.markers.name')
            v = r.take(MARKER_DESC, f'{field}.markers')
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
    if r.end - r.pos == SERVER_VERSIONS.size:   # sSender only: no connection info
        v = r.take(SERVER_VERSIONS, 'server_info')
        return ServerInfo(name, tuple(v[0:4]), tuple(v[4:8]))
    v = r.take(SERVER_TAIL, 'server_info')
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
