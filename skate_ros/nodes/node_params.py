"""Declaring a node's parameters from the installed ``config/*.yaml`` files, typed and ranged.

Defaults come from the YAML files (topics.yaml for every node, then the node's own file), so the
code holds no defaults; ``--ros-args --params-file`` or ``-p`` override them as usual. Every
parameter is declared with a :class:`ParameterDescriptor` that carries its type, its range
(``FloatingPointRange``/``IntegerRange``) or its choices, its unit, and ``read_only`` unless the
node applies it live. The same :class:`Spec` checks each value at start-up (a clear
``ParameterError``, no traceback) and on every change (the set-parameters callback refuses with
the reason). A node gets its parameters back as one nested dict, the shape the core parameter
sets are built from.

Values are taken as users type them: ``-p natnet.up_axis:=y`` reaches ROS as the boolean True
(YAML 1.1 reads y/n/yes/no/on/off as booleans, and digits as numbers), so a string parameter
takes the text that was typed (from the command line or the params file when it can be found
there, else the word the value stands for); an integer typed for a float parameter is that float.
A parameter name the node does not have is reported with the known names.
"""
from __future__ import annotations

import difflib
import math
import sys
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from skate_ros.core.errors import ParameterError, SkateError
from skate_ros.core.params import flatten, load_ros_parameters, unflatten

TOPICS_CONFIG = 'topics.yaml'
INT32 = 2 ** 31 - 1
# Parameters rclpy itself declares or reads: never "unknown".
ROS_OWN = ('use_sim_time', 'start_type_description_service', 'qos_overrides.')
# YAML 1.1 booleans (what rcl's parser reads as true/false), lower case.
TRUE_WORDS = ('y', 'yes', 'true', 'on')
FALSE_WORDS = ('n', 'no', 'false', 'off')


@dataclass(frozen=True)
class Spec:
    """What one parameter may hold.

    Attributes:
        kind: 'float', 'int', 'bool', 'str' or 'str[]'.
        lo, hi: inclusive range of a number.
        choices: the strings a 'str' may be (empty: any text).
        nonempty: a 'str' or 'str[]' must not be empty.
        unit: for people (the descriptor's description).
        live: applied while running (else read_only: a change needs a restart).
    """

    kind: str
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] = ()
    nonempty: bool = False
    unit: str = ''
    live: bool = False

    def describe(self) -> str:
        if self.choices:
            return f'one of {list(self.choices)}'
        if self.kind in ('float', 'int'):
            unit = f' {self.unit}' if self.unit else ''
            return f'{"an integer" if self.kind == "int" else "a number"} in [{_num(self.lo)}, ' \
                   f'{_num(self.hi)}]{unit}'
        if self.kind == 'bool':
            return 'true or false'
        if self.kind == 'str[]':
            return 'a non-empty list of strings' if self.nonempty else 'a list of strings'
        return 'a non-empty string' if self.nonempty else 'a string'

    def check(self, value: Any) -> str | None:
        """None if ``value`` (already of the parameter's type) is allowed, else why not."""
        if self.kind in ('float', 'int'):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'must be {self.describe()}, got {value!r}'
            if not math.isfinite(value) or not self.lo <= value <= self.hi:
                return f'must be {self.describe()}, got {value!r}'
        elif self.kind == 'bool':
            if not isinstance(value, bool):
                return f'must be true or false, got {value!r}'
        elif self.kind == 'str':
            if not isinstance(value, str):
                return f'must be {self.describe()}, got {value!r}'
            if self.choices and value not in self.choices:
                return f'must be {self.describe()}, got {value!r}'
            if self.nonempty and not value.strip():
                return 'must not be empty'
        elif self.kind == 'str[]':
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                return f'must be {self.describe()}, got {value!r}'
            if self.nonempty and not value:
                return 'must not be empty'
        return None

    def descriptor(self, name: str) -> ParameterDescriptor:
        d = ParameterDescriptor(name=name, type=_ROS_TYPES[self.kind], read_only=not self.live,
                                description=self.describe())
        if self.kind == 'float':
            d.floating_point_range = [FloatingPointRange(from_value=float(self.lo),
                                                         to_value=float(self.hi), step=0.0)]
        elif self.kind == 'int':
            d.integer_range = [IntegerRange(from_value=int(self.lo), to_value=int(self.hi),
                                            step=1)]
        if self.choices:
            d.additional_constraints = f'one of {list(self.choices)}'
        return d


