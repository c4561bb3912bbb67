"""NatNet byte layouts the encoder and the decoder share (little-endian ``struct`` formats).

Field order and sizes as the NatNet SDK's samples read and write them (PacketClient.cpp,
NatNetClient.py).
"""
from __future__ import annotations

import struct

from .packets import MessageId

I32 = struct.Struct('<i')
VEC3 = struct.Struct('<3f')
QUAT = struct.Struct('<4f')
F32 = struct.Struct('<f')
RIGID = struct.Struct('<i3f4ffH')          # id, xyz, qxqyqzqw, mean error, params
LABELED = struct.Struct('<i3ffHf')         # id, xyz, size, params, residual
SUFFIX = struct.Struct('<IId3Q')           # timecode, sub, timestamp, 3 tick stamps
PRECISION = struct.Struct('<II')
TAIL = struct.Struct('<Hi')                # params, end of data
SERVER_TAIL = struct.Struct('<4B4BQHB4B')  # versions, clock, data port, multicast, address
SERVER_VERSIONS = struct.Struct('<4B4B')   # app version, NatNet version (all SERVERINFOs)
RB_DESC = struct.Struct('<ii3f')           # id, parent, offset
CAMERA = struct.Struct('<3f4f')
PLATE_GEOMETRY = struct.Struct('<2f3f144f12f')  # width, length, origin, 12x12 cal, 4 corners
PLATE_TYPES = struct.Struct('<ii')         # plate type, channel data type
MARKER_DESC = struct.Struct('<i3ffh')      # id, initial position, size, params

REQUEST_IDS = frozenset({MessageId.CONNECT, MessageId.REQUEST, MessageId.REQUEST_MODELDEF,
                         MessageId.REQUEST_FRAMEOFDATA, MessageId.KEEPALIVE,
                         MessageId.DISCONNECT})
