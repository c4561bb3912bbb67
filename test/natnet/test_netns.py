"""NatNet across a real, non-loopback link: a network namespace and a veth pair made here.

The simulator runs inside the namespace at 10.117.N.1; the client (the bridge's NatNet source,
built the way the bridge builds it) runs outside at 10.117.N.2, with the default
``local_host`` (every interface), then with ``local_host`` naming its address, then over
multicast joined on that interface. Skipped only where namespaces cannot be made (not root, no
``ip``), and never in CI (CI=true): there such a machine fails the test instead.
"""
from __future__ import annotations

import json
import os
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from skate_ros.natnet.receiver import NatNetReceiver
from skate_ros.nodes.sources import make_source

LABELS = ('board', 'front', 'rear')
REPO = Path(__file__).resolve().parents[2]
BUDGET_S = 15.0   # give-up time, not a timing assertion
N_FRAMES = 120

SERVER = '''
import json, sys, time
import numpy as np
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.natnet.server import NatNetServer
host, multicast, group_port = sys.argv[1], sys.argv[2] == "1", int(sys.argv[3])
frames = [MarkerFrame(1 + i, i / 240.0, {labels!r}, np.array([[0.01 * i, 0.0, 0.02],
          [0.3, 0.1, 0.02], [-0.3, -0.1, 0.02]]), float(i)) for i in range({n})]
server = NatNetServer(frames, rate_hz=240.0, host=host, command_port=0,
                      data_port=group_port if multicast else 0, multicast=multicast,
                      multicast_interface=host, start_trigger="modeldef").start()
print(json.dumps(server.ports), flush=True)
server.done.wait(30.0)
time.sleep(0.5)
server.stop()
print(json.dumps({{"sent": server.stats.sent, "error": str(server.error or "")}}), flush=True)
'''.format(labels=LABELS, n=N_FRAMES)


def _ip(*args: str) -> None:
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


@pytest.fixture
def namespace():
    """(namespace name, server address, client address); torn down afterwards."""
    tag = os.getpid() % 100000
    name, outside, inside = f'skate{tag}', f'sk{tag}a', f'sk{tag}b'
    subnet = f'10.117.{tag % 250}'
    try:
        _ip('netns', 'add', name)
    except (OSError, subprocess.CalledProcessError) as exc:
        why = getattr(exc, 'stderr', '') or exc
        message = f'network namespaces cannot be made here ({why!s:.200})'
        if os.environ.get('CI') == 'true':
            pytest.fail(f'{message}: CI must run this test')
        pytest.skip(message)
    try:
        _ip('link', 'add', outside, 'type', 'veth', 'peer', 'name', inside)
        _ip('link', 'set', inside, 'netns', name)
        _ip('addr', 'add', f'{subnet}.2/24', 'dev', outside)
        _ip('link', 'set', outside, 'up')
        _ip('-n', name, 'addr', 'add', f'{subnet}.1/24', 'dev', inside)
        _ip('-n', name, 'link', 'set', inside, 'up')
        _ip('-n', name, 'link', 'set', 'lo', 'up')
        # multicast leaves by the veth inside the namespace (it has no default route)
        _ip('-n', name, 'route', 'add', '224.0.0.0/4', 'dev', inside)
        yield name, f'{subnet}.1', f'{subnet}.2'
    finally:
        subprocess.run(['ip', 'link', 'del', outside], capture_output=True)
        subprocess.run(['ip', 'netns', 'del', name], capture_output=True)


def _start_server(ns: str, host: str, multicast: bool = False, group_port: int = 0):
    proc = subprocess.Popen(['ip', 'netns', 'exec', ns, sys.executable, '-c', SERVER, host,
                             '1' if multicast else '0', str(group_port)], cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], BUDGET_S)
    line = proc.stdout.readline() if ready else ''
    if not line:
        proc.kill()
        raise AssertionError(f'server did not start: {proc.stderr.read()[-2000:]}')
    return proc, json.loads(line)


def _finish(proc) -> dict:
    out, err = proc.communicate(timeout=BUDGET_S)
    assert proc.returncode == 0, err[-2000:]
    return json.loads(out.strip().splitlines()[-1])


def _collect(poll, until) -> list:
    got, deadline = [], time.monotonic() + BUDGET_S
    while len(got) < N_FRAMES and time.monotonic() < deadline and not until():
        got += poll(0.02)
    return got + poll(0.1)


@pytest.mark.parametrize('local_host', ['', 'client'])
def test_unicast_to_a_server_on_another_address(namespace, local_host):
    ns, server_ip, client_ip = namespace
    proc, (command_port, _) = _start_server(ns, server_ip)
    natnet = {'server_host': server_ip, 'command_port': command_port, 'up_axis': 'y',
              'length_unit': 'm', 'multicast': False, 'natnet_major': 4, 'natnet_minor': 2,
              'local_host': client_ip if local_host else '', 'multicast_interface': ''}
    source = make_source({'source': 'natnet', 'natnet': natnet}, LABELS)   # as the bridge does
    try:
        got = _collect(source.poll, lambda: proc.poll() is not None)
        stats = source.stats()
    finally:
        source.close()
    summary = _finish(proc)
    assert summary['error'] == '' and summary['sent'] == N_FRAMES
    assert [f.frame_number for f in got] == list(range(1, N_FRAMES + 1))
    assert stats['connected'] and stats['server_version'] == '4.2' and stats['foreign'] == 0
    assert source.receiver.transport.server == (server_ip, command_port)


def test_multicast_joined_on_the_given_interface(namespace):
    ns, server_ip, client_ip = namespace
    group_port = 20000 + os.getpid() % 20000
    proc, (command_port, data_port) = _start_server(ns, server_ip, True, group_port)
    assert data_port == group_port
    with NatNetReceiver(server_ip, command_port, labels=LABELS, multicast=True,
                        data_port=group_port, local_host=client_ip) as rx:   # joins on it
        rx.connect(5.0)
        got = _collect(rx.poll, lambda: proc.poll() is not None)
        stats = rx.stats
    _finish(proc)
    assert [f.frame_number for f in got] == list(range(1, N_FRAMES + 1))
    assert stats.foreign == 0 and stats.malformed == 0