_ROS_TYPES = {'float': ParameterType.PARAMETER_DOUBLE, 'int': ParameterType.PARAMETER_INTEGER,
              'bool': ParameterType.PARAMETER_BOOL, 'str': ParameterType.PARAMETER_STRING,
              'str[]': ParameterType.PARAMETER_STRING_ARRAY}


def _num(x: float | None) -> str:
    return f'{x:g}' if isinstance(x, float) else str(x)


def _f(lo: float, hi: float, unit: str = '', live: bool = False) -> Spec:
    return Spec('float', float(lo), float(hi), unit=unit, live=live)


def _i(lo: int, hi: int, unit: str = '') -> Spec:
    return Spec('int', int(lo), int(hi), unit=unit)


def _s(*choices: str, nonempty: bool = False) -> Spec:
    return Spec('str', choices=tuple(choices), nonempty=nonempty or bool(choices))


BOOL = Spec('bool')
TEXT = _s()
NAME = _s(nonempty=True)        # a frame id, a topic, a file or host name
# Periods of timers: 1 ms at least (a zero period spins a core at 100 %), a day at most.
PERIOD = _f(1e-3, 86400.0, 's')
DURATION = _f(0.0, 86400.0, 's')   # waits and timeouts that may be zero
# A bound on what a node publishes (nodes/outputs.py): 1 Hz to 100 kHz, beyond any capture rate
RATE_BOUND = _f(1.0, 1e5, 'Hz')

