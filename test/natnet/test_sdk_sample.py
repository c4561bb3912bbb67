"""The official NatNet SDK 4.3 Python sample client, unmodified, against the simulator.

The SDK's sample sources (NatNetClient.py, DataDescriptions.py, MoCapData.py) are under the
OptiTrack Plugins EULA and are not part of this repository: put the three files of the SDK's
``Samples/PythonClient`` in a folder and name it in ``NATNET_SDK_PYTHONCLIENT``; without it this
check is skipped (it says so). The sample connects the way it always does (its CONNECT asks
for 4.2), and for 3.1 and 4.1 it changes the stream with its own ``set_nat_net_version``
(``Bitstream,X.Y``). Every frame it decodes is compared with what the simulator encoded.

Known sample defect (pinned below): its suffix branch for ``major >= 3`` comes before the
4.1+ one, so it never reads the 4.1+ precision timestamp and takes the precision seconds'
low 16 bits as the frame params. It also scales residuals by 1000 (m to mm).
"""
from __future__ import annotations

import contextlib
import importlib
import io
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from skate_ros.core.interfaces import MarkerFrame
from skate_ros.natnet import encoder
from skate_ros.natnet.packets import MessageId
from skate_ros.natnet.server import NatNetServer

SDK_DIR = os.environ.get('NATNET_SDK_PYTHONCLIENT', '')
LABELS = ('board', 'front', 'rear')
BUDGET_S = 15.0   # give-up time, not a timing assertion
pytestmark = pytest.mark.skipif(
    not (SDK_DIR and (Path(SDK_DIR) / 'NatNetClient.py').is_file()),
    reason='NATNET_SDK_PYTHONCLIENT does not name a folder with the NatNet SDK Python sample '
           '(EULA: not redistributable); see the module docstring')


def _frames(n=60):
    out = []
    for i in range(n):
        pos = np.array([[0.01 * i, 0.2, 0.3], [0.4, 0.005 * i, 0.6], [0.7, 0.8, 0.9]])
        if i % 7 == 3:
            pos[1] = np.nan
        out.append(MarkerFrame(500 + i, 0.01 * i, LABELS, pos, 3.0 * i))
    return out


def _text(value) -> str:
    return value.decode('utf-8') if isinstance(value, bytes) else str(value)


def _f32(values) -> tuple:
    return tuple(float(np.float32(v)) for v in values)


def _first(value):
    return value[0] if isinstance(value, tuple) else value


def _sdk():
    sys.path.insert(0, SDK_DIR)
    try:
        return importlib.import_module('NatNetClient')
    finally:
        sys.path.remove(SDK_DIR)


def _run(version: str):
    sdk = _sdk()
    sent = _frames()
    server = NatNetServer(sent, rate_hz=240.0, host='127.0.0.1', command_port=0, data_port=0,
                          start_trigger='modeldef').start()
    client = sdk.NatNetClient()
    client.set_client_address('127.0.0.1')
    client.set_server_address('127.0.0.1')
    client.set_use_multicast(False)
    client.command_port = server.ports[0]
    client.set_print_level(0)
    frames = []
    client.new_frame_with_data_listener = lambda d: frames.append(d['mocap_data'])
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            assert client.run('d')
            deadline = time.monotonic() + BUDGET_S
            while not client.connected() and time.monotonic() < deadline:
                time.sleep(0.01)
            major, minor = (int(v) for v in version.split('.'))
            if (major, minor) != tuple(client.get_nat_net_version_server()[:2]):
                assert client.set_nat_net_version(major, minor) >= 0   # its own way
            client.send_request(client.command_socket, client.NAT_REQUEST_MODELDEF, '',
                                ('127.0.0.1', server.ports[0]))
            while (not server.done.is_set() or len(frames) < len(sent)) \
                    and time.monotonic() < deadline:
                time.sleep(0.01)
            model = _sample_model(client, server, (major, minor))
    finally:
        # its unicast data thread blocks in recvfrom without a timeout, and closing a socket
        # does not wake it on Linux: wake it with one datagram once it is told to stop
        client.stop_threads = True
        if client.data_socket is not None:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as wake:
                wake.sendto(b'\0\0\0\0', client.data_socket.getsockname())
        with contextlib.redirect_stdout(out):
            client.shutdown()
        server.stop()
    return client, sent, frames, model, server


