"""The simulator and the receiver over real UDP sockets on 127.0.0.1 (ephemeral ports)."""
from __future__ import annotations

import dataclasses
import math
import socket
import struct
import time

import numpy as np
import pytest

from skate_ros.core.errors import DataError, ParameterError
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.natnet import decoder, encoder
from skate_ros.natnet.packets import MessageId, Response
from skate_ros.natnet.receiver import NatNetReceiver
from skate_ros.natnet.server import FaultParams, NatNetServer, ServerParams
from skate_ros.natnet.transport import NatNetTimeoutError

LABELS = ('board', 'front', 'rear')


def make_frames(n: int = 40, first: int = 100, rate_hz: float = 120.0, occlude_every: int = 0,
                labels: tuple[str, ...] = LABELS) -> list[MarkerFrame]:
    """Board-like frames: markers 0.3 m apart moving along x, force a ramp; every
    ``occlude_every``-th frame hides the last marker (NaN row)."""
    frames = []
    for i in range(n):
        t = i / rate_hz
        pos = np.array([[0.5 * t, 0.01 * i, 0.02], [0.5 * t + 0.3, -0.1, 0.03],
                        [0.5 * t - 0.3, 0.1, 0.04]])[:len(labels)]
        if occlude_every and i % occlude_every == 0:
            pos[-1] = np.nan
        frames.append(MarkerFrame(first + i, t, labels, pos, 2.5 * i - 10.0))
    return frames


def float32_world(pos: np.ndarray) -> np.ndarray:
    """What a Z-up-metre position becomes after a float32 trip through a Y-up metre stream
    (the Y-up swap and sign flip are exact, so only the float32 rounding remains)."""
    return np.asarray(pos, dtype=np.float32).astype(float)


RATE_HZ = 500.0   # fast enough to keep the suite short, slow enough for 2 busy cores
BUDGET_S = 10.0   # give-up time for a run, not a timing assertion


def _asking(version) -> dict:
    """Receiver overrides that ask for ``version`` ('4.1')."""
    major, minor = (int(v) for v in str(version).split('.'))
    return {'natnet_major': major, 'natnet_minor': minor}


def _serve(frames, version, faults=None, labels=None, rx_labels=None, **kw):
    server = NatNetServer(frames, labels, RATE_HZ, '127.0.0.1', 0, 0, version=version,
                          faults=faults, **kw).start()
    rx_kw = {k: kw[k] for k in ('up_axis', 'length_unit') if k in kw}
    rx_kw.update(_asking(version or '4.2'))
    try:
        with NatNetReceiver('127.0.0.1', server.ports[0], labels=rx_labels, **rx_kw) as rx:
            rx.connect(2.0)
            got = []
            deadline = time.monotonic() + BUDGET_S
            while not server.done.is_set() and time.monotonic() < deadline:
                got += rx.poll(0.02)
            got += rx.poll(0.05)   # the last datagrams in flight
            return got, rx.stats, server
    finally:
        server.stop()


@pytest.mark.parametrize('version', ['3.1', '4.1', '4.2'])
def test_frames_labels_positions_stamps_force(version):
    frames = make_frames(60, occlude_every=9)
    got, stats, server = _serve(frames, version)
    assert server.error is None and server.stats.sent == 60
    assert [f.frame_number for f in got] == [f.frame_number for f in frames]
    assert stats.drops == 0 and stats.malformed == 0
    params = server.params
    for sent, rec in zip(frames, got):
        assert rec.labels == LABELS
        visible = np.isfinite(sent.positions).all(axis=1)
        # float32 on the wire: the received value is the float32 rounding of what was sent
        np.testing.assert_array_equal(rec.positions[visible], float32_world(
            sent.positions[visible]))
        assert np.isnan(rec.positions[~visible]).all()   # occluded -> NaN, never zeros
        # stamp: round(t * f) ticks / f, so within half a tick of epoch + t
        assert abs(rec.stamp_s - (params.clock_epoch_s + sent.stamp_s)) <= (
            0.5 / params.clock_frequency_hz + 1e-12)
        assert rec.force_n == np.float32(sent.force_n)
    assert stats.occlusions == sum(1 for i in range(60) if i % 9 == 0)


