"""Schema text and type hashes against the installed ROS wheels' own files."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from mcap_ros2.decoder import DecoderFactory
from mcap.records import Schema
from rosbags.typesys import get_types_from_msg

from skate_ros.core.errors import FormatError
from skate_ros.formats import cdr, msgdefs

SHARE = Path(sys.prefix) / 'share'
# Every type config/topics.yaml names (docs/TOPICS.md)
TOPIC_TYPES = ['sensor_msgs/msg/PointCloud2', 'std_msgs/msg/String',
               'geometry_msgs/msg/PoseStamped', 'geometry_msgs/msg/WrenchStamped',
               'sensor_msgs/msg/JointState', 'nav_msgs/msg/Odometry',
               'std_msgs/msg/Float64MultiArray', 'diagnostic_msgs/msg/DiagnosticArray',
               'rosgraph_msgs/msg/Clock']


def _file(pkg_type: str, suffix: str) -> str:
    pkg, name = pkg_type.split('/')[0], pkg_type.split('/')[-1]
    return (SHARE / pkg / 'msg' / f'{name}{suffix}').read_text()


def test_wrench_stamped_schema_built_by_hand():
    # rosbag2 order: root, then sorted deps depth-first: geometry_msgs/Wrench (-> Vector3),
    # then std_msgs/Header (-> builtin_interfaces/Time).
    sep = '\n' + '=' * 80 + '\nMSG: '
    expected = (_file('geometry_msgs/WrenchStamped', '.msg')
                + sep + 'geometry_msgs/Wrench\n' + _file('geometry_msgs/Wrench', '.msg')
                + sep + 'geometry_msgs/Vector3\n' + _file('geometry_msgs/Vector3', '.msg')
                + sep + 'std_msgs/Header\n' + _file('std_msgs/Header', '.msg')
                + sep + 'builtin_interfaces/Time\n' + _file('builtin_interfaces/Time', '.msg'))
    assert msgdefs.schema_text('geometry_msgs/msg/WrenchStamped') == expected


def test_no_dependency_repeats():
    # Odometry reaches Header once and Vector3/Point/Quaternion through several paths.
    text = msgdefs.schema_text('nav_msgs/msg/Odometry')
    names = [ln[5:] for ln in text.splitlines() if ln.startswith('MSG: ')]
    assert len(names) == len(set(names))
    assert set(names) >= {'std_msgs/Header', 'geometry_msgs/Vector3', 'geometry_msgs/Point'}


@pytest.mark.parametrize('msg_type', TOPIC_TYPES)
def test_recorded_type_hash_is_the_installed_distributions(msg_type):
    """The bags carry rosbags' RIHS01 hash (computed from its store); the installed wheels'
    type description (Kilted's or Jazzy's) is an independent statement of it."""
    doc = json.loads(_file(msg_type, '.json'))
    assert cdr.typestore().hash_rihs01(msg_type) == doc['type_hashes'][0]['hash_string']


@pytest.mark.parametrize('msg_type', TOPIC_TYPES)
def test_schema_parses_to_the_store_definitions(msg_type):
    parsed = get_types_from_msg(msgdefs.schema_text(msg_type), msg_type)
    store = cdr.typestore().fielddefs
    for name, definition in parsed.items():
        assert definition == store[name], name


def test_mcap_ros2_decoder_reads_our_cdr_with_our_schema():
    # mcap_ros2 parses the schema text independently of rosbags
    msg_type = 'geometry_msgs/msg/WrenchStamped'
    data = cdr.serialize(msg_type, cdr.wrench_stamped(1_500_000_000, 'board', (0.0, 12.5, 0.0)))
    schema = Schema(id=1, name=msg_type, encoding='ros2msg',
                    data=msgdefs.schema_text(msg_type).encode())
    decoder = DecoderFactory().decoder_for('cdr', schema)
    msg = decoder(data)
    assert msg.wrench.force.y == 12.5 and msg.header.frame_id == 'board'
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)


def test_unknown_type_is_a_clear_error():
    with pytest.raises(FormatError, match='no nosuch_msgs/msg/Thing.msg'):
        msgdefs.schema_text('nosuch_msgs/msg/Thing')
    with pytest.raises(FormatError, match='not of the form'):
        msgdefs.full_name('PointCloud2')
