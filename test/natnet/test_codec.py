"""Round trips of every NatNet record in 3.1, 4.1 and 4.2, and malformed bytes of every kind."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from skate_ros.core.errors import ProtocolError
from skate_ros.natnet import decoder, encoder
from skate_ros.natnet.packets import (AnalogData, Asset, AssetDescription, AssetMarker,
                                      CameraDescription, DeviceDescription,
                                      ForcePlateDescription, FrameOfData, LabeledMarker,
                                      MarkerDescription, MarkerSet, MarkerSetDescription,
                                      MessageId, MessageString, ModelDef, Request, Response,
                                      RigidBody, RigidBodyDescription, RigidBodyMarker,
                                      ServerInfo, Skeleton, SkeletonDescription)

VERSIONS = [(3, 1), (4, 1), (4, 2)]
# Values exactly representable in float32, so a round trip must give them back bit for bit.
FRAME = FrameOfData(
    frame_number=4711,
    marker_sets=(MarkerSet('skateboard', ((0.5, 0.25, -1.0), (1.5, 0.0, 2.0), (0.0, 0.0, 0.0))),
                 MarkerSet('all', ())),
    unlabeled_markers=((0.125, 0.5, 0.75),),
    rigid_bodies=(RigidBody(1, (1.0, 2.0, 3.0), (0.0, 0.0, 0.5, 0.75), 0.0009765625, 1),
                  RigidBody(2, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), 0.0, 0)),
    skeletons=(Skeleton(7, (RigidBody(70, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0, 1.0), 0.5, 1),)),
               Skeleton(8, ())),
    assets=(Asset(3, (RigidBody(31, (0.5, 0.5, 0.5), (0.0, 0.0, 0.0, 1.0), 0.25, 1),),
                  (AssetMarker(65537, (0.25, 0.5, 1.0), 0.015625, 0x04, 0.125),)),),
    labeled_markers=(LabeledMarker(65537, (0.5, 0.25, -1.0), 0.015625, 0x0C, 0.0625),
                     LabeledMarker(65539, (0.0, 0.0, 0.0), 0.015625, 0x01, 0.0)),
    force_plates=(AnalogData(1, ((1.0, 2.0, 3.0), (), (4.5,))),),
    devices=(AnalogData(2, ((-12.5,),)), AnalogData(3, ())),
    timecode=0x01020304, timecode_sub=5, timestamp=12.345678901234,
    stamp_mid_exposure=123456789012, stamp_data_received=123456800000,
    stamp_transmit=123456900000, precision_secs=12345, precision_fraction=0x80000000, params=2)

BOARD = RigidBodyDescription('board', 1, -1, (0.0, 0.5, 0.0),
                             (RigidBodyMarker((0.25, 0.0, 0.0), 1, 'front'),
                              RigidBodyMarker((-0.25, 0.0, 0.0), 2, 'rear')),
                             (0.0, 0.0, 0.5, 0.75))
PLATE = ForcePlateDescription(
    4, 'AMTI-1234', 0.5, 0.75, (0.25, 0.0, -0.125),
    tuple(tuple(float(12 * i + j) for j in range(12)) for i in range(12)),
    ((0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 0.75, 0.0), (0.0, 0.75, 0.0)), 2, 1,
    ('Fx', 'Fy', 'Fz', 'Mx', 'My', 'Mz'))
MODEL = ModelDef((
    MarkerSetDescription('skateboard', ('board', 'front', 'rear')),
    BOARD,
    SkeletonDescription('rider', 9, (RigidBodyDescription('hip', 91, -1, (0.0, 1.0, 0.0)),)),
    PLATE,
    DeviceDescription(1, 'FN', 'SN-1', 1, 2, ('FN',)),
    CameraDescription('cam1', (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0)),
    AssetDescription('board_asset', 1, 3, (BOARD,),
                     (MarkerDescription('front', 65537, (0.25, 0.0, 0.0), 0.015625, 4),)),
))


def _expected_frame(version):
    if version < (4, 1):  # no assets, no precision stamp below 4.1
        return FrameOfData(**{**{f: getattr(FRAME, f) for f in FRAME.__dataclass_fields__},
                              'assets': (), 'precision_secs': 0, 'precision_fraction': 0})
    return FRAME


def _model(version):
    """MODEL as ``version`` can carry it: assets from 4.1 (SDK 4.3 NatNetClient.py)."""
    if version >= (4, 1):
        return MODEL
    return ModelDef(tuple(d for d in MODEL.descriptions if not isinstance(d, AssetDescription)))


def _expected_rb(rb, version):
    names = version >= (4, 0)               # marker names in rigid bodies from 4.0
    quat = version >= (4, 2)                # orientation offset from 4.2
    return RigidBodyDescription(rb.name, rb.id, rb.parent_id, rb.offset, tuple(
        RigidBodyMarker(m.offset, m.active_label, m.name if names else '') for m in rb.markers),
        rb.orientation if quat else (0.0, 0.0, 0.0, 1.0))


def _expected_model(version):
    out = []
    for d in _model(version).descriptions:
        if isinstance(d, RigidBodyDescription):
            d = _expected_rb(d, version)
        elif isinstance(d, SkeletonDescription):
            d = SkeletonDescription(d.name, d.id, tuple(_expected_rb(rb, version)
                                                        for rb in d.rigid_bodies))
        elif isinstance(d, AssetDescription):
            d = AssetDescription(d.name, d.asset_type, d.id, tuple(
                _expected_rb(rb, version) for rb in d.rigid_bodies), d.markers)
        out.append(d)
    return ModelDef(tuple(out))


@pytest.mark.parametrize('version', VERSIONS)
def test_frame_round_trip(version):
    packet = encoder.encode_frame(FRAME, version)
    assert decoder.decode(packet, version) == _expected_frame(version)


def test_layouts_differ_by_the_41_additions():
    # 4.1 adds a byte count to each of the 7 older blocks, the asset block and the precision
    # stamp (2 x uint32)
    n31 = len(encoder.encode_frame(FRAME, (3, 1)))
    n41 = len(encoder.encode_frame(FRAME, (4, 1)))
    asset = 4 + 4 + 4 + 4 + 38 + 4 + 26   # count, n_bytes, id, n_rbs, rb, n_markers, marker
    assert n41 - n31 == 7 * 4 + asset + 8


@pytest.mark.parametrize('version', VERSIONS)
def test_modeldef_round_trip(version):
    packet = encoder.encode_modeldef(_model(version), version)
    assert decoder.decode(packet, version) == _expected_model(version)


@pytest.mark.parametrize('version', [(3, 0), (3, 1), (4, 0)])
def test_3x_modeldef_with_force_plates_and_devices_decodes_whole(version):
    # Before 4.1 descriptions carry no size: a force plate must be parsed to reach what follows
    # (the SDK samples parse it from 3.0: PacketClient.cpp 4.0, NatNetClient.py 4.3).
    model = ModelDef((PLATE, MODEL.descriptions[0], PLATE, MODEL.descriptions[4]))
    assert decoder.decode(encoder.encode_modeldef(model, version), version) == model


def test_42_rigid_body_description_is_16_bytes_longer_by_its_quaternion():
    one = ModelDef((BOARD,))
    b41, b42 = encoder.encode_modeldef(one, (4, 1)), encoder.encode_modeldef(one, (4, 2))
    assert len(b42) - len(b41) == 16
    # name, id, parent, offset, then qx qy qz qw (NatNetClient.py 4.3, 4_2_to_current)
    at = 4 + 4 + 8 + len(b'board\0') + 4 + 4 + 12
    assert struct.unpack_from('<4f', b42, at) == BOARD.orientation


def test_unknown_description_is_skipped_in_41_and_refused_in_31():
    body = b'\x01\x00\x00\x00' + struct.pack('<ii', 99, 5) + b'abcde'
    packet = struct.pack('<HH', MessageId.MODELDEF, len(body)) + body
    model = decoder.decode(packet, (4, 1))
    assert model.descriptions == () and model.skipped == ((99, 5),)
    body31 = b'\x01\x00\x00\x00' + struct.pack('<i', 99) + b'abcde'
    with pytest.raises(ProtocolError, match='type 99 is unknown in NatNet 3.1') as info:
        decoder.decode(struct.pack('<HH', 5, len(body31)) + body31, (3, 1))
    assert info.value.field == 'descriptions.type' and info.value.offset == 8


def test_server_info_and_commands_round_trip():
    info = ServerInfo('Motive', (3, 1, 0, 0), (4, 1, 0, 0), 10_000_000, 1511, True,
                      '239.255.42.99')
    assert decoder.decode(encoder.encode_server_info(info)) == info
    assert decoder.decode(encoder.encode_connect()) == Request(MessageId.CONNECT, 'Ping',
                                                            (4, 2, 0, 0))
    assert decoder.decode(encoder.encode_connect((3, 1))) == Request(MessageId.CONNECT, 'Ping',
                                                                  (3, 1, 0, 0))
    assert decoder.decode(encoder.encode_connect(None)).version is None
    assert decoder.decode(encoder.encode_keepalive()) == Request(MessageId.KEEPALIVE, '')
    assert decoder.decode(encoder.encode_message_string('hello')) == MessageString('hello')
    assert decoder.decode(encoder.encode_response(b'\x00\x00\x00\x00')) == Response(
        MessageId.RESPONSE, b'\x00\x00\x00\x00')


def test_server_info_of_any_version_decodes_and_a_pre_30_one_has_no_connection_info():
    # the version is judged by the client, which then says what to set (test_client.py)
    info = ServerInfo('Motive', (9, 0, 0, 0), (5, 0, 0, 0), 1, 1511, False)
    assert decoder.decode(encoder.encode_server_info(info)) == info
    sender = b'Old'.ljust(256, b'\0') + bytes((2, 0, 0, 0, 2, 9, 0, 0))  # sSender only
    old = decoder.decode(struct.pack('<HH', MessageId.SERVERINFO, len(sender)) + sender)
    assert old.version == (2, 9) and old.clock_frequency_hz == 0


def _sdk_connect(version):
    """CONNECT as the SDK 4.3 Python sample builds it: 270 bytes ('Ping', zeros, the
    version at 265) plus a NUL, n_bytes 271."""
    body = bytearray(270)
    body[0:4] = b'Ping'
    body[265:269] = bytes(version)
    body += b'\0'
    return struct.pack('<HH', MessageId.CONNECT, len(body)) + bytes(body)


def test_requests_in_every_form_the_sdk_clients_send():
    assert decoder.decode(_sdk_connect((4, 2, 0, 0))) == Request(MessageId.CONNECT, 'Ping',
                                                               (4, 2, 0, 0))
    assert decoder.decode(_sdk_connect((0, 0, 0, 0))).version is None
    assert decoder.decode(struct.pack('<HH', 0, 0)) == Request(MessageId.CONNECT, '')
    for mid in (MessageId.REQUEST_MODELDEF, MessageId.REQUEST_FRAMEOFDATA, MessageId.KEEPALIVE):
        bare = struct.pack('<HH', mid, 0)                 # PacketClient.cpp: header only
        python = bare + b'\0'                             # NatNetClient.py: n_bytes 0 + NUL
        assert decoder.decode(bare) == decoder.decode(python) == Request(mid, '')
    with pytest.raises(ProtocolError, match='header says 0 payload bytes, packet has 1'):
        decoder.decode(struct.pack('<HH', MessageId.KEEPALIVE, 0) + b'x')  # not padding
    with pytest.raises(ProtocolError, match='header says'):  # only requests may be padded
        decoder.decode(struct.pack('<HH', MessageId.SERVERINFO, 0) + b'\0')


@pytest.mark.parametrize('version', VERSIONS)
def test_truncation_at_every_offset_raises_protocol_error(version):
    packet = encoder.encode_frame(FRAME, version)
    for cut in range(len(packet)):
        # header left as is (says more than there is), and header fixed up to the cut
        for data in (packet[:cut],
                     struct.pack('<HH', 7, max(cut - 4, 0)) + packet[4:cut] if cut >= 4
                     else packet[:cut]):
            with pytest.raises(ProtocolError) as info:
                decoder.decode(data, version)
            assert info.value.field and info.value.offset is not None, (cut, str(info.value))
            assert 0 <= info.value.offset <= len(data)


@pytest.mark.parametrize('version', VERSIONS)
def test_truncated_modeldef_and_server_info_raise(version):
    for packet in (encoder.encode_modeldef(_model(version), version), encoder.encode_server_info(
            ServerInfo('M', (1, 0, 0, 0), (*version, 0, 0), 1000, 1511, False))):
        for cut in range(4, len(packet)):
            if packet[0] == MessageId.SERVERINFO and cut == 4 + 256 + 8:
                continue  # name and versions only: a whole pre-3.0 SERVERINFO
            data = struct.pack('<HH', packet[0], cut - 4) + packet[4:cut]
            with pytest.raises(ProtocolError) as info:
                decoder.decode(data, version)
            assert info.value.field is not None and info.value.offset is not None


def _patch_i32(packet: bytes, offset: int, value: int) -> bytes:
    return packet[:offset] + struct.pack('<i', value) + packet[offset + 4:]


@pytest.mark.parametrize('version', VERSIONS)
def test_counts_larger_than_the_packet(version):
    packet = encoder.encode_frame(FRAME, version)
    for value in (2**31 - 1, 1000, -1):
        with pytest.raises(ProtocolError, match='count') as info:
            decoder.decode(_patch_i32(packet, 8, value), version)
        assert info.value.field == 'marker_sets.count' and info.value.offset == 8


def test_41_byte_count_must_match_its_block():
    packet = encoder.encode_frame(FRAME, (4, 1))
    (n_bytes,) = struct.unpack_from('<i', packet, 12)
    for value in (n_bytes - 1, n_bytes + 1, 2**31 - 1, -5):
        with pytest.raises(ProtocolError, match='byte count') as info:
            decoder.decode(_patch_i32(packet, 12, value), (4, 1))
        assert info.value.field == 'marker_sets.n_bytes'


def test_end_of_data_trailing_bytes_and_header_mismatch():
    packet = encoder.encode_frame(FRAME, (3, 1))
    with pytest.raises(ProtocolError, match='end-of-data tag is 7'):
        decoder.decode(_patch_i32(packet, len(packet) - 4, 7), (3, 1))
    longer = struct.pack('<HH', 7, len(packet) - 4 + 2) + packet[4:] + b'\0\0'
    with pytest.raises(ProtocolError, match='2 bytes after the end of data'):
        decoder.decode(longer, (3, 1))
    with pytest.raises(ProtocolError, match='header says') as info:
        decoder.decode(packet + b'\0', (3, 1))
    assert info.value.field == 'n_bytes' and info.value.offset == 2


def test_strings_must_end_and_be_utf8():
    body = struct.pack('<ii', 1, 0) + b'abc'   # one marker set whose name never ends
    with pytest.raises(ProtocolError, match='not NUL-terminated') as info:
        decoder.decode(struct.pack('<HH', 5, len(body)) + body, (3, 1))
    assert info.value.field.endswith('.name') and info.value.offset == 12
    packet = encoder.encode_modeldef(ModelDef((MarkerSetDescription('ab', ()),)), (3, 1))
    bad = packet.replace(b'ab\0', b'\xff\xfe\0')
    with pytest.raises(ProtocolError, match='not UTF-8'):
        decoder.decode(bad, (3, 1))


def test_unknown_id_short_packet_and_missing_version():
    with pytest.raises(ProtocolError, match='unknown message id 77') as info:
        decoder.decode(struct.pack('<HH', 77, 0))
    assert info.value.field == 'message_id'
    with pytest.raises(ProtocolError, match='shorter than the 4-byte header'):
        decoder.decode(b'\x07\x00')
    with pytest.raises(ProtocolError, match='feed SERVERINFO first'):
        decoder.decode(encoder.encode_frame(FRAME, (3, 1)))


@pytest.mark.parametrize('version', VERSIONS)
def test_random_garbage_never_escapes_as_another_exception(version):
    rng = np.random.default_rng(1)
    real = encoder.encode_frame(FRAME, version)
    decoded = 0
    for _ in range(2000):
        n = int(rng.integers(0, len(real)))
        body = rng.bytes(n)
        if rng.random() < 0.5:   # mutate a real frame instead: harder to reject
            body = bytearray(real[4:])
            for i in rng.integers(0, len(body), size=3):
                body[i] = int(rng.integers(0, 256))
            body = bytes(body)
        try:
            decoder.decode(struct.pack('<HH', 7, len(body)) + body, version)
            decoded += 1
        except ProtocolError as exc:
            assert exc.field is not None and exc.offset is not None
    assert decoded < 2000  # most mutations must be caught (a flip inside a float is valid)


def test_encoder_refuses_what_does_not_fit():
    with pytest.raises(ProtocolError, match='does not fit one packet'):
        encoder.encode_frame(FrameOfData(1, unlabeled_markers=((0.0, 0.0, 0.0),) * 6000), (3, 1))
    with pytest.raises(ProtocolError, match='NUL'):
        encoder.encode_modeldef(ModelDef((MarkerSetDescription('a\0b', ()),)), (3, 1))
