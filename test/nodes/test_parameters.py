"""Every node parameter: declared with its type and range, checked at start and on change.

The walk takes each node's parameters from the real node (so a parameter added to a YAML file
is walked too) and tries, for each, values inside its range (accepted) and outside it, of the
wrong type, NaN and infinity (refused with a ParameterError at start, a reason on change).
"""
from __future__ import annotations

import math
import os
import subprocess
import sys

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.msg import ParameterType

from skate_ros.cli.main import main as cli_main
from skate_ros.core.errors import ParameterError
from skate_ros.nodes import node_params
from skate_ros.nodes.estimator import Estimator
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.node_params import declare_from_config, spec_for
from skate_ros.nodes.player import Player
from skate_ros.nodes.recorder import Recorder
from skate_ros.nodes.sources import source_parameter_defaults
from skate_ros.nodes.wobble_monitor import WobbleMonitor

CONFIGS = {'mocap_bridge': 'mocap_bridge.yaml', 'estimator': 'estimator_node.yaml',
           'wobble_monitor': 'wobble_monitor.yaml', 'recorder': 'recorder.yaml',
           'player': 'player.yaml'}
TYPES = {'float': ParameterType.PARAMETER_DOUBLE, 'int': ParameterType.PARAMETER_INTEGER,
         'bool': ParameterType.PARAMETER_BOOL, 'str': ParameterType.PARAMETER_STRING,
         'str[]': ParameterType.PARAMETER_STRING_ARRAY}
YAML_WORDS = ('y', 'n', 'yes', 'no', 'on', 'off', 'true', 'false', 'True', '1', '2.50')


@pytest.fixture
def bag(tmp_path):
    out = tmp_path / 'bag'
    assert cli_main(['simulate', '--duration', '0.5', '--out', str(out)]) == 0
    return str(out)


def real_nodes(ros, tmp_path, bag):
    """Each node as it runs, with only the overrides it needs to start here."""
    return [MocapBridge(context=ros, parameter_overrides=[
                Parameter('start_delay_s', value=3600.0)]),
            Estimator(context=ros),
            WobbleMonitor(context=ros),
            Recorder(context=ros, parameter_overrides=[
                Parameter('output_dir', value=str(tmp_path / 'rec'))]),
            Player(context=ros, parameter_overrides=[
                Parameter('bag', value=bag), Parameter('wait_for_subscribers_s', value=0.0)])]


def declared(node) -> dict:
    def value(name):
        p = node._parameters[name]
        return [] if p.type_ == Parameter.Type.NOT_SET else p.value  # an empty list
    return {name: value(name) for name in node._parameters
            if not name.startswith(node_params.ROS_OWN)}


def inside(spec) -> list:
    if spec.kind == 'float':
        return [spec.lo, spec.hi, 0.5 * (spec.lo + spec.hi)]
    if spec.kind == 'int':
        return [int(spec.lo), int(spec.hi)]
    if spec.kind == 'bool':
        return [True, False]
    if spec.kind == 'str':
        return list(spec.choices) or ['some_text']
    return [['a', 'b']]


def outside(spec) -> list:
    if spec.kind == 'float':
        span = max(1.0, spec.hi - spec.lo)
        return [spec.lo - 1e-3 * span, spec.hi + 1e-3 * span, math.nan, math.inf, -math.inf,
                'abc']
    if spec.kind == 'int':
        return [int(spec.lo) - 1, int(spec.hi) + 1, 'abc', 1.5]
    if spec.kind == 'bool':
        return ['maybe', 2]
    if spec.kind == 'str':
        return (['not_a_choice'] if spec.choices else []) + ([''] if spec.nonempty else [])
    return [[]] if spec.nonempty else []


def start(ros, node_name, overrides):
    node = Node(node_name, context=ros, parameter_overrides=overrides)
    try:
        # the bridge also declares its live sources' client settings (natnet.yaml, qualisys.yaml)
        extra = source_parameter_defaults() if node_name == 'mocap_bridge' else None
        return (declared(node) if declare_from_config(node, CONFIGS[node_name],
                                                      extra_defaults=extra) else {})
    finally:
        node.destroy_node()


def test_every_parameter_of_every_node_is_typed_ranged_and_checked(ros, tmp_path, bag):
    nodes = real_nodes(ros, tmp_path, bag)
    walked = 0
    try:
        for node in nodes:
            name = node.get_name()
            params = declared(node)
            assert params and set(params) == set(start(ros, name, []))
            for pname, default in params.items():
                spec = spec_for(name, pname, default)
                d = node.describe_parameter(pname)
                assert d.type == TYPES[spec.kind], pname
                if spec.kind == 'float':
                    assert d.floating_point_range and not d.integer_range, pname
                if spec.kind == 'int':
                    assert d.integer_range, pname
                live = spec.live or pname.startswith('warning.') or pname == 'natnet.marker_set'
                assert d.read_only is (not live), pname
                # on change: out of range refused with a reason (read-only ones refused too)
                for bad in outside(spec):
                    result = node.set_parameters([Parameter(pname, value=bad)])[0]
                    assert not result.successful and result.reason, (pname, bad)
                if live:
                    for good in inside(spec):
                        assert node.set_parameters([Parameter(pname, value=good)])[0] \
                            .successful, (pname, good)
                    node.set_parameters([Parameter(pname, value=default)])
                # at start: out of range a ParameterError naming it (the first bad value
                # through a real declaration, the others through the same check)
                bad_values = outside(spec)
                if bad_values:
                    with pytest.raises(ParameterError, match=pname.replace('.', r'\.')):
                        start(ros, name, [Parameter(pname, value=bad_values[0])])
                for bad in bad_values[1:]:
                    with pytest.raises(ParameterError, match=pname.replace('.', r'\.')):
                        node_params._checked(name, pname, spec, bad, None)
                walked += 1
            # at start: in range accepted as given (every parameter at once: low ends, high
            # ends, middles)
            for k in range(3):
                given = {pname: inside(spec_for(name, pname, v)) for pname, v in params.items()}
                given = {pname: vs[min(k, len(vs) - 1)] for pname, vs in given.items()}
                got = start(ros, name, [Parameter(n, value=v) for n, v in given.items()])
                assert got == given
    finally:
        for node in nodes:
            node.destroy_node()
    assert walked >= 60  # 5 nodes; topics.yaml alone gives each 16


