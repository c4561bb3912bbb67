"""Frames from Qualisys QTM through its own SDK, ``qtm-rt``: the bridge's ``qualisys`` source.

:func:`frame_from_packet` turns one ``qtm_rt`` data packet (3D with residuals, analog) into a
:class:`~skate_ros.core.interfaces.MarkerFrame` in REP-103 Z-up metres: a marker whose
coordinates are NaN (QTM's "not seen") or whose residual is negative is occluded (a NaN row,
never zeros), F_N is the mean of the finite samples of channel ``force_channel`` of the analog
device ``force_device_name``. :class:`QtmReceiver` runs qtm-rt's asyncio client in a thread
(connect, ``getparameters`` for the labels and devices, ``streamframes``) and hands frames out
through :meth:`QtmReceiver.poll`, like the NatNet receiver does.
"""
from __future__ import annotations

import asyncio
import math
import queue
import struct
import threading
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from skate_ros.core.errors import DataError, ParameterError, ProtocolError, SkateError
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.core.params import from_mapping, load_ros_parameters, spec
from skate_ros.natnet.client import check_axes, to_world
from . import rt

CONFIG_FILE = 'qualisys.yaml'
COMPONENTS = ('3dres', 'analog')       # what the source streams


def qualisys_parameters(section: str, path: str | None = None) -> dict[str, Any]:
    """The ``client`` or ``server`` section of config/qualisys.yaml (or ``path``)."""
    params = load_ros_parameters(path or CONFIG_FILE)
    if section not in params:
        raise ParameterError(f'{path or CONFIG_FILE}: no section {section!r}')
    return dict(params[section])


@dataclass(frozen=True)
class QtmParams:
    """The ``client`` section of config/qualisys.yaml (see the comments there)."""

    host: str = field(metadata=spec('', 'any'))
    port: int = field(metadata=spec('', 'int>0'))
    protocol_version: str = field(metadata=spec('', 'any'))
    up_axis: str = field(metadata=spec('', 'any'))
    length_unit: str = field(metadata=spec('', 'any'))
    force_device_name: str = field(metadata=spec('', 'any'))
    force_channel: int = field(metadata=spec('', 'int>=0'))
    connect_timeout_s: float = field(metadata=spec('s', 'positive'))
    max_queued_frames: int = field(metadata=spec('', 'int>0'))

    def validate(self, where: str) -> None:
        check_axes(where, self.up_axis, self.length_unit)
        for name in ('host', 'protocol_version', 'force_device_name'):
            if not isinstance(getattr(self, name), str):
                raise ParameterError(f'{where}: {name} must be a string (quote it in YAML)')

    @classmethod
    def load(cls, path: str | None = None, **overrides: Any) -> QtmParams:
        return from_mapping(cls, {**qualisys_parameters('client', path), **overrides},
                            'qualisys.client')


@dataclass
class QtmStats:
    frames: int = 0            # frames handed out
    drops: int = 0             # frame numbers skipped between consecutive frames
    malformed: int = 0         # packets that did not decode
    occlusions: int = 0        # occluded marker rows handed out
    overflows: int = 0         # frames discarded because nobody polled (queue full)
    residual_mean_mm: float = math.nan   # mean residual of the visible markers, last frame
    qtm_drop_rate: int = 0     # QTM's own 3D drop rate of the last frame
    connected: bool = False
    qtm_version: str = ''
    last_error: str = ''


class _Mapping:
    """Labels wanted -> rows of QTM's 3D component, and the force channel."""

    def __init__(self, params: QtmParams, parameters: rt.Parameters,
                 labels: Sequence[str] | None):
        self.labels = tuple(labels) if labels is not None else parameters.labels
        missing = [n for n in self.labels if n not in parameters.labels]
        if missing:
            raise DataError(f'QTM has no 3D label(s) {missing} (has {list(parameters.labels)})')
        self.index = np.array([parameters.labels.index(n) for n in self.labels], dtype=int)
        self.n_labels = len(parameters.labels)
        device = parameters.device(params.force_device_name)
        self.device_id = None if device is None else device.id
        self.channel = params.force_channel


