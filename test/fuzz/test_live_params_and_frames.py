"""Property-based fuzz of the live path: parameter values of every kind into the real
declaration, and mutated MarkerFrames into a real bridge's source thread over real DDS."""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

rclpy = pytest.importorskip('rclpy')
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from skate_ros.core.errors import ParameterError  # noqa: E402
from skate_ros.core.interfaces import MarkerFrame  # noqa: E402
from skate_ros.nodes import convert  # noqa: E402
from skate_ros.nodes.node_params import config_defaults, declare_from_config, spec_for  # noqa
from skate_ros.nodes.runner import SpinningGraph  # noqa: E402

from nodes.test_mocap_bridge import LABELS, TOPICS, bridge_on_queue, good_frame, statuses  # noqa
from ros_helpers import wait_for  # noqa: E402

CONFIGS = {'mocap_bridge': 'mocap_bridge.yaml', 'estimator': 'estimator_node.yaml',
           'wobble_monitor': 'wobble_monitor.yaml', 'recorder': 'recorder.yaml',
           'player': 'player.yaml'}
NAMES = sorted((node, name) for node, cfg in CONFIGS.items()
               for name in config_defaults(cfg, node))

values = st.one_of(
    st.booleans(), st.integers(-2 ** 40, 2 ** 40),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(['', 'y', 'n', 'yes', 'off', 'abc', '1510', '-1', 'nan', '1e300', 'z', 'mm']),
    st.text(max_size=8), st.lists(st.text(max_size=4), max_size=3))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(target=st.sampled_from(NAMES), value=values)
def test_any_parameter_value_is_declared_valid_or_refused_by_name(ros_context, target, value):
    node_name, name = target
    try:
        param = Parameter(name, value=value)
    except (TypeError, ValueError):
        return  # not a ROS parameter value at all: rclpy refuses it before any node
    node = Node(node_name, context=ros_context, parameter_overrides=[param])
    try:
        declare_from_config(node, CONFIGS[node_name])
    except ParameterError as exc:
        assert name in str(exc)  # refused, naming the parameter
        return
    finally:
        node.destroy_node()
    # accepted: the value the node holds is of the parameter's type and inside its range
    default = config_defaults(CONFIGS[node_name], node_name)[name]
    spec = spec_for(node_name, name, default)
    from skate_ros.nodes.node_params import coerce
    held = coerce(spec, value)
    assert spec.check(held) is None


@pytest.fixture(scope='module')
def ros_context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


def mutate(frame: MarkerFrame, kind: str, x: float, n: int) -> MarkerFrame:
    pos = frame.positions.copy()
    if kind == 'stamp':
        return MarkerFrame(frame.frame_number, x, frame.labels, pos, frame.force_n)
    if kind == 'number':
        return MarkerFrame(n, frame.stamp_s, frame.labels, pos, frame.force_n)
    if kind == 'position':
        pos[n % 3, n % 3] = x
        return MarkerFrame(frame.frame_number, frame.stamp_s, frame.labels, pos, frame.force_n)
    if kind == 'force':
        return MarkerFrame(frame.frame_number, frame.stamp_s, frame.labels, pos, x)
    if kind == 'shape':
        return MarkerFrame(frame.frame_number, frame.stamp_s, frame.labels,
                           np.zeros((n % 6, 3)), frame.force_n)
    return MarkerFrame(frame.frame_number, frame.stamp_s, frame.labels, pos[:, :2],
                       frame.force_n)


def test_mutated_frames_never_stop_the_bridge(ros_context):
    floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
    mutation = st.tuples(st.sampled_from(['stamp', 'number', 'position', 'force', 'shape',
                                          'columns']), floats, st.integers(-2 ** 63, 2 ** 63))
    with SpinningGraph(ros_context) as graph:
        bridge, source, sink = bridge_on_queue(ros_context, graph, diagnostics_period_s=0.1)
        assert wait_for(lambda: bridge.pub_markers.get_subscription_count() >= 1, 5.0)
        clock = {'i': 0}

        @settings(max_examples=40, deadline=None,
                  suppress_health_check=[HealthCheck.too_slow,
                                         HealthCheck.function_scoped_fixture])
        @given(mutations=st.lists(mutation, min_size=1, max_size=4))
        def check(mutations):
            for kind, x, n in mutations:
                clock['i'] += 1
                source.queue.put(mutate(good_frame(clock['i'], clock['i'] / 120), kind, x, n))
            # then a good frame, far on in time: it must come out
            clock['i'] += 200
            before = sink.count('/mocap/markers')
            source.queue.put(good_frame(clock['i'], clock['i'] / 120))
            assert wait_for(lambda: sink.count('/mocap/markers') > before, 5.0)
            assert bridge._thread.is_alive()

        check()
        assert bridge.internal_errors == 0, bridge.last_error
        assert bridge.bad_frames > 0
        assert wait_for(lambda: any('bad frame' in s.message for s in statuses(sink)), 3.0)
    for msg in sink.messages['/mocap/markers']:   # nothing non-finite reached the topic
        frame = convert.marker_frame_from_cloud(msg, LABELS)
        assert math.isfinite(frame.stamp_s)
        assert not np.isinf(frame.positions).any()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(node_name=st.sampled_from(sorted(CONFIGS)),
       name=st.from_regex(r'[a-z][a-z_]{0,12}(\.[a-z][a-z_]{0,12})?', fullmatch=True),
       value=st.one_of(st.booleans(), st.integers(-10, 10), st.text(max_size=5)))
def test_a_name_the_node_does_not_have_is_named_and_ignored(ros_context, node_name, name, value):
    known = config_defaults(CONFIGS[node_name], node_name)
    if name in known or name.startswith(('use_sim_time', 'qos_overrides')):
        return
    node = Node(node_name, context=ros_context, parameter_overrides=[
        Parameter(name, value=value)])
    try:
        params = declare_from_config(node, CONFIGS[node_name])   # starts, with a warning
        assert not node.has_parameter(name)
        assert set(known) <= set(node._parameters) and params
    finally:
        node.destroy_node()
