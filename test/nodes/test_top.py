"""skate-ros top, run as its own process against a real graph over DDS."""
from __future__ import annotations

import os
import re
import subprocess
import sys

from rclpy.parameter import Parameter

from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.runner import SpinningGraph

from ros_helpers import rider_config, wait_for


def test_top_shows_topics_rates_and_diagnostics(ros, tmp_path):
    cfg = rider_config(tmp_path, duration_s=2.0)
    with SpinningGraph(ros) as graph:
        bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('start_delay_s', value=0.0),
            Parameter('loop', value=True)]))  # streams until the test ends
        assert wait_for(lambda: bridge.published > 0, 10.0)
        # refreshing every 2 s for 10 s (discovery on a loaded machine takes seconds): the
        # last view is checked
        proc = subprocess.run([sys.executable, '-m', 'skate_ros.cli.main', 'top',
                               '--duration', '10', '--period', '2', '--window', '3'],
                              capture_output=True, text=True, timeout=90, env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    views = proc.stdout.split('skate-ros top  (')
    assert len(views) >= 4, proc.stdout   # one view every 2 s
    out = views[-1]
    row = re.search(r'^/mocap/markers\s+sensor_msgs/msg/PointCloud2\s+([\d.]+)\s+([\d.]+)\s+(\d+)',
                    out, re.M)
    assert row, out
    rate, age, count = float(row[1]), float(row[2]), int(row[3])
    # The rider streams 120 Hz; a loaded 2-core machine delays, not halves, delivery.
    assert 60.0 < rate < 180.0 and count > 100, out
    assert age < 1.0, out   # last frame well within the listening time
    assert re.search(r'^\s+(OK|WARN)\s+skate_ros: mocap_bridge\s+\S', out, re.M), out
    assert 'rider warning: none received' in out   # no monitor in this graph


def test_top_once_prints_one_view_and_exits():
    proc = subprocess.run([sys.executable, '-m', 'skate_ros.cli.main', 'top', '--once',
                           '--duration', '0.5'], capture_output=True, text=True, timeout=60,
                          env=dict(os.environ))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count('skate-ros top  (') == 1
    assert re.search(r'^TOPIC\s+TYPE\s+RATE_HZ\s+AGE_S\s+COUNT$', proc.stdout, re.M)
