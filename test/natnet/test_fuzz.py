"""Property-based checks (hypothesis) of the NatNet input classes: any datagram a server or a
client receives, any frame suffix, any sender."""
from __future__ import annotations

import math
import struct

from hypothesis import HealthCheck, given, settings, strategies as st

from skate_ros.core.errors import DataError, ProtocolError
from skate_ros.natnet import decoder, encoder
from skate_ros.natnet.client import ClientParams, ClientProtocol, NatNetVersionError
from skate_ros.natnet.packets import (MessageId,
                                      DeviceDescription, FrameOfData, MarkerSet,
                                      MarkerSetDescription, ModelDef, ServerInfo)
from skate_ros.natnet.transport import Datagram, UdpTransport

FAST = settings(max_examples=200, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])
PARAMS = ClientParams.load()
MODEL = ModelDef((MarkerSetDescription('skateboard', ('board', 'front', 'rear')),
                  DeviceDescription(4, 'FN', channel_names=('FN',))))
REQUESTS = [MessageId.CONNECT, MessageId.REQUEST, MessageId.REQUEST_MODELDEF,
            MessageId.REQUEST_FRAMEOFDATA, MessageId.KEEPALIVE, MessageId.DISCONNECT]


@FAST
@given(st.sampled_from(REQUESTS), st.integers(0, 300), st.binary(max_size=300))
def test_any_request_bytes_decode_or_raise_protocol_error(mid, n_bytes, body):
    packet = struct.pack('<HH', mid, min(n_bytes, 0xFFFF)) + body
    try:
        request = decoder.decode(packet)
    except ProtocolError:
        return
    assert request.message_id == mid
    if request.version is not None:     # a version asked for is 4 bytes, not all zero
        assert len(request.version) == 4 and any(request.version)


def _ready():
    proto = ClientProtocol(PARAMS)
    proto.feed(encoder.encode_server_info(ServerInfo('M', (3, 2, 0, 0), (4, 2, 0, 0), 10**7,
                                                   1511, False)))
    proto.feed(encoder.encode_modeldef(MODEL, (4, 2)))
    return proto


@FAST
@given(st.integers(-2**31, 2**31 - 1), st.floats(allow_nan=True, allow_infinity=True),
       st.integers(0, 2**64 - 1), st.integers(0, 2**64 - 1))
def test_any_frame_number_timestamp_and_ticks_never_escape_the_decoder(number, stamp, mid,
                                                                       transmit):
    proto = _ready()
    frame = encoder.encode_frame(FrameOfData(number, (MarkerSet('skateboard', ((1.0, 2.0, 3.0),
                                                                         (0.0, 0.0, 0.0),
                                                                         (4.0, 5.0, 6.0))),),
                                           timestamp=stamp, stamp_mid_exposure=mid,
                                           stamp_transmit=transmit), (4, 2))
    for out in proto.feed(frame):       # never raises: at most a counted per-frame error
        assert math.isfinite(out.stamp_s)
    assert proto.stats.frames + proto.stats.bad_stamps == 1


@FAST
@given(st.lists(st.tuples(st.binary(min_size=4, max_size=400),
                          st.integers(1, 65535)), max_size=20))
def test_datagrams_from_any_other_port_never_reach_the_decoder(datagrams):
    transport = UdpTransport('127.0.0.1', 1510)
    try:
        for data, port in datagrams:
            if port == 1510:
                port = 1509
            assert not transport.accept(Datagram(data, ('127.0.0.1', port), False))
        assert transport.foreign == len(datagrams)
        assert transport.accept(Datagram(b'', ('127.0.0.1', 1510), False))
    finally:
        transport.close()


@FAST
@given(st.binary(max_size=600))
def test_any_datagram_fed_to_a_ready_client_raises_only_documented_errors(data):
    proto = _ready()
    try:
        proto.feed(data)
    except (ProtocolError, NatNetVersionError, DataError):
        pass
