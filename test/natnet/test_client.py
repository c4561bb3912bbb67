"""The sans-IO client state machine: fed real encoded packets, no sockets."""
from __future__ import annotations

import math

import numpy as np
import pytest

from skate_ros.core.errors import DataError, ParameterError, ProtocolError
from skate_ros.natnet import decoder, encoder
from skate_ros.natnet.client import (ClientParams, ClientProtocol, NatNetVersionError, State,
                                     from_world, to_world, world_row)
from skate_ros.natnet.packets import (AnalogData, DeviceDescription, FrameOfData, LabeledMarker,
                                      MarkerSet, MarkerSetDescription, ModelDef, ServerInfo)

FREQ = 10_000_000
MODEL = ModelDef((MarkerSetDescription('skateboard', ('board', 'front', 'rear')),
                  DeviceDescription(4, 'FN', channel_names=('FN',))))


def _info(version=(4, 1)):
    return encoder.encode_server_info(ServerInfo('Motive', (3, 1, 0, 0), (*version, 0, 0), FREQ,
                                               1511, False))


def _frame(number, xyz=((1.0, 2.0, 3.0), (4.0, 5.0, 6.0), (7.0, 8.0, 9.0)), flags=(0, 0, 0),
           force=(12.0, 14.0), ticks=None, version=(4, 1), params=0):
    labeled = tuple(LabeledMarker((1 << 16) | (i + 1), p, 0.01, f, 0.0)
                    for i, (p, f) in enumerate(zip(xyz, flags)))
    record = FrameOfData(number, (MarkerSet('skateboard', xyz),), labeled_markers=labeled,
                         devices=(AnalogData(4, (force,)),),
                         stamp_mid_exposure=FREQ * number if ticks is None else ticks,
                         timestamp=0.25, params=params)
    return encoder.encode_frame(record, version)


def _ready(labels=None, version=(4, 1), **overrides):
    proto = ClientProtocol(ClientParams.load(**overrides), labels)
    proto.feed(_info(version))
    proto.feed(encoder.encode_modeldef(MODEL, version))
    return proto


def test_states_and_frames_before_the_model_are_counted():
    proto = ClientProtocol(ClientParams.load())
    assert proto.state is State.IDLE and proto.needs_modeldef
    assert proto.connect_request() == encoder.encode_connect()
    assert proto.feed(_frame(1)) == [] and proto.stats.before_model == 1
    proto.feed(_info())
    assert proto.state is State.CONNECTED and proto.version == (4, 1)
    assert proto.clock_frequency_hz == FREQ
    assert proto.feed(_frame(2)) == [] and proto.stats.before_model == 2
    proto.feed(encoder.encode_modeldef(MODEL, (4, 1)))
    assert proto.state is State.READY and not proto.needs_modeldef
    assert proto.labels == ('board', 'front', 'rear')


@pytest.mark.parametrize('version', [(3, 1), (4, 1), (4, 2)])
def test_labels_reordered_y_up_to_z_up_stamp_and_force(version):
    proto = _ready(labels=('rear', 'board'), version=version)
    [frame] = proto.feed(_frame(5, version=version))
    assert frame.labels == ('rear', 'board') and frame.frame_number == 5
    # Y-up (x, y, z) -> Z-up (x, -z, y); integers are exact in float32
    np.testing.assert_array_equal(frame.positions, [[7.0, -9.0, 8.0], [1.0, -3.0, 2.0]])
    assert frame.stamp_s == 5.0           # ticks / frequency, exact for these integers
    assert frame.force_n == 13.0          # mean of the frame's two analog samples


def test_z_up_millimetres():
    proto = _ready(up_axis='z', length_unit='mm')
    [frame] = proto.feed(_frame(1, xyz=((1000.0, 2000.0, 500.0), (0.5, 1.0, 2.0),
                                        (3.0, 4.0, 5.0))))
    # 1e-3 scaling of float32-exact values: one double rounding, relative 1.2e-16
    np.testing.assert_allclose(frame.positions[0], [1.0, 2.0, 0.5], rtol=1e-15)


