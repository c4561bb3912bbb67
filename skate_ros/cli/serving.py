"""The foreground of the protocol simulators (``natnet-server``, ``qtm-server``): wait for the
server thread to finish its session, linger, stop it on Ctrl-C, and report."""
from __future__ import annotations

import sys
import time

POLL_S = 0.2   # how often the foreground checks the server thread (and answers Ctrl-C)


def serve_until_done(server, linger_s: float, name: str) -> int:
    """Run ``server`` (started, with ``done``, ``stop()``, ``stats`` and ``error``) until it
    has served its session and ``linger_s`` more, or until Ctrl-C; print its statistics.

    Raises:
        the server thread's own error, once it is stopped.
    """
    try:
        while not server.done.wait(POLL_S):
            pass
        end = time.monotonic() + linger_s
        while time.monotonic() < end:
            time.sleep(min(POLL_S, max(0.0, end - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    print(f'{name}: {server.stats}', file=sys.stderr)
    if server.error is not None:
        raise server.error
    return 0
