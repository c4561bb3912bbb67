"""The /mocap/markers PointCloud2 layout of docs/TOPICS.md."""
from __future__ import annotations

import numpy as np
import pytest

from skate_ros.core.errors import FormatError
from skate_ros.formats import cdr, marker_cloud as mc


def test_layout_matches_topics_doc():
    # docs/TOPICS.md table: x,y,z FLOAT64 at 0,8,16; marker_id/flags UINT16 at 24/26;
    # frame_number UINT32 at 28; point_step 32. PointField codes: UINT16 = 4, UINT32 = 6, F64 = 8.
    assert [tuple(f) for f in mc.FIELDS] == [('x', 0, 8, 1), ('y', 8, 8, 1), ('z', 16, 8, 1),
                                            ('marker_id', 24, 4, 1), ('flags', 26, 4, 1),
                                            ('frame_number', 28, 6, 1)]
    assert mc.POINT_STEP == 32 == mc.POINT_DTYPE.itemsize


def test_pack_leaves_occluded_out_and_unpacks_exactly():
    pos = np.array([[1.0, 2.0, 3.0], [np.nan, np.nan, np.nan], [-4.5, 5.25, 1e-9]])
    data, width = mc.pack_markers(pos, 123456, flags=[1, 0, 6])
    assert width == 2 and len(data) == 64
    back, frame, flags = mc.unpack_markers(data, width, 32, mc.FIELDS, 3)
    np.testing.assert_array_equal(back, pos)  # float64 on the wire: exact
    assert frame == 123456
    assert flags.tolist() == [1, 0, 6]


def test_raw_bytes_are_little_endian_at_documented_offsets():
    data, _ = mc.pack_markers(np.array([[0.5, 0.0, 0.0], [1.0, 2.0, 3.0]]), 7, flags=[0, 5])
    second = data[32:64]
    assert np.frombuffer(second[0:24], '<f8').tolist() == [1.0, 2.0, 3.0]
    assert int.from_bytes(second[24:26], 'little') == 1
    assert int.from_bytes(second[26:28], 'little') == 5
    assert int.from_bytes(second[28:32], 'little') == 7


def test_empty_cloud_has_no_frame_number():
    data, width = mc.pack_markers(np.full((3, 3), np.nan), 9)
    assert (data, width) == (b'', 0)
    pos, frame, _ = mc.unpack_markers(data, 0, 32, mc.FIELDS, 3)
    assert frame is None and np.isnan(pos).all()


def test_partial_nan_row_is_occluded():
    data, width = mc.pack_markers(np.array([[1.0, np.nan, 0.0]]), 1)
    assert width == 0


@pytest.mark.parametrize('kwargs, match', [
    ({'point_step': 24}, 'point_step'),
    ({'fields': mc.FIELDS[:5]}, 'fields'),
    ({'fields': mc.FIELDS[:3] + (mc.Field('marker_id', 24, 6, 1),) + mc.FIELDS[4:]}, 'fields'),
    ({'is_bigendian': True}, 'big-endian'),
    ({'n_labels': 2}, 'marker_id 2 out of range'),
    ({'width': 4}, 'expected width 4'),
])
def test_decode_refuses_other_layouts(kwargs, match):
    data, width = mc.pack_markers(np.array([[1.0, 2, 3], [4, 5, 6], [7, 8, 9]]), 1)
    args = {'data': data, 'width': width, 'point_step': 32, 'fields': mc.FIELDS, 'n_labels': 3}
    args.update(kwargs)
    with pytest.raises(FormatError, match=match):
        mc.unpack_markers(**args)


def test_decode_refuses_nan_and_repeated_ids():
    raw = np.zeros(2, dtype=mc.POINT_DTYPE)
    raw['marker_id'] = [0, 0]
    with pytest.raises(FormatError, match='repeats'):
        mc.unpack_markers(raw.tobytes(), 2, 32, mc.FIELDS, 3)
    raw['marker_id'] = [0, 1]
    raw['x'][1] = np.nan
    with pytest.raises(FormatError, match='non-finite'):
        mc.unpack_markers(raw.tobytes(), 2, 32, mc.FIELDS, 3)


@pytest.mark.parametrize('pos, frame, match', [
    (np.zeros((3, 2)), 0, r'\(K, 3\)'),
    (np.array([[np.inf, 0.0, 0.0]]), 0, 'infinity'),
    (np.zeros((1, 3)), -1, 'UINT32'),
    (np.zeros((1, 3)), 2**32, 'UINT32'),
])
def test_pack_refuses_bad_input(pos, frame, match):
    with pytest.raises(FormatError, match=match):
        mc.pack_markers(pos, frame)


def test_rosbags_pointcloud2_round_trip():
    pos = np.array([[0.1, 0.2, 0.3], [np.nan] * 3, [1.0, 1.0, 1.0]])
    data, width = mc.pack_markers(pos, 42)
    msg = cdr.point_cloud2(5_000_000_123, 'world', data, width, mc.FIELDS, mc.POINT_STEP)
    back = cdr.deserialize('sensor_msgs/msg/PointCloud2',
                           cdr.serialize('sensor_msgs/msg/PointCloud2', msg))
    assert back.header.frame_id == 'world' and cdr.stamp_ns(back.header.stamp) == 5_000_000_123
    assert back.row_step == 64 and back.is_dense and back.height == 1
    out, frame, _ = mc.unpack_markers(back.data, back.width, back.point_step, back.fields, 3,
                                      back.is_bigendian, back.height)
    np.testing.assert_array_equal(out, pos)
    assert frame == 42
