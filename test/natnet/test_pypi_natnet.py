"""The independent PyPI ``natnet`` 0.3.0 client parses what the simulator sends over UDP.

Its own sockets bind INADDR_ANY, so the datagrams are received here on a 127.0.0.1 socket and
handed to its message dispatcher (``_NatNetClient__process_message``), which is the code path
its receive threads run: SERVERINFO sets its protocol version, then MODELDEF and frames parse.
Known gap (REFERENCE.md): for 4.1 it does not read the two precision-timestamp words, so its
frame ``param`` is the low 16 bits of the precision seconds and ``is_recording`` /
``tracked_models_changed`` are wrong; everything before the suffix params is right. It also
reads three force-plate corners where both SDK samples read four, so it is handed the model
without the force plate (the test below pins that misread).
"""
from __future__ import annotations

import contextlib
import io
import socket
import time

import numpy as np
import pytest

import natnet
import natnet.data_descriptions

from skate_ros.core.interfaces import MarkerFrame
from skate_ros.natnet import decoder, encoder
from skate_ros.natnet.packets import ForcePlateDescription, MessageId, ModelDef
from skate_ros.natnet.server import NatNetServer

LABELS = ('board', 'front', 'rear')
BUDGET_S = 10.0   # give-up time, not a timing assertion


def _frames(n=20):
    out = []
    for i in range(n):
        pos = np.array([[0.1 * i, 0.2, 0.3], [0.4, 0.5 * i, 0.6], [0.7, 0.8, 0.9]])
        if i % 5 == 0:
            pos[1] = np.nan
        out.append(MarkerFrame(1000 + i, 0.01 * i, LABELS, pos, float(i)))
    return out


def _without_force_plates(packet: bytes, version) -> bytes:
    """natnet 0.3.0 reads 3 force-plate corners where the SDK samples read 4
    (test_pypi_natnet_reads_three_force_plate_corners), which garbles what follows: it gets
    the model without its force plates, everything else as served."""
    model = decoder.decode(packet, version)
    return encoder.encode_modeldef(ModelDef(tuple(
        d for d in model.descriptions if not isinstance(d, ForcePlateDescription))), version)


def test_pypi_natnet_reads_three_force_plate_corners():
    # the 4th corner is zeros, so its misread ends (a non-zero one reads a float as the
    # channel count, and it then reads strings for ever)
    plate = ForcePlateDescription(1, 'P', corners=((1.0, 2.0, 3.0), (4.0, 5.0, 6.0),
                                                   (7.0, 8.0, 9.0), (0.0, 0.0, 0.0)),
                                  plate_type=2, channel_data_type=1, channel_names=('Fz',))
    packet = encoder.encode_modeldef(ModelDef((plate,)), (3, 1))
    assert decoder.decode(packet, (3, 1)).descriptions == (plate,)
    buffer = natnet.PacketBuffer(packet[4 + 4 + 4:])   # after header, count and type
    desc = natnet.data_descriptions.ForcePlateDescription.read_from_buffer(
        buffer, natnet.version.Version(3, 1))
    # its corners are the first 9 floats; the 4th corner's 12 bytes become its plate type,
    # channel data type and channel count (all 0), so the real ones are never read
    assert [tuple(c) for c in desc.corners] == [(1.0, 2.0, 3.0), (4.0, 5.0, 6.0),
                                                 (7.0, 8.0, 9.0)]
    assert (desc.plate_type, desc.channel_data_type, list(desc.channel_list)) == (0, 0, [])


def _exchange(version):
    """Talk to the simulator over loopback and collect what natnet 0.3.0 makes of it."""
    client = natnet.NatNetClient(server_ip_address='127.0.0.1', local_ip_address='127.0.0.1',
                                 use_multicast=False)
    frames, models = [], []
    client.on_data_frame_received_event.handlers.append(frames.append)
    client.on_data_description_received_event.handlers.append(models.append)
    process = client._NatNetClient__process_message
    server = NatNetServer(_frames(), rate_hz=400.0, host='127.0.0.1', command_port=0,
                          data_port=0, version=version).start()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('127.0.0.1', 0))
    sock.settimeout(0.05)
    try:
        target = ('127.0.0.1', server.ports[0])
        sock.sendto(encoder.encode_connect(None), target)   # no version asked: the server's
        sock.sendto(encoder.encode_request_modeldef(), target)
        deadline = time.monotonic() + BUDGET_S
        while (not server.done.is_set() or len(frames) < 20) and time.monotonic() < deadline:
            try:
                data = sock.recv(65535)
            except socket.timeout:
                continue
            if data[0] == MessageId.MODELDEF:
                data = _without_force_plates(data, server.version)
            with contextlib.redirect_stdout(io.StringIO()):   # its size warnings
                process(natnet.PacketBuffer(data))
    finally:
        sock.close()
        server.stop()
    return client, frames, models, server


@pytest.mark.parametrize('version', ['3.1', '4.1'])
def test_pypi_natnet_reads_server_info_model_and_frames(version):
    client, frames, models, server = _exchange(version)
    info = client.server_info
    assert info.application_name == server.params.app_name
    assert str(client.protocol_version) == f'{version}.0.0'
    assert models and models[0].marker_sets[0].name == server.params.marker_set
    assert models[0].marker_sets[0].marker_names == LABELS
    assert models[0].devices[0].name == server.params.force_device_name

    sent = _frames()
    assert [f.prefix.frame_number for f in frames] == [f.frame_number for f in sent]
    freq = server.params.clock_frequency_hz
    for got, want in zip(frames, sent):
        record = server.frame_record(want)   # what was encoded (no random faults configured)
        assert got.marker_sets[0].marker_pos_list == tuple(
            tuple(np.float32(v) for v in p) for p in record.marker_sets[0].positions)
        assert [m.occluded for m in got.labeled_markers] == [
            not np.isfinite(p).all() for p in want.positions]
        assert got.devices[0].channel_arrays == ((np.float32(want.force_n),),)
        assert got.suffix.stamp_camera_mid_exposure == record.stamp_mid_exposure
        # ticks / frequency: within half a tick of epoch + t
        assert abs(got.suffix.stamp_camera_mid_exposure / freq
                   - (server.params.clock_epoch_s + want.stamp_s)) <= 0.5 / freq + 1e-12
        assert got.suffix.timestamp == want.stamp_s
        if version == '4.1':
            # documented misread: it takes the precision seconds' low 16 bits as params
            assert got.suffix.param == record.precision_secs & 0xFFFF
        else:
            assert got.suffix.param == record.params