def test_faults_show_up_as_drops_and_malformed():
    faults = FaultParams(seed=3, drop_probability=0.1, skip_frames=(105, 106),
                         occlusion_probability=0.2, truncate_frames=(110,),
                         bad_count_frames=(112,), garbage_frames=(114, 115))
    got, stats, server = _serve(make_frames(80), '4.1', faults)
    s = server.stats
    # a random drop may fall on a frame listed as malformed: it is then just dropped
    assert s.skipped == 2 and s.dropped > 0 and 1 <= s.malformed <= 5
    assert stats.malformed == s.malformed
    lost = s.skipped + s.dropped + s.malformed
    assert len(got) == 80 - lost
    numbers = [f.frame_number for f in got]
    # frames lost before the first or after the last received leave no gap to count
    assert stats.drops == numbers[-1] - numbers[0] + 1 - len(got) > 0
    assert 0 < stats.occlusions <= s.occluded     # occlusions inside malformed frames vanish
    nan_rows = sum(int(np.isnan(f.positions).all(axis=1).sum()) for f in got)
    assert nan_rows == stats.occlusions > 0


def test_mm_z_up_stream_and_label_subset():
    frames = make_frames(20)
    got, stats, _ = _serve(frames, '3.1', up_axis='z', length_unit='mm',
                           rx_labels=('front', 'board'))
    assert len(got) == 20 and got[0].labels == ('front', 'board')
    for sent, rec in zip(frames, got):
        want = sent.positions[[1, 0]]
        # mm in float32: relative spacing 2^-24, plus the exact-enough 1e3 scalings
        np.testing.assert_allclose(rec.positions, want, rtol=2**-23, atol=1e-9)


def test_frames_with_other_labels_serve_missing_markers_as_occluded():
    frames = make_frames(10, labels=('board', 'front'))
    got, _, _ = _serve(frames, '4.1', labels=LABELS)
    assert all(np.isnan(f.positions[2]).all() for f in got)
    assert all(np.isfinite(f.positions[:2]).all() for f in got)


def _reply(sock, message_id):
    """The next packet of ``message_id`` (frames streamed meanwhile are skipped)."""
    while True:
        data = sock.recv(65535)
        if data[0] == message_id:
            return decoder.decode(data)


def test_requests_answered_over_udp():
    server = NatNetServer(make_frames(5), rate_hz=RATE_HZ, host='127.0.0.1', command_port=0,
                          data_port=0, start_trigger='immediate').start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    sock.settimeout(2.0)
    try:
        target = ('127.0.0.1', server.ports[0])
        sock.sendto(encoder.encode_request(MessageId.REQUEST, 'TimelinePlay'), target)
        reply = _reply(sock, MessageId.UNRECOGNIZED_REQUEST)
        assert reply == Response(MessageId.UNRECOGNIZED_REQUEST, b'')
        sock.sendto(b'\x00', target)                    # malformed: ignored, counted
        sock.sendto(encoder.encode_connect(), target)     # asks for 4.2: answered in 4.2
        info = _reply(sock, MessageId.SERVERINFO)
        assert info.version == (4, 2) and info.data_port == server.ports[1]
        assert server.stats.bad_requests == 1
    finally:
        sock.close()
        server.stop()
    assert not server._thread.is_alive()


def test_each_client_gets_the_version_it_asks_for_with_every_section():
    """Five receivers at once, asking 3.0 to 4.2, from a server configured for 3.1: each
    decodes every frame from its connection on in its own layout, with the rigid body,
    skeleton, (4.1+) asset, force plate and device sections present."""
    frames = make_frames(250)     # 0.5 s: the receivers connect one after the other meanwhile
    server = NatNetServer(frames, None, RATE_HZ, '127.0.0.1', 0, 0, version='3.1',
                          start_trigger='connect').start()
    asked = ['3.0', '3.1', '4.0', '4.1', '4.2']
    receivers = [NatNetReceiver('127.0.0.1', server.ports[0], **_asking(v)) for v in asked]
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)   # decodes the sections itself
    raw.bind(('127.0.0.1', 0))
    raw.settimeout(2.0)
    try:
        raw.sendto(encoder.encode_connect((4, 2)), ('127.0.0.1', server.ports[0]))
        assert _reply(raw, MessageId.SERVERINFO).version == (4, 2)
        for rx in receivers:
            rx.connect(2.0)
        got = {v: [] for v in asked}
        deadline = time.monotonic() + BUDGET_S
        while not server.done.is_set() and time.monotonic() < deadline:
            for v, rx in zip(asked, receivers):
                got[v] += rx.poll(0.005)
        for v, rx in zip(asked, receivers):
            got[v] += rx.poll(0.05)
            assert rx.server_info.version == tuple(int(x) for x in v.split('.'))
            numbers = [f.frame_number for f in got[v]]
            assert len(numbers) > 50 and numbers[-1] == frames[-1].frame_number, v
            assert numbers == list(range(numbers[0], numbers[-1] + 1)), v
            assert rx.stats.malformed == 0 and rx.stats.drops == 0
        frame = decoder.decode(_reply_raw(raw, MessageId.FRAMEOFDATA), (4, 2))
        assert frame.rigid_bodies[0].id == server.params.rigid_body_id
        assert frame.skeletons[0].rigid_bodies == frame.rigid_bodies
        assert frame.assets[0].rigid_bodies == frame.rigid_bodies
        assert len(frame.force_plates[0].channels) == 6 and frame.devices
        assert server.stats.versions_asked == {**{v: 1 for v in asked}, '4.2': 2}
    finally:
        for rx in receivers:
            rx.close()
        raw.close()
        server.stop()


