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


@pytest.mark.parametrize('k', [1, 3, mc.SMALL_CLOUD])
def test_small_clouds_pack_and_unpack_as_the_array_path(k, monkeypatch):
    # A board's few markers go point by point (struct), larger clouds through numpy's
    # structured dtype: the two must give the same bytes, the same rows and the same errors.
    rng = np.random.default_rng(k)
    cases = []
    for trial in range(20):
        pos = rng.normal(size=(k, 3))
        pos[rng.random(k) < 0.3] = np.nan          # occluded rows
        if trial % 5 == 4:
            pos[rng.integers(k), rng.integers(3)] = np.nan   # one NaN coordinate: occluded too
        cases.append((pos, int(rng.integers(0, 2 ** 32))))
    small = [mc.pack_markers(p, n) for p, n in cases]
    small_back = [mc.unpack_markers(d, w, 32, mc.FIELDS, k) for d, w in small]
    monkeypatch.setattr(mc, 'SMALL_CLOUD', -1)      # every cloud through the array path
    for (pos, n), (data, width), back in zip(cases, small, small_back):
        assert (data, width) == mc.pack_markers(pos, n)
        for got, want in zip(back, mc.unpack_markers(data, width, 32, mc.FIELDS, k)):
            np.testing.assert_array_equal(got, want)
    inf = np.zeros((k, 3))
    inf[0, 1] = np.inf
    with pytest.raises(FormatError, match='infinity'):
        mc.pack_markers(inf, 1)
    monkeypatch.undo()
    with pytest.raises(FormatError, match='infinity'):
        mc.pack_markers(inf, 1)


def test_small_cloud_unpack_refuses_what_the_array_path_refuses():
    good, _ = mc.pack_markers(np.zeros((2, 3)), 5)
    point = mc.POINT_DTYPE
    for mutate, message in ((lambda a: a['marker_id'].__setitem__(1, 0), 'repeats'),
                            (lambda a: a['marker_id'].__setitem__(1, 7), 'out of range'),
                            (lambda a: a['frame_number'].__setitem__(1, 6), 'disagree'),
                            (lambda a: a['x'].__setitem__(0, np.inf), 'non-finite')):
        arr = np.frombuffer(good, dtype=point).copy()
        mutate(arr)
        with pytest.raises(FormatError, match=message):
            mc.unpack_markers(arr.tobytes(), 2, 32, mc.FIELDS, 3)


def test_unpacking_a_small_cloud_costs_per_point_not_per_label():
    # A reader that only wants the frame number passes a huge label count (the graph's
    # observer: 2**16); the three points must not cost 65536 rows of Python work. Measured as
    # the work's size, not a time: the result is numpy's own (n_labels, 3) array, not a list.
    data, width = mc.pack_markers(np.zeros((3, 3)), 11)
    import tracemalloc
    tracemalloc.start()
    positions, number, flags = mc.unpack_markers(data, width, 32, mc.FIELDS, 2 ** 16)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert number == 11 and positions.shape == (2 ** 16, 3) and flags.shape == (2 ** 16,)
    # the arrays themselves: 65536 x 3 x 8 + 65536 x 2 bytes = 1.7 MB; a list of 65536 Python
    # rows would add ~8 MB of objects
    assert peak < 2.5e6


