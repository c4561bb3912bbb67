"""A structural check of a C3D file in plain Python, from the C3D specification (c3d.org).

ezc3d trusts the file: a truncated or corrupt one can make it read out of bounds, allocate
without limit or loop. :func:`check_c3d` reads the header block and the whole parameter section
with every length, pointer and count checked against the file's size, and refuses the file with
a :class:`FormatError` saying which field is wrong before ezc3d ever sees it.

Layout (16-bit words, 512-byte blocks, block numbers from 1):
- header block: byte 0 = first block of the parameter section, byte 1 = 0x50; words 2-5 =
  points, analog samples per frame, first and last frame (uint16); bytes 12-15 the scale
  factor (float, negative = float data), word 9 the first data block, word 10 the analog
  samples per point frame, bytes 20-23 the frame rate;
- parameter section: a 4-byte header (byte 2 = its length in blocks, byte 3 = processor:
  84 Intel, 85 DEC, 86 MIPS), then records: int8 name length (negative = locked), int8 group
  id (negative = a group, positive = a parameter of that group), the name, int16 offset to the
  next record (counted from the offset field itself, 0 = last), then for a parameter: int8 type
  (-1 char, 1 byte, 2 int16, 4 float), uint8 number of dimensions, the dimensions, the data, and
  for both a uint8 description length and the description;
- data section from the first data block: per frame, 4 values per point and then the analog
  samples, 2-byte integers or (scale < 0) 4-byte floats.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from skate_ros.core.errors import FormatError

BLOCK = 512
HEADER_KEY = 0x50
PROCESSORS = {84: 'intel', 85: 'dec', 86: 'mips'}
TYPE_BYTES = {-1: 1, 1: 1, 2: 2, 4: 4}


@dataclass(frozen=True)
class C3dLayout:
    """What the header and the parameter section say (the data section is only sized).

    Attributes:
        processor: 'intel' | 'dec' | 'mips'.
        points: 3D points per frame; ``analog_per_frame``: analog samples per point frame (all
            channels).
        first_frame, last_frame: the header's (1-based, uint16); ``frames`` the frame count
            the data section is sized with (POINT:FRAMES when the header's uint16 overflows).
        float_data: True for 4-byte float data (negative scale factor).
        data_offset: byte offset of the data section; ``frame_bytes``: bytes per frame.
        rate_hz: POINT:RATE.
        params: group -> parameter -> value (list of str for char data, else a float array).
        offsets: 'GROUP:NAME' -> (byte offset of the data, type, dimensions).
    """

    processor: str
    points: int
    analog_per_frame: int
    first_frame: int
    last_frame: int
    frames: int
    float_data: bool
    data_offset: int
    frame_bytes: int
    rate_hz: float
    params: dict[str, dict[str, Any]]
    offsets: dict[str, tuple[int, int, tuple]]


def _dec_floats(raw: bytes) -> np.ndarray:
    """DEC (VAX F) floats: the 16-bit words swapped give an IEEE pattern four times too big."""
    words = np.frombuffer(raw, dtype='<u2').reshape(-1, 2)[:, ::-1].copy()
    return words.view('<f4').reshape(-1).astype(float) / 4.0


class _Bytes:
    """Bounded reads of a byte string in the file's byte order; every read is range-checked."""

    def __init__(self, data: bytes, path: Path, processor: str):
        self.data, self.path, self.processor = data, path, processor
        self.end = '>' if processor == 'mips' else '<'

    def need(self, pos: int, n: int, what: str, limit: int | None = None) -> None:
        stop = len(self.data) if limit is None else limit
        if pos < 0 or n < 0 or pos + n > stop:
            raise FormatError(f'{self.path}: C3D {what} at byte {pos} ({n} bytes) runs past '
                              f'{"the end of the file" if limit is None else "its section"} '
                              f'(byte {stop})')

    def ints(self, pos: int, fmt: str, what: str, limit: int | None = None) -> tuple:
        size = struct.calcsize(self.end + fmt)
        self.need(pos, size, what, limit)
        return struct.unpack_from(self.end + fmt, self.data, pos)

    def floats(self, pos: int, count: int, what: str, limit: int | None = None) -> np.ndarray:
        self.need(pos, 4 * count, what, limit)
        raw = self.data[pos:pos + 4 * count]
        if self.processor == 'dec':
            return _dec_floats(raw)
        return np.frombuffer(raw, dtype=self.end + 'f4').astype(float)


def _header_float(b: _Bytes, pos: int, what: str) -> float:
    return float(b.floats(pos, 1, what)[0])


def _parse_parameters(b: _Bytes, start: int, stop: int) -> tuple[dict, dict]:
    """Group and parameter records of the section [start, stop): the values by group and
    name, and where each parameter's data lies ('GROUP:NAME' -> (offset, type, dimensions))."""
    path = b.path
    groups: dict[int, str] = {}
    by_group: dict[int, dict[str, Any]] = {}
    offsets: dict[tuple[int, str], tuple[int, int, tuple]] = {}
    pos = start
    while pos < stop:
        (name_len, group_id) = b.ints(pos, 'bb', 'parameter record', stop)
        if name_len == 0 or group_id == 0:  # the end of the records
            break
        n = abs(name_len)
        b.need(pos + 2, n + 2, 'parameter name', stop)
        name = b.data[pos + 2:pos + 2 + n].decode('latin-1').strip().upper()
        if not name or not name.isprintable():
            raise FormatError(f'{path}: C3D parameter record at byte {pos} has an unprintable '
                              f'name {name!r}')
        field = pos + 2 + n
        (offset,) = b.ints(field, 'h', f'offset field of {name}', stop)
        if offset < 0 or (offset and offset < 2):
            raise FormatError(f'{path}: C3D record {name} at byte {pos}: offset to the next '
                              f'record {offset} points backwards')
        after = field + offset if offset else stop
        if after > stop:
            raise FormatError(f'{path}: C3D record {name} at byte {pos}: next record at byte '
                              f'{after} is past the parameter section (ends at {stop})')
        body = field + 2
        if group_id < 0:
            gid = -group_id
            if gid in groups:
                raise FormatError(f'{path}: C3D group id {gid} defined twice ({groups[gid]}, '
                                  f'{name})')
            groups[gid] = name
            b.ints(body, 'B', f'description length of group {name}', after)
        else:
            (dtype, ndims) = b.ints(body, 'bB', f'type of parameter {name}', after)
            if dtype not in TYPE_BYTES:
                raise FormatError(f'{path}: C3D parameter {name} at byte {pos}: data type '
                                  f'{dtype} is not one of -1, 1, 2, 4')
            dims = b.ints(body + 2, f'{ndims}B', f'dimensions of parameter {name}', after) \
                if ndims else ()
            count = math.prod(dims) if dims else 1
            data_at = body + 2 + ndims
            nbytes = count * TYPE_BYTES[dtype]
            b.need(data_at, nbytes, f'data of parameter {name}', after)
            by_group.setdefault(group_id, {})[name] = _value(b, data_at, dtype, dims, name)
            offsets[(group_id, name)] = (data_at, dtype, dims)
            b.ints(data_at + nbytes, 'B', f'description length of parameter {name}', after)
        if not offset:
            break
        pos = after
    out: dict[str, dict[str, Any]] = {g: {} for g in groups.values()}
    for gid, params in by_group.items():
        if gid not in groups:
            raise FormatError(f'{path}: C3D parameter(s) {sorted(params)} belong to group id '
                              f'{gid}, which has no group record')
        out[groups[gid]].update(params)
    where = {f'{groups[gid]}:{name}': v for (gid, name), v in offsets.items()}
    return out, where


def _value(b: _Bytes, pos: int, dtype: int, dims: tuple, name: str) -> Any:
    count = math.prod(dims) if dims else 1
    if dtype == -1:  # char: the first dimension is the string length
        raw = b.data[pos:pos + count]
        width = dims[0] if dims else 1
        if width == 0:  # strings of length 0: one empty string per column
            return [''] * (math.prod(dims[1:]) if len(dims) > 1 else 0)
        return [raw[i:i + width].decode('latin-1').strip() for i in range(0, len(raw), width)]
    if dtype == 1:
        return np.frombuffer(b.data[pos:pos + count], dtype='i1').astype(float)
    if dtype == 2:
        return np.frombuffer(b.data[pos:pos + 2 * count], dtype=b.end + 'i2').astype(float)
    return b.floats(pos, count, f'data of parameter {name}')


def _scalar(params: dict, group: str, name: str, path: Path,
            required: bool = True) -> float | None:
    value = params.get(group, {}).get(name)
    if value is None:
        if required:
            raise FormatError(f'{path}: C3D has no {group}:{name} parameter')
        return None
    if isinstance(value, list) or np.size(value) < 1:
        raise FormatError(f'{path}: C3D {group}:{name} holds no number ({value!r})')
    x = float(np.asarray(value).reshape(-1)[0])
    if not math.isfinite(x):
        raise FormatError(f'{path}: C3D {group}:{name} is {x}, not a finite number')
    return x


def check_c3d(path: str | Path, max_rate_hz: float, max_frames: int) -> C3dLayout:
    """Check the header and parameter section of ``path`` and size its data section.

    Args:
        max_rate_hz: the highest POINT:RATE accepted as a capture rate.
        max_frames: the most frames accepted (a bound on what the reader will allocate).

    Raises:
        FormatError: naming the file and the field that is wrong (truncated header or section,
        a pointer or length out of the file, an unknown processor or data type, a count that
        the file's size cannot hold, an implausible rate).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FormatError(f'{path}: cannot read C3D: {exc}') from None
    if len(data) < BLOCK:
        raise FormatError(f'{path}: {len(data)} bytes, shorter than the 512-byte C3D header')
    if data[1] != HEADER_KEY:
        raise FormatError(f'{path}: not a C3D file (header byte 2 is 0x{data[1]:02x}, '
                          f'expected 0x{HEADER_KEY:02x})')
    param_block = data[0]
    if param_block < 2:
        raise FormatError(f'{path}: C3D parameter section pointer {param_block} (must be a '
                          'block after the header, >= 2)')
    p0 = (param_block - 1) * BLOCK
    if p0 + 4 > len(data):
        raise FormatError(f'{path}: C3D parameter section at byte {p0} is past the end of the '
                          f'file ({len(data)} bytes)')
    n_blocks, proc = data[p0 + 2], data[p0 + 3]
    if proc not in PROCESSORS:
        raise FormatError(f'{path}: C3D processor type {proc} unknown (84 Intel, 85 DEC, '
                          '86 MIPS)')
    if n_blocks < 1:
        raise FormatError(f'{path}: C3D parameter section is 0 blocks long')
    p_end = p0 + n_blocks * BLOCK
    if p_end > len(data):
        raise FormatError(f'{path}: C3D parameter section of {n_blocks} blocks ends at byte '
                          f'{p_end}, past the end of the file ({len(data)} bytes): truncated')
    b = _Bytes(data, path, PROCESSORS[proc])
    points, analog, first, last = b.ints(2, 'HHHH', 'header counts')
    scale = _header_float(b, 12, 'header scale factor')
    (data_block,) = b.ints(16, 'H', 'header data start')
    if not math.isfinite(scale) or scale == 0:
        raise FormatError(f'{path}: C3D header scale factor {scale} (must be finite, not 0)')
    params, offsets = _parse_parameters(b, p0 + 4, p_end)
    if 'POINT' not in params:
        raise FormatError(f'{path}: C3D has no POINT group')

    used = _scalar(params, 'POINT', 'USED', path)
    if int(used) % 65536 != points:  # POINT:USED is an int16 read as unsigned
        raise FormatError(f'{path}: C3D header says {points} points, POINT:USED {int(used)}')
    rate = _scalar(params, 'POINT', 'RATE', path)
    if not 0 < rate <= max_rate_hz:
        raise FormatError(f'{path}: C3D POINT:RATE {rate:g} Hz is not a capture rate '
                          f'(0 < rate <= {max_rate_hz:g})')
    if first < 1:
        raise FormatError(f'{path}: C3D header first frame {first} (frames count from 1)')
    if last < first - 1:
        raise FormatError(f'{path}: C3D header last frame {last} is before the first, {first}')
    frames = last - first + 1
    long_frames = _scalar(params, 'POINT', 'FRAMES', path, required=False)
    if long_frames is not None and frames == 65535 - first + 1 and long_frames > frames:
        frames = int(long_frames)  # the header's uint16 overflowed: POINT:FRAMES holds the count
    if frames > max_frames:
        raise FormatError(f'{path}: C3D says {frames} frames, more than the {max_frames} '
                          'accepted (c3d.max_frames)')
    if data_block < param_block + n_blocks:
        raise FormatError(f'{path}: C3D data start block {data_block} lies inside the header or '
                          f'parameter section (blocks 1-{param_block + n_blocks - 1})')
    data_offset = (data_block - 1) * BLOCK
    value_bytes = 4 if scale < 0 else 2
    frame_bytes = (4 * points + analog) * value_bytes
    if 'ANALOG' in params:
        a_used = _scalar(params, 'ANALOG', 'USED', path, required=False) or 0.0
        if a_used < 0 or (a_used and analog % int(a_used)):
            raise FormatError(f'{path}: C3D header says {analog} analog samples per frame, not '
                              f'a multiple of ANALOG:USED {int(a_used)}')
    elif analog:
        raise FormatError(f'{path}: C3D header says {analog} analog samples per frame but the '
                          'file has no ANALOG group')
    needed = data_offset + frames * frame_bytes
    if needed > len(data):
        whole = max(0, (len(data) - data_offset) // frame_bytes) if frame_bytes else 0
        raise FormatError(f'{path}: C3D truncated: {frames} frames of {frame_bytes} bytes from '
                          f'byte {data_offset} need {needed} bytes, the file has {len(data)} '
                          f'({whole} whole frames)')
    return C3dLayout(PROCESSORS[proc], points, analog, first, last, frames, scale < 0,
                     data_offset, frame_bytes, rate, params, offsets)
