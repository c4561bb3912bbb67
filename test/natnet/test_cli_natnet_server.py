"""``skate-ros natnet-server``: argument handling and serving caller-given frames on loopback."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from skate_ros.cli import natnet_server
from skate_ros.cli.main import build_parser, main
from skate_ros.core.interfaces import MarkerFrame
from skate_ros.natnet.receiver import NatNetReceiver

LABELS = ('board', 'front', 'rear')


def test_serve_frames_given_by_the_caller():
    frames = [MarkerFrame(i, i / 100, LABELS, np.full((3, 3), 0.5 * i), 1.0) for i in range(30)]
    # fixed ephemeral port: bind once to learn a free one for the command socket
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    args = build_parser().parse_args(['natnet-server', '--rate', '400', '--command-port',
                                      str(port), '--data-port', '0', '--skip-frames', '3,4'])
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault(
        'rc', natnet_server.serve(frames, LABELS, args)))
    thread.start()
    got = []
    with NatNetReceiver('127.0.0.1', port) as rx:
        rx.connect(2.0)
        while thread.is_alive():
            got += rx.poll(0.02)
        got += rx.poll(0.02)
    thread.join(5.0)
    assert result['rc'] == 0
    assert [f.frame_number for f in got] == [i for i in range(30) if i not in (3, 4)]
    assert rx.stats.drops == 2


def test_missing_session_and_bad_flags_are_errors(capsys):
    assert main(['natnet-server']) == 2
    assert 'give --session' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        build_parser().parse_args(['natnet-server', '--skip-frames', 'a,b'])
    assert main(['natnet-server', '--session', '/nonexistent/x.csv']) == 2


def test_help_gives_every_option_its_default_and_units():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == 'command')
    server = sub.choices['natnet-server']
    for action in server._actions:
        if action.dest in ('help', 'session'):
            continue
        assert '(default' in action.help, action.dest
    helps = {a.dest: a.help for a in server._actions}
    assert 'Hz' in helps['rate'] and ', s ' in helps['linger'] + ' '
    assert '4.2' in helps['natnet_version'] and 'chance 0-1' in helps['drop_probability']
