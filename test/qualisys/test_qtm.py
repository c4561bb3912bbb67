"""The QTM RT simulator checked by Qualisys' own client, qtm-rt 3.1.0, over real TCP on
loopback; then the bridge's qualisys source (built on qtm-rt) end to end; and the codec's
size checks on bad streams."""
from __future__ import annotations

import asyncio
import math
import struct
import time

import numpy as np
import pytest
import qtm_rt
from qtm_rt.packet import QRTComponentType

from skate_ros.core.errors import DataError, ProtocolError, SkateError
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.nodes.sources import make_source
from skate_ros.qualisys import rt
from skate_ros.qualisys.client import QtmReceiver
from skate_ros.qualisys.server import QtmServer

LABELS = ('board', 'front', 'rear')
RATE_HZ = 400.0
BUDGET_S = 10.0   # give-up time, not a timing assertion


def make_frames(n=60, first=1000):
    out = []
    for i in range(n):
        pos = np.array([[0.01 * i, 0.25, 0.05], [0.3, -0.1 + 0.002 * i, 0.05],
                        [-0.3, 0.1, 0.0625]])
        if i % 6 == 2:
            pos[2] = np.nan
        out.append(MarkerFrame(first + i, 2.0 + i / 120.0, LABELS, pos, 5.0 * i - 40.0))
    return out


async def _qtm_rt_session(port, n_frames):
    conn = await qtm_rt.connect('127.0.0.1', port, version='1.25', timeout=5)
    assert conn is not None
    version = await conn.qtm_version()
    order = await conn.byte_order()
    xml = await conn.get_parameters(['general', '3d', 'analog'])
    packets = []
    done = asyncio.get_running_loop().create_future()

    def on_packet(packet):
        packets.append(packet)
        if len(packets) == n_frames and not done.done():
            done.set_result(None)
    assert await conn.stream_frames(components=['3dres', 'analog'], on_packet=on_packet) == b'Ok'
    await asyncio.wait_for(done, BUDGET_S)
    await conn.stream_frames_stop()
    with pytest.raises(qtm_rt.QRTCommandException, match='not served'):
        await conn.get_current_frame(components=['6d'])
    current = await conn.get_current_frame(components=['3d'])
    conn.disconnect()
    return version, order, xml, packets, current


def test_qtm_rt_reads_parameters_and_every_streamed_frame():
    sent = make_frames()
    with QtmServer(sent, LABELS, port=0, rate_hz=RATE_HZ) as server:
        version, order, xml, packets, current = asyncio.run(
            _qtm_rt_session(server.port, len(sent)))
    assert version.startswith(b'QTM Version is') and order == b'Byte order is little endian'
    params = rt.parse_parameters(xml)
    assert params.labels == LABELS and params.axis_upwards == '+Z'
    assert params.frequency_hz == RATE_HZ and params.device('FN').channels == ('FN',)
    assert [p.framenumber for p in packets] == [f.frame_number for f in sent]
    for packet, frame in zip(packets, sent):
        assert packet.timestamp == round(frame.stamp_s * 1e6)      # microseconds
        assert set(packet.components) == {QRTComponentType.Component3dRes,
                                          QRTComponentType.ComponentAnalog}
        info, markers = packet.get_3d_markers_residual()
        assert info.marker_count == 3
        for m, xyz in zip(markers, frame.positions):
            if np.isnan(xyz).any():     # QTM's "not seen": NaN coordinates, residual -1
                assert math.isnan(m.x) and m.residual == -1.0
            else:                       # Z-up millimetres, float32
                assert (m.x, m.y, m.z) == tuple(np.float32(v * 1000.0) for v in xyz)
                assert m.residual == 0.5
        _, analog = packet.get_analog()
        [(device, sample_number, channel)] = analog
        assert device.id == 1 and device.channel_count == 1 and device.sample_count == 1
        assert channel.samples == (np.float32(frame.force_n),)
    _, markers = current.get_3d_markers()
    assert len(markers) == 3 and QRTComponentType.Component3d in current.components


def test_qualisys_source_hands_out_z_up_metres_nan_occlusion_and_force():
    sent = make_frames()
    with QtmServer(sent, LABELS, port=0, rate_hz=RATE_HZ, analog_samples_per_frame=4) as server:
        source = make_source({'source': 'qualisys', 'qualisys': {
            'host': '127.0.0.1', 'port': server.port}}, ('rear', 'board'))   # as the bridge
        got, deadline = [], time.monotonic() + BUDGET_S
        try:
            while len(got) < len(sent) and time.monotonic() < deadline:
                got += source.poll(0.05)
            stats = source.stats()
        finally:
            source.close()
    assert [f.frame_number for f in got] == [f.frame_number for f in sent]
    for frame, want in zip(got, sent):
        assert frame.labels == ('rear', 'board')
        expected = want.positions[[2, 0]]
        # float32 millimetres: within half an ulp of 300 mm, 1.5e-5 mm, far below 1e-6 m
        np.testing.assert_allclose(frame.positions, expected, atol=1e-6, rtol=0)
        assert np.isnan(frame.positions[0]).all() == np.isnan(want.positions[2]).any()
        assert frame.force_n == pytest.approx(want.force_n, abs=1e-5)   # mean of 4 samples
        assert frame.stamp_s == pytest.approx(want.stamp_s, abs=1e-6)   # us resolution
    assert stats['connected'] and stats['drops'] == 0 and stats['malformed'] == 0
    assert stats['occlusions'] == sum(np.isnan(f.positions[2]).any() for f in sent)
    assert stats['residual_mean_mm'] == 0.5


def test_missing_label_and_no_server_are_clear_errors():
    with QtmServer(make_frames(5), LABELS, port=0, rate_hz=RATE_HZ) as server:
        rx = QtmReceiver('127.0.0.1', server.port, labels=('board', 'nose'))
        with pytest.raises(DataError, match=r"no 3D label\(s\) \['nose'\]"):
            rx.connect(5.0)
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        free = s.getsockname()[1]      # nothing listens there once closed
    with pytest.raises(SkateError, match=f'cannot connect to QTM at 127.0.0.1:{free}'):
        QtmReceiver('127.0.0.1', free).connect(5.0)


def test_stream_decoder_checks_sizes_before_slicing():
    decoder = rt.StreamDecoder()
    whole = rt.encode_text(rt.PacketType.COMMAND, 'Version set to 1.25')
    assert decoder.feed(whole[:5]) == [] and decoder.feed(whole[5:]) == [
        (rt.PacketType.COMMAND, b'Version set to 1.25')]
    for size in (0, 7, rt.MAX_PACKET_BYTES + 1):   # qtm-rt's own receiver loops on 0
        with pytest.raises(ProtocolError, match=f'packet size {size} outside') as info:
            rt.StreamDecoder().feed(struct.pack('<II', size, 1) + b'x' * 8)
        assert info.value.field == 'size'
    with pytest.raises(ProtocolError, match='not readable'):
        rt.parse_parameters('<QTM_Parameters_Ver_1.25><General><Frequency>x</Frequency>'
                            '</General></QTM_Parameters_Ver_1.25>')


def test_the_qualisys_package_imports_no_ros():
    import ast
    from pathlib import Path
    package = Path(rt.__file__).parent
    for path in package.glob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.split('.')[0] == 'rclpy' for n in names), path.name
