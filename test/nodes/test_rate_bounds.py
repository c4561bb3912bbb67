"""What the nodes publish at high frame rates, over real DDS: every frame estimated, the topics
people read bounded on the frames' stamps (publish_max_rate_hz), a queued backlog drained into
one publication, and a 120 Hz source still getting every message of every topic."""
from __future__ import annotations

import time

from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64MultiArray

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.nodes import convert
from skate_ros.nodes.estimator import Estimator
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.node_params import config_defaults
from skate_ros.nodes.outputs import BURST
from skate_ros.nodes.runner import SpinningGraph, make_executor
from skate_ros.nodes.wobble_monitor import WobbleMonitor

from ros_helpers import Collector, rider_config, wait_for

BOUNDED = {'/board/wheel_angles': JointState, '/board/wrench_estimate': WrenchStamped,
           '/board/sine_fit': Float64MultiArray, '/board/denoised/wheel_angles': JointState,
           '/board/denoised/force': WrenchStamped}
OUTPUTS = {**BOUNDED, '/board/odometry': Odometry, '/wobble/margins': Float64MultiArray,
           '/diagnostics': DiagnosticArray}
DEPTH = 5000     # every queue holds a whole test session: nothing is lost to a full queue
PUBLISH_MAX = config_defaults('estimator_node.yaml', 'estimator')['publish_max_rate_hz']
ODOMETRY_MAX = config_defaults('estimator_node.yaml', 'estimator')['odometry_max_rate_hz']


class Frames:
    """A simulated session as the bridge sends it: (F_N, markers) messages per frame, from a
    publisher of this test (QoS deep enough for the whole session)."""

    def __init__(self, ros, rate_hz: float, duration_s: float):
        sim = simulate_session(RiderParams.from_config(duration_s=duration_s, rate_hz=rate_hz))
        self.labels = sim.session.labels
        fill = convert.BridgeMessages('world', 'board', self.labels[:3])
        self.messages = []
        for i, frame in enumerate(sim.session.frames()):
            force, cloud, _ = fill.fill(frame, 1000.0 + i / rate_hz)   # stamps at the rate
            self.messages.append((_copy(force), _copy(cloud)))
        from rclpy.node import Node
        self.node = Node('test_frames', context=ros)
        qos = QoSProfile(depth=DEPTH, reliability=ReliabilityPolicy.RELIABLE)
        self.pub_force = self.node.create_publisher(WrenchStamped, '/mocap/force', qos)
        self.pub_markers = self.node.create_publisher(PointCloud2, '/mocap/markers', qos)

    def publish(self, k: int) -> None:
        force, cloud = self.messages[k]
        if force is not None:
            self.pub_force.publish(force)
        self.pub_markers.publish(cloud)

    def matched(self) -> bool:
        return (self.pub_markers.get_subscription_count() > 0
                and self.pub_force.get_subscription_count() > 0)


def _copy(msg):
    """A message of its own (BridgeMessages refills one set)."""
    if msg is None:
        return None
    out = type(msg)()
    from rclpy.serialization import deserialize_message, serialize_message
    return deserialize_message(serialize_message(msg), type(out))


def _estimator(ros, **params):
    return Estimator(context=ros, parameter_overrides=[
        Parameter('queue_depth', value=DEPTH), Parameter('diagnostics_period_s', value=0.2),
        *(Parameter(k, value=v) for k, v in params.items())])


def test_a_1khz_source_is_estimated_every_frame_and_bounded_on_the_rest(ros):
    n = 2001                                   # 2 s at 1 kHz
    frames = Frames(ros, 1000.0, (n - 1) / 1000.0)
    assert len(frames.messages) == n
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, OUTPUTS))
        estimator = graph.add(_estimator(ros))
        graph.add(WobbleMonitor(context=ros, parameter_overrides=[
            Parameter('queue_depth', value=DEPTH)]))
        assert wait_for(frames.matched, 30.0)
        time.sleep(0.5)                        # the sink matched too (same process)
        start = time.monotonic()
        for k in range(n):                     # paced at about 1 kHz (in bursts of 10)
            frames.publish(k)
            if k % 10 == 9:
                while time.monotonic() < start + (k + 1) / 1000.0:
                    time.sleep(0.001)
        assert wait_for(lambda: estimator.counts['frames'] == n, 60.0), estimator.counts
        time.sleep(1.0)                        # the last messages land
        counts = dict(estimator.counts)
        got = {topic: sink.count(topic) for topic in OUTPUTS}
    span_s = (n - 1) / 1000.0
    # every frame estimated: the EKF fused each from the second on (two complete frames
    # start the filter), and the fits were fed each
    assert counts['fused'] == n - 1, counts
    # the rest of the frame: at most publish_max_rate_hz on the stamps' axis, plus the
    # bound's burst (outputs.BURST); at least one estimate went out
    bound = PUBLISH_MAX * span_s + BURST
    for topic in BOUNDED:
        assert 0 < got[topic] <= bound, (topic, got[topic], bound)
    assert counts['estimates'] <= bound
    # the odometry: every frame up to odometry_max_rate_hz, above it that many a second and
    # the newest of each burst (at most one a callback beyond the bound); the monitor's
    # margins are bounded as the estimator's rest
    callbacks = counts['frames'] - counts['drained']
    assert 0 < got['/board/odometry'] <= min(ODOMETRY_MAX * span_s + BURST + callbacks, n - 1)
    assert counts['odometry'] <= ODOMETRY_MAX * span_s + BURST + callbacks
    monitor_bound = config_defaults('wobble_monitor.yaml', 'wobble_monitor')[
        'publish_max_rate_hz'] * span_s + BURST
    assert 0 < got['/wobble/margins'] <= monitor_bound
    # /diagnostics says how many frames the EKF fused
    last = [st for m in sink.messages['/diagnostics'] for st in m.status
            if st.name == 'skate_ros: estimator']
    assert {kv.key: kv.value for kv in last[-1].values}['fused'] == str(n - 1)