# Every node parameter's type and range, by node ('*': topics.yaml, shared by every node).
# Keys are dotted names; a key ending in '.' covers every name under it.
SPECS: dict[str, dict[str, Spec]] = {
    '*': {
        'world_frame': NAME, 'board_frame': NAME, 'force_label': NAME,
        'marker_labels': Spec('str[]', nonempty=True),
        'topics.': NAME,
    },
    'mocap_bridge': {
        'source': _s('simulated', 'natnet', 'qualisys', 'file'),
        'file': TEXT,                      # needed (and checked) for source = file
        'rider_config': NAME,
        'realtime': BOOL, 'loop': BOOL,
        'start_delay_s': _f(0.0, 3600.0, 's'),
        'natnet.server_host': NAME,
        'natnet.local_host': TEXT,          # '' = every interface
        'natnet.multicast_interface': TEXT, # '' = local_host
        'natnet.natnet_major': _i(2, 4),    # the NatNet version asked for; the server decides
        'natnet.natnet_minor': _i(0, 9),
        'qualisys.host': NAME,
        'qualisys.port': _i(1, 65535),
        'qualisys.up_axis': _s('y', 'z'),
        'qualisys.length_unit': _s('m', 'mm'),
        'qualisys.force_device_name': TEXT,
        'qualisys.force_channel': _i(0, 65535),
        'natnet.command_port': _i(1, 65535),
        'natnet.up_axis': _s('y', 'z'),
        'natnet.length_unit': _s('m', 'mm'),
        'natnet.multicast': BOOL,
        'clock.window': _i(1, 100_000, 'frames'),
        'clock.reset_jump_s': _f(1e-3, 3600.0, 's'),
        'clock.max_slew': _f(1e-3, 1.0),   # offset fall per source second: a fraction
        'wait_for_subscribers': _i(0, 1000),
        'wait_for_subscribers_timeout_s': DURATION,
        'restart_after_frames': _i(1, INT32, 'frames'),
        # The source returns within this: the thread's shutdown latency; 1 ms at least.
        'poll_timeout_s': _f(1e-3, 1.0, 's'),
        'diagnostics_period_s': PERIOD,
        'stale_after_s': _f(1e-3, 3600.0, 's'),
        'missing_after_s': _f(1e-3, 3600.0, 's'),   # capture time a label may be absent
        'console_period_s': PERIOD,
        'publish_max_rate_hz': RATE_BOUND,
    },
    'estimator': {
        'estimator_config': NAME,
        'summary_topic': NAME,
        'force_absent_after_s': DURATION,
        'diagnostics_period_s': PERIOD,
        'stale_after_s': _f(1e-3, 3600.0, 's'),
        'console_period_s': PERIOD,
        'queue_depth': _i(1, 10_000_000, 'messages'),
        'odometry_max_rate_hz': RATE_BOUND,
        'publish_max_rate_hz': RATE_BOUND,
        'drain_queue': BOOL,
    },
    'wobble_monitor': {
        'rosatello_config': NAME,
        'somatosensory_weight': _f(0.0, 1.0),   # W_s, a weight (W_v = 1 - W_s)
        'table_max_speed_mps': _f(0.1, 100.0, 'm/s'),
        # 1 mm/s at the finest: 15 000 rows at 15 m/s already cost seconds at start-up.
        'table_step_mps': _f(1e-3, 1.0, 'm/s'),
        'diagnostics_period_s': PERIOD,
        'warning.warn_speed_margin_mps': _f(0.0, 100.0, 'm/s', live=True),
        'warning.lookahead_s': _f(0.0, 60.0, 's', live=True),
        'warning.warn_real_part_per_s': _f(-1000.0, 1000.0, '1/s', live=True),
        'warning.hysteresis_mps': _f(0.0, 100.0, 'm/s', live=True),
        'warning.hysteresis_real_part_per_s': _f(0.0, 1000.0, '1/s', live=True),
        'warning.hold_s': _f(0.0, 60.0, 's', live=True),
        # up to 10 kHz: above any mocap frame rate (a benchmark lifts the limit this way)
        'warning.max_rate_hz': _f(1e-3, 1e4, 'Hz', live=True),
        'warning.accel_time_constant_s': _f(1e-3, 60.0, 's', live=True),
        'warning.stale_after_s': _f(1e-3, 3600.0, 's', live=True),
        'warning.warn_below_self_stable_speed': Spec('bool', live=True),
        'stale_check_period_s': PERIOD,
        'queue_depth': _i(1, 10_000_000, 'messages'),
        'publish_max_rate_hz': RATE_BOUND,
        'scoring.approach_horizon_s': _f(0.0, 3600.0, 's'),
        'compact_topics.': NAME,
    },
    'wearable_link': {
        'transport': _s('serial', 'udp'),
        'serial.port': NAME,
        'serial.baud': _i(50, 4_000_000, 'baud'),
        'udp.host': NAME,
        'udp.port': _i(1, 65535),
        'udp.broadcast': BOOL,
        'udp.interface': TEXT,              # '' = as routed
        'heartbeat_hz': _f(0.5, 1000.0, 'Hz'),
        'upstream_timeout_s': _f(1e-3, 60.0, 's'),
        'check_period_s': PERIOD,
        'reopen_min_s': _f(1e-3, 60.0, 's'),
        'reopen_max_s': _f(1e-3, 3600.0, 's'),
        'diagnostics_period_s': PERIOD,
        'queue_depth': _i(1, 10_000_000, 'messages'),
    },
    'recorder': {
        'output_dir': NAME, 'bag_name': TEXT, 'record_all': BOOL,
        'discovery_period_s': PERIOD,
        'queue_depth': _i(1, 10_000_000, 'messages'),
        'stale_after_s': _f(1e-3, 3600.0, 's'),   # nothing written this long: WARN
    },
    'player': {
        'bag': TEXT,
        'rate': _f(0.0, 1000.0),           # 0: as fast as possible
        'only_topics': Spec('str[]'),
        'publish_clock': BOOL,
        'clock_period_s': PERIOD,
        'wait_for_subscribers_s': DURATION,
        'queue_depth': _i(1, 10_000_000, 'messages'),
    },
}


def spec_for(node_name: str, name: str, default: Any) -> Spec:
    """The :class:`Spec` of ``name``: from :data:`SPECS`, else inferred from its default's type
    and its name's unit suffix (so a parameter added to a YAML file is never unranged)."""
    for table in (SPECS.get(node_name, {}), SPECS['*']):
        if name in table:
            return table[name]
        for key, spec in table.items():
            if key.endswith('.') and name.startswith(key):
                return spec
    leaf = name.rsplit('.', 1)[-1]
    if isinstance(default, bool):
        return BOOL
    if isinstance(default, int):
        return _i(1, 65535) if leaf.endswith('port') else _i(0, INT32)
    if isinstance(default, float):
        if leaf.endswith('period_s'):
            return PERIOD
        if leaf.endswith(('_s', '_hz', '_m', '_n', '_mps')):
            return _f(0.0, 1e9)
        return _f(-1e9, 1e9)
    if isinstance(default, list):
        return Spec('str[]')
    return TEXT


