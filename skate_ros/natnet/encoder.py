"""Sans-IO NatNet encoding: ``encode_*`` functions build the packets a server or a client sends.

Every length is checked before it is written (names shorter than the string limit and without
NUL, payloads that fit one packet); a violation raises
:class:`~skate_ros.core.errors.ProtocolError` naming the ``field``.
"""
from __future__ import annotations

import struct
from typing import Sequence

from skate_ros.core.errors import ProtocolError
from .packets import (ASSETS_SINCE, BYTE_COUNTS_SINCE, CONNECT_PAYLOAD_BYTES, CONNECT_SENDER_BYTES,
                      HEADER, MAX_PAYLOAD_BYTES, MAX_STRING_BYTES, NEWEST_VERSION,
                      PRECISION_STAMP_SINCE, RB_DESC_ORIENTATION_SINCE, RB_MARKER_NAMES_SINCE,
                      SERVER_NAME_BYTES, AnalogData, AssetDescription, CameraDescription,
                      DescriptionType, DeviceDescription, ForcePlateDescription, FrameOfData,
                      MarkerSetDescription, MessageId, ModelDef, RigidBody, RigidBodyDescription,
                      ServerInfo, SkeletonDescription, Version, version_text)
from .wire import (CAMERA, I32, LABELED, MARKER_DESC, PLATE_GEOMETRY, PLATE_TYPES, PRECISION, QUAT,
                   RB_DESC, RIGID, SERVER_TAIL, SUFFIX, TAIL, VEC3)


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
    payload = name.ljust(SERVER_NAME_BYTES, b'\0') + SERVER_TAIL.pack(
        *info.app_version, *info.natnet_version, info.clock_frequency_hz, info.data_port,
        1 if info.multicast else 0, *addr)
    return _packet(MessageId.SERVERINFO, payload)


def _sized(out: bytearray, version: Version, count: int, body: bytes | bytearray) -> None:
    # count, then (4.1+) the byte count of the elements, then the elements
    out += I32.pack(count)
    if version >= BYTE_COUNTS_SINCE:
        out += I32.pack(len(body))
    out += body


def _rigid(rb: RigidBody) -> bytes:
    return RIGID.pack(rb.id, *rb.position, *rb.orientation, rb.mean_error, rb.params)


def _rb_description(desc: RigidBodyDescription, version: Version) -> bytes:
    out = bytearray(_cstr(desc.name))
    out += RB_DESC.pack(desc.id, desc.parent_id, *desc.offset)
    if version >= RB_DESC_ORIENTATION_SINCE:
        out += QUAT.pack(*desc.orientation)
    out += I32.pack(len(desc.markers))
    for m in desc.markers:
        out += VEC3.pack(*m.offset)
    for m in desc.markers:
        out += I32.pack(m.active_label)
    if version >= RB_MARKER_NAMES_SINCE:
        for m in desc.markers:
            out += _cstr(m.name)
    return bytes(out)


def _description(desc, version: Version) -> tuple[int, bytes]:
    if isinstance(desc, MarkerSetDescription):
        body = _cstr(desc.name) + I32.pack(len(desc.marker_names))
        return DescriptionType.MARKER_SET, body + b''.join(map(_cstr, desc.marker_names))
    if isinstance(desc, RigidBodyDescription):
        return DescriptionType.RIGID_BODY, _rb_description(desc, version)
    if isinstance(desc, SkeletonDescription):
        body = _cstr(desc.name) + I32.pack(desc.id) + I32.pack(len(desc.rigid_bodies))
        return DescriptionType.SKELETON, body + b''.join(
            _rb_description(rb, version) for rb in desc.rigid_bodies)
    if isinstance(desc, DeviceDescription):
        body = (_cstr(desc.name) + _cstr(desc.serial)
                + struct.pack('<iii', desc.device_type, desc.channel_data_type,
                              len(desc.channel_names)))
        return DescriptionType.DEVICE, (I32.pack(desc.id) + body
                                        + b''.join(map(_cstr, desc.channel_names)))
    if isinstance(desc, CameraDescription):
        return DescriptionType.CAMERA, (_cstr(desc.name)
                                        + CAMERA.pack(*desc.position, *desc.orientation))
    if isinstance(desc, ForcePlateDescription):
        body = bytearray(I32.pack(desc.id) + _cstr(desc.serial))
        cal = [float(v) for row in desc.cal_matrix for v in row]
        corners = [float(v) for corner in desc.corners for v in corner]
        if len(cal) != 144 or len(corners) != 12:
            raise ProtocolError('force plate needs a 12x12 calibration matrix and 4 corners',
                                field='descriptions')
        body += PLATE_GEOMETRY.pack(desc.width, desc.length, *desc.origin, *cal, *corners)
        body += PLATE_TYPES.pack(desc.plate_type, desc.channel_data_type)
        body += I32.pack(len(desc.channel_names)) + b''.join(map(_cstr, desc.channel_names))
        return DescriptionType.FORCE_PLATE, bytes(body)
    if isinstance(desc, AssetDescription):
        if version < ASSETS_SINCE:
            raise ProtocolError(f'asset descriptions need NatNet {version_text(ASSETS_SINCE)}+',
                                field='descriptions')
        body = bytearray(_cstr(desc.name) + struct.pack('<iii', desc.asset_type, desc.id,
                                                        len(desc.rigid_bodies)))
        body += b''.join(_rb_description(rb, version) for rb in desc.rigid_bodies)
        body += I32.pack(len(desc.markers))
        for m in desc.markers:
            body += _cstr(m.name) + MARKER_DESC.pack(m.id, *m.position, m.size, m.params)
        return DescriptionType.ASSET, bytes(body)
    raise ProtocolError(f'cannot encode a {type(desc).__name__} description',
                        field='descriptions')


