"""The ``/mocap/markers`` PointCloud2 layout (docs/TOPICS.md), packed and unpacked with numpy.

One point per **visible** marker, ``point_step`` 32, little-endian:
``x, y, z`` FLOAT64 at 0, 8, 16 (m, world frame); ``marker_id`` UINT16 at 24 (index into the
label list); ``flags`` UINT16 at 26 (bit 0 model-solved, bit 1 interpolated, bit 2 low
quality); ``frame_number`` UINT32 at 28 (same for every point; NatNet's int32 counter goes in as
its unsigned reading, so it runs on through the counter's wrap). An occluded marker is left out.

Plain numpy: a node fills a real ``sensor_msgs/PointCloud2`` from :data:`FIELDS` and the bytes,
the formats layer a rosbags one (:func:`skate_ros.formats.cdr.point_cloud2`).
"""
from __future__ import annotations

import math
import struct
from typing import Any, NamedTuple, Sequence

import numpy as np

from skate_ros.core.errors import FormatError

# sensor_msgs/PointField datatype codes
INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)

FLAG_MODEL_SOLVED = 0x1
FLAG_INTERPOLATED = 0x2
FLAG_LOW_QUALITY = 0x4


class Field(NamedTuple):
    """One PointField row: name, byte offset, datatype code, element count."""

    name: str
    offset: int
    datatype: int
    count: int


FIELDS: tuple[Field, ...] = (
    Field('x', 0, FLOAT64, 1),
    Field('y', 8, FLOAT64, 1),
    Field('z', 16, FLOAT64, 1),
    Field('marker_id', 24, UINT16, 1),
    Field('flags', 26, UINT16, 1),
    Field('frame_number', 28, UINT32, 1),
)
POINT_STEP = 32

# The same layout as a structured dtype (explicit offsets, little-endian).
POINT_DTYPE = np.dtype({'names': ['x', 'y', 'z', 'marker_id', 'flags', 'frame_number'],
                        'formats': ['<f8', '<f8', '<f8', '<u2', '<u2', '<u4'],
                        'offsets': [0, 8, 16, 24, 26, 28], 'itemsize': POINT_STEP})

_UINT16_MAX = 0xFFFF
_UINT32_MAX = 0xFFFFFFFF
# One point as a struct (the same bytes as POINT_DTYPE). Up to SMALL_CLOUD points a frame is
# packed and unpacked point by point: numpy's fixed cost per call is most of the work on the
# few markers of a board, and the bridge and the estimator do it on every frame.
_POINT = struct.Struct('<dddHHI')
SMALL_CLOUD = 16


def pack_markers(positions: np.ndarray, frame_number: int,
                 flags: np.ndarray | Sequence[int] | None = None) -> tuple[bytes, int]:
    """Pack one frame of K labelled markers into the point data of the cloud.

    Args:
        positions: (K, 3) positions, m; a row with any NaN is an occluded marker (left out).
        frame_number: capture frame counter, 0..2**32-1.
        flags: (K,) per-marker quality bits, or None for all zero.

    Returns:
        (data, width): the ``data`` bytes and the number of visible points.

    Raises:
        FormatError: wrong shapes, infinite coordinates, or numbers out of the field ranges.
    """
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise FormatError(f'positions must be (K, 3), got shape {pos.shape}')
    k = pos.shape[0]
    if k > _UINT16_MAX + 1:
        raise FormatError(f'{k} markers do not fit the UINT16 marker_id field')
    if not 0 <= int(frame_number) <= _UINT32_MAX:
        raise FormatError(f'frame_number {frame_number} outside the UINT32 field')
    if flags is None:
        flag_arr = np.zeros(k, dtype=np.int64)
    else:
        flag_arr = np.asarray(flags, dtype=np.int64).reshape(-1)
        if flag_arr.shape != (k,):
            raise FormatError(f'flags must have one entry per marker ({k}), got {flag_arr.shape}')
        if ((flag_arr < 0) | (flag_arr > _UINT16_MAX)).any():
            raise FormatError('flags outside the UINT16 field')
    if flags is None and k <= SMALL_CLOUD:
        return _pack_small(pos.tolist(), int(frame_number))
    visible = ~np.isnan(pos).any(axis=1)
    if not np.isfinite(pos[visible]).all():
        raise FormatError('positions must be finite or NaN (occluded), got an infinity')
    ids = np.flatnonzero(visible)
    out = np.zeros(ids.size, dtype=POINT_DTYPE)
    out['x'], out['y'], out['z'] = pos[ids, 0], pos[ids, 1], pos[ids, 2]
    out['marker_id'] = ids
    out['flags'] = flag_arr[ids]
    out['frame_number'] = int(frame_number)
    return out.tobytes(), int(ids.size)


def _pack_small(rows: list, frame_number: int) -> tuple[bytes, int]:
    """:func:`pack_markers` of a few rows without flags, point by point."""
    out = []
    for i, (x, y, z) in enumerate(rows):
        if x != x or y != y or z != z:   # a NaN: occluded, left out
            continue
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            raise FormatError('positions must be finite or NaN (occluded), got an infinity')
        out.append(_POINT.pack(x, y, z, i, 0, frame_number))
    return b''.join(out), len(out)


