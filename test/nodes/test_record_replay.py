"""Recorder and player over real DDS: the bag is rosbag2-compatible and replays what was sent."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rclpy.parameter import Parameter

from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import PointCloud2

from skate_ros.formats import BagReader
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.player import Player
from skate_ros.nodes.recorder import Recorder
from skate_ros.nodes.runner import SpinningGraph

from ros_helpers import Collector, rider_config, wait_for


def record_simulated(ros, tmp_path, duration_s=1.0) -> Path:
    cfg = rider_config(tmp_path, duration_s=duration_s)
    with SpinningGraph(ros) as graph:
        recorder = graph.add(Recorder(context=ros, parameter_overrides=[
            Parameter('output_dir', value=str(tmp_path)), Parameter('bag_name', value='rec')]))
        # the recorder must see the topics before the first frame: start it first
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg)]))
        expected = int(duration_s * 120) + 1
        assert wait_for(lambda: recorder.counts.get('/mocap/markers', 0) >= expected, 15.0), \
            recorder.counts
        assert bridge.finished
    return tmp_path / 'rec'


def test_recorded_bag_reads_in_rosbags_and_the_strict_mcap_reader(ros, tmp_path):
    bag = record_simulated(ros, tmp_path)
    assert (bag / 'metadata.yaml').is_file()
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns['/mocap/markers'].msgtype == 'sensor_msgs/msg/PointCloud2'
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in
                reader.messages(connections=[conns['/mocap/markers']])]
    assert len(msgs) == 121
    assert msgs[0].header.frame_id == 'world' and msgs[0].point_step == 32
    from mcap.stream_reader import StreamReader
    with open(bag / 'rec_0.mcap', 'rb') as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    assert len(records) > 121
    assert BagReader(bag).damage is None


def test_player_republishes_the_bag_with_clock(ros, tmp_path):
    bag = record_simulated(ros, tmp_path)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/mocap/markers': PointCloud2, '/clock': Clock}))
        player = graph.add(Player(context=ros, parameter_overrides=[
            Parameter('bag', value=str(bag)), Parameter('rate', value=4.0)]))
        assert wait_for(lambda: player.done.is_set(), 10.0)
        assert wait_for(lambda: sink.count('/mocap/markers') >= 121, 3.0)
    assert sink.count('/mocap/markers') == 121
    clocks = [c.clock.sec + c.clock.nanosec * 1e-9 for c in sink.messages['/clock']]
    assert len(clocks) > 50 and clocks == sorted(clocks)


def test_nodes_follow_the_players_clock_with_use_sim_time(ros):
    from skate_ros.nodes.wobble_monitor import WobbleMonitor
    bag = Path(__file__).resolve().parents[2] / 'bags' / 'session_trial5'
    last_log_ns = max(m.log_time_ns for m in BagReader(bag).messages())
    with SpinningGraph(ros) as graph:
        monitor = graph.add(WobbleMonitor(context=ros, parameter_overrides=[
            Parameter('use_sim_time', value=True)]))
        player = graph.add(Player(context=ros, parameter_overrides=[
            Parameter('bag', value=str(bag)), Parameter('rate', value=4.0)]))
        assert wait_for(lambda: player.done.is_set(), 25.0)
        wait_for(lambda: False, 0.3)
        now_ns = monitor.get_clock().now().nanoseconds
    # the bag was recorded long before this test: the monitor's clock is the bag's, to within
    # the /clock period (10 ms) plus delivery
    assert abs(now_ns - last_log_ns) < 0.1e9
    assert player.played > 700


def test_recorder_stores_the_publishers_offered_qos(ros, tmp_path):
    """As rosbag2 does: offered_qos_profiles = what the publishers offer (discovery), not the
    recorder's own subscription (depth 1000, config/recorder.yaml)."""
    import yaml
    bag = record_simulated(ros, tmp_path)
    topics = BagReader(bag).topics
    labels = yaml.safe_load(topics['/mocap/marker_labels'].qos_profile_yaml)
    markers = yaml.safe_load(topics['/mocap/markers'].qos_profile_yaml)
    assert len(labels) == len(markers) == 1  # one publisher each: the bridge
    assert labels[0]['durability'] == 'transient_local' and labels[0]['reliability'] == 'reliable'
    assert markers[0]['durability'] == 'volatile' and markers[0]['reliability'] == 'reliable'
    # DDS discovery does not carry history or depth: rosbag2 stores what rmw reports
    assert markers[0]['depth'] != 1000
    assert set(markers[0]) == {'history', 'depth', 'reliability', 'durability', 'deadline',
                               'lifespan', 'liveliness', 'liveliness_lease_duration',
                               'avoid_ros_namespace_conventions'}


def test_replay_logs_at_the_original_time_and_loses_nothing(tmp_path, capsys):
    """`replay` at rate 1: every frame reaches the estimator and the new bag, logged at its
    original log time (the player's /clock), not the wall clock of the replay."""
    import json
    from skate_ros.cli.main import main
    from skate_ros.core.board.rider import RiderParams, simulate_session
    from skate_ros.formats import write_session
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=3.0)).session
    src = tmp_path / 'src'
    write_session(sim, src)  # stamps from 2024-01-01 (config/formats.yaml)
    original = {m.publish_time_ns: m.log_time_ns for m in BagReader(src).messages(
        ['/mocap/markers'])}
    code = main(['replay', str(src), '--out', str(tmp_path / 'out'), '--rate', '1', '--json'])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    assert summary['frames_replayed'] == summary['frames_in_bag'] == len(sim) == 361
    out = BagReader(tmp_path / 'out')
    assert out.topics['/mocap/markers'].message_count == len(sim)
    # the player publishes /clock before each new frame time (clock_period_s 1 ms,
    # config/player.yaml); the recorder dates a message by the /clock in force at its DDS
    # receive time: the frame's own time, or the previous frame's if DDS delivered the frame
    # before its /clock
    lags = np.array([original[cdr_stamp(m)] - m.log_time_ns
                     for m in out.messages(['/mocap/markers'])])
    period_ns = 1e9 / sim.rate_hz
    assert ((lags == 0) | (np.abs(lags - period_ns) < 2)).all(), np.unique(lags)
    assert (lags == 0).mean() > 0.9, np.unique(lags, return_counts=True)
    first, last = min(original.values()), max(original.values())
    for m in out.messages(['/board/odometry']):  # estimates: at the time of their frame
        assert first <= m.log_time_ns <= last


def cdr_stamp(msg) -> int:
    from skate_ros.formats import cdr
    return cdr.stamp_ns(cdr.deserialize(msg.msg_type, msg.data).header.stamp)
