"""The wearable frame: 14 bytes, little-endian, CRC-16/CCITT-FALSE; COBS-framed on serial.

==========  ====  ==========================================================================
offset      size  field
==========  ====  ==========================================================================
0           2     magic ``S`` ``K`` (0x53 0x4B)
2           1     format version (1)
3           2     sequence number, uint16, +1 per frame sent (wraps)
5           1     level: 0 OK, 1 WARN, 2 ERROR, 3 STALE
6           1     condition code (:data:`CONDITIONS`)
7           2     time to wobble, uint16, units of 10 ms; 0xFFFF none (not approaching)
9           2     age of the mocap frame behind it when sent, uint16 ms; 0xFFFF unknown
11          1     flags: bit 0 = a repeat of the last warning (heartbeat), others 0
12          2     CRC-16/CCITT-FALSE of bytes 0-11, little-endian
==========  ====  ==========================================================================

The same bytes are one UDP datagram; on serial each frame is COBS-encoded (15 bytes) and
followed by a 0x00 delimiter, so a receiver resynchronises at the next zero after noise.
The CRC is the standard's (poly 0x1021, init 0xFFFF, no reflection; check value 0x29B1 over
"123456789"), which the standard library computes as ``binascii.crc_hqx(data, 0xFFFF)``.
"""
from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass

from cobs import cobs

from skate_ros.core.errors import SkateError

MAGIC = b'SK'
VERSION = 1
FRAME_SIZE = 14
_BODY = struct.Struct('<2sBHBBHHB')    # everything before the CRC: 12 bytes
_CRC = struct.Struct('<H')
NONE_U16 = 0xFFFF                      # "none" / "unknown" for the coded 16-bit fields
TTW_UNIT_S = 0.01                      # time to wobble in 10 ms steps: 0-655.34 s
FLAG_REPEAT = 0x01

OK, WARN, ERROR, STALE = 0, 1, 2, 3
# condition code <- the warning's `state` value (docs/WEARABLE.md); 7: the link itself heard
# no warning for its `upstream_timeout_s` (the monitor or the graph stopped), sent as STALE
CONDITIONS = {'ok': 0, 'below self-stable speed': 1, 'near wobble speed': 2,
              'wobble speed ahead': 3, 'wobble lightly damped': 4, 'wobble growing': 5,
              'stale': 6, 'no warning': 7}
NO_WARNING = CONDITIONS['no warning']
UNKNOWN_CONDITION = 0xFF


class FrameError(SkateError):
    """Bytes that are not a valid frame (the reason says which check failed)."""


@dataclass(frozen=True)
class Frame:
    seq: int
    level: int
    condition: int
    time_to_wobble_s: float | None     # None: not approaching the wobble speed
    age_s: float | None                # None: unknown (no frame behind it)
    repeat: bool = False
    version: int = VERSION


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE."""
    return binascii.crc_hqx(data, 0xFFFF)


def _u16(value: float | None, unit: float) -> int:
    """A non-negative quantity in ``unit`` steps; None (or not finite) -> 0xFFFF, saturating
    at 0xFFFE (still a value, "at least this")."""
    if value is None or not math.isfinite(value):
        return NONE_U16
    return min(NONE_U16 - 1, max(0, int(round(value / unit))))


def encode(f: Frame) -> bytes:
    if not 0 <= f.level <= STALE:
        raise FrameError(f'level {f.level} is not 0-3')
    body = _BODY.pack(MAGIC, f.version, f.seq & 0xFFFF, f.level, f.condition & 0xFF,
                      _u16(f.time_to_wobble_s, TTW_UNIT_S), _u16(f.age_s, 1e-3),
                      FLAG_REPEAT if f.repeat else 0)
    return body + _CRC.pack(crc16(body))


def decode(data: bytes) -> Frame:
    """One frame's 14 bytes (a UDP datagram, or a COBS packet decoded) -> the frame."""
    if len(data) != FRAME_SIZE:
        raise FrameError(f'{len(data)} bytes, a frame has {FRAME_SIZE}')
    if _CRC.unpack_from(data, 12)[0] != crc16(data[:12]):
        raise FrameError('CRC mismatch')
    magic, version, seq, level, condition, ttw, age, flags = _BODY.unpack_from(data)
    if magic != MAGIC:
        raise FrameError(f'magic {magic!r}, expected {MAGIC!r}')
    if version != VERSION:
        raise FrameError(f'format version {version}, this decoder reads {VERSION}')
    if level > STALE:
        raise FrameError(f'level {level} is not 0-3')
    return Frame(seq, level, condition, None if ttw == NONE_U16 else ttw * TTW_UNIT_S,
                 None if age == NONE_U16 else age * 1e-3, bool(flags & FLAG_REPEAT), version)


def cobs_packet(frame_bytes: bytes) -> bytes:
    """A frame as it goes on a serial line: COBS-encoded, then the 0x00 delimiter."""
    return cobs.encode(frame_bytes) + b'\x00'


def condition_code(state: str) -> int:
    return CONDITIONS.get(state, UNKNOWN_CONDITION)
