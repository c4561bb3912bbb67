"""`pip install .` into a fresh virtual environment gives a working `skate-ros`.

The fresh environment gets only what setup.py's install_requires names (at the pinned
versions of requirements.txt, so pip's cache serves them), never the ROS wheels: the offline
subcommands must run without ROS. `skate-ros wobble --json` then runs from a directory outside
the source tree, so it uses the installed package and its installed config (share/skate_ros).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


# a venv and about ten wheels from pip's cache (not byte-compiled: sympy alone is large);
# with MuJoCo and byte-compiling it took 71 s of CPU (8 min of wall time, machine loaded)
@pytest.mark.timeout(1200)
def test_pip_install_then_skate_ros_wobble(tmp_path):
    venv = tmp_path / 'venv'
    subprocess.run([sys.executable, '-m', 'venv', str(venv)], check=True, timeout=120)
    pip = [str(venv / 'bin' / 'python'), '-m', 'pip', 'install', '--disable-pip-version-check',
           '-q', '--no-compile', '-c', str(ROOT / 'requirements.txt')]
    # a copy, so the build's egg-info and build/ never land in the working tree
    src = tmp_path / 'src'
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard'], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.splitlines()
    for rel in files:
        if (ROOT / rel).is_file() and not rel.startswith(('test/', 'bags/', 'docs/')):
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            (src / rel).write_bytes((ROOT / rel).read_bytes())
    install = subprocess.run(pip + [str(src)], capture_output=True, text=True, timeout=1100)
    assert install.returncode == 0, install.stdout[-3000:] + install.stderr[-3000:]
    run = subprocess.run([str(venv / 'bin' / 'skate-ros'), 'wobble', '--json'],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    doc = json.loads(run.stdout)
    # Rosatello's Table 1 rider: Model 1's critical speed (docs/MODEL.md), no Model 2 wobble
    assert doc['model1']['critical_speed_mps'] == pytest.approx(1.2841, abs=5e-5)  # 4 decimals
    assert doc['model2']['critical_speed_mps'] is None
    freeze = subprocess.run([str(venv / 'bin' / 'python'), '-m', 'pip', 'freeze'],
                            capture_output=True, text=True, check=True).stdout.lower()
    assert 'rclpy' not in freeze          # nothing pulled in the ROS wheels
