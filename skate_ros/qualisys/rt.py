"""Sans-IO codec for the Qualisys QTM real-time (RT) protocol over TCP, little-endian.

Layouts from the QTM RT protocol documentation and the vendor's own client, ``qtm-rt`` 3.1.0
(``qtm_rt/packet.py``, ``qtm_rt/receiver.py``): every packet is ``uint32 size`` (header
included) and ``uint32 type`` (0 error, 1 command, 2 XML, 3 data, 4 no more data, 6 event),
then the payload; command, error and XML payloads are NUL-terminated text. A data packet is
``int64 timestamp`` (microseconds), ``uint32 frame number``, ``uint32 component count``, then
per component ``uint32 size`` (its 8-byte header included), ``uint32 type`` and the body.
Bodies written here: 3D with residuals (type 9: ``uint32 marker count, int16 drop rate,
int16 out-of-sync rate``, then ``x y z residual`` float32 per label, millimetres, NaN when
occluded), 3D (type 1, the same without residuals) and analog (type 3: ``int32 device
count``, per device ``int32 id, channel count, sample count``, ``int32 first sample number``
when there are samples, then per channel ``sample count`` float32). The stream decoder checks
every size before it slices (qtm-rt's own loops forever on a zero size).
"""
from __future__ import annotations

import math
import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Sequence

from skate_ros.core.errors import ProtocolError

HEADER = struct.Struct('<II')           # size (header included), type
DATA_HEADER = struct.Struct('<qII')     # timestamp us, frame number, component count
COMPONENT_HEADER = struct.Struct('<II')  # size (header included), type
MARKERS_3D = struct.Struct('<Ihh')      # marker count, drop rate, out-of-sync rate
ANALOG = struct.Struct('<i')            # device count
ANALOG_DEVICE = struct.Struct('<iii')   # id, channel count, sample count
MAX_PACKET_BYTES = 64 << 20             # a bigger size field is corruption, not data
DEFAULT_PORT = 22223                    # QTM's little-endian RT port
PROTOCOL_VERSION = '1.25'               # what qtm-rt 3.1.0 asks for
CONNECTED_TEXT = 'QTM RT Interface connected'


class PacketType(IntEnum):
    ERROR = 0
    COMMAND = 1
    XML = 2
    DATA = 3
    NO_MORE_DATA = 4
    EVENT = 6


class ComponentType(IntEnum):
    MARKERS_3D = 1
    ANALOG = 3
    MARKERS_3D_RESIDUAL = 9


def encode_packet(kind: PacketType, payload: bytes = b'') -> bytes:
    return HEADER.pack(HEADER.size + len(payload), int(kind)) + payload


def encode_text(kind: PacketType, text: str) -> bytes:
    """A command, error or XML packet: the text, NUL-terminated."""
    return encode_packet(kind, text.encode('utf-8') + b'\0')


