"""``skate-ros qtm-server`` serving a C3D trial (as a Vicon or QTM export) to the bridge's
qualisys source over TCP."""
from __future__ import annotations

import socket
import threading
import time
import numpy as np

from skate_ros.cli import qtm_server
from skate_ros.cli.main import build_parser, main
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.formats import read_session
from skate_ros.formats.c3d import write_c3d
from skate_ros.qualisys.client import QtmReceiver

BUDGET_S = 20.0   # give-up time, not a timing assertion


def test_a_c3d_trial_served_as_qtm_arrives_whole(tmp_path):
    trial = tmp_path / 'trial.c3d'
    write_c3d(simulate_session(RiderParams.from_config(duration_s=1.0)).session, trial)
    with socket.socket() as s:     # a free port for the server's fixed --port
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    args = build_parser().parse_args(['qtm-server', '--session', str(trial), '--rate', '600',
                                      '--port', str(port), '--linger', '0.5'])
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault('rc', qtm_server.run(args)))
    thread.start()
    session = read_session(str(trial))
    got, deadline = [], time.monotonic() + BUDGET_S
    rx = QtmReceiver('127.0.0.1', port)
    while time.monotonic() < deadline:
        try:
            rx.connect(2.0)
            break
        except Exception:  # noqa: BLE001 - the server thread is still starting
            time.sleep(0.05)
    try:
        while thread.is_alive() and time.monotonic() < deadline:
            got += rx.poll(0.05)
        got += rx.poll(0.1)
    finally:
        rx.close()
    thread.join(5.0)
    assert result['rc'] == 0
    numbers = [f.frame_number for f in got]
    assert numbers == list(session.frame_numbers)   # streaming waits for streamframes
    want = {int(n): m for n, m in zip(session.frame_numbers, session.markers)}
    for frame in got:
        # through float32 millimetres: 1e-6 m is far above the rounding (< 2e-5 mm at 1 m)
        np.testing.assert_allclose(frame.positions, want[frame.frame_number], atol=1e-6)


def test_missing_session_is_an_error(capsys):
    assert main(['qtm-server']) == 2
    assert 'give --session' in capsys.readouterr().err