def test_a_backlog_is_taken_from_the_queue_and_each_frame_published_within_the_bounds(ros):
    n = 50                                     # 50 frames at 120 Hz, queued before any spin
    frames = Frames(ros, 120.0, (n - 1) / 120.0)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, OUTPUTS))
        estimator = _estimator(ros)            # spun by hand, below
        executor = make_executor(ros)
        executor.add_node(estimator)
        try:
            assert wait_for(frames.matched, 30.0)
            assert wait_for(lambda: sink.count('/board/odometry') == 0 and all(
                pub.get_subscription_count() > 0 for pub in (estimator.pub_odom,
                                                             estimator.pub_joints)), 30.0)
            for k in range(n):
                frames.publish(k)
            from rclpy.duration import Duration
            for pub in (frames.pub_force, frames.pub_markers):   # in the estimator's queues
                assert pub.wait_for_all_acked(Duration(seconds=10.0))
            deadline = time.monotonic() + 30.0
            while estimator.counts['frames'] < n and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
            for _ in range(20):                # events of the messages taken: nothing left
                executor.spin_once(timeout_sec=0.01)
            assert wait_for(lambda: sink.count('/board/odometry') >= 1, 10.0)
            time.sleep(0.5)
        finally:
            executor.remove_node(estimator)
            estimator.destroy_node()
            executor.shutdown(timeout_sec=1.0)
    counts = estimator.counts
    assert counts['frames'] == n and counts['fused'] == n - 1, counts
    # a callback took the other clouds (and their F_N) from the queue and estimated every
    # frame. (When the executor hands over every F_N first, the first cloud's has left the
    # pairing's buffer of 16 and that cloud waits for the next one, which the executor hands
    # over too: 48 taken, not 49.) 120 Hz is below both bounds (300 Hz): every frame's
    # messages went out, queued or not, in the frames' order, the newest last
    assert counts['drained'] >= n - 2, counts
    assert counts['odometry'] == counts['estimates'] == n - 1, counts
    assert sink.count('/board/odometry') == n - 1 and sink.count('/board/wheel_angles') == n - 1
    stamps = [convert.to_seconds(m.header.stamp) for m in sink.messages['/board/odometry']]
    assert stamps == sorted(stamps)
    assert abs(stamps[-1] - (1000.0 + (n - 1) / 120.0)) < 1e-6   # the last frame's stamp


def test_a_120hz_source_gets_every_message_of_every_topic(ros, tmp_path):
    n = 241                                    # 2 s at 120 Hz, one frame at a time
    frames = Frames(ros, 120.0, (n - 1) / 120.0)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, OUTPUTS))
        estimator = graph.add(_estimator(ros))
        monitor = graph.add(WobbleMonitor(context=ros, parameter_overrides=[
            Parameter('queue_depth', value=DEPTH)]))
        # every reader matched before the first frame (the monitor and this sink on the
        # odometry, the sink on the margins): a message sent before is not theirs
        assert wait_for(lambda: frames.matched()
                        and estimator.pub_odom.get_subscription_count() >= 2
                        and monitor.pub_margins.get_subscription_count() >= 1, 30.0)
        time.sleep(0.5)
        for k in range(n):   # the next frame once this one is in: nothing queues
            frames.publish(k)
            assert wait_for(lambda: estimator.counts['frames'] == k + 1, 10.0), k
        assert wait_for(lambda: sink.count('/wobble/margins') == n - 1, 20.0), \
            sink.count('/wobble/margins')
        time.sleep(0.5)
        counts = dict(estimator.counts)
        got = {topic: sink.count(topic) for topic in OUTPUTS}
        denoised = [convert.to_seconds(m.header.stamp)
                    for m in sink.messages['/board/denoised/wheel_angles']]
    assert counts['fused'] == counts['odometry'] == counts['estimates'] == n - 1, counts
    for topic in ('/board/odometry', '/board/wheel_angles', '/board/wrench_estimate',
                  '/board/sine_fit', '/wobble/margins'):
        assert got[topic] == n - 1, (topic, got[topic])
    # the band-passes speak once they have data: from then on, every frame
    assert denoised and len(denoised) == got['/board/denoised/force']
    assert len(denoised) == round((denoised[-1] - denoised[0]) * 120.0) + 1

    # the bridge: markers, F_N and the pose of every frame of a 120 Hz camera
    cfg = rider_config(tmp_path, duration_s=1.0)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/mocap/markers': PointCloud2,
                                         '/mocap/board_pose': PoseStamped,
                                         '/mocap/force': WrenchStamped}))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('wait_for_subscribers', value=1),
            Parameter('wait_for_subscribers_timeout_s', value=30.0)]))
        assert wait_for(lambda: bridge.finished, 60.0)
        assert wait_for(lambda: sink.count('/mocap/board_pose') == 121, 20.0), \
            sink.count('/mocap/board_pose')
    assert bridge.published == sink.count('/mocap/markers') == sink.count('/mocap/force') == 121