def encode_modeldef(model: ModelDef, version: Version) -> bytes:
    """MODELDEF: description count, then per description its type, (4.1+) size, body."""
    out = bytearray(I32.pack(len(model.descriptions)))
    for desc in model.descriptions:
        kind, body = _description(desc, version)
        out += I32.pack(kind)
        if version >= BYTE_COUNTS_SINCE:
            out += I32.pack(len(body))
        out += body
    return _packet(MessageId.MODELDEF, out)


def _analog(items: Sequence[AnalogData]) -> bytes:
    out = bytearray()
    for item in items:
        out += I32.pack(item.id) + I32.pack(len(item.channels))
        for samples in item.channels:
            out += I32.pack(len(samples)) + struct.pack(f'<{len(samples)}f', *samples)
    return bytes(out)


def encode_frame(frame: FrameOfData, version: Version) -> bytes:
    """FRAMEOFDATA in the ``version`` layout (assets and precision stamp only in 4.1+)."""
    out = bytearray(I32.pack(frame.frame_number))
    body = bytearray()
    for ms in frame.marker_sets:
        body += _cstr(ms.name) + I32.pack(len(ms.positions))
        for p in ms.positions:
            body += VEC3.pack(*p)
    _sized(out, version, len(frame.marker_sets), body)
    _sized(out, version, len(frame.unlabeled_markers),
           b''.join(VEC3.pack(*p) for p in frame.unlabeled_markers))
    _sized(out, version, len(frame.rigid_bodies), b''.join(map(_rigid, frame.rigid_bodies)))
    _sized(out, version, len(frame.skeletons), b''.join(
        I32.pack(sk.id) + I32.pack(len(sk.rigid_bodies)) + b''.join(map(_rigid, sk.rigid_bodies))
        for sk in frame.skeletons))
    if version >= ASSETS_SINCE:
        body = bytearray()
        for asset in frame.assets:
            body += I32.pack(asset.id) + I32.pack(len(asset.rigid_bodies))
            body += b''.join(map(_rigid, asset.rigid_bodies))
            body += I32.pack(len(asset.markers))
            body += b''.join(LABELED.pack(m.id, *m.position, m.size, m.params, m.residual)
                             for m in asset.markers)
        _sized(out, version, len(frame.assets), body)
    _sized(out, version, len(frame.labeled_markers), b''.join(
        LABELED.pack(m.id, *m.position, m.size, m.params, m.residual)
        for m in frame.labeled_markers))
    _sized(out, version, len(frame.force_plates), _analog(frame.force_plates))
    _sized(out, version, len(frame.devices), _analog(frame.devices))
    out += SUFFIX.pack(frame.timecode, frame.timecode_sub, frame.timestamp,
                        frame.stamp_mid_exposure, frame.stamp_data_received, frame.stamp_transmit)
    if version >= PRECISION_STAMP_SINCE:
        out += PRECISION.pack(frame.precision_secs, frame.precision_fraction)
    out += TAIL.pack(frame.params, 0)
    return _packet(MessageId.FRAMEOFDATA, out)
