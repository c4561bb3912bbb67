"""The link's rules without ROS: the heartbeat, STALE when warnings stop, the reopen backoff
over a real serial path that comes and goes, and the demo's target syntax."""
from __future__ import annotations

import os

import pytest

from skate_ros.wearable import frame as fr
from skate_ros.wearable.link import (Forwarder, Link, LinkError, SerialTransport, UdpTransport,
                                     parse_target)


def test_heartbeat_repeats_the_last_warning_then_says_stale():
    f = Forwarder(heartbeat_hz=20.0, upstream_timeout_s=0.25)
    assert f.tick(ros_now=10.0, now=0.0) is None          # nothing said yet: silence
    first = fr.decode(f.warning(1, 'near wobble speed', 0.8, stamp_s=9.99, ros_now=10.0,
                                now=0.0))
    assert (first.level, first.condition, first.repeat) == (1, 2, False)
    assert f.tick(10.02, 0.02) is None                     # within one heartbeat
    repeat = fr.decode(f.tick(10.06, 0.06))
    assert (repeat.level, repeat.repeat, repeat.seq) == (1, True, first.seq + 1)
    assert repeat.age_s == pytest.approx(0.07, abs=1e-3)   # 1 ms coding
    stale = fr.decode(f.tick(10.31, 0.31))                 # no warning for 0.31 s > 0.25 s
    assert (stale.level, stale.condition, stale.time_to_wobble_s) == (3, fr.NO_WARNING, None)
    assert [s for s, _ in f.log] == [first.seq]            # only warnings are logged


def test_a_serial_path_that_comes_back_is_reopened_with_doubling_backoff(tmp_path):
    clock = {'t': 0.0}
    path = tmp_path / 'ttyWEAR'
    master, slave = os.openpty()
    try:
        path.symlink_to(os.ttyname(slave))
        link = Link(SerialTransport(str(path), 115200), 0.1, 0.4, clock=lambda: clock['t'])
        link.start()
        assert link.send(fr.encode(fr.Frame(1, 0, 0, None, None)))
        os.close(master)
        master = None
        assert not link.send(fr.encode(fr.Frame(2, 0, 0, None, None)))   # EIO: unplugged
        assert link.state == 'down' and link.stats.failures == 1
        path.unlink()
        os.close(slave)
        slave = None
        tries = []
        for step in range(1, 25):       # 50 ms steps over 1.2 s
            clock['t'] = step * 0.05
            before = link.stats.attempts
            link.poll()
            if link.stats.attempts != before:
                tries.append(round(clock['t'], 2))
        # down at 0: after 0.1 s, then 0.2, then 0.4 (the maximum) and 0.4 again
        assert tries == [0.1, 0.3, 0.7, 1.1] and link.state == 'down'
        assert link.stats.frames_dropped == 1 and link.stats.reopens == 0
        master, slave = os.openpty()
        path.symlink_to(os.ttyname(slave))
        clock['t'] = 2.0
        assert link.send(fr.encode(fr.Frame(3, 0, 0, None, None)))
        assert link.state == 'up' and link.stats.reopens == 1
        # the first bytes after a reopen are a delimiter: a partial packet left on the
        # device's side is thrown away whole
        assert os.read(master, 64)[:1] == b'\x00'
    finally:
        for fd in (master, slave):
            if fd is not None:
                os.close(fd)


def test_a_missing_port_at_start_is_an_error_naming_it(tmp_path):
    with pytest.raises(LinkError, match=str(tmp_path / 'nope')):
        Link(SerialTransport(str(tmp_path / 'nope'), 115200), 0.1, 1.0).start()


def test_udp_host_and_interface_errors_are_clear():
    with pytest.raises(LinkError, match="UDP host 'no.such.host.invalid'"):
        UdpTransport('no.such.host.invalid', 5790)
    with pytest.raises(LinkError, match="interface 'nosuchif0'"):
        UdpTransport('127.0.0.1', 5790, interface='nosuchif0')
    assert UdpTransport('127.0.0.1', 5790, interface='lo').local == '127.0.0.1'


def test_demo_targets():
    assert parse_target('serial:/dev/ttyACM0') == {'transport': 'serial',
                                                   'serial.port': '/dev/ttyACM0'}
    assert parse_target('udp:192.168.4.1:5790') == {'transport': 'udp',
                                                    'udp.host': '192.168.4.1', 'udp.port': 5790}
    for bad in ('udp:host', 'udp:host:0', 'serial:', 'tcp:x:1'):
        with pytest.raises(LinkError):
            parse_target(bad)