def test_every_request_form_of_the_sdk_clients_is_answered():
    """The SDK Python sample's forms (CONNECT of 270 bytes + NUL with the version at byte
    265; MODELDEF/FRAMEOFDATA/KEEPALIVE as n_bytes 0 + one NUL) and the C++ sample's
    (the bare 4-byte header): none is dropped, the version asked is the one served."""
    server = NatNetServer(make_frames(200), None, RATE_HZ, '127.0.0.1', 0, 0,
                          start_trigger='immediate').start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    sock.settimeout(2.0)
    target = ('127.0.0.1', server.ports[0])
    python_connect = bytearray(270)
    python_connect[0:4] = b'Ping'
    python_connect[265:269] = bytes((4, 1, 0, 0))
    python_connect = struct.pack('<HH', MessageId.CONNECT, 271) + python_connect + b'\0'
    try:
        sock.sendto(python_connect, target)
        assert _reply(sock, MessageId.SERVERINFO).version == (4, 1)
        for pad in (b'\0', b''):      # Python sample, then C++ sample
            sock.sendto(struct.pack('<HH', MessageId.REQUEST_MODELDEF, 0) + pad, target)
            model = decoder.decode(_reply_raw(sock, MessageId.MODELDEF), (4, 1))
            kinds = {type(d).__name__ for d in model.descriptions}
            assert kinds == {'MarkerSetDescription', 'RigidBodyDescription',
                             'SkeletonDescription', 'ForcePlateDescription',
                             'DeviceDescription', 'CameraDescription', 'AssetDescription'}
            sock.sendto(struct.pack('<HH', MessageId.REQUEST_FRAMEOFDATA, 0) + pad, target)
            assert decoder.decode(_reply_raw(sock, MessageId.FRAMEOFDATA), (4, 1)).frame_number
            sock.sendto(struct.pack('<HH', MessageId.KEEPALIVE, 0) + pad, target)
        sock.sendto(encoder.encode_request(MessageId.REQUEST, 'Bitstream'), target)
        assert _reply(sock, MessageId.RESPONSE).payload == b'Bitstream,4.1\0'
        sock.sendto(encoder.encode_request(MessageId.REQUEST, 'Bitstream,3.1'), target)
        assert _reply(sock, MessageId.RESPONSE).payload == struct.pack('<i', 0)
        sock.sendto(encoder.encode_request(MessageId.REQUEST, 'Bitstream,2.9'), target)
        assert _reply(sock, MessageId.RESPONSE).payload == struct.pack('<i', -1)
        decoder.decode(_reply_raw(sock, MessageId.FRAMEOFDATA), (3, 1))  # streamed in 3.1 now
        assert server.stats.bad_requests == 0 and server.stats.requests == 10
    finally:
        sock.close()
        server.stop()


def _reply_raw(sock, message_id) -> bytes:
    while True:
        data = sock.recv(65535)
        if data[0] == message_id:
            return data


def test_only_the_server_is_heard_a_forged_serverinfo_and_injected_frames_are_counted():
    frames = make_frames(60)
    server = NatNetServer(frames, None, RATE_HZ, '127.0.0.1', 0, 0, version='4.1').start()
    rogue = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rogue.bind(('127.0.0.1', 0))                      # another local port
    forged_info = encoder.encode_server_info(dataclasses.replace(
        server.server_info((3, 1)), app_name='rogue'))
    injected = encoder.encode_frame(server.frame_record(make_frames(1, first=5000)[0]), (4, 1))
    try:
        with NatNetReceiver('127.0.0.1', server.ports[0], **_asking('4.1')) as rx:
            rx.connect(2.0)
            got, forged = [], False
            deadline = time.monotonic() + BUDGET_S
            while not server.done.is_set() and time.monotonic() < deadline:
                if len(got) >= 10 and not forged:
                    for packet in (forged_info, injected, injected):
                        rogue.sendto(packet, ('127.0.0.1', rx.transport.local_address[1]))
                    forged = True
                got += rx.poll(0.02)
            got += rx.poll(0.05)
            assert rx.server_info.version == (4, 1) and rx.server_info.app_name != 'rogue'
            assert [f.frame_number for f in got] == [f.frame_number for f in frames]
            assert rx.stats.foreign == 3 and rx.stats.malformed == 0
            assert rx.transport.last_foreign == rogue.getsockname()
    finally:
        rogue.close()
        server.stop()


