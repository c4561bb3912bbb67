"""The link to a device that does not run ROS: serial (pyserial) or UDP, one frame per write,
no queue, reopened with backoff when the device goes away.

:class:`Forwarder` turns warnings into frames and keeps the heartbeat; :class:`Link` is the
state machine over a transport (``up``, or ``down`` with the next attempt due after a backoff
that doubles from ``reopen_min_s`` to ``reopen_max_s``). A frame that cannot be written now
is dropped and counted, never queued: an old level is worse than none.
"""
from __future__ import annotations

import fcntl
import collections
import math
import os
import socket
import struct
import time
from dataclasses import dataclass, field
from typing import Callable

from skate_ros.core.errors import SkateError
from . import frame as fr


class LinkError(SkateError):
    """The link cannot start (a port that does not exist, a refused baud, an unknown host)."""


class LinkDown(Exception):
    """The transport failed while running (unplugged, unreachable): reopen later."""


class SerialTransport:
    """A serial port (USB CDC as ESP32, Arduino and nRF52 boards present it), raw, at ``baud``.
    Frames go COBS-encoded with a 0x00 delimiter."""

    def __init__(self, port: str, baud: int):
        self.port, self.baud = port, baud
        self.name = f'serial {port} at {baud} baud'
        self._serial = None
        self._resync = False    # a packet went out in part: a delimiter first, next time

    def open(self) -> None:
        import serial
        try:
            s = serial.Serial(self.port, self.baud, timeout=0, write_timeout=0)
        except (serial.SerialException, ValueError, OSError) as exc:
            raise LinkDown(self._reason(exc)) from None
        self._serial, self._resync = s, True   # the device may hold a partial packet

    def _reason(self, exc: Exception) -> str:
        text = str(exc)
        if isinstance(exc, ValueError) or 'configure port' in text:   # termios refused it
            return f'{self.port} refused {self.baud} baud (or is not a serial port): {text}'
        return text

    def write(self, frame_bytes: bytes) -> bool:
        """True if written, False if the port's buffer is full (dropped); LinkDown if gone."""
        packet = fr.cobs_packet(frame_bytes)
        if self._resync:
            packet = b'\x00' + packet
        try:
            # os.write on pyserial's non-blocking descriptor: pyserial 3.5's own write with
            # write_timeout=0 retries EAGAIN in a loop, a busy wait on a full buffer
            n = os.write(self._serial.fileno(), packet)
        except BlockingIOError:
            return False
        except OSError as exc:   # EIO: the other side closed (unplugged)
            raise LinkDown(f'{self.port}: {exc.strerror or exc}') from None
        self._resync = n < len(packet)
        return n == len(packet)

    def close(self) -> None:
        if self._serial is not None:
            try:
                self._serial.close()
            except OSError:
                pass
            self._serial = None


def interface_address(interface: str) -> str:
    """An IPv4 address, or a network interface's name -> its IPv4 address ('' stays '')."""
    if not interface:
        return ''
    try:
        socket.inet_aton(interface)
        return interface
    except OSError:
        pass
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:   # SIOCGIFADDR (linux/sockios.h): the interface's IPv4 address
            req = struct.pack('256s', interface.encode()[:15])
            return socket.inet_ntoa(fcntl.ioctl(s.fileno(), 0x8915, req)[20:24])
        except OSError as exc:
            raise LinkError(f'interface {interface!r}: {exc.strerror or exc}') from None


class UdpTransport:
    """UDP to ``host:port`` (a WiFi wearable): one frame per datagram, unicast or broadcast,
    sent from ``interface`` (a name such as wlan0 or an address; '' = as routed)."""

    def __init__(self, host: str, port: int, broadcast: bool = False, interface: str = ''):
        self.host, self.port, self.broadcast = host, port, broadcast
        self.local = interface_address(interface)
        self.name = f"udp {host}:{port}{' broadcast' if broadcast else ''}" + \
            (f' from {interface}' if interface else '')
        try:
            infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise LinkError(f'wearable_link: UDP host {host!r}: {exc.strerror}') from None
        self.address = infos[0][4]
        self._sock: socket.socket | None = None

    def open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if self.broadcast:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
            if self.local:
                s.bind((self.local, 0))
            # connected: the kernel reports an unreachable host or a closed port on send
            s.connect(self.address)
            s.setblocking(False)
        except OSError as exc:
            s.close()
            raise LinkDown(f'{self.host}:{self.port}: {exc.strerror or exc}') from None
        self._sock = s

    def write(self, frame_bytes: bytes) -> bool:
        try:
            self._sock.send(frame_bytes)
        except BlockingIOError:
            return False
        except OSError as exc:   # ECONNREFUSED, EHOSTUNREACH, ENETUNREACH...
            raise LinkDown(f'{self.host}:{self.port}: {exc.strerror or exc}') from None
        return True

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


@dataclass
class LinkStats:
    frames_sent: int = 0
    frames_dropped: int = 0      # not written: link down or the port's buffer full
    buffer_full: int = 0
    reopens: int = 0             # successful opens after a failure
    attempts: int = 0            # reopen attempts, failed or not
    failures: int = 0            # times the link went down
    last_error: str = ''


