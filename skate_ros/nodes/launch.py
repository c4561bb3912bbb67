"""Starting nodes as separate processes (what `ros2 launch` would do; it is not on PyPI).

Each node is its console script's module run with ``--ros-args``; the processes share the
environment (ROS_DOMAIN_ID, discovery range) and are stopped with SIGINT, then killed if they
do not exit in time.
"""
from __future__ import annotations

import signal
import subprocess
import sys
from typing import Any

NODE_MODULES = {
    'mocap_bridge': 'skate_ros.nodes.mocap_bridge', 'estimator': 'skate_ros.nodes.estimator',
    'wobble_monitor': 'skate_ros.nodes.wobble_monitor', 'recorder': 'skate_ros.nodes.recorder',
    'player': 'skate_ros.nodes.player', 'wearable_link': 'skate_ros.nodes.wearable_link',
}


def ros_value(value: Any) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):  # quoted: YAML would read y, n, on, off... as booleans
        return "'" + value.replace("'", "''") + "'"
    return repr(value)


def start_node(name: str, params: dict[str, Any] | None = None,
               log_path: str | None = None) -> subprocess.Popen:
    """Start node ``name`` in its own Python process with parameter overrides."""
    cmd = [sys.executable, '-m', NODE_MODULES[name], '--ros-args']
    for key, value in (params or {}).items():
        cmd += ['-p', f'{key}:={ros_value(value)}']
    out = open(log_path, 'w') if log_path else subprocess.DEVNULL
    return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT)


def stop_nodes(procs: list[subprocess.Popen], timeout_s: float = 5.0) -> list[int]:
    """SIGINT every process (clean shutdown: bags closed), then kill stragglers."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    codes = []
    for p in procs:
        try:
            codes.append(p.wait(timeout=timeout_s))
        except subprocess.TimeoutExpired:
            p.kill()
            codes.append(p.wait())
    return codes