def config_defaults(config: str | None, section: str | None) -> dict[str, Any]:
    """Flattened defaults: topics.yaml, then ``config`` (section ``section``) on top."""
    values = flatten(load_ros_parameters(TOPICS_CONFIG))
    if config:
        values.update(flatten(load_ros_parameters(config, section)))
    return values


def graph_topics() -> dict[str, str]:
    """The graph's topic names by key (``markers``, ``odometry``...), from topics.yaml."""
    return dict(load_ros_parameters(TOPICS_CONFIG)['topics'])


def coerce(spec: Spec, value: Any, typed: str | None = None) -> Any:
    """``value`` as the parameter's type, the way a user meant it.

    Args:
        spec: the parameter's spec.
        value: what ROS parsed (YAML 1.1 rules).
        typed: the text the user typed, when known (command line or params file).

    Raises:
        ParameterError: the value cannot be read as the parameter's type (without the node
            name: the caller adds it).
    """
    kind = spec.kind
    if kind == 'float':
        if isinstance(value, str):
            value = _number(value, float)
        if isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, float):
            return value
    elif kind == 'int':
        if isinstance(value, str):
            value = _number(value, int)
        if isinstance(value, float) and value.is_integer():
            return int(value)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif kind == 'bool':
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in TRUE_WORDS + FALSE_WORDS:
            return value.strip().lower() in TRUE_WORDS
    elif kind == 'str':
        text = value if isinstance(value, str) else typed if typed is not None \
            else _as_text(spec, value)
        if spec.choices and text not in spec.choices:  # Y-up typed as Y: the choice y
            folded = [c for c in spec.choices if c.lower() == text.strip().lower()]
            return folded[0] if len(folded) == 1 else text
        return text
    elif kind == 'str[]':
        if isinstance(value, (list, tuple)):
            return [v if isinstance(v, str) else _as_text(Spec('str'), v) for v in value]
        if isinstance(value, str):  # one name typed without brackets
            return [value]
    raise ParameterError(f'must be {spec.describe()}, got {value!r} '
                         f'({type(value).__name__})')


def _number(text: str, kind: type) -> Any:
    try:
        return kind(text.strip())
    except ValueError:
        try:
            return float(text.strip()) if kind is int else text
        except ValueError:
            return text


def _as_text(spec: Spec, value: Any) -> str:
    """A bool or number that YAML read from what was meant as text, back to that text."""
    if isinstance(value, bool):
        words = TRUE_WORDS if value else FALSE_WORDS
        if spec.choices:  # the one choice this boolean can have been typed as: y -> 'y'
            hits = [c for c in spec.choices if c.lower() in words]
            if len(hits) == 1:
                return hits[0]
        return 'true' if value else 'false'
    if isinstance(value, float) and value.is_integer() and spec.choices:
        as_int = str(int(value))
        if as_int in spec.choices:
            return as_int
    return str(value)


def typed_overrides(node_name: str, argv: Sequence[str] | None = None) -> dict[str, str]:
    """Parameter values as typed (text) on the command line: ``-p name:=text``, ``-p
    node:name:=text`` and ``--params-file FILE`` (read as plain text, YAML's typing off)."""
    import yaml
    args = list(sys.argv if argv is None else argv)
    out: dict[str, str] = {}
    for i, arg in enumerate(args[:-1]):
        nxt = args[i + 1]
        if arg in ('-p', '--param') and ':=' in nxt:
            name, text = nxt.split(':=', 1)
            owner, _, bare = name.rpartition(':')
            if owner in ('', node_name, '/' + node_name, '/**'):
                out[bare] = text
        elif arg == '--params-file':
            try:
                with open(nxt, encoding='utf-8') as f:
                    doc = yaml.load(f, Loader=yaml.BaseLoader)  # every scalar a string
            except (OSError, yaml.YAMLError, UnicodeDecodeError):
                continue  # rcl reports a bad params file itself
            if not isinstance(doc, dict):
                continue
            for key in ('/**', node_name, '/' + node_name):
                section = doc.get(key)
                if isinstance(section, dict) and isinstance(section.get('ros__parameters'),
                                                              dict):
                    for name, text in flatten(section['ros__parameters']).items():
                        if isinstance(text, str):
                            out[name] = text
    return out


