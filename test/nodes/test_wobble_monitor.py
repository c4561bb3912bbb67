"""The wobble monitor and the example wearable over real DDS: warnings rise at once, fall with
hysteresis, carry the frame's stamp; stale input is level 3 with its reason, on the warning and
on the monitor's own diagnostics; bad parameter changes are refused with a reason."""
from __future__ import annotations

import math
import time

from rclpy.parameter import Parameter

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

from skate_ros.core.wobble.warning import WarningParams
from skate_ros.core.wobble.wobble import RosatelloParams, WobbleAnalyzer
from skate_ros.nodes import convert
from skate_ros.nodes.runner import SpinningGraph
from skate_ros.nodes.wearable_example import WearableExample
from skate_ros.nodes.wobble_monitor import WobbleMonitor

from ros_helpers import Collector, wait_for

W_S = 0.05


def odometry(stamp: float, speed: float) -> Odometry:
    msg = Odometry()
    msg.header.stamp = convert.to_time(stamp)
    msg.twist.twist.linear.x = speed
    return msg


def test_speed_ramp_through_the_wobble_speed(ros):
    u_crw = WobbleAnalyzer(RosatelloParams.from_config().with_overrides(W_s=W_S)) \
        .model2_critical_wobble_speed_mps  # 6.13 m/s (docs/WOBBLE.md)
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/rider/warning': DiagnosticArray}))
        monitor = graph.add(WobbleMonitor(context=ros, parameter_overrides=[
            Parameter('somatosensory_weight', value=W_S)]))
        wearable = graph.add(WearableExample(context=ros))
        pub = monitor.create_publisher(Odometry, '/board/odometry', 100)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 5.0)
        # 0 -> 7 m/s over 7 s, then back down to 3 m/s, at 120 Hz of stamps
        speeds = [k / 120 for k in range(840)] + [7.0 - 4.0 * k / 240 for k in range(240)]
        stamps = [100.0 + k / 120 for k in range(len(speeds))]
        for t, u in zip(stamps, speeds):
            pub.publish(odometry(t, u))
            time.sleep(0.001)  # ~1 kHz: the monitor keeps up, nothing is queued out
        assert wait_for(lambda: sink.count('/rider/warning') > 100, 5.0)
        assert wait_for(lambda: wearable.level is not None, 2.0)
    warnings = sink.messages['/rider/warning']
    levels = [int.from_bytes(w.status[0].level, 'little') for w in warnings]
    stamp_of = [convert.to_seconds(w.header.stamp) for w in warnings]
    # each warning carries the stamp of the frame behind it (ns rounding of the stamp only)
    assert all(min(abs(s - x) for x in stamps) < 1e-6 for s in stamp_of)
    first_warn = stamp_of[levels.index(1)]
    first_error = stamp_of[levels.index(2)]
    speed_at = {round(t, 6): u for t, u in zip(stamps, speeds)}
    # WARN anticipates: before the wobble speed (lookahead 1.2 s at 1 m/s^2, margin 0.5 m/s)
    assert speed_at[round(first_warn, 6)] < u_crw - 0.4
    # ERROR once past it (the wobble pole crosses at the critical speed itself)
    assert abs(speed_at[round(first_error, 6)] - u_crw) < 0.05
    # coming back down, it falls below ERROR only after the hold time
    last_error = max(t for t, lvl in zip(stamp_of, levels) if lvl == 2)
    crossed_down = next(t for t, u in zip(stamps, speeds) if t > 107.0 and u < u_crw)
    assert last_error - crossed_down >= 0.45  # hold_s = 0.5 s (config), one frame of slack
    # rate limit: no more than max_rate_hz (20) messages per second besides level changes
    changes = sum(1 for a, b in zip(levels, levels[1:]) if a != b)
    assert len(warnings) <= 20 * (stamps[-1] - stamps[0]) + changes + 2
    assert wearable.level in (0, 1, 2, 3)   # 3 once the ramp's frames have stopped


def _level(status) -> int:
    return int.from_bytes(status.level, 'little')