def test_connect_times_out_when_nobody_answers():
    quiet = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    quiet.bind(('127.0.0.1', 0))      # a port that receives but never answers
    try:
        with NatNetReceiver('127.0.0.1', quiet.getsockname()[1]) as rx:
            with pytest.raises(NatNetTimeoutError, match='no SERVERINFO'):
                rx.connect(0.2)
            assert rx.poll(0.01) == []
    finally:
        quiet.close()


def test_multicast_on_loopback():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(('127.0.0.1', 0))
    port = probe.getsockname()[1]     # a free port number for the group
    probe.close()
    server = NatNetServer(make_frames(30), rate_hz=RATE_HZ, host='127.0.0.1', command_port=0,
                          data_port=port, multicast=True).start()
    try:
        try:
            rx = NatNetReceiver('127.0.0.1', server.ports[0], multicast=True, data_port=port,
                                multicast_interface='127.0.0.1')
        except OSError as exc:
            pytest.skip(f'multicast not available on loopback here: {exc}')
        with rx:
            rx.connect(2.0)
            got = []
            deadline = time.monotonic() + BUDGET_S
            while not server.done.is_set() and time.monotonic() < deadline:
                got += rx.poll(0.02)
            got += rx.poll(0.05)
        assert [f.frame_number for f in got] == list(range(100, 130))
    finally:
        server.stop()


def test_bad_server_parameters_and_inputs():
    with pytest.raises(ParameterError, match='start_trigger'):
        ServerParams.load(start_trigger='later')
    with pytest.raises(ParameterError, match='natnet_major'):
        ServerParams.load(natnet_major=2)
    with pytest.raises(ParameterError, match='drop_probability'):
        FaultParams.load(drop_probability=1.5)
    with pytest.raises(DataError, match='no frames and no labels'):
        NatNetServer([], host='127.0.0.1', command_port=0, data_port=0)
    server = NatNetServer(make_frames(2), host='127.0.0.1', command_port=0, data_port=0)
    bad = dataclasses.replace(make_frames(1)[0], positions=np.zeros((2, 3)))
    with pytest.raises(DataError, match='positions shape'):
        server.frame_record(bad)
    early = dataclasses.replace(make_frames(1)[0], stamp_s=-1e6)
    with pytest.raises(DataError, match='before the host clock epoch'):
        server.frame_record(early)
    server.stop()
    assert math.isfinite(server.params.rate_hz)


def test_a_server_of_an_unsupported_version_is_reported_with_what_to_set():
    """A server answering CONNECT with NatNet 5.0: the bridge's source says so (number and
    what to set in Motive) in the stats the bridge puts in /diagnostics, and retries."""
    from skate_ros.natnet.packets import ServerInfo
    from skate_ros.nodes.sources import make_source
    fake = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    fake.bind(('127.0.0.1', 0))
    fake.settimeout(0.02)
    info = encoder.encode_server_info(ServerInfo('Motive', (9, 0, 0, 0), (5, 0, 0, 0), 10**7,
                                               1511, False))
    natnet = {'server_host': '127.0.0.1', 'command_port': fake.getsockname()[1],
              'up_axis': 'y', 'length_unit': 'm', 'multicast': False}
    source = make_source({'source': 'natnet', 'natnet': natnet}, LABELS)
    answered = 0
    try:
        deadline = time.monotonic() + BUDGET_S
        while answered < 2 and time.monotonic() < deadline:
            assert source.poll(0.05) == []
            try:
                data, addr = fake.recvfrom(65535)
            except socket.timeout:
                continue
            if decoder.decode(data).message_id == MessageId.CONNECT:
                fake.sendto(info, addr)
                answered += 1
        assert source.poll(0.2) == []
        stats = source.stats()
    finally:
        source.close()
        fake.close()
    assert not stats['connected'] and stats['server_version'] == '5.0'
    assert stats['unsupported'] >= 1
    assert 'streams NatNet 5.0' in stats['last_error']
    assert 'Bitstream Version to 4.2' in stats['last_error']