class StreamDecoder:
    """Splits a TCP byte stream into (type, payload) packets; text payloads lose their NUL."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.offset = 0          # stream offset of the buffer's start, for error messages

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        """Packets completed by ``data``.

        Raises:
            ProtocolError: a size field below the header size or above MAX_PACKET_BYTES (the
                stream cannot be resynchronised after it: close the connection).
        """
        self._buffer += data
        out = []
        while len(self._buffer) >= HEADER.size:
            size, kind = HEADER.unpack_from(self._buffer, 0)
            if size < HEADER.size or size > MAX_PACKET_BYTES:
                raise ProtocolError(f'packet size {size} outside {HEADER.size}-'
                                    f'{MAX_PACKET_BYTES} bytes', offset=self.offset,
                                    field='size')
            if len(self._buffer) < size:
                break
            payload = bytes(self._buffer[HEADER.size:size])
            if kind in (PacketType.ERROR, PacketType.COMMAND, PacketType.XML):
                payload = payload.rstrip(b'\0')
            out.append((kind, payload))
            del self._buffer[:size]
            self.offset += size
        return out


def _component(kind: ComponentType, body: bytes) -> bytes:
    return COMPONENT_HEADER.pack(COMPONENT_HEADER.size + len(body), int(kind)) + body


def encode_markers(positions_mm: Sequence[Sequence[float]],
                   residuals_mm: Sequence[float] | None = None,
                   drop_rate: int = 0, out_of_sync_rate: int = 0) -> bytes:
    """A 3D component, with residuals (type 9) when ``residuals_mm`` is given, else type 1."""
    body = bytearray(MARKERS_3D.pack(len(positions_mm), drop_rate, out_of_sync_rate))
    for i, xyz in enumerate(positions_mm):
        values = [float(v) for v in xyz]
        if residuals_mm is not None:
            values.append(float(residuals_mm[i]))
        body += struct.pack(f'<{len(values)}f', *values)
    kind = (ComponentType.MARKERS_3D_RESIDUAL if residuals_mm is not None
            else ComponentType.MARKERS_3D)
    return _component(kind, bytes(body))


@dataclass(frozen=True)
class AnalogBlock:
    """One analog device's samples in a frame: ``channels[c][s]``, first sample's number."""

    device_id: int
    first_sample: int
    channels: tuple[tuple[float, ...], ...]


def encode_analog(blocks: Sequence[AnalogBlock]) -> bytes:
    body = bytearray(ANALOG.pack(len(blocks)))
    for block in blocks:
        samples = len(block.channels[0]) if block.channels else 0
        if any(len(c) != samples for c in block.channels):
            raise ProtocolError('analog channels of one device need the same sample count',
                                field='analog')
        body += ANALOG_DEVICE.pack(block.device_id, len(block.channels), samples)
        if samples:
            body += struct.pack('<i', block.first_sample)
            for channel in block.channels:
                body += struct.pack(f'<{samples}f', *channel)
    return _component(ComponentType.ANALOG, bytes(body))


def encode_data(frame_number: int, timestamp_us: int, components: Sequence[bytes]) -> bytes:
    """A data packet holding ``components`` (:func:`encode_markers`, :func:`encode_analog`)."""
    payload = DATA_HEADER.pack(int(timestamp_us), int(frame_number) & 0xFFFFFFFF,
                               len(components)) + b''.join(components)
    return encode_packet(PacketType.DATA, payload)


# ---------------------------------------------------------------- parameters (XML)

@dataclass(frozen=True)
class AnalogDevice:
    id: int
    name: str
    channels: tuple[str, ...]
    frequency_hz: float = 0.0


@dataclass(frozen=True)
class Parameters:
    """What ``getparameters general 3d analog`` says: capture rate, up axis, 3D labels in
    stream order, analog devices."""

    frequency_hz: float
    axis_upwards: str
    labels: tuple[str, ...]
    analog: tuple[AnalogDevice, ...] = field(default=())

    def device(self, name: str) -> AnalogDevice | None:
        return next((d for d in self.analog if d.name == name), None)


def parameters_xml(params: Parameters, version: str = PROTOCOL_VERSION) -> str:
    """The XML document QTM answers ``getparameters`` with (the sections modelled here)."""
    root = ET.Element(f'QTM_Parameters_Ver_{version}')
    general = ET.SubElement(root, 'General')
    ET.SubElement(general, 'Frequency').text = f'{params.frequency_hz:g}'
    the_3d = ET.SubElement(root, 'The_3D')
    ET.SubElement(the_3d, 'AxisUpwards').text = params.axis_upwards
    ET.SubElement(the_3d, 'Labels').text = str(len(params.labels))
    for name in params.labels:
        label = ET.SubElement(the_3d, 'Label')
        ET.SubElement(label, 'Name').text = name
        ET.SubElement(label, 'RGBColor').text = '65280'
    analog = ET.SubElement(root, 'Analog')
    for dev in params.analog:
        d = ET.SubElement(analog, 'Device')
        ET.SubElement(d, 'Device_ID').text = str(dev.id)
        ET.SubElement(d, 'Device_Name').text = dev.name
        ET.SubElement(d, 'Channels').text = str(len(dev.channels))
        ET.SubElement(d, 'Frequency').text = f'{dev.frequency_hz:g}'
        for name in dev.channels:
            c = ET.SubElement(d, 'Channel')
            ET.SubElement(c, 'Label').text = name
            ET.SubElement(c, 'Unit').text = 'N'
    return ET.tostring(root, encoding='unicode')


def parse_parameters(xml: str | bytes) -> Parameters:
    """Parse a ``getparameters`` answer (sections absent: empty).

    Raises:
        ProtocolError: not XML, or a number that is not one.
    """
    try:
        root = ET.fromstring(xml)
        frequency = float(root.findtext('General/Frequency') or 'nan')
        axis = root.findtext('The_3D/AxisUpwards') or '+Z'
        labels = tuple((label.findtext('Name') or '') for label in root.findall('The_3D/Label'))
        devices = tuple(
            AnalogDevice(int(d.findtext('Device_ID') or -1), d.findtext('Device_Name') or '',
                         tuple((c.findtext('Label') or '') for c in d.findall('Channel')),
                         float(d.findtext('Frequency') or 'nan'))
            for d in root.findall('Analog/Device'))
    except (ET.ParseError, ValueError) as exc:
        raise ProtocolError(f'QTM parameters are not readable: {exc}', field='xml') from None
    if not math.isfinite(frequency) and root.find('General') is not None:
        raise ProtocolError('QTM parameters: General/Frequency missing', field='xml')
    return Parameters(frequency, axis, labels, devices)
