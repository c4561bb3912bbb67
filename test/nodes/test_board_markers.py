"""What ROS tools see in a recorded bag: the estimator's board on /board/markers
(visualization_msgs/MarkerArray) and the Foxglove layout the repository ships.

The bag is recorded here: `skate-ros replay` of the committed simulated session through the
real estimator and monitor over DDS, recorded by the real recorder.
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from skate_ros.core.board.drawing import BoardShape, board_picture, level_colour
from skate_ros.core.params import load_ros_parameters
from skate_ros.formats import BagReader, cdr
from skate_ros.nodes.node_params import graph_topics

ROOT = Path(__file__).resolve().parents[2]
LAYOUT = ROOT / 'docs' / 'foxglove' / 'skate_ros_layout.json'
TOPICS = graph_topics()
# The marker points are float64 copies of the drawing's float64 geometry: 1e-9 m is far above
# any rounding and far below a millimetre.
TOL_M = 1e-9


@pytest.fixture(scope='module')
def replayed(tmp_path_factory) -> dict[str, list]:
    """topic -> [(type, log time ns, message)] of a replay of bags/session_trial5."""
    from skate_ros.cli.main import main
    out = tmp_path_factory.mktemp('markers') / 'replayed'
    assert main(['replay', str(ROOT / 'bags' / 'session_trial5'), '--out', str(out),
                 '--rate', '0']) == 0
    messages: dict[str, list] = {}
    for m in BagReader(out).messages():
        messages.setdefault(m.topic, []).append(
            (m.msg_type, m.log_time_ns, cdr.deserialize(m.msg_type, m.data)))
    return messages


def _stamp(header) -> int:
    return cdr.stamp_ns(header.stamp)


def test_the_board_is_on_its_topic_in_the_world_frame(replayed):
    markers = replayed[TOPICS['board_markers']]
    assert {t for t, _, _ in markers} == {'visualization_msgs/msg/MarkerArray'}
    period_ns = load_ros_parameters('estimator_node.yaml')['board_markers']['period_s'] * 1e9
    odometry = {_stamp(m.header): m for _, _, m in replayed[TOPICS['odometry']]}
    wheels = {_stamp(m.header): m for _, _, m in replayed[TOPICS['wheel_angles']]}
    frames = len(odometry)
    # one per period_s of stamps: the session's frames over period_s (and the first)
    assert len(markers) >= 0.9 * frames * (1e9 / 120) / period_ns, (len(markers), frames)
    drawn = load_ros_parameters('estimator_node.yaml')['board_markers']
    shape = BoardShape.from_config(drawn['wheel_length_m'], drawn['velocity_arrow_s'])
    levels = {0, 1, 2, 3}
    for _, _, msg in markers:
        deck, casters, arrow = msg.markers
        assert [m.id for m in msg.markers] == [0, 1, 2]
        assert {m.ns for m in msg.markers} == {'board'}
        assert {m.header.frame_id for m in msg.markers} == {'world'}
        assert (deck.type, casters.type, arrow.type) == (4, 5, 0)  # LINE_STRIP, LINE_LIST, ARROW
        stamp = _stamp(deck.header)
        odom, joints = odometry[stamp], wheels[stamp]   # drawn from that frame's estimate
        q = odom.pose.pose.orientation
        pic = board_picture(shape, odom.pose.pose.position.x, odom.pose.pose.position.y,
                            2 * math.atan2(q.z, q.w), odom.twist.twist.linear.x,
                            odom.twist.twist.linear.y, *joints.position)

        def xyz(marker):
            return np.array([[p.x, p.y, p.z] for p in marker.points])

        np.testing.assert_allclose(xyz(deck), pic.deck, atol=TOL_M)
        np.testing.assert_allclose(xyz(casters), pic.casters.reshape(-1, 3), atol=TOL_M)
        np.testing.assert_allclose(xyz(arrow), [pic.velocity_origin,
                                                pic.velocity_origin + pic.velocity], atol=TOL_M)
        rgb = tuple(round(c * 255) for c in (deck.color.r, deck.color.g, deck.color.b))
        assert any(rgb == level_colour(k) for k in levels), rgb


def _resolve(msg, path: str):
    """``msg`` followed along a Foxglove message path's fields (``a.b[2].c``)."""
    value = msg
    for part in path.split('.'):
        m = re.fullmatch(r'(\w+)((?:\[\d+\])*)', part)
        assert m, f'{path}: cannot read {part!r}'
        value = getattr(value, m.group(1))
        for index in re.findall(r'\[(\d+)\]', m.group(2)):
            value = value[int(index)]
    return value


def _layout_paths(layout: dict) -> list[tuple[str, str, str]]:
    """(panel, topic, field path or '') of every topic and message path the layout names."""
    out = []
    for panel, cfg in layout['configById'].items():
        kind = panel.split('!')[0]
        for entry in cfg.get('paths', []):
            topic, _, fields = entry['value'].partition('.')
            out.append((kind, topic, fields))
        for topic in cfg.get('topics', {}):
            out.append((kind, topic, ''))
        if 'topicToRender' in cfg:
            out.append((kind, cfg['topicToRender'], ''))
        if 'topicPath' in cfg:
            topic, _, fields = cfg['topicPath'].partition('.')
            out.append((kind, topic, fields))
    return out


# what each panel reads: the types its data must have
PANEL_TYPES = {'3D': {'visualization_msgs/msg/MarkerArray', 'sensor_msgs/msg/PointCloud2'},
               'DiagnosticSummary': {'diagnostic_msgs/msg/DiagnosticArray'}}


def test_the_foxglove_layout_names_only_what_a_recorded_bag_holds(replayed):
    layout = json.loads(LAYOUT.read_text())
    named = _layout_paths(layout)
    panels = {kind for kind, _, _ in named}
    assert {'3D', 'Plot', 'StateTransitions', 'DiagnosticSummary'} <= panels
    mosaic = json.dumps(layout['layout'])
    assert all(f'"{panel}"' in mosaic for panel in layout['configById']), 'a panel not laid out'
    for kind, topic, fields in named:
        assert topic in replayed, f'{kind}: {topic} is not in the recorded bag'
        types = {t for t, _, _ in replayed[topic]}
        if kind in PANEL_TYPES:
            assert types <= PANEL_TYPES[kind], (kind, topic, types)
        if fields:
            # the last message of the topic has the field, and a plot's field is a number
            value = _resolve(replayed[topic][-1][2], fields)
            if kind == 'Plot':
                assert isinstance(value, (int, float, np.floating, np.integer)), \
                    (topic, fields, value)
    speed = [v for k, t, f in named if k == 'Plot' for v in [f] if t == TOPICS['odometry']]
    assert 'twist.twist.linear.x' in speed          # the speed plot plots the speed
