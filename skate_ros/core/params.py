"""Parameter sets loaded from ``config/*.yaml`` (ROS ``ros__parameters`` form), validated by name.

A parameter set is a frozen dataclass whose fields carry their unit and constraint in
``metadata``; :func:`from_mapping` builds one from a dict, rejecting unknown and missing keys
by name, non-finite numbers and values outside their physical range. Nothing is silently
defaulted: defaults live in the YAML files, not in code.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
from pathlib import Path
from typing import Any, Mapping, TypeVar

import yaml

from skate_ros.core.errors import ParameterError

T = TypeVar('T')

PACKAGE = 'skate_ros'


def spec(unit: str, check: str = 'finite', doc: str = '') -> dict:
    """Field metadata: ``unit`` (SI), ``check`` one of finite|positive|nonnegative|any|int>=0|int>0."""
    return {'unit': unit, 'check': check, 'doc': doc}


def config_dir() -> Path:
    """Where the shipped YAML files are: the source tree's ``config/`` or the installed share."""
    env = os.environ.get('SKATE_ROS_CONFIG_DIR')
    if env:
        return Path(env)
    source = Path(__file__).resolve().parents[2] / 'config'
    if source.is_dir():
        return source
    for prefix in [sys.prefix, *os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)]:
        candidate = Path(prefix) / 'share' / PACKAGE / 'config'
        if prefix and candidate.is_dir():
            return candidate
    raise ParameterError(f'cannot find the {PACKAGE} config directory (set SKATE_ROS_CONFIG_DIR)')


def config_path(name: str | os.PathLike) -> Path:
    """Resolve ``name`` as a path, or as a file name inside :func:`config_dir`."""
    path = Path(name)
    if path.exists():
        return path
    candidate = config_dir() / path
    if candidate.exists():
        return candidate
    raise ParameterError(f'config file {str(name)!r} not found (looked in {config_dir()})')


def load_ros_parameters(name: str | os.PathLike, node: str | None = None) -> dict[str, Any]:
    """Read ``<node>: ros__parameters: {...}`` from a YAML file; ``node`` None takes the only one.

    Raises:
        ParameterError: the file is missing, not YAML, or not in ``ros__parameters`` form.
    """
    path = config_path(name)
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ParameterError(f'{path}: not valid YAML: {exc}') from None
    if not isinstance(doc, dict) or not doc:
        raise ParameterError(f'{path}: expected a mapping of node names to ros__parameters')
    if node is None:
        if len(doc) != 1:
            raise ParameterError(f'{path}: holds several nodes {sorted(doc)}; say which')
        node = next(iter(doc))
    if node not in doc:
        raise ParameterError(f'{path}: no section {node!r} (has {sorted(doc)})')
    section = doc[node]
    if not isinstance(section, dict) or 'ros__parameters' not in section:
        raise ParameterError(f'{path}: section {node!r} has no ros__parameters')
    params = section['ros__parameters']
    if not isinstance(params, dict):
        raise ParameterError(f'{path}: {node}.ros__parameters must be a mapping')
    return params


def flatten(params: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested dict -> ROS dotted names (``{'a': {'b': 1}}`` -> ``{'a.b': 1}``)."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def unflatten(params: Mapping[str, Any]) -> dict[str, Any]:
    """ROS dotted names -> nested dict (inverse of :func:`flatten`)."""
    out: dict[str, Any] = {}
    for name, value in params.items():
        node = out
        *parents, leaf = name.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def _check(where: str, key: str, value: Any, check: str) -> Any:
    if check == 'any':
        return value
    if check.startswith('int'):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f'{where}: {key} must be an integer, got {value!r}')
        if check == 'int>0' and value <= 0 or check == 'int>=0' and value < 0:
            raise ParameterError(f'{where}: {key} must be {check[3:]} 0, got {value}')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{where}: {key} must be a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(f'{where}: {key} must be finite, got {value}')
    if check == 'positive' and value <= 0:
        raise ParameterError(f'{where}: {key} must be positive, got {value}')
    if check == 'nonnegative' and value < 0:
        raise ParameterError(f'{where}: {key} must be non-negative, got {value}')
    return value


def from_mapping(cls: type[T], mapping: Mapping[str, Any], where: str = '') -> T:
    """Build the frozen dataclass ``cls`` from ``mapping``, validating every field by name.

    Raises:
        ParameterError: an unknown key, a missing key, or a value that fails its check.
    """
    where = where or cls.__name__
    if not isinstance(mapping, Mapping):
        raise ParameterError(f'{where}: expected a mapping, got {type(mapping).__name__}')
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        raise ParameterError(f'{where}: unknown parameter(s) {unknown}; known: {sorted(fields)}')
    values = {}
    for name, field in fields.items():
        if name not in mapping:
            if field.default is not dataclasses.MISSING:
                values[name] = field.default
                continue
            raise ParameterError(f'{where}: missing parameter {name!r}')
        check = field.metadata.get('check', 'any')
        raw = mapping[name]
        if check.startswith('list'):
            if not isinstance(raw, (list, tuple)):
                raise ParameterError(f'{where}: {name} must be a list, got {raw!r}')
            values[name] = tuple(raw if check == 'list' else
                                 (_check(where, f'{name}[{i}]', v, check[5:])
                                  for i, v in enumerate(raw)))
        else:
            values[name] = _check(where, name, raw, check)
    obj = cls(**values)
    validate = getattr(obj, 'validate', None)
    if validate is not None:
        validate(where)
    return obj


def with_overrides(obj: T, where: str = '', **overrides: Any) -> T:
    """A copy of parameter set ``obj`` with ``overrides`` applied and validated again."""
    return from_mapping(type(obj), {**dataclasses.asdict(obj), **overrides}, where)


def section_from_config(cls, path: str | os.PathLike, section: str, overrides: Mapping):
    """``cls`` from section ``section`` of the YAML file ``path`` with keyword overrides."""
    raw = load_ros_parameters(path)
    if section not in raw:
        raise ParameterError(f'{path}: no section {section}')
    return from_mapping(cls, {**raw[section], **overrides}, f'{path}: {section}')
