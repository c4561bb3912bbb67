"""UDP transport for NatNet: moves bytes, knows nothing of their layout.

A command socket talks to the server's command port (unicast; frames sent to this socket are
received too, which is how a unicast Motive stream arrives). Optionally a data socket joins
the multicast group on the data port. :meth:`UdpTransport.receive` waits at most its timeout.

Only the server may speak. :meth:`UdpTransport.receive` hands out each datagram with its
sender, in arrival order, and :meth:`UdpTransport.accept` judges it: on the command socket a
datagram is kept if it comes from the server's address and its command port, or from its data
port once :meth:`allow_data_port` named it (the receiver does, on SERVERINFO, before it judges
the next datagram); on the multicast socket, if it comes from the server's address. The rest
is counted in :attr:`UdpTransport.foreign`, so that a stray or forged SERVERINFO from another
port cannot change the stream's version, and injected frames never reach the decoder.
"""
from __future__ import annotations

import selectors
import socket
import time
from typing import NamedTuple

from skate_ros.core.errors import SkateError

MAX_DATAGRAM = 65535 + 8  # NatNet payloads are < 64 KiB (uint16 n_bytes) plus the header
ANY_INTERFACE = '0.0.0.0'


class TransportError(SkateError, OSError):
    """A socket could not be opened, bound, joined or written."""


class NatNetTimeoutError(SkateError, TimeoutError):
    """The server did not answer in time."""


class Datagram(NamedTuple):
    data: bytes
    sender: tuple[str, int]
    multicast: bool          # received on the multicast group's socket


class UdpTransport:
    """Sockets to one NatNet server.

    Args:
        server_host: server address (dotted quad or name, resolved once here).
        command_port: server command port (1510 on Motive).
        local_host: address to bind the client sockets to; '' binds all interfaces.
        multicast_address: group to join for frames, or None for unicast only.
        data_port: the group's port (1511 on Motive).
        multicast_interface: local interface address to join the group on; '' takes
            ``local_host``, and if that is '' too the kernel's choice (the route to the group).
        receive_buffer_bytes: SO_RCVBUF asked for (the kernel may cap it).

    Attributes:
        foreign: datagrams discarded because another sender sent them.
        last_foreign: (address, port) of the last one, or None.
    """

    def __init__(self, server_host: str, command_port: int, local_host: str = '',
                 multicast_address: str | None = None, data_port: int = 1511,
                 multicast_interface: str = '', receive_buffer_bytes: int = 1 << 22):
        self._selector = selectors.DefaultSelector()
        self._sockets: list[socket.socket] = []
        self.foreign = 0
        self.last_foreign: tuple[str, int] | None = None
        try:
            server_ip = socket.gethostbyname(server_host)
        except (OSError, UnicodeError) as exc:
            raise TransportError(f'cannot resolve NatNet server {server_host!r}: {exc}') from None
        self.server = (server_ip, int(command_port))
        self._allowed = {self.server}
        bind_host = local_host or ANY_INTERFACE
        try:
            self.command = self._open(receive_buffer_bytes)
            self.command.bind((bind_host, 0))
            self.data: socket.socket | None = None
            if multicast_address is not None:
                interface = multicast_interface or local_host or ANY_INTERFACE
                self.data = self._open(receive_buffer_bytes)
                self.data.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                # binding the group address (not INADDR_ANY) receives only the group's packets
                self.data.bind((multicast_address, int(data_port)))
                self.data.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                                     socket.inet_aton(multicast_address)
                                     + socket.inet_aton(interface))
        except OSError as exc:
            self.close()
            raise TransportError(f'cannot open NatNet client sockets (local {bind_host}, '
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

    def allow_data_port(self, port: int) -> None:
        """Also accept unicast datagrams from the server's data port (from SERVERINFO)."""
        if port:
            self._allowed.add((self.server[0], int(port)))

    def send(self, packet: bytes) -> None:
        """Send ``packet`` to the server's command port."""
        try:
            self.command.sendto(packet, self.server)
        except OSError as exc:
            raise TransportError(f'cannot send to {self.server[0]}:{self.server[1]}: '
                                 f'{exc}') from None

    def receive(self, timeout_s: float) -> list[Datagram]:
        """Wait up to ``timeout_s`` for a datagram, then return everything queued (maybe []),
        unjudged: pass each to :meth:`accept` in order."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        out: list[Datagram] = []
        while True:
            remaining = max(0.0, deadline - time.monotonic())
            ready = self._selector.select(remaining if not out else 0.0)
            if not ready:
                return out
            for key, _ in ready:
                out.extend(self._drain(key.fileobj))
            if out or remaining <= 0.0:
                return out

    def accept(self, datagram: Datagram) -> bool:
        """True if the server sent ``datagram``; else it is counted in :attr:`foreign`."""
        sender = datagram.sender[:2]
        if datagram.multicast:
            ok = sender[0] == self.server[0]   # the group's packets, sent by the server
        else:
            ok = sender in self._allowed
        if not ok:
            self.foreign += 1
            self.last_foreign = sender
        return ok

    def _drain(self, sock) -> list[Datagram]:
        out = []
        multicast = sock is self.data
        while True:
            try:
                data, sender = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except ConnectionRefusedError:
                # ICMP port unreachable from an earlier send: nothing to read, keep going
                return out
            out.append(Datagram(data, sender, multicast))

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
