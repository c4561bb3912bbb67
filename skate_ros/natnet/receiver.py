"""NatNetReceiver: the client state machine on a UDP transport, for bridge nodes and tools.

    with NatNetReceiver('127.0.0.1', 1510, labels=('board', 'front', 'rear')) as rx:
        rx.connect()                       # SERVERINFO and MODELDEF, or NatNetTimeoutError
        while running:
            for frame in rx.poll(0.05):    # MarkerFrames in Z-up metres, NaN rows if occluded
                ...
        print(rx.stats)                    # frames, drops, malformed, occlusions, ...
"""
from __future__ import annotations

import time
from typing import Any, Sequence

from skate_ros.core.errors import DataError, ProtocolError
from skate_ros.core.interfaces import MarkerFrame
from .client import ClientParams, ClientProtocol, ClientStats, NatNetVersionError, State
from .transport import Datagram, NatNetTimeoutError, UdpTransport


class NatNetReceiver:
    """Receive MarkerFrames from a NatNet server (Motive or the simulator).

    Args:
        server_host: server address.
        command_port: server command port.
        labels: marker names wanted, in output order (None: the marker set's own order).
        up_axis: axes of the stream, 'y' (Motive default) or 'z'; None takes the config.
        length_unit: 'm' or 'mm'; None takes the config.
        params: client parameters; None loads config/natnet.yaml ``client``.
        **overrides: any other ClientParams field (multicast=True, data_port=..., ...).
    """

    def __init__(self, server_host: str, command_port: int,
                 labels: Sequence[str] | None = None, up_axis: str | None = None,
                 length_unit: str | None = None, params: ClientParams | None = None,
                 **overrides: Any):
        given = {k: v for k, v in (('up_axis', up_axis), ('length_unit', length_unit))
                 if v is not None}
        base = params if params is not None else ClientParams.load()
        if given or overrides:
            from skate_ros.core.params import with_overrides
            base = with_overrides(base, 'natnet.client', **given, **overrides)
        self.params = base
        self.protocol = ClientProtocol(base, labels)
        self.transport = UdpTransport(
            server_host, command_port, base.local_host,
            base.multicast_address if base.multicast else None, base.data_port,
            base.multicast_interface, base.receive_buffer_bytes)
        self._last_keepalive = -float('inf')
        self._last_modeldef = -float('inf')
        self._pending: list[MarkerFrame] = []   # frames that arrived during connect()

    @property
    def stats(self) -> ClientStats:
        self.protocol.stats.foreign = self.transport.foreign
        return self.protocol.stats

    @property
    def labels(self) -> tuple[str, ...]:
        return self.protocol.labels

    @property
    def server_info(self):
        return self.protocol.server_info

    def connect(self, timeout_s: float | None = None) -> None:
        """Send CONNECT, then REQUEST_MODELDEF, until both are answered.

        Raises:
            NatNetTimeoutError: no SERVERINFO or no MODELDEF within ``timeout_s``.
            NatNetVersionError: the server streams a version this client cannot decode (the
                message names it and what to set in Motive).
            DataError: the model lacks the configured marker set or labels.
        """
        timeout_s = self.params.connect_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        retry = self.params.modeldef_retry_s
        last_sent, sent_in = -float('inf'), None
        while self.protocol.state is not State.READY:
            now = time.monotonic()
            if now >= deadline:
                what = ('SERVERINFO' if self.protocol.state is State.IDLE else 'MODELDEF')
                host, port = self.transport.server
                raise NatNetTimeoutError(f'no {what} from {host}:{port} within {timeout_s} s')
            # ask again after ``retry``, and at once for the model when SERVERINFO came
            if now - last_sent >= retry or self.protocol.state is not sent_in:
                if self.protocol.state is State.IDLE:
                    self.transport.send(self.protocol.connect_request())
                else:
                    self.transport.send(self.protocol.modeldef_request())
                last_sent, sent_in = now, self.protocol.state
            self._pending += self._handle(
                self.transport.receive(min(retry, max(0.0, deadline - now))), raising=True)
        self._last_keepalive = time.monotonic()

    def poll(self, timeout_s: float) -> list[MarkerFrame]:
        """Frames received within ``timeout_s`` (returns as soon as some arrived; maybe [])."""
        now = time.monotonic()
        if now - self._last_keepalive >= self.params.keepalive_interval_s:
            self.transport.send(self.protocol.keepalive_request())
            self._last_keepalive = now
        if (self.protocol.needs_modeldef and self.protocol.state is not State.IDLE
                and now - self._last_modeldef >= self.params.modeldef_retry_s):
            self.transport.send(self.protocol.modeldef_request())
            self._last_modeldef = now
        frames, self._pending = self._pending, []
        if frames:
            timeout_s = 0.0
        return frames + self._handle(self.transport.receive(timeout_s))

    def _handle(self, datagrams: list[Datagram], raising: bool = False) -> list[MarkerFrame]:
        """Feed the server's datagrams, in order; others are counted as foreign, errors in the
        stats (text in ``last_error``). With ``raising`` (while connecting) a version or model
        error is raised after the batch."""
        frames: list[MarkerFrame] = []
        failure: Exception | None = None
        for datagram in datagrams:
            if not self.transport.accept(datagram):
                continue
            try:
                frames.extend(self.protocol.feed(datagram.data))
            except ProtocolError:
                continue  # a malformed packet: the next one may be fine
            except (NatNetVersionError, DataError) as exc:
                failure = exc
            info = self.protocol.server_info
            if info is not None:
                self.transport.allow_data_port(info.data_port)
        if raising and failure is not None and self.protocol.state is not State.READY:
            raise failure
        return frames

    def close(self) -> None:
        """Say DISCONNECT (best effort) and close the sockets."""
        try:
            if self.protocol.state is not State.IDLE:
                self.transport.send(self.protocol.disconnect_request())
        except OSError:
            pass
        self.transport.close()

    def __enter__(self) -> NatNetReceiver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
