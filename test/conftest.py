"""Test set-up shared by every test: one ROS domain per test process, localhost discovery, and
the CI rule that a missing dependency fails rather than skips (test/skip_policy.py)."""
from __future__ import annotations

import os

pytest_plugins = ['skip_policy']

# One DDS domain per pytest process so parallel runs (and CI next to a session) never cross-talk.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('MPLBACKEND', 'Agg')