def test_occluded_flag_and_zero_rows_become_nan_never_zero():
    proto = _ready()
    [frame] = proto.feed(_frame(1, xyz=((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (7.0, 8.0, 9.0)),
                                flags=(0, 0, 0x01)))
    assert np.isfinite(frame.positions[0]).all()
    assert np.isnan(frame.positions[1:]).all()
    assert proto.stats.occlusions == 2
    strict = _ready(zero_is_occluded=False)
    [frame] = strict.feed(_frame(1, xyz=((1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (7.0, 8.0, 9.0))))
    np.testing.assert_array_equal(frame.positions[1], [0.0, 0.0, 0.0])


def test_drops_duplicates_and_resets_from_frame_numbers():
    proto = _ready()
    numbers = [10, 11, 14, 14, 15, 20, 3, 4]
    got = [f.frame_number for n in numbers for f in proto.feed(_frame(n))]
    assert got == [10, 11, 14, 15, 20, 3, 4]
    assert proto.stats.drops == 2 + 4      # 12, 13 and 16-19
    assert proto.stats.duplicates == 1 and proto.stats.resets == 1
    assert proto.stats.frames == 7


def test_missing_stamp_falls_back_and_missing_force_is_nan():
    proto = _ready(force_device_name='absent')
    [frame] = proto.feed(_frame(1, ticks=0))
    assert frame.stamp_s == 0.25 and proto.stats.stamp_fallbacks == 1
    assert math.isnan(frame.force_n)
    proto = _ready()
    [frame] = proto.feed(_frame(2, force=(math.nan,)))
    assert math.isnan(frame.force_n)


def test_no_ticks_and_a_nan_timestamp_is_a_counted_per_frame_error():
    proto = _ready()
    record = decoder.decode(_frame(1, ticks=0), (4, 1))
    for stamp in (math.nan, math.inf):
        bad = encoder.encode_frame(FrameOfData(**{**{f: getattr(record, f) for f in
                                                   record.__dataclass_fields__},
                                                'frame_number': 2, 'timestamp': stamp}), (4, 1))
        assert proto.feed(bad) == []
    assert proto.stats.bad_stamps == 1 and 'timestamp nan' in proto.stats.last_error
    [good] = proto.feed(_frame(3))
    assert good.stamp_s == 3.0 and proto.stats.frames == 1


def test_connect_asks_for_the_configured_version_and_serverinfo_decides():
    proto = ClientProtocol(ClientParams.load(natnet_major=3, natnet_minor=1))
    assert decoder.decode(proto.connect_request()).version == (3, 1, 0, 0)
    proto.feed(_info((4, 2)))            # the server answers 4.2: frames decode as 4.2
    assert proto.version == (4, 2) and proto.stats.server_version == '4.2'
    proto.feed(encoder.encode_modeldef(MODEL, (4, 2)))
    assert [f.frame_number for f in proto.feed(_frame(5, version=(4, 2)))] == [5]


def test_unsupported_server_version_says_which_and_what_to_set_in_motive():
    proto = ClientProtocol(ClientParams.load())
    with pytest.raises(NatNetVersionError, match=r'streams NatNet 5\.0.*decodes 3\.0, 3\.1, '
                       r'4\.0, 4\.1, 4\.2.*Bitstream Version to 4\.2'):
        proto.feed(_info((5, 0)))
    assert proto.state is State.IDLE and proto.stats.unsupported == 1
    assert proto.stats.server_version == '5.0' and 'Motive' in proto.stats.last_error
    assert proto.feed(_frame(1)) == [] and proto.stats.malformed == 0   # not decoded at all
    proto.feed(_info((4, 1)))            # Motive reconfigured: the next answer connects
    assert proto.state is State.CONNECTED
    with pytest.raises(ParameterError, match='natnet_major.natnet_minor 2.9'):
        ClientParams.load(natnet_major=2, natnet_minor=9)


def test_a_model_without_the_marker_set_is_counted_and_asked_for_again():
    proto = _ready()
    with pytest.raises(DataError):
        proto.feed(encoder.encode_modeldef(ModelDef((MarkerSetDescription('renamed', ('a',)),)),
                                         (4, 1)))
    assert proto.stats.model_errors == 1 and "no marker set 'skateboard'" in \
        proto.stats.last_error
    assert proto.needs_modeldef                        # the receiver asks again
    proto.feed(encoder.encode_modeldef(MODEL, (4, 1)))   # the set is back: learnt again
    assert not proto.needs_modeldef and proto.feed(_frame(9))


def test_models_changed_asks_for_the_model_again():
    proto = _ready()
    proto.feed(_frame(1, params=0x02))
    assert proto.needs_modeldef


def test_malformed_is_counted_then_raised():
    proto = _ready()
    packet = _frame(1)
    with pytest.raises(ProtocolError):
        proto.feed(packet[:-3])
    assert proto.stats.malformed == 1 and 'n_bytes' in proto.stats.last_error
    one_marker = (MarkerSet('skateboard', ((1.0, 1.0, 1.0),)),)
    bad_members = encoder.encode_frame(FrameOfData(2, one_marker), (4, 1))
    with pytest.raises(ProtocolError, match='MODELDEF says 3'):
        proto.feed(bad_members)
    assert proto.stats.malformed == 2


def test_model_without_marker_set_or_label_names_what_is_missing():
    proto = ClientProtocol(ClientParams.load(), ('board', 'nose'))
    proto.feed(_info())
    with pytest.raises(DataError, match=r"no marker\(s\) \['nose'\]"):
        proto.feed(encoder.encode_modeldef(MODEL, (4, 1)))
    proto = ClientProtocol(ClientParams.load(marker_set='deck'))
    proto.feed(_info())
    with pytest.raises(DataError, match="no marker set 'deck'"):
        proto.feed(encoder.encode_modeldef(MODEL, (4, 1)))


def test_bad_parameters_name_the_key():
    with pytest.raises(ParameterError, match='up_axis'):
        ClientParams.load(up_axis='x')
    with pytest.raises(ParameterError, match='length_unit'):
        ClientParams.load(length_unit='cm')
    with pytest.raises(ParameterError, match='keepalive_interval_s'):
        ClientParams.load(keepalive_interval_s=0.0)
    with pytest.raises(ParameterError, match='unknown parameter'):
        ClientParams.load(colour='red')


def test_axis_conversion_is_a_proper_rotation_and_inverts():
    rng = np.random.default_rng(0)
    xyz = rng.normal(size=(20, 3))
    for axis in ('y', 'z'):
        for unit in ('m', 'mm'):
            # exact up to the 1e-3 scaling's rounding (a few ulp)
            np.testing.assert_allclose(to_world(from_world(xyz, axis, unit), axis, unit), xyz,
                                       rtol=1e-15, atol=1e-15)
    # Y-up -> Z-up keeps handedness: x cross y = z holds in both frames
    ex, ey = to_world(np.eye(3), 'y', 'm')[0], to_world(np.eye(3), 'y', 'm')[1]
    np.testing.assert_array_equal(np.cross(ex, ey), to_world(np.eye(3), 'y', 'm')[2])


def test_one_position_converts_as_the_array_form():
    # the client converts a frame's few markers row by row (world_row); to_world is the
    # array form the other readers use: the same numbers, bit for bit
    rng = np.random.default_rng(1)
    xyz = rng.normal(size=(50, 3)) * 1e3
    for axis in ('y', 'z'):
        for unit in ('m', 'mm'):
            rows = np.array([world_row(*p, axis, unit) for p in xyz.tolist()])
            np.testing.assert_array_equal(rows, to_world(xyz, axis, unit))