def frame_from_packet(packet, mapping: _Mapping, params: QtmParams,
                      stats: QtmStats | None = None) -> MarkerFrame:
    """One qtm-rt ``QRTPacket`` -> MarkerFrame (see the module docstring).

    Raises:
        ProtocolError: the packet lacks the 3D component, its marker count differs from the
            labels QTM announced, or a component is cut short.
    """
    try:
        got = packet.get_3d_markers_residual()
        analog = packet.get_analog()
    except (struct.error, ValueError, IndexError) as exc:
        raise ProtocolError(f'QTM frame {packet.framenumber}: {exc}', field='components') from None
    if got is None:
        raise ProtocolError(f'QTM frame {packet.framenumber} has no 3D-with-residuals component',
                            field='components')
    info, markers = got
    if len(markers) != mapping.n_labels:
        raise ProtocolError(f'QTM frame {packet.framenumber}: {len(markers)} markers, the '
                            f'parameters list {mapping.n_labels} labels', field='3d')
    raw = np.array([[m.x, m.y, m.z, m.residual] for m in markers], dtype=float).reshape(-1, 4)
    raw = raw[mapping.index]
    occluded = ~np.isfinite(raw[:, :3]).all(axis=1) | (raw[:, 3] < 0)
    positions = to_world(raw[:, :3], params.up_axis, params.length_unit)
    positions[occluded] = np.nan
    if stats is not None:
        seen = raw[~occluded, 3]
        stats.residual_mean_mm = float(seen.mean()) if len(seen) else math.nan
        stats.qtm_drop_rate = int(info.drop_rate)
        stats.occlusions += int(occluded.sum())
    return MarkerFrame(int(packet.framenumber), packet.timestamp * 1e-6, mapping.labels,
                       positions, _force(analog, mapping))


def _force(analog, mapping: _Mapping) -> float:
    if analog is None or mapping.device_id is None:
        return math.nan
    _, entries = analog     # qtm-rt: one (device, first sample number, channel) per channel
    samples, seen = [], {}
    for device, _, channel in entries:
        number = seen[device.id] = seen.get(device.id, -1) + 1
        if device.id == mapping.device_id and number == mapping.channel:
            samples = [v for v in channel.samples if math.isfinite(v)]
    # several analog samples per mocap frame: their mean is the frame's value
    return float(sum(samples) / len(samples)) if samples else math.nan