def _sample_model(client, server, version):
    """The simulator's MODELDEF in ``version``, parsed by the sample's own description parser
    (the 4.3 sample parses MODELDEF in its message handler but hands it to no listener), and
    rendered by its ``get_as_string``, which must not fail either."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(('127.0.0.1', 0))
        sock.settimeout(2.0)
        target = ('127.0.0.1', server.ports[0])
        sock.sendto(encoder.encode_connect(version), target)
        sock.sendto(encoder.encode_request_modeldef(), target)
        while True:
            data = sock.recv(65535)
            if data[0] == MessageId.MODELDEF:
                break
    size = int.from_bytes(data[2:4], 'little')
    _, model = client._NatNetClient__unpack_data_descriptions(data[4:], size, *version)
    assert model.get_as_string()
    return model


@pytest.mark.parametrize('version', ['3.1', '4.1', '4.2'])
def test_sdk_sample_decodes_every_frame_and_the_model(version):
    client, sent, frames, model, server = _run(version)
    major, minor = (int(v) for v in version.split('.'))
    assert (client.get_major(), client.get_minor()) == (major, minor)
    assert client.get_application_name() == server.params.app_name
    assert server.stats.bad_requests == 0

    p = server.params
    assert [_text(m.marker_set_name) for m in model.marker_set_list][:1] == [p.marker_set]
    assert [_text(n) for n in model.marker_set_list[0].marker_names_list] == list(LABELS)
    assert model.rigid_body_list[0].id_num == p.rigid_body_id
    assert [_text(m.marker_name) for m in model.rigid_body_list[0].rb_marker_list] == (
        list(LABELS) if major >= 4 else [''] * 3)        # marker names from 4.0
    assert model.skeleton_list[0].id_num == p.skeleton_id
    assert model.force_plate_list[0].id_num == p.force_plate_id
    assert _text(model.force_plate_list[0].serial_number) == p.force_plate_serial
    assert [_text(c) for c in model.force_plate_list[0].channel_list] == [
        'Fx', 'Fy', 'Fz', 'Mx', 'My', 'Mz']
    assert _text(model.device_list[0].name) == p.force_device_name
    assert _text(model.camera_list[0].name) == p.camera_name
    assert len(model.asset_list) == (1 if (major, minor) >= (4, 1) else 0)

    # every frame after the version change, in order, decoded as it was encoded
    numbers = [f.prefix_data.frame_number for f in frames]
    assert numbers == [f.frame_number for f in sent][-len(numbers):] and len(numbers) >= 40
    for got in frames:
        want = server.frame_record(sent[got.prefix_data.frame_number - sent[0].frame_number])
        [ms] = got.marker_set_data.marker_data_list
        assert _text(ms.model_name) == p.marker_set
        assert [tuple(v) for v in ms.marker_pos_list] == [_f32(v) for v in
                                                          want.marker_sets[0].positions]
        [rb] = got.rigid_body_data.rigid_body_list
        assert (rb.id_num, tuple(rb.pos), rb.tracking_valid) == (
            want.rigid_bodies[0].id, _f32(want.rigid_bodies[0].position),
            want.rigid_bodies[0].tracking_valid)
        assert [b.id_num for b in got.skeleton_data.skeleton_list[0].rigid_body_list] == [
            p.rigid_body_id]
        labeled = got.labeled_marker_data.labeled_marker_list
        assert [(m.id_num, tuple(m.pos), m.param) for m in labeled] == [
            (m.id, _f32(m.position), m.params) for m in want.labeled_markers]
        assert [m.residual for m in labeled] == [1000.0 * m.residual       # it shows mm
                                                 for m in want.labeled_markers]
        if (major, minor) >= (4, 1):
            [asset] = got.asset_data.asset_list
            assert asset.asset_id == p.asset_id and len(asset.marker_list) == 3
        [plate] = got.force_plate_data.force_plate_list
        assert plate.id_num == p.force_plate_id and len(plate.channel_data_list) == 6
        [device] = got.device_data.device_list
        assert [_first(v) for v in device.channel_data_list[0].frame_list] == [
            float(np.float32(want.devices[0].channels[0][0]))]
        suffix = got.suffix_data
        assert suffix.timestamp == want.timestamp
        assert suffix.stamp_camera_mid_exposure == want.stamp_mid_exposure
        assert suffix.stamp_transmit == want.stamp_transmit
        if (major, minor) >= (4, 1):   # the sample's defect: precision seconds read as params
            low = want.precision_secs & 0xFFFF
            assert suffix.param == (low - 0x10000 if low >= 0x8000 else low)
        else:
            assert suffix.param == want.params