def test_a_1khz_camera_gets_markers_and_force_every_frame_and_the_pose_bounded(ros, tmp_path):
    cfg = rider_config(tmp_path, duration_s=1.0, rate_hz=1000.0)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/mocap/board_pose': PoseStamped}))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('wait_for_subscribers', value=1),
            Parameter('wait_for_subscribers_timeout_s', value=30.0)]))
        assert wait_for(lambda: bridge.finished, 60.0)
        time.sleep(1.0)
        poses = sink.count('/mocap/board_pose')
    assert bridge.published == 1001
    bound = config_defaults('mocap_bridge.yaml', 'mocap_bridge')['publish_max_rate_hz'] * 1.0
    assert 0.5 * bound <= poses <= bound + BURST, poses   # on the stamps: ~300 of 1001


def test_a_bag_recorded_at_1khz_replays_and_compares_with_the_truth(tmp_path, capsys):
    """A graph at 1 kHz records the markers and F_N of every frame and its bounded outputs;
    that bag replays, and its estimates compare with the simulated truth."""
    import json
    from skate_ros.cli.main import main
    from skate_ros.formats import BagReader, write_session
    sim = simulate_session(RiderParams.from_config(trial=5, duration_s=3.0, rate_hz=1000.0))
    truth = json.dumps(sim.truth_dict())
    src = tmp_path / 'src'
    write_session(sim.session, src)
    (tmp_path / 'src.truth.json').write_text(truth)
    summaries = {}
    for bag_in, bag_out in (('src', 'at_1khz'), ('at_1khz', 'again')):
        # at half speed: one process holds the player, the graph, the recorder and the
        # summary's observer, whose queue (1000) a faster replay overruns on a loaded machine
        assert main(['replay', str(tmp_path / bag_in), '--out', str(tmp_path / bag_out),
                     '--rate', '0.5', '--json']) == 0
        summaries[bag_in] = json.loads(capsys.readouterr().out)
        (tmp_path / f'{bag_out}.truth.json').write_text(truth)
    n = len(sim.session)
    assert n == 3001
    recorded = BagReader(tmp_path / 'at_1khz').topics
    # what was published: every frame's markers and F_N; the odometry at most
    # odometry_max_rate_hz and the rest of the frame at most publish_max_rate_hz on the stamps
    # (replay publishes each frame in turn: drain_queue false, no burst beyond the bounds)
    assert recorded['/mocap/markers'].message_count == n
    assert recorded['/mocap/force'].message_count == n
    odometry_bound = ODOMETRY_MAX * (n - 1) / 1000.0 + BURST
    assert 0.5 * odometry_bound < recorded['/board/odometry'].message_count <= odometry_bound
    bound = PUBLISH_MAX * (n - 1) / 1000.0 + BURST
    for topic in BOUNDED:
        assert 0.5 * bound < recorded[topic].message_count <= bound, topic
    # the 1 kHz bag replays like its source: every frame reaches the new bag
    assert BagReader(tmp_path / 'again').topics['/mocap/markers'].message_count == n
    for summary in summaries.values():
        assert summary['frames_in_bag'] == n
        cmp = summary['estimates_vs_truth']
        # speed from 0.5 mm markers: the EKF's own 1-sigma is ~0.01 m/s at 120 Hz (less at
        # 1 kHz); 3 sigma, as the 120 Hz session's test
        assert cmp['speed_rms_error_mps'] < 0.03, cmp
        # the yaw moment is never measured: its RMS error well below its size
        assert cmp['torque_rms_error_nm'] < 0.25 * cmp['torque_rms_true_nm'], cmp