def test_stale_input_is_level_3_with_the_reason_while_the_monitor_lives(ros):
    stale_after = WarningParams.from_config().stale_after_s
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/rider/warning': DiagnosticArray,
                                         '/diagnostics': DiagnosticArray}))
        monitor = graph.add(WobbleMonitor(context=ros, parameter_overrides=[
            Parameter('diagnostics_period_s', value=0.1)]))
        wearable = graph.add(WearableExample(context=ros))
        pub = monitor.create_publisher(Odometry, '/board/odometry', 100)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 5.0)
        stamps = [200.0 + k / 120 for k in range(60)]
        for t in stamps:
            pub.publish(odometry(t, 2.0))
            time.sleep(1 / 120)
        stopped = time.monotonic()

        def monitor_status():
            return [st for m in sink.messages['/diagnostics'] for st in m.status
                    if st.name == 'skate_ros: wobble_monitor']

        assert wait_for(lambda: any(_level(w.status[0]) == 3
                                    for w in sink.messages['/rider/warning']), 5.0)
        assert wait_for(lambda: any(_level(st) == 3 for st in monitor_status()), 5.0)
        assert wait_for(lambda: wearable.level == 3, 2.0)
        fresh = pub.get_subscription_count() > 0   # still alive, still listening
    warnings = sink.messages['/rider/warning']
    levels = [_level(w.status[0]) for w in warnings]
    stamp_of = [convert.to_seconds(w.header.stamp) for w in warnings]
    # each STALE carries the stamp of the last frame behind it (a loaded machine can stall
    # this publisher longer than stale_after_s between frames: a STALE then, rightly)
    assert all(min(abs(t - x) for x in stamps) < 1e-6
               for t, lvl in zip(stamp_of, levels) if lvl == 3)
    assert all(lvl in (0, 3) for lvl in levels)   # 2 m/s, W_s = 0.5: nothing else to say
    first = next(k for k, (t, lvl) in enumerate(zip(stamp_of, levels))
                 if lvl == 3 and abs(t - stamps[-1]) < 1e-6)   # once the frames stopped
    stale = warnings[first]
    assert 'no odometry' in stale.status[0].message
    # not before stale_after_s of silence (arrival times on this process's monotonic clock)
    arrived = sink.receive_times['/rider/warning'][first]
    assert arrived - stopped >= stale_after - 0.02   # the last frame's own 1/120 s of slack
    values = {kv.key: kv.value for kv in stale.status[0].values}
    assert values['level'] == 'STALE' and values['state'] == 'stale'
    status = next(st for st in monitor_status() if _level(st) == 3)
    assert status.message.startswith('stale') and fresh


def test_a_bad_warning_parameter_is_refused_with_the_reason(ros):
    with SpinningGraph(ros) as graph:
        monitor = graph.add(WobbleMonitor(context=ros))
        result = monitor.set_parameters([Parameter('warning.max_rate_hz', value=-5.0)])[0]
        # refused by its declared range (node_params), the reason naming it and the range
        assert not result.successful and 'warning.max_rate_hz out of range' in result.reason
        ok = monitor.set_parameters([Parameter('warning.hold_s', value=0.2)])[0]
        assert ok.successful and math.isclose(monitor.policy.p.hold_s, 0.2)
        fixed = monitor.set_parameters([Parameter('rosatello_config', value='x.yaml')])[0]
        assert not fixed.successful and 'read-only parameter: rosatello_config' in fixed.reason


def test_a_speed_beyond_any_board_is_refused_with_the_reason_and_the_monitor_keeps_up(ros):
    """An estimate of 1e8 m/s (a diverged filter, a corrupt bag) once took the monitor minutes
    to follow Model 2's wobble mode up to it; it is refused at once and counted."""
    limit = RosatelloParams.from_config().u_valid_max
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/rider/warning': DiagnosticArray,
                                         '/diagnostics': DiagnosticArray}))
        monitor = graph.add(WobbleMonitor(context=ros, parameter_overrides=[
            Parameter('diagnostics_period_s', value=0.1)]))
        pub = monitor.create_publisher(Odometry, '/board/odometry', 100)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 5.0)
        pub.publish(odometry(300.0, 1e8))
        pub.publish(odometry(300.0 + 1 / 120, 2 * limit))
        for k in range(2, 30):   # then a board at 2 m/s: its warnings follow at once
            pub.publish(odometry(300.0 + k / 120, 2.0))
            time.sleep(1 / 120)

        def rejections():
            return [{kv.key: kv.value for kv in st.values}
                    for m in sink.messages['/diagnostics'] for st in m.status
                    if st.name == 'skate_ros: wobble_monitor']

        # 10 s: discovery and the first diagnostics on a loaded 2-core machine, not the refusal
        assert wait_for(lambda: any(v.get('rejected_speeds') == '2' for v in rejections()), 10.0)
        assert wait_for(lambda: sink.count('/rider/warning') > 0, 5.0)
    last = next(v for v in rejections() if v.get('rejected_speeds') == '2')
    assert 'u_valid_max' in last['last_rejection'] and 'not a board speed' in last['last_rejection']
    stamps = [convert.to_seconds(w.header.stamp) for w in sink.messages['/rider/warning']]
    assert all(t > 300.0 + 1.5 / 120 for t in stamps)   # no warning from a refused speed
