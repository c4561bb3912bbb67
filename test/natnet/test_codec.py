"""Round trips of every NatNet record in 3.1 and 4.1, and malformed bytes of every kind."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from skate_ros.core.errors import ProtocolError
from skate_ros.natnet import codec
from skate_ros.natnet.packets import (AnalogData, Asset, AssetMarker, CameraDescription,
                                      DeviceDescription, FrameOfData, LabeledMarker, MarkerSet,
                                      MarkerSetDescription, MessageId, MessageString, ModelDef,
                                      Request, Response, RigidBody, RigidBodyDescription,
                                      RigidBodyMarker, ServerInfo, Skeleton,
                                      SkeletonDescription)

VERSIONS = [(3, 1), (4, 1)]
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

MODEL = ModelDef((
    MarkerSetDescription('skateboard', ('board', 'front', 'rear')),
    RigidBodyDescription('board', 1, -1, (0.0, 0.5, 0.0),
                         (RigidBodyMarker((0.25, 0.0, 0.0), 1, 'front'),
                          RigidBodyMarker((-0.25, 0.0, 0.0), 2, 'rear'))),
    SkeletonDescription('rider', 9, (RigidBodyDescription('hip', 91, -1, (0.0, 1.0, 0.0)),)),
    DeviceDescription(1, 'FN', 'SN-1', 1, 2, ('FN',)),
    CameraDescription('cam1', (1.0, 2.0, 3.0), (0.0, 0.0, 0.0, 1.0)),
))


def _expected_frame(version):
    if version < (4, 1):  # no assets, no precision stamp below 4.1
        return FrameOfData(**{**{f: getattr(FRAME, f) for f in FRAME.__dataclass_fields__},
                              'assets': (), 'precision_secs': 0, 'precision_fraction': 0})
    return FRAME


def _expected_model(version):
    if version >= (4, 0):
        return MODEL
    descs = list(MODEL.descriptions)  # marker names in rigid bodies exist from 4.0 only
    rb = descs[1]
    descs[1] = RigidBodyDescription(rb.name, rb.id, rb.parent_id, rb.offset, tuple(
        RigidBodyMarker(m.offset, m.active_label, '') for m in rb.markers))
    return ModelDef(tuple(descs))


@pytest.mark.parametrize('version', VERSIONS)
def test_frame_round_trip(version):
    packet = codec.encode_frame(FRAME, version)
    assert codec.decode(packet, version) == _expected_frame(version)


def test_layouts_differ_by_the_41_additions():
    # 4.1 adds a byte count to each of the 7 older blocks, the asset block and the precision
    # stamp (2 x uint32)
    n31 = len(codec.encode_frame(FRAME, (3, 1)))
    n41 = len(codec.encode_frame(FRAME, (4, 1)))
    asset = 4 + 4 + 4 + 4 + 38 + 4 + 26   # count, n_bytes, id, n_rbs, rb, n_markers, marker
    assert n41 - n31 == 7 * 4 + asset + 8


@pytest.mark.parametrize('version', VERSIONS)
def test_modeldef_round_trip(version):
    packet = codec.encode_modeldef(MODEL, version)
    assert codec.decode(packet, version) == _expected_model(version)


def test_unknown_description_is_skipped_in_41_and_refused_in_31():
    body = b'\x01\x00\x00\x00' + struct.pack('<ii', 3, 5) + b'abcde'
    packet = struct.pack('<HH', MessageId.MODELDEF, len(body)) + body
    model = codec.decode(packet, (4, 1))
    assert model.descriptions == () and model.skipped == ((3, 5),)
    body31 = b'\x01\x00\x00\x00' + struct.pack('<i', 3) + b'abcde'
    with pytest.raises(ProtocolError, match='type 3 is not supported') as info:
        codec.decode(struct.pack('<HH', 5, len(body31)) + body31, (3, 1))
    assert info.value.field == 'descriptions.type' and info.value.offset == 8


def test_server_info_and_commands_round_trip():
    info = ServerInfo('Motive', (3, 1, 0, 0), (4, 1, 0, 0), 10_000_000, 1511, True,
                      '239.255.42.99')
    assert codec.decode(codec.encode_server_info(info)) == info
    assert codec.decode(codec.encode_connect()) == Request(MessageId.CONNECT, 'Ping')
    assert codec.decode(codec.encode_keepalive()) == Request(MessageId.KEEPALIVE, '')
    assert codec.decode(codec.encode_message_string('hello')) == MessageString('hello')
    assert codec.decode(codec.encode_response(b'\x00\x00\x00\x00')) == Response(
        MessageId.RESPONSE, b'\x00\x00\x00\x00')


def test_server_info_with_unsupported_version_is_refused():
    info = ServerInfo('Old', (2, 0, 0, 0), (2, 9, 0, 0), 1, 1511, False)
    with pytest.raises(ProtocolError, match='NatNet 2.9 is not supported') as info_:
        codec.decode(codec.encode_server_info(info))
    assert info_.value.field == 'natnet_version' and info_.value.offset == 4 + 256 + 4


@pytest.mark.parametrize('version', VERSIONS)
def test_truncation_at_every_offset_raises_protocol_error(version):
    packet = codec.encode_frame(FRAME, version)
    for cut in range(len(packet)):
        # header left as is (says more than there is), and header fixed up to the cut
        for data in (packet[:cut],
                     struct.pack('<HH', 7, max(cut - 4, 0)) + packet[4:cut] if cut >= 4
                     else packet[:cut]):
            with pytest.raises(ProtocolError) as info:
                codec.decode(data, version)
            assert info.value.field and info.value.offset is not None, (cut, str(info.value))
            assert 0 <= info.value.offset <= len(data)


@pytest.mark.parametrize('version', VERSIONS)
def test_truncated_modeldef_and_server_info_raise(version):
    for packet in (codec.encode_modeldef(MODEL, version), codec.encode_server_info(
            ServerInfo('M', (1, 0, 0, 0), (*version, 0, 0), 1000, 1511, False))):
        for cut in range(4, len(packet)):
            data = struct.pack('<HH', packet[0], cut - 4) + packet[4:cut]
            with pytest.raises(ProtocolError) as info:
                codec.decode(data, version)
            assert info.value.field is not None and info.value.offset is not None


def _patch_i32(packet: bytes, offset: int, value: int) -> bytes:
    return packet[:offset] + struct.pack('<i', value) + packet[offset + 4:]


@pytest.mark.parametrize('version', VERSIONS)
def test_counts_larger_than_the_packet(version):
    packet = codec.encode_frame(FRAME, version)
    for value in (2**31 - 1, 1000, -1):
        with pytest.raises(ProtocolError, match='count') as info:
            codec.decode(_patch_i32(packet, 8, value), version)
        assert info.value.field == 'marker_sets.count' and info.value.offset == 8


def test_41_byte_count_must_match_its_block():
    packet = codec.encode_frame(FRAME, (4, 1))
    (n_bytes,) = struct.unpack_from('<i', packet, 12)
    for value in (n_bytes - 1, n_bytes + 1, 2**31 - 1, -5):
        with pytest.raises(ProtocolError, match='byte count') as info:
            codec.decode(_patch_i32(packet, 12, value), (4, 1))
        assert info.value.field == 'marker_sets.n_bytes'


def test_end_of_data_trailing_bytes_and_header_mismatch():
    packet = codec.encode_frame(FRAME, (3, 1))
    with pytest.raises(ProtocolError, match='end-of-data tag is 7'):
        codec.decode(_patch_i32(packet, len(packet) - 4, 7), (3, 1))
    longer = struct.pack('<HH', 7, len(packet) - 4 + 2) + packet[4:] + b'\0\0'
    with pytest.raises(ProtocolError, match='2 bytes after the end of data'):
        codec.decode(longer, (3, 1))
    with pytest.raises(ProtocolError, match='header says') as info:
        codec.decode(packet + b'\0', (3, 1))
    assert info.value.field == 'n_bytes' and info.value.offset == 2


def test_strings_must_end_and_be_utf8():
    body = struct.pack('<ii', 1, 0) + b'abc'   # one marker set whose name never ends
    with pytest.raises(ProtocolError, match='not NUL-terminated') as info:
        codec.decode(struct.pack('<HH', 5, len(body)) + body, (3, 1))
    assert info.value.field.endswith('.name') and info.value.offset == 12
    packet = codec.encode_modeldef(ModelDef((MarkerSetDescription('ab', ()),)), (3, 1))
    bad = packet.replace(b'ab\0', b'\xff\xfe\0')
    with pytest.raises(ProtocolError, match='not UTF-8'):
        codec.decode(bad, (3, 1))


def test_unknown_id_short_packet_and_missing_version():
    with pytest.raises(ProtocolError, match='unknown message id 77') as info:
        codec.decode(struct.pack('<HH', 77, 0))
    assert info.value.field == 'message_id'
    with pytest.raises(ProtocolError, match='shorter than the 4-byte header'):
        codec.decode(b'\x07\x00')
    with pytest.raises(ProtocolError, match='feed SERVERINFO first'):
        codec.decode(codec.encode_frame(FRAME, (3, 1)))


@pytest.mark.parametrize('version', VERSIONS)
def test_random_garbage_never_escapes_as_another_exception(version):
    rng = np.random.default_rng(1)
    real = codec.encode_frame(FRAME, version)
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
            codec.decode(struct.pack('<HH', 7, len(body)) + body, version)
            decoded += 1
        except ProtocolError as exc:
            assert exc.field is not None and exc.offset is not None
    assert decoded < 2000  # most mutations must be caught (a flip inside a float is valid)


def test_encoder_refuses_what_does_not_fit():
    with pytest.raises(ProtocolError, match='does not fit one packet'):
        codec.encode_frame(FrameOfData(1, unlabeled_markers=((0.0, 0.0, 0.0),) * 6000), (3, 1))
    with pytest.raises(ProtocolError, match='NUL'):
        codec.encode_modeldef(ModelDef((MarkerSetDescription('a\0b', ()),)), (3, 1))