def _unpack_small(raw: bytes, n_labels: int) -> tuple[np.ndarray, int | None, np.ndarray]:
    """:func:`unpack_markers` of a few points (layout and size already checked); the work is
    per point, whatever the number of labels."""
    positions = np.full((n_labels, 3), np.nan)
    flags = np.zeros(n_labels, dtype=np.uint16)
    seen = set()
    number = None
    for x, y, z, i, flag, n in _POINT.iter_unpack(raw):
        if i >= n_labels:
            raise FormatError(f'marker_id {i} out of range for {n_labels} labels')
        if i in seen:
            raise FormatError('marker cloud repeats a marker_id: '
                              f'{[p[3] for p in _POINT.iter_unpack(raw)]}')
        if number is not None and n != number:
            raise FormatError('marker cloud points disagree on frame_number: '
                              f'{[p[5] for p in _POINT.iter_unpack(raw)]}')
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
            raise FormatError('marker cloud holds a non-finite coordinate (occluded markers '
                              'must be left out)')
        seen.add(i)
        number = n
        positions[i] = x, y, z
        flags[i] = flag
    return positions, number, flags


def _as_field(f: Any) -> Field:
    """A tuple or any PointField-like object (rclpy or rosbags) -> :class:`Field`."""
    if isinstance(f, (tuple, list)):
        return Field(str(f[0]), int(f[1]), int(f[2]), int(f[3]))
    return Field(str(f.name), int(f.offset), int(f.datatype), int(f.count))


def check_layout(point_step: int, fields: Sequence[Any], is_bigendian: bool = False,
                 height: int = 1) -> None:
    """Raise FormatError unless the cloud has exactly our layout (extra fields are refused)."""
    if is_bigendian:
        raise FormatError('marker cloud is big-endian; the layout is little-endian')
    if int(height) != 1:
        raise FormatError(f'marker cloud height must be 1, got {height}')
    if int(point_step) != POINT_STEP:
        raise FormatError(f'marker cloud point_step {point_step} != {POINT_STEP}')
    got = tuple(_as_field(f) for f in fields)
    if got != FIELDS:  # the usual order is ours; otherwise compare in offset order
        got = tuple(sorted(got, key=lambda f: f.offset))
    if got != FIELDS:
        raise FormatError(f'marker cloud fields {[tuple(f) for f in got]} are not the layout '
                          f'{[tuple(f) for f in FIELDS]}')


def unpack_markers(data: bytes | memoryview | np.ndarray, width: int, point_step: int,
                   fields: Sequence[Any], n_labels: int, is_bigendian: bool = False,
                   height: int = 1) -> tuple[np.ndarray, int | None, np.ndarray]:
    """Unpack a marker cloud into K label rows.

    Args:
        data: the cloud's ``data`` bytes (or a uint8 array).
        width, point_step, fields, is_bigendian, height: the cloud's header fields.
        n_labels: K, the length of the label list ``marker_id`` indexes.

    Returns:
        (positions, frame_number, flags): (K, 3) float with NaN rows for markers not in the
        cloud; the frame number (None for an empty cloud, which carries none); (K,) uint16 flags,
        0 for absent markers.

    Raises:
        FormatError: not our layout, data size not ``width * point_step``, marker_id out of
        range or repeated, frame numbers differing between points, non-finite coordinates.
    """
    check_layout(point_step, fields, is_bigendian, height)
    data = bytes(data) if not isinstance(data, np.ndarray) else data.tobytes()
    width = int(width)
    if width < 0 or len(data) != width * POINT_STEP:
        raise FormatError(f'marker cloud data is {len(data)} bytes, expected width {width} x '
                          f'{POINT_STEP}')
    if width <= SMALL_CLOUD:
        return _unpack_small(data, int(n_labels))
    raw = np.frombuffer(data, dtype=np.uint8)
    pts = raw.view(POINT_DTYPE)
    positions = np.full((int(n_labels), 3), np.nan)
    flags = np.zeros(int(n_labels), dtype=np.uint16)
    if width == 0:
        return positions, None, flags
    ids = pts['marker_id'].astype(np.int64)
    bad = ids[ids >= n_labels]
    if bad.size:
        raise FormatError(f'marker_id {int(bad[0])} out of range for {n_labels} labels')
    if len(set(ids.tolist())) != ids.size:  # a set: np.unique costs ~60 us on 3 points
        raise FormatError(f'marker cloud repeats a marker_id: {ids.tolist()}')
    frames = pts['frame_number']
    if (frames != frames[0]).any():
        raise FormatError(f'marker cloud points disagree on frame_number: {frames.tolist()}')
    xyz = np.column_stack((pts['x'], pts['y'], pts['z']))
    if not np.isfinite(xyz).all():
        raise FormatError('marker cloud holds a non-finite coordinate (occluded markers must be '
                          'left out)')
    positions[ids] = xyz
    flags[ids] = pts['flags']
    return positions, int(frames[0]), flags
