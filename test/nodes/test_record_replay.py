"""Recorder and player over real DDS: the bag is rosbag2-compatible and replays what was sent."""
from __future__ import annotations

from pathlib import Path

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
        assert wait_for(lambda: player.done.is_set(), 15.0)
        wait_for(lambda: False, 0.3)
        now_ns = monitor.get_clock().now().nanoseconds
    # the bag was recorded long before this test: the monitor's clock is the bag's, to within
    # the /clock period (10 ms) plus delivery
    assert abs(now_ns - last_log_ns) < 0.1e9
    assert player.played > 700
