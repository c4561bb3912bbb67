"""OptiTrack NatNet: sans-IO codec, client state machine, UDP transport, server simulator.

No rclpy here; bridge nodes use :class:`NatNetReceiver`, tests and the demo :class:`NatNetServer`.
"""
from __future__ import annotations

from .client import (ClientParams, ClientProtocol, ClientStats, NatNetVersionError, State,
                     from_world, to_world)
from .decoder import decode
from .encoder import encode_frame, encode_modeldef, encode_server_info
from .packets import FrameOfData, MessageId, ModelDef, ServerInfo
from .receiver import NatNetReceiver
from .server import FaultParams, NatNetServer, ServerParams, ServerStats
from .transport import Datagram, NatNetTimeoutError, TransportError, UdpTransport

__all__ = ['ClientParams', 'ClientProtocol', 'ClientStats', 'Datagram', 'FaultParams',
           'FrameOfData', 'MessageId', 'ModelDef', 'NatNetReceiver', 'NatNetServer',
           'NatNetTimeoutError', 'NatNetVersionError',
           'ServerInfo', 'ServerParams', 'ServerStats', 'State', 'TransportError',
           'UdpTransport', 'decode', 'encode_frame', 'encode_modeldef', 'encode_server_info',
           'from_world', 'to_world']
