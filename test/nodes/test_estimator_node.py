"""The estimator node over real DDS, fed by the real bridge: a full occlusion ends in "no fix"
(nothing published, /diagnostics says so), the denoised inputs are published."""
from __future__ import annotations

import math

from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from skate_ros.nodes import convert
from skate_ros.nodes.estimator import Estimator
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.runner import SpinningGraph

from ros_helpers import Collector, rider_config, wait_for

TOPICS = {'/board/odometry': Odometry, '/diagnostics': DiagnosticArray,
          '/board/denoised/wheel_angles': JointState, '/board/denoised/force': WrenchStamped}


def test_full_occlusion_gives_no_fix_in_diagnostics_and_no_estimates(ros, tmp_path):
    # 5 s session, every marker hidden from 1.5 s for 2.5 s (> max_coast_s = 1 s)
    cfg = rider_config(tmp_path, duration_s=5.0, occlusions=[
        'board:1.5:2.5', 'front:1.5:2.5', 'rear:1.5:2.5'])
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, TOPICS))
        estimator = graph.add(Estimator(context=ros, parameter_overrides=[
            Parameter('diagnostics_period_s', value=0.2)]))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('wait_for_subscribers', value=1),
            Parameter('wait_for_subscribers_timeout_s', value=30.0)]))
        assert wait_for(lambda: bridge.finished, 60.0)

        def no_fix(msg):
            return any(st.name == 'skate_ros: estimator' and st.message == 'no fix'
                       for st in msg.status)
        # (a loaded machine drops frames in the queues: the test asks for the no-fix
        # diagnostic and for estimates after the markers return, not for every frame)
        assert wait_for(lambda: any(no_fix(m) for m in list(sink.messages['/diagnostics'])),
                        20.0)
        assert wait_for(lambda: estimator.last_status not in ('no_fix', 'coasting'), 20.0)

        def seconds() -> list[float]:          # odometry stamps from the first estimate's frame
            with sink._lock:
                stamps = [convert.to_seconds(m.header.stamp)
                          for m in sink.messages['/board/odometry']]
            return [s - stamps[0] + 2 / 120 for s in stamps] if stamps else []
        assert wait_for(lambda: (seconds() or [0.0])[-1] > 4.0, 20.0)  # markers back at 4 s
    # no estimate between the coast bound (1 s into the occlusion) and the markers' return
    assert [t for t in seconds() if 1.5 + 1.0 + 0.05 < t < 4.0 - 0.05] == []
    assert sink.count('/board/denoised/wheel_angles') > 10
    assert sink.count('/board/denoised/force') > 10


def test_the_row_summary_topic_has_its_documented_layout(ros, tmp_path):
    from std_msgs.msg import Float64MultiArray

    from skate_ros.core.estimation.row_summary import SUMMARY_KEYS
    from skate_ros.core.params import load_ros_parameters
    topic = load_ros_parameters('estimator_node.yaml')['summary_topic']
    # 3 s of a wandering rider: past the 2-s fit window, so the rows are the window's
    cfg = rider_config(tmp_path, duration_s=3.0, rider='strong')
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {topic: Float64MultiArray}))
        graph.add(Estimator(context=ros))
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('wait_for_subscribers', value=1),
            Parameter('wait_for_subscribers_timeout_s', value=30.0)]))
        assert wait_for(lambda: bridge.finished, 60.0)
        assert wait_for(lambda: sink.count(topic) > 20, 20.0)
    msgs = list(sink.messages[topic])
    last = msgs[-1]
    assert [d.label for d in last.layout.dim] == [','.join(SUMMARY_KEYS), 'value,sigma,spread']
    assert [d.size for d in last.layout.dim] == [len(SUMMARY_KEYS), 3]
    for m in msgs:
        rows = [m.data[3 * i:3 * i + 3] for i in range(len(SUMMARY_KEYS))]
        assert len(m.data) == 3 * len(SUMMARY_KEYS)
        assert all(math.isfinite(v) for v in m.data)
        # (the first frames' amplitudes start at 0, where their sigma is 0 on /board/sine_fit too)
        assert all(sigma >= 0 for _, sigma, _ in rows)
        assert all(spread >= 0 or spread == convert.NO_SPREAD for _, _, spread in rows)
    assert all(last.data[3 * i + 1] > 0 for i in range(len(SUMMARY_KEYS)))
    # the nominal relative phase of trial 5 (config/rider.yaml), within 3 of its own sigma
    value, sigma, _ = last.data[0:3]
    assert abs(math.degrees(value) - (19.0 + 15.2)) <= 3.0 * math.degrees(sigma) + 1e-9