@pytest.mark.parametrize('node_class,name,value', [
    (WobbleMonitor, 'table_step_mps', 0.0),            # divided by zero
    (WobbleMonitor, 'table_step_mps', -0.01),          # killed the monitor on its first message
    (MocapBridge, 'diagnostics_period_s', 0.0),        # a zero-period timer: 100 % CPU
    (Estimator, 'diagnostics_period_s', 0.0),
    (WobbleMonitor, 'diagnostics_period_s', 0.0),
    (Recorder, 'discovery_period_s', 0.0),
    (MocapBridge, 'poll_timeout_s', -1.0),             # killed the source thread
    (MocapBridge, 'start_delay_s', math.nan),          # busy-looped
    (MocapBridge, 'natnet.command_port', 'abc'),       # a traceback
])
def test_known_bad_parameters_are_refused_at_start(ros, tmp_path, node_class, name, value):
    overrides = [Parameter(name, value=value), Parameter('output_dir', value=str(tmp_path))]
    with pytest.raises(ParameterError, match=name.replace('.', r'\.')):
        node_class(context=ros, parameter_overrides=overrides[:1] if node_class is not Recorder
                   else overrides)


def test_strings_typed_as_yaml_words_stay_the_text_typed(ros, monkeypatch):
    # ROS reads -p x:=y as True and -p x:=1 as 1: the text typed is what the parameter holds
    for word in YAML_WORDS:
        monkeypatch.setattr(sys, 'argv', ['node', '--ros-args', '-p', f'bag_name:={word}'])
        parsed = {'y': True, 'n': False, 'yes': True, 'no': False, 'on': True, 'off': False,
                  'true': True, 'false': False, 'True': True, '1': 1, '2.50': 2.5}[word]
        got = start(ros, 'recorder', [Parameter('bag_name', value=parsed)])
        assert got['bag_name'] == word
    # without the text (a launch file's Parameter), a choice is recovered from the boolean
    monkeypatch.setattr(sys, 'argv', ['node'])
    assert start(ros, 'mocap_bridge', [Parameter('natnet.up_axis', value=True)])[
        'natnet.up_axis'] == 'y'
    assert start(ros, 'mocap_bridge', [Parameter('start_delay_s', value=2)])[
        'start_delay_s'] == 2.0
    # a choice typed in another case is that choice (Motive says "Y up")
    monkeypatch.setattr(sys, 'argv', ['node', '--ros-args', '-p', 'natnet.up_axis:=Y'])
    assert start(ros, 'mocap_bridge', [Parameter('natnet.up_axis', value=True)])[
        'natnet.up_axis'] == 'y'


def test_params_file_text_is_kept(ros, tmp_path, monkeypatch):
    path = tmp_path / 'p.yaml'
    path.write_text('mocap_bridge:\n  ros__parameters:\n    natnet:\n      up_axis: y\n'
                    '    file: no\n')
    monkeypatch.setattr(sys, 'argv', ['node', '--ros-args', '--params-file', str(path)])
    got = start(ros, 'mocap_bridge', [Parameter('natnet.up_axis', value=True),
                                      Parameter('file', value=False)])
    assert got['natnet.up_axis'] == 'y' and got['file'] == 'no'


def run_node(module, *ros_args, timeout=60):
    env = dict(os.environ)
    return subprocess.run([sys.executable, '-m', module, '--ros-args', *ros_args],
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.mark.parametrize('module,arg,says', [
    ('mocap_bridge', 'natnet.command_port:=abc',
     'natnet.command_port must be an integer in [1, 65535]'),
    ('recorder', 'discovery_period_s:=0', 'discovery_period_s must be a number in [0.001, '),
    ('wobble_monitor', 'table_step_mps:=-0.01', 'table_step_mps must be a number in [0.001, '),
])
def test_a_bad_value_on_the_command_line_is_a_clear_error(module, arg, says):
    proc = run_node(f'skate_ros.nodes.{module}', '-p', arg)
    assert proc.returncode == 2, proc.stderr
    assert says in proc.stderr
    assert 'Traceback' not in proc.stderr


def test_misspelt_name_is_reported_and_what_users_type_works(tmp_path):
    from skate_ros.core.board.rider import RiderParams, simulate_session
    from skate_ros.formats import write_session
    path = tmp_path / 'short.csv'
    write_session(simulate_session(RiderParams.from_config(duration_s=0.3)).session, path)
    proc = run_node('skate_ros.nodes.mocap_bridge', '-p', 'source:=file', '-p', f'file:={path}',
                    '-p', 'realtime:=false', '-p', 'start_delay_s:=0', '-p', 'natnet.up_axis:=y',
                    '-p', 'natnet.comand_port:=1511', '-p', 'diagnostics_period_s:=1')
    # the file is served, its end reported, and the node exits 0
    assert proc.returncode == 0, proc.stderr
    assert "ignoring parameter 'natnet.comand_port'" in proc.stderr
    assert 'Did you mean natnet.command_port' in proc.stderr
    assert 'end of file' in proc.stderr and '37 frames published' in proc.stderr
    assert 'Traceback' not in proc.stderr