@dataclass
class Link:
    """The state machine over a transport. ``clock``: monotonic seconds."""

    transport: SerialTransport | UdpTransport
    reopen_min_s: float
    reopen_max_s: float
    clock: Callable[[], float] = time.monotonic
    state: str = 'closed'
    stats: LinkStats = field(default_factory=LinkStats)
    _backoff_s: float = 0.0
    _next_try: float = 0.0

    def start(self) -> None:
        """The first open: a failure is a :class:`LinkError` naming the port."""
        try:
            self.transport.open()
        except LinkDown as exc:
            raise LinkError(f'wearable_link: {self.transport.name}: {exc}') from None
        self.state, self._backoff_s = 'up', self.reopen_min_s

    def _down(self, reason: str, now: float) -> None:
        self.transport.close()
        self.state = 'down'
        self.stats.failures += 1
        self.stats.last_error = reason
        self._backoff_s = self.reopen_min_s
        self._next_try = now + self._backoff_s

    def poll(self) -> None:
        """Try to reopen a link that is down, once its backoff has passed."""
        now = self.clock()
        if self.state != 'down' or now < self._next_try:
            return
        self.stats.attempts += 1
        try:
            self.transport.open()
        except LinkDown as exc:
            self.stats.last_error = str(exc)
            self._backoff_s = min(self.reopen_max_s, self._backoff_s * 2)
            self._next_try = now + self._backoff_s
            return
        self.state = 'up'
        self.stats.reopens += 1

    def send(self, frame_bytes: bytes) -> bool:
        self.poll()
        if self.state != 'up':
            self.stats.frames_dropped += 1
            return False
        try:
            written = self.transport.write(frame_bytes)
        except LinkDown as exc:
            self._down(str(exc), self.clock())
            self.stats.frames_dropped += 1
            return False
        if written:
            self.stats.frames_sent += 1
        else:
            self.stats.frames_dropped += 1
            self.stats.buffer_full += 1
        return written

    def retry_in_s(self) -> float:
        return max(0.0, self._next_try - self.clock()) if self.state == 'down' else 0.0

    def close(self) -> None:
        self.transport.close()
        self.state = 'closed'


@dataclass
class Forwarder:
    """Warnings in, frames out: one frame per warning, a repeat of the last one whenever
    ``1 / heartbeat_hz`` passes without a warning, and STALE (condition ``no warning``) once
    no warning has come for ``upstream_timeout_s``: the device never hears OK that the
    monitor did not say just now. Times: ``now`` monotonic, stamps and ``ros_now`` on the
    ROS clock (the age of the mocap frame behind the level)."""

    heartbeat_hz: float
    upstream_timeout_s: float
    seq: int = 0
    last_level: int | None = None
    _last: tuple[int, int, float | None, float] | None = None  # level, condition, ttw, stamp
    _last_warning: float | None = None    # monotonic
    _last_sent: float | None = None
    # (seq, stamp of the frame behind it) of the last warnings forwarded: what a frame the
    # device decoded stood for (benchmarks/wearable_latency.py)
    log: collections.deque = field(default_factory=lambda: collections.deque(maxlen=8192))

    def _frame(self, level: int, condition: int, ttw: float | None, age: float | None,
               now: float, repeat: bool = False) -> bytes:
        self.seq = (self.seq + 1) & 0xFFFF
        self._last_sent, self.last_level = now, level
        return fr.encode(fr.Frame(self.seq, level, condition, ttw, age, repeat))

    def warning(self, level: int, state: str, time_to_wobble_s: float | None, stamp_s: float,
                ros_now: float, now: float) -> bytes:
        condition = fr.condition_code(state)
        self._last, self._last_warning = (level, condition, time_to_wobble_s, stamp_s), now
        frame = self._frame(level, condition, time_to_wobble_s, _age(ros_now, stamp_s), now)
        self.log.append((self.seq, stamp_s))
        return frame

    def tick(self, ros_now: float, now: float) -> bytes | None:
        """The heartbeat's frame if one is due (None before the first warning: the device
        hears silence, which it reads as no protection)."""
        if self._last is None or now - self._last_sent < 1.0 / self.heartbeat_hz:
            return None
        level, condition, ttw, stamp = self._last
        age = _age(ros_now, stamp)
        if now - self._last_warning > self.upstream_timeout_s:
            return self._frame(fr.STALE, fr.NO_WARNING, None, age, now, repeat=True)
        return self._frame(level, condition, ttw, age, now, repeat=True)


def _age(ros_now: float, stamp_s: float) -> float | None:
    age = ros_now - stamp_s
    return age if math.isfinite(age) and age >= 0 else None


def parse_target(text: str) -> dict:
    """``serial:PORT`` or ``udp:HOST:PORT`` (the demo's ``--wearable``) -> link parameters."""
    kind, _, rest = text.partition(':')
    if kind == 'serial' and rest:
        return {'transport': 'serial', 'serial.port': rest}
    if kind == 'udp':
        host, _, port = rest.rpartition(':')
        if host and port.isdigit() and 0 < int(port) < 65536:
            return {'transport': 'udp', 'udp.host': host, 'udp.port': int(port)}
    raise LinkError(f'--wearable {text!r}: expected serial:PORT or udp:HOST:PORT')