def declare_from_config(node: Node, config: str | None,
                        validate: Callable[[dict], None] | None = None,
                        runtime_keys: tuple[str, ...] = (),
                        extra_defaults: dict[str, Any] | None = None) -> dict[str, Any]:
    """Declare every parameter of the node's config, typed and ranged; return them nested.

    Args:
        node: the node.
        config: its YAML file name in config/ (section = the node's name, or ``/**``).
        validate: called with the nested values at start and after a change; raises
            SkateError to refuse (checks that span several parameters).
        runtime_keys: dotted-name prefixes the node applies live; any other is read_only.
        extra_defaults: more parameters by dotted name whose defaults live in another config
            file (the bridge's NatNet and Qualisys client settings); the node's own YAML wins.

    Raises:
        ParameterError: an override of the wrong type or outside its range (names it, says
            what is allowed).
    """
    node_name = node.get_name()
    section = None
    if config:
        doc_sections = _sections(config)
        section = node_name if node_name in doc_sections else next(iter(doc_sections))
    defaults = config_defaults(config, section)
    for name, default in (extra_defaults or {}).items():
        defaults.setdefault(name, default)
    specs = {}
    for name, default in defaults.items():
        spec = spec_for(node_name, name, default)
        if any(name.startswith(k) for k in runtime_keys):
            spec = Spec(**{**spec.__dict__, 'live': True})
        specs[name] = spec

    # rclpy keeps the command line's and the caller's overrides here (no public accessor).
    given = dict(getattr(node, '_parameter_overrides', {}))
    typed = typed_overrides(node_name)
    values: dict[str, Any] = {}
    for name, default in defaults.items():
        spec = specs[name]
        value = [] if default is None else default
        if name in given:
            value = _checked(node_name, name, spec, given[name].value, typed.get(name))
        values[name] = value
    _warn_unknown(node, given, specs)

    for name, value in values.items():
        descriptor = specs[name].descriptor(name)
        if isinstance(value, list) and not value:   # rclpy cannot infer an empty list's type
            node.declare_parameter(name, Parameter.Type.STRING_ARRAY, descriptor,
                                   ignore_override=True)
        else:
            node.declare_parameter(name, value, descriptor, ignore_override=True)

    def value(name: str) -> Any:
        try:
            return node.get_parameter(name).value
        except ParameterUninitializedException:  # an empty list nobody has set
            return []

    def pre_set(params: list[Parameter]) -> list[Parameter]:
        out = []
        for p in params:  # a live change typed as "1" for a float is 1.0, y for a string 'y'
            spec = specs.get(p.name)
            if spec is not None and p.type_ != Parameter.Type.NOT_SET:
                try:
                    p = Parameter(p.name, value=coerce(spec, p.value))
                except ParameterError:
                    pass  # left as given: on_set refuses it with the reason
            out.append(p)
        return out

    def on_set(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            spec = specs.get(p.name)
            if spec is None:
                continue
            if not spec.live:
                return SetParametersResult(
                    successful=False, reason=f'{p.name} is read at start-up: restart the node')
            why = spec.check(p.value)
            if why is not None:
                return SetParametersResult(successful=False, reason=f'{p.name} {why}')
        if validate is not None:
            current = {name: value(name) for name in defaults}
            current.update({p.name: p.value for p in params})
            try:
                validate(unflatten(current))
            except SkateError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(pre_set)
    node.add_on_set_parameters_callback(on_set)
    nested = unflatten(values)
    if validate is not None:
        validate(nested)
    return nested


def _checked(node_name: str, name: str, spec: Spec, raw: Any, typed: str | None) -> Any:
    try:
        value = coerce(spec, raw, typed)
    except ParameterError as exc:
        raise ParameterError(f'{node_name}: parameter {name} {exc}') from None
    why = spec.check(value)
    if why is not None:
        raise ParameterError(f'{node_name}: parameter {name} {why}')
    return value


def _warn_unknown(node: Node, given: dict, specs: dict[str, Spec]) -> list[str]:
    unknown = [n for n in given if n not in specs and not n.startswith(ROS_OWN)]
    for name in unknown:
        close = difflib.get_close_matches(name, list(specs), n=3, cutoff=0.6)
        hint = f' Did you mean {", ".join(close)}?' if close else ''
        node.get_logger().warning(
            f'ignoring parameter {name!r}: {node.get_name()} has no such parameter.{hint} '
            f'Known: {", ".join(sorted(specs))}')
    return unknown


def _sections(config: str) -> list[str]:
    import yaml

    from skate_ros.core.params import config_path
    return list(yaml.safe_load(config_path(config).read_text()))
