"""Declaring a node's parameters from the installed ``config/*.yaml`` files.

Defaults come from the YAML files (topics.yaml for every node, then the node's own file), so the
code holds no literals; ``--ros-args --params-file`` or ``-p`` override them as usual. A node gets
its parameters back as one nested dict, the shape the core parameter sets are built from.
"""
from __future__ import annotations

from typing import Any, Callable

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from skate_ros.core.errors import SkateError
from skate_ros.core.params import flatten, load_ros_parameters, unflatten

TOPICS_CONFIG = 'topics.yaml'


def config_defaults(config: str | None, section: str | None) -> dict[str, Any]:
    """Flattened defaults: topics.yaml, then ``config`` (section ``section``) on top."""
    values = flatten(load_ros_parameters(TOPICS_CONFIG))
    if config:
        values.update(flatten(load_ros_parameters(config, section)))
    return values


def graph_topics() -> dict[str, str]:
    """The graph's topic names by key (``markers``, ``odometry``...), from topics.yaml."""
    return dict(load_ros_parameters(TOPICS_CONFIG)['topics'])


def declare_from_config(node: Node, config: str | None,
                        validate: Callable[[dict], None] | None = None,
                        runtime_keys: tuple[str, ...] = ()) -> dict[str, Any]:
    """Declare every parameter of the node's config and return their values, nested.

    Args:
        node: the node.
        config: its YAML file name in config/ (section = the node's name, or ``/**``).
        validate: called with the nested values after a change; raises SkateError to refuse.
        runtime_keys: dotted-name prefixes that may change while running; others are refused
            with the reason (they are read once at start-up).
    """
    section = None
    if config:
        doc_sections = _sections(config)
        section = node.get_name() if node.get_name() in doc_sections else next(iter(doc_sections))
    defaults = config_defaults(config, section)
    for name, value in defaults.items():
        if isinstance(value, list) and not value:
            node.declare_parameter(name, Parameter.Type.STRING_ARRAY)
        else:
            node.declare_parameter(name, value, ParameterDescriptor(dynamic_typing=True))

    def value(name: str) -> Any:
        try:
            return node.get_parameter(name).value
        except ParameterUninitializedException:  # an empty list nobody has set
            return []

    def current() -> dict[str, Any]:
        return {name: value(name) for name in defaults}

    def on_set(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name in defaults and not any(p.name.startswith(k) for k in runtime_keys):
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is read at start-up: restart the node')
        if validate is not None:
            values = current()
            values.update({p.name: p.value for p in params})
            try:
                validate(unflatten(values))
            except SkateError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    values = unflatten({k: ([] if v is None else v) for k, v in current().items()})
    if validate is not None:
        validate(values)
    return values


def _sections(config: str) -> list[str]:
    import yaml

    from skate_ros.core.params import config_path
    return list(yaml.safe_load(config_path(config).read_text()))
