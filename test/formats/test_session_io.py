"""Sessions through every format: C3D, CSV, MCAP file, rosbag2 directory."""
from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader

from formats.session_factory import LABELS, assert_same_session, make_session
from skate_ros.core.errors import FormatError
from skate_ros.core.interfaces import Session
from skate_ros.formats import cdr, marker_cloud, read_session, write_session
from skate_ros.formats.c3d import write_c3d
from skate_ros.formats.csv_session import write_csv
from skate_ros.formats.rosbag2_mcap import BagWriter, qos_profile_yaml

# Tolerances: C3D stores float32. Positions reach |3.3| m (3300 mm), where one float32 ulp is
# 2.4e-4 mm = 2.4e-7 m (and 2.4e-7 at 3.3 m too); rounding to nearest is within half an ulp,
# two such roundings (m vs mm files) within one. Force |F| <= 30 N: one float32 ulp is 1.9e-6 N.
# Bags store float64 positions (exact) and ns stamps (t within 0.5 ns). CSV writes 17
# significant digits (exact for float64); the mm path multiplies and divides by 1000 (a few ulp
# of 3.3 m, ~1e-15 m).
C3D_POS_ATOL = float(np.spacing(np.float32(3300.0))) * 1e-3
C3D_FORCE_ATOL = float(np.spacing(np.float32(30.0)))
NS_ATOL = 0.5e-9
CSV_MM_ATOL = 1e-15


