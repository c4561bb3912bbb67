"""UDP transport for NatNet: moves bytes, knows nothing of their layout.

A command socket talks to the server's command port (unicast; frames sent to this socket are
received too, which is how a unicast Motive stream arrives). Optionally a data socket joins
the multicast group on the data port. :meth:`UdpTransport.receive` waits at most its timeout.
"""
from __future__ import annotations

import selectors
import socket
import time

from skate_ros.core.errors import SkateError

MAX_DATAGRAM = 65535 + 8  # NatNet payloads are < 64 KiB (uint16 n_bytes) plus the header


class TransportError(SkateError, OSError):
    """A socket could not be opened, bound, joined or written."""


class NatNetTimeoutError(SkateError, TimeoutError):
    """The server did not answer in time."""


class UdpTransport:
    """Sockets to one NatNet server.

    Args:
        server_host: server address (dotted quad or name).
        command_port: server command port (1510 on Motive).
        local_host: address to bind the client sockets to.
        multicast_address: group to join for frames, or None for unicast only.
        data_port: the group's port (1511 on Motive).
        multicast_interface: local interface address to join the group on.
        receive_buffer_bytes: SO_RCVBUF asked for (the kernel may cap it).
    """

    def __init__(self, server_host: str, command_port: int, local_host: str = '127.0.0.1',
                 multicast_address: str | None = None, data_port: int = 1511,
                 multicast_interface: str = '127.0.0.1', receive_buffer_bytes: int = 1 << 22):
        self.server = (server_host, int(command_port))
        self._selector = selectors.DefaultSelector()
        self._sockets: list[socket.socket] = []
        try:
            self.command = self._open(receive_buffer_bytes)
            self.command.bind((local_host, 0))
            self.data: socket.socket | None = None
            if multicast_address is not None:
                self.data = self._open(receive_buffer_bytes)
                self.data.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                # binding the group address (not INADDR_ANY) receives only the group's packets
                self.data.bind((multicast_address, int(data_port)))
                self.data.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                                     socket.inet_aton(multicast_address)
                                     + socket.inet_aton(multicast_interface))
        except OSError as exc:
            self.close()
            raise TransportError(f'cannot open NatNet client sockets (local {local_host}, '
                                 f'multicast {multicast_address}:{data_port}): {exc}') from None
        for sock in self._sockets:
            self._selector.register(sock, selectors.EVENT_READ)

    def _open(self, rcvbuf: int) -> socket.socket:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        self._sockets.append(sock)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        sock.setblocking(False)
        return sock

    @property
    def local_address(self) -> tuple[str, int]:
        return self.command.getsockname()

    def send(self, packet: bytes) -> None:
        """Send ``packet`` to the server's command port."""
        try:
            self.command.sendto(packet, self.server)
        except OSError as exc:
            raise TransportError(f'cannot send to {self.server[0]}:{self.server[1]}: '
                                 f'{exc}') from None

    def receive(self, timeout_s: float) -> list[bytes]:
        """Wait up to ``timeout_s`` for a datagram, then return everything queued (maybe [])."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        out: list[bytes] = []
        while True:
            remaining = max(0.0, deadline - time.monotonic())
            ready = self._selector.select(remaining if not out else 0.0)
            if not ready:
                return out
            for key, _ in ready:
                out.extend(self._drain(key.fileobj))
            if out or remaining <= 0.0:
                return out

    @staticmethod
    def _drain(sock) -> list[bytes]:
        out = []
        while True:
            try:
                data = sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                # ICMP port unreachable from an earlier send: nothing to read, keep going
                return out
            out.append(data)

    def close(self) -> None:
        """Close every socket (idempotent)."""
        try:
            self._selector.close()
        except (OSError, ValueError):
            pass
        for sock in self._sockets:
            sock.close()
        self._sockets = []

    def __enter__(self) -> UdpTransport:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
