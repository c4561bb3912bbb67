"""Parameter sets of the formats layer, loaded from ``config/formats.yaml`` and
``config/topics.yaml`` (ROS ``ros__parameters`` form) and validated by name."""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

from skate_ros.core.errors import ParameterError
from skate_ros.core.params import from_mapping, load_ros_parameters, spec

COMPRESSIONS = ('zstd', 'lz4', 'none')


@dataclass(frozen=True)
class McapParams:
    """How the MCAP writer chunks and compresses (``mcap.*`` in formats.yaml)."""

    chunk_size_bytes: int = field(metadata=spec('B', 'int>0', 'uncompressed chunk size bound'))
    chunk_max_span_s: float = field(metadata=spec('s', 'positive', 'log-time span bound'))
    compression: str = field(metadata=spec('', 'any', 'zstd | lz4 | none'))
    ros_distro: str = field(metadata=spec('', 'any', 'written to metadata.yaml'))

    def validate(self, where: str) -> None:
        if self.compression not in COMPRESSIONS:
            raise ParameterError(f'{where}: compression must be one of {COMPRESSIONS}, '
                                 f'got {self.compression!r}')
        if not isinstance(self.ros_distro, str):
            raise ParameterError(f'{where}: ros_distro must be a string')


@dataclass(frozen=True)
class SessionParams:
    """Session <-> bag conventions (``session.*``)."""

    start_epoch_ns: int = field(metadata=spec('ns', 'int>=0', 'epoch of t = 0 when writing'))
    force_match_periods: float = field(metadata=spec('1', 'positive', 'force/frame stamp match'))
    max_rate_hz: float = field(metadata=spec('Hz', 'positive', 'highest capture rate read'))
    max_duration_s: float = field(metadata=spec('s', 'positive', 'longest session read'))
    step_rate_ratio_max: float = field(metadata=spec('1', 'positive', 'median step x rate'))
    max_abs_position_m: float = field(metadata=spec('m', 'positive', 'largest coordinate'))
    max_abs_force_n: float = field(metadata=spec('N', 'positive', 'largest force'))
    board_extent_m: tuple = field(metadata=spec('m', 'list:positive',
                                                     'widest marker distance range'))

    def validate(self, where: str) -> None:
        lo_hi = self.board_extent_m
        if len(lo_hi) != 2 or not lo_hi[0] < lo_hi[1]:
            raise ParameterError(f'{where}: board_extent_m must be [low, high] m, 0 < low < '
                                 f'high, got {list(lo_hi)}')
        if self.step_rate_ratio_max < 1:
            raise ParameterError(f'{where}: step_rate_ratio_max must be >= 1')


@dataclass(frozen=True)
class C3dParams:
    """C3D writing (``c3d.*``)."""

    analog_ratio: int = field(metadata=spec('1', 'int>0', 'analog samples per point frame'))
    read_timeout_s: float = field(metadata=spec('s', 'positive', 'ezc3d child time limit'))
    reader_memory_mb: int = field(metadata=spec('MiB', 'int>0', 'ezc3d child address space'))
    max_rate_hz: float = field(metadata=spec('Hz', 'positive', 'highest POINT:RATE accepted'))
    max_frames: int = field(metadata=spec('1', 'int>0', 'most frames accepted'))


@dataclass(frozen=True)
class CsvParams:
    """CSV writing (``csv.*``)."""

    float_digits: int = field(metadata=spec('1', 'int>0', 'significant digits'))


@dataclass(frozen=True)
class TopicsParams:
    """The parts of ``config/topics.yaml`` the formats layer needs."""

    world_frame: str
    board_frame: str
    marker_labels: tuple[str, ...]
    force_label: str
    topics: dict[str, str]


@functools.lru_cache(maxsize=None)
def _formats(name: str = 'formats.yaml') -> dict[str, Any]:
    return load_ros_parameters(name)


def _section(key: str, name: str) -> Any:
    params = _formats(name)
    if key not in params:
        raise ParameterError(f'{name}: missing section {key!r}')
    return params[key]


def mcap_params(name: str = 'formats.yaml') -> McapParams:
    """``mcap.*`` of formats.yaml."""
    return from_mapping(McapParams, _section('mcap', name), f'{name}: mcap')


def session_params(name: str = 'formats.yaml') -> SessionParams:
    """``session.*`` of formats.yaml."""
    return from_mapping(SessionParams, _section('session', name), f'{name}: session')


def c3d_params(name: str = 'formats.yaml') -> C3dParams:
    """``c3d.*`` of formats.yaml."""
    return from_mapping(C3dParams, _section('c3d', name), f'{name}: c3d')


def csv_params(name: str = 'formats.yaml') -> CsvParams:
    """``csv.*`` of formats.yaml."""
    return from_mapping(CsvParams, _section('csv', name), f'{name}: csv')


@functools.lru_cache(maxsize=None)
def topics_params(name: str = 'topics.yaml') -> TopicsParams:
    """Frames, default labels and topic names of topics.yaml.

    Raises:
        ParameterError: a key is missing or of the wrong type (named).
    """
    params = load_ros_parameters(name)
    where = f'{name}'
    for key in ('world_frame', 'board_frame', 'marker_labels', 'force_label', 'topics'):
        if key not in params:
            raise ParameterError(f'{where}: missing parameter {key!r}')
    labels = params['marker_labels']
    if not isinstance(labels, list) or not labels or not all(isinstance(x, str) for x in labels):
        raise ParameterError(f'{where}: marker_labels must be a non-empty list of names')
    if len(set(labels)) != len(labels):
        raise ParameterError(f'{where}: marker_labels repeats a name: {labels}')
    topics = params['topics']
    if not isinstance(topics, dict) or not all(isinstance(v, str) for v in topics.values()):
        raise ParameterError(f'{where}: topics must map names to topic strings')
    for key in ('markers', 'marker_labels', 'force'):
        if key not in topics:
            raise ParameterError(f'{where}: missing parameter topics.{key}')
    for key in ('world_frame', 'board_frame', 'force_label'):
        if not isinstance(params[key], str) or not params[key]:
            raise ParameterError(f'{where}: {key} must be a non-empty string')
    return TopicsParams(params['world_frame'], params['board_frame'], tuple(labels),
                        params['force_label'], dict(topics))
