"""Test set-up shared by every test: one ROS domain per test process, localhost discovery, and
the CI rule that a missing dependency fails rather than skips (test/skip_policy.py)."""
from __future__ import annotations

import os

pytest_plugins = ['skip_policy']

# One DDS domain per pytest process so parallel runs (and CI next to a session) never cross-talk:
# the run's own (from the environment, else from this process's pid), and under pytest-xdist
# one more per worker, since the workers inherit the controller's environment.
_base = int(os.environ.get('ROS_DOMAIN_ID') or 1 + os.getpid() % 90)
_worker = os.environ.get('PYTEST_XDIST_WORKER', '')       # 'gw0', 'gw1'... under xdist
_offset = 1 + int(_worker[2:]) if _worker.startswith('gw') else 0
os.environ['ROS_DOMAIN_ID'] = str((_base + _offset) % 102)  # 0-101: Linux's default port range
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')