@pytest.mark.parametrize('name, pos_atol, t_atol, force_atol', [
    ('s.c3d', C3D_POS_ATOL, 1e-12, C3D_FORCE_ATOL),
    ('s.csv', 0.0, 0.0, 0.0),
    ('s.mcap', 0.0, NS_ATOL, 0.0),
    ('bagdir', 0.0, NS_ATOL, 0.0),
])
def test_round_trip_every_format(tmp_path, session, name, pos_atol, t_atol, force_atol):
    path = tmp_path / name
    write_session(session, path)
    back = read_session(path)
    assert_same_session(session, back, pos_atol, t_atol, force_atol)
    assert np.isnan(back.markers[len(session) // 2]).all()  # the all-occluded frame survives


def test_bags_are_read_by_rosbags_and_strict_mcap(tmp_path, session):
    write_session(session, tmp_path / 'file.mcap')
    write_session(session, tmp_path / 'dir')
    assert sorted(p.name for p in (tmp_path / 'dir').iterdir()) == ['dir_0.mcap', 'metadata.yaml']
    for target, mcap_file in ((tmp_path / 'file.mcap', tmp_path / 'file.mcap'),
                              (tmp_path / 'dir', tmp_path / 'dir' / 'dir_0.mcap')):
        with open(mcap_file, 'rb') as f:
            assert sum(1 for _ in StreamReader(f, validate_crcs=True).records) > len(session)
        with AnyReader([target]) as reader:
            counts = {c.topic: c.msgcount for c in reader.connections}
            clouds = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                      reader.messages([c for c in reader.connections
                                       if c.topic == '/mocap/markers'])]
        assert counts['/mocap/markers'] == len(session)
        assert counts['/mocap/force'] == int(np.isfinite(session.force_n).sum())
        assert counts['/mocap/marker_labels'] == 1
        pos, fn, _ = marker_cloud.unpack_markers(clouds[3].data, clouds[3].width,
                                                 clouds[3].point_step, clouds[3].fields, 3)
        np.testing.assert_array_equal(pos, session.markers[3])
        assert fn == session.frame_numbers[3]


def test_c3d_in_mm_and_in_m_read_identically(tmp_path, session):
    import ezc3d

    write_c3d(session, tmp_path / 'mm.c3d')
    c = ezc3d.c3d(str(tmp_path / 'mm.c3d'))
    assert c['parameters']['POINT']['UNITS']['value'] == ['mm']
    assert c['parameters']['POINT']['LABELS']['value'] == list(LABELS)
    assert c['parameters']['ANALOG']['LABELS']['value'] == ['FN']
    assert c['parameters']['ANALOG']['UNITS']['value'] == ['N']
    residuals = c['data']['meta_points']['residuals'][0]
    np.testing.assert_array_equal(residuals.T < 0, np.isnan(session.markers).any(axis=2))
    # the same data stored in m
    c['parameters']['POINT']['UNITS']['value'] = ['m']
    c['data']['points'][:3] *= 1e-3
    c.write(str(tmp_path / 'm.c3d'))
    a, b = read_session(tmp_path / 'mm.c3d'), read_session(tmp_path / 'm.c3d')
    # float32 storage of m vs mm values: both within a float32 ulp of the float64 truth
    assert_same_session(a, b, C3D_POS_ATOL, 0.0, 0.0)
    assert_same_session(session, b, C3D_POS_ATOL, 1e-12, C3D_FORCE_ATOL)


def test_c3d_large_frame_numbers_and_gaps(tmp_path):
    s = make_session(n=50, first_frame=1_234_567)
    keep = np.ones(50, bool)
    keep[[10, 11, 30]] = False  # three dropped frames
    s = Session(s.rate_hz, s.labels, s.t[keep], s.frame_numbers[keep], s.markers[keep],
                s.force_n[keep])
    write_session(s, tmp_path / 'g.c3d')
    back = read_session(tmp_path / 'g.c3d')
    assert back.frame_numbers[0] == 1_234_567 and len(back) == 50  # gaps become frames
    gaps = [10, 11, 30]
    assert np.isnan(back.markers[gaps]).all() and np.isnan(back.force_n[gaps]).all()
    np.testing.assert_allclose(back.markers[keep], s.markers, atol=C3D_POS_ATOL)


def test_c3d_errors(tmp_path, session):
    write_session(session, tmp_path / 's.c3d')
    with pytest.raises(FormatError, match=r"\['toe'\] not in POINT:LABELS"):
        read_session(tmp_path / 's.c3d', labels=['board', 'toe'])
    with pytest.raises(FormatError, match="analog channel 'FZ'"):
        read_session(tmp_path / 's.c3d', force_label='FZ')
    import ezc3d

    c = ezc3d.c3d(str(tmp_path / 's.c3d'))
    c['parameters']['POINT']['UNITS']['value'] = ['in']
    c.write(str(tmp_path / 'inch.c3d'))
    with pytest.raises(FormatError, match="POINT:UNITS 'in' unknown"):
        read_session(tmp_path / 'inch.c3d')
    (tmp_path / 'junk.c3d').write_bytes(b'\x00' * 700)
    with pytest.raises(FormatError, match='junk.c3d'):
        read_session(tmp_path / 'junk.c3d')


def test_c3d_label_subset_in_requested_order(tmp_path, session):
    write_session(session, tmp_path / 's.c3d')
    back = read_session(tmp_path / 's.c3d', labels=['rear', 'board'])
    assert back.labels == ('rear', 'board')
    np.testing.assert_allclose(back.marker('rear'), session.marker('rear'), atol=C3D_POS_ATOL)


def test_csv_in_mm_reads_back_in_m(tmp_path, session):
    write_csv(session, tmp_path / 'mm.csv', units='mm')
    first = (tmp_path / 'mm.csv').read_text().splitlines()[0]
    assert first.startswith('# skate_ros session v1, rate_hz=120.0, units=mm')
    assert_same_session(session, read_session(tmp_path / 'mm.csv'), CSV_MM_ATOL, 0.0, 0.0)



def test_csv_in_cm_reads_in_metres(tmp_path):
    # written by hand (write_csv shares the unit table, so a round trip cannot catch a wrong
    # factor): a 0.80 m board, its centre at (1.234, -0.567) m, 0.089 m up
    (tmp_path / 'cm.csv').write_text(
        '# skate_ros session v1, rate_hz=120, units=cm\n'
        't_s,frame,board_x,board_y,board_z,front_x,front_y,front_z,rear_x,rear_y,rear_z,FN\n'
        '0,1,123.4,-56.7,8.9,163.4,-56.7,8.9,83.4,-56.7,8.9,412.5\n'
        '0.00833,2,124.4,-56.7,8.9,164.4,-56.7,8.9,84.4,-56.7,8.9,410.0\n')
    s = read_session(tmp_path / 'cm.csv')
    assert s.meta['units_read'] == 'cm'
    # one product by 1e-2 after parsing: within a few ulp of 1.6 m (~1e-15 m)
    np.testing.assert_allclose(s.marker('board')[0], [1.234, -0.567, 0.089], rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.marker('front')[1] - s.marker('rear')[1], [0.80, 0.0, 0.0],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(s.force_n, [412.5, 410.0], rtol=0, atol=0)  # N in every unit

CSV_HEAD = '# skate_ros session v1, rate_hz=120, units=m\nt_s,frame,board_x,board_y,board_z,FN\n'


@pytest.mark.parametrize('rows, match', [
    ('0,1,0,0,0,1\n0.1,2,0,0\n', r'bad\.csv:4: 4 cells, expected 6'),
    ('0,1,0,0,0,1\n0.1,2,0,abc,0,1\n', r"bad\.csv:4: column 'board_y': 'abc' is not a number"),
    ('0,1.5,0,0,0,1\n', r"bad\.csv:3: frame '1.5' is not an integer"),
    ('0,1,0,inf,0,1\n', r'bad\.csv:3: .* is not finite'),
    (',1,0,0,0,1\n', r'bad\.csv:3: t_s is empty'),
])
def test_csv_malformed_row_names_the_line(tmp_path, rows, match):
    (tmp_path / 'bad.csv').write_text(CSV_HEAD + rows)
    with pytest.raises(FormatError, match=match):
        read_session(tmp_path / 'bad.csv')


def test_csv_empty_and_nan_cells_are_occlusions(tmp_path):
    (tmp_path / 'ok.csv').write_text(CSV_HEAD + '0,1,1,2,3,4\n# note\n\n0.00833,2,,nan,3,\n')
    s = read_session(tmp_path / 'ok.csv')
    assert s.labels == ('board',) and len(s) == 2
    assert np.isnan(s.markers[1]).all() and np.isnan(s.force_n[1])
    np.testing.assert_array_equal(s.markers[0, 0], [1, 2, 3])


@pytest.mark.parametrize('text, match', [
    ('', 'empty file'),
    ('t_s,frame\n', 'not a skate_ros session CSV'),
    ('# skate_ros session v1, units=m\nt_s,frame\n', 'no rate_hz'),
    ('# skate_ros session v1, rate_hz=120, units=ft\nt_s,frame\n', "units 'ft' unknown"),
    ('# skate_ros session v1, rate_hz=-1\nt_s,frame\n', 'not a positive number'),
    ('# skate_ros session v1, rate_hz=120\nt_s,frame,a_x,a_y\n', 'column a_z missing'),
])
def test_csv_bad_header(tmp_path, text, match):
    (tmp_path / 'h.csv').write_text(text)
    with pytest.raises(FormatError, match=match):
        read_session(tmp_path / 'h.csv')


def test_csv_missing_label(tmp_path, session):
    write_session(session, tmp_path / 's.csv')
    with pytest.raises(FormatError, match=r"\['toe'\] not in the columns"):
        read_session(tmp_path / 's.csv', labels=['toe'])


def test_unknown_extension_and_missing_path(tmp_path, session):
    with pytest.raises(FormatError, match="unknown session format '.txt'"):
        write_session(session, tmp_path / 's.txt')
    with pytest.raises(FormatError, match='no such file'):
        read_session(tmp_path / 'nothing.csv')


def test_live_style_bag_with_other_topics(tmp_path):
    """A bag as the recorder would write it: receive-time log stamps, an extra topic, no
    custom_data, labels in another order, an empty cloud, force stamped 1 ms off."""
    s = make_session(n=120, first_frame=500)
    labels = ('rear', 'board', 'front')
    order = [s.labels.index(x) for x in labels]
    t0 = 1_800_000_000_000_000_000
    with BagWriter(tmp_path / 'live') as bag:
        bag.add_topic('/rosout_like', 'std_msgs/msg/String')
        bag.add_topic('/mocap/marker_labels', 'std_msgs/msg/String',
                      qos_profile_yaml(durability='transient_local', depth=1))
        bag.add_topic('/mocap/markers', 'sensor_msgs/msg/PointCloud2')
        bag.add_topic('/mocap/force', 'geometry_msgs/msg/WrenchStamped')
        text = json.dumps({'labels': list(labels), 'force_label': 'FN', 'world_frame': 'world'})
        bag.write('/mocap/marker_labels', cdr.serialize('std_msgs/msg/String',
                                                        cdr.string_msg(text)), t0)
        for i in range(len(s)):
            stamp = t0 + int(round(s.t[i] * 1e9))
            recv = stamp + 2_000_000  # 2 ms transport delay
            data, width = marker_cloud.pack_markers(s.markers[i][order], s.frame_numbers[i])
            msg = cdr.point_cloud2(stamp, 'world', data, width, marker_cloud.FIELDS, 32)
            bag.write('/mocap/markers', cdr.serialize('sensor_msgs/msg/PointCloud2', msg), recv,
                      stamp)
            if np.isfinite(s.force_n[i]):
                w = cdr.wrench_stamped(stamp + 1_000_000, 'board', (0.0, s.force_n[i], 0.0))
                bag.write('/mocap/force', cdr.serialize('geometry_msgs/msg/WrenchStamped', w),
                          recv + 1_000_000)
            bag.write('/rosout_like', cdr.serialize('std_msgs/msg/String',
                                                    cdr.string_msg('noise')), recv)
    back = read_session(tmp_path / 'live', labels=list(s.labels))
    # rate estimated from frame numbers over ns stamps, rounded to 1e-3 Hz
    assert back.rate_hz == 120.0
    assert_same_session(s, back, 0.0, NS_ATOL, 0.0)  # incl. the empty cloud's frame number
    assert back.meta['start_epoch_ns'] == t0 and back.meta['damage'] is None


def test_bag_without_markers_topic(tmp_path):
    with BagWriter(tmp_path / 'b') as bag:
        bag.add_topic('/other', 'std_msgs/msg/String')
    with pytest.raises(FormatError, match='no /mocap/markers topic'):
        read_session(tmp_path / 'b')


def test_empty_session_round_trips_through_bag_and_csv(tmp_path):
    s = Session(120.0, LABELS, np.zeros(0), np.zeros(0), np.zeros((0, 3, 3)), np.zeros(0))
    for name in ('e.mcap', 'e.csv'):
        write_session(s, tmp_path / name)
        back = read_session(tmp_path / name)
        assert len(back) == 0 and back.rate_hz == 120.0 and back.labels == LABELS