class QtmReceiver:
    """Frames from QTM (or ``skate-ros qtm-server``) through qtm-rt, in a background thread.

    Args:
        host, port: QTM's address and little-endian RT port; None takes the config.
        labels: 3D labels wanted, in output order (None: QTM's own order).
        params: client parameters; None loads config/qualisys.yaml ``client``.
    """

    def __init__(self, host: str | None = None, port: int | None = None,
                 labels: Sequence[str] | None = None, params: QtmParams | None = None,
                 **overrides: Any):
        given = {k: v for k, v in (('host', host), ('port', port)) if v is not None}
        self.params = params or QtmParams.load(**{**given, **overrides})
        self.wanted = labels
        self.stats = QtmStats()
        self.labels: tuple[str, ...] = ()
        self.parameters: rt.Parameters | None = None
        self._queue: queue.Queue = queue.Queue(self.params.max_queued_frames)
        self._ready = threading.Event()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._stop: asyncio.Future | None = None
        self._last_number: int | None = None
        self._mapping: _Mapping | None = None

    def connect(self, timeout_s: float | None = None) -> None:
        """Connect, read the parameters and start streaming.

        Raises:
            SkateError: QTM did not answer (the message names host and port), or refused.
            DataError: a wanted label is not among QTM's 3D labels.
        """
        timeout_s = self.params.connect_timeout_s if timeout_s is None else timeout_s
        if self._thread is None or not self._thread.is_alive():
            self._ready.clear()
            self._error: Exception | None = None
            self._thread = threading.Thread(target=self._run, name='qtm-rt', daemon=True)
            self._thread.start()
        if not self._ready.wait(timeout_s) or self._error is not None:
            error = self._error or SkateError(
                f'no answer from QTM at {self.params.host}:{self.params.port} within '
                f'{timeout_s} s')
            self.stats.last_error = str(error)
            self.close()
            raise error

    def poll(self, timeout_s: float) -> list[MarkerFrame]:
        """Frames received within ``timeout_s`` (returns as soon as some arrived; maybe [])."""
        out = []
        try:
            out.append(self._queue.get(timeout=max(0.0, timeout_s)))
            while True:
                out.append(self._queue.get_nowait())
        except queue.Empty:
            return out

    # -- the asyncio thread
    def _run(self) -> None:
        loop = self._loop = asyncio.new_event_loop()
        try:
            loop.run_until_complete(self._session())
        except Exception as exc:  # noqa: BLE001 - handed to connect() / the stats
            self._error = exc if isinstance(exc, SkateError) else SkateError(
                f'QTM at {self.params.host}:{self.params.port}: {type(exc).__name__}: {exc}')
            self.stats.last_error = str(self._error)
        finally:
            self.stats.connected = False
            self._ready.set()
            loop.close()

    async def _session(self) -> None:
        import qtm_rt
        p = self.params
        self._stop = asyncio.get_running_loop().create_future()
        conn = await qtm_rt.connect(p.host, p.port, version=p.protocol_version,
                                    timeout=p.connect_timeout_s,
                                    on_disconnect=self._on_disconnect)
        if conn is None:
            raise SkateError(f'cannot connect to QTM at {p.host}:{p.port} (is QTM running, '
                             'real time output on, the port the little-endian one?)')
        try:
            self.stats.qtm_version = (await conn.qtm_version()).decode('utf-8', 'replace')
            xml = await conn.get_parameters(['general', '3d', 'analog'])
            self.parameters = rt.parse_parameters(xml)
            self._mapping = _Mapping(p, self.parameters, self.wanted)
            self.labels = self._mapping.labels
            await conn.stream_frames(components=list(COMPONENTS), on_packet=self._on_packet)
            self.stats.connected = True
            self._ready.set()
            await self._stop
        finally:
            if conn.has_transport():
                try:
                    await asyncio.wait_for(conn.stream_frames_stop(), p.connect_timeout_s)
                except Exception:  # noqa: BLE001 - closing anyway
                    pass
                conn.disconnect()

    def _on_disconnect(self, exc) -> None:
        self.stats.connected = False
        self.stats.last_error = f'QTM disconnected{": " + str(exc) if exc else ""}'
        if self._stop is not None and not self._stop.done():
            self._stop.set_result(None)

    def _on_packet(self, packet) -> None:
        try:
            frame = frame_from_packet(packet, self._mapping, self.params, self.stats)
        except (ProtocolError, SkateError) as exc:
            self.stats.malformed += 1
            self.stats.last_error = str(exc)
            return
        last = self._last_number
        if last is not None and frame.frame_number > last + 1:
            self.stats.drops += frame.frame_number - last - 1
        self._last_number = frame.frame_number
        try:
            self._queue.put_nowait(frame)
            self.stats.frames += 1
        except queue.Full:
            self.stats.overflows += 1

    def close(self) -> None:
        """Stop streaming, disconnect and join the thread (idempotent)."""
        loop, stop = self._loop, self._stop
        if loop is not None and stop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(lambda: stop.done() or stop.set_result(None))
            except RuntimeError:
                pass  # the loop has ended meanwhile
        if self._thread is not None:
            self._thread.join(self.params.connect_timeout_s + 1.0)

    def __enter__(self) -> QtmReceiver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