@pytest.mark.parametrize('k', [3, mc.SMALL_CLOUD + 2])   # point by point, and through numpy
def test_every_refusal_says_exactly_what_is_wrong_on_both_paths(k):
    good, _ = mc.pack_markers(np.zeros((k, 3)), 5)

    def cloud(mutate):
        arr = np.frombuffer(good, dtype=mc.POINT_DTYPE).copy()
        mutate(arr)
        return arr.tobytes()

    ids = list(range(k))
    repeated, numbers = [0] + ids[:1] + ids[2:], [5] * (k - 1) + [6]
    cases = [
        (lambda a: a['marker_id'].__setitem__(1, 0),
         rf'^marker cloud repeats a marker_id: \[{", ".join(map(str, repeated))}\]$'),
        (lambda a: a['marker_id'].__setitem__(1, k),        # one past the last label
         rf'^marker_id {k} out of range for {k} labels$'),
        (lambda a: a['frame_number'].__setitem__(k - 1, 6),
         rf'^marker cloud points disagree on frame_number: \[{", ".join(map(str, numbers))}\]$'),
        (lambda a: a['y'].__setitem__(0, np.nan),
         r'^marker cloud holds a non-finite coordinate \(occluded markers must be left out\)$'),
    ]
    for mutate, message in cases:
        with pytest.raises(FormatError, match=message):
            mc.unpack_markers(cloud(mutate), k, 32, mc.FIELDS, k)
    inf = np.zeros((k, 3))
    inf[1, 2] = -np.inf
    with pytest.raises(FormatError, match=r'^positions must be finite or NaN \(occluded\), got an '
                                          r'infinity$'):
        mc.pack_markers(inf, 1)
    positions, number, flags = mc.unpack_markers(good, k, 32, mc.FIELDS, k + 1)
    assert flags.dtype == np.uint16 and flags.tolist() == [0] * (k + 1) and number == 5
    assert positions.dtype == np.float64 and np.isnan(positions[k]).all()


def test_the_layout_check_defaults_messages_and_field_order():
    mc.check_layout(32, mc.FIELDS)                        # little-endian, height 1 by default
    mc.check_layout(32, tuple(reversed(mc.FIELDS)))       # the same fields in another order
    mc.check_layout(32, mc.FIELDS[3:] + mc.FIELDS[:3])
    with pytest.raises(FormatError, match=r'^marker cloud is big-endian; the layout is '
                                          r'little-endian$'):
        mc.check_layout(32, mc.FIELDS, True)
    with pytest.raises(FormatError, match=r'^marker cloud height must be 1, got 2$'):
        mc.check_layout(32, mc.FIELDS, False, 2)
    with pytest.raises(FormatError, match=r'^marker cloud point_step 24 != 32$'):
        mc.check_layout(24, mc.FIELDS)
    with pytest.raises(FormatError, match=r"^marker cloud fields \[\('x', 0, 8, 1\)"):
        mc.check_layout(32, mc.FIELDS[:5])
    data, width = mc.pack_markers(np.zeros((2, 3)), 1)
    with pytest.raises(FormatError, match='height must be 1, got 2'):
        mc.unpack_markers(data, width, 32, mc.FIELDS, 2, False, 2)
    positions, _, _ = mc.unpack_markers(data, width, 32, tuple(reversed(mc.FIELDS)), 2)
    np.testing.assert_array_equal(positions, np.zeros((2, 3)))


def test_pack_limits_flags_and_inputs():
    # 65536 markers fit the UINT16 marker_id field, 65537 do not
    assert mc.pack_markers(np.zeros((2 ** 16, 3)), 1)[1] == 2 ** 16
    with pytest.raises(FormatError, match=r'^65537 markers do not fit the UINT16 marker_id '
                                          r'field$'):
        mc.pack_markers(np.zeros((2 ** 16 + 1, 3)), 1)
    data, _ = mc.pack_markers(np.zeros((1, 3)), 2 ** 32 - 1)        # the largest frame number
    assert mc.unpack_markers(data, 1, 32, mc.FIELDS, 1)[1] == 2 ** 32 - 1
    pos = np.zeros((3, 3))
    for bad in ([-1, 0, 0], [0, 2 ** 16, 0]):
        with pytest.raises(FormatError, match=r'^flags outside the UINT16 field$'):
            mc.pack_markers(pos, 1, flags=bad)
    with pytest.raises(FormatError, match=r'^flags must have one entry per marker \(3\), got '
                                          r'\(2,\)$'):
        mc.pack_markers(pos, 1, flags=[0, 1])
    # flags as a column, or as text digits (as a file gives them): one entry per marker
    for flags in ([[65535], [0], [6]], ['65535', '0', '6']):
        data, width = mc.pack_markers(pos, 1, flags=flags)
        assert mc.unpack_markers(data, width, 32, mc.FIELDS, 3)[2].tolist() == [65535, 0, 6]
    # positions as plain lists, None for an occluded coordinate (as numpy reads it: NaN)
    for k in (2, mc.SMALL_CLOUD + 2):
        rows = [[1, 2, 3]] + [[None, None, None]] * (k - 1)
        data, width = mc.pack_markers(rows, 1)
        assert width == 1
