"""The package builds and tests as a ROS package: colcon build and colcon test in a workspace."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COLCON = Path(sys.prefix) / 'bin' / 'colcon'


def _tracked_files() -> list[str]:
    out = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip('not a git checkout')
    return [f for f in out.stdout.splitlines() if not f.startswith(('bags/', 'test/data/'))]


@pytest.fixture(scope='module')
def workspace(tmp_path_factory):
    if not COLCON.exists():
        pytest.skip('colcon is not installed in this environment')
    ws = tmp_path_factory.mktemp('ws')
    src = ws / 'src' / 'skate_ros'
    for rel in _tracked_files():
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    env = {**os.environ, 'AMENT_PREFIX_PATH': sys.prefix}
    build = subprocess.run([str(COLCON), 'build'], cwd=ws, env=env, capture_output=True,
                           text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    return ws, env


def test_colcon_build_installs_nodes_config_and_the_ament_index(workspace):
    ws, _ = workspace
    install = ws / 'install' / 'skate_ros'
    for script in ('mocap_bridge', 'estimator', 'wobble_monitor', 'recorder', 'player',
                   'wearable_link', 'skate-ros'):
        assert (install / 'lib' / 'skate_ros' / script).is_file(), script
    assert (install / 'share' / 'skate_ros' / 'package.xml').is_file()
    assert (install / 'share' / 'skate_ros' / 'config' / 'topics.yaml').is_file()
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'skate_ros').is_file()


def test_installed_command_runs_from_the_workspace(workspace, tmp_path):
    ws, env = workspace
    # as `ros2 run skate_ros skate-ros wobble --json` would, with the source tree out of reach
    cmd = (f'COLCON_CURRENT_PREFIX={ws}/install . {ws}/install/setup.sh && cd {tmp_path} && '
           f'{ws}/install/skate_ros/lib/skate_ros/skate-ros wobble --json')
    out = subprocess.run(['bash', '-c', cmd], env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert abs(result['model1']['critical_speed_mps'] - 1.2841) < 1e-4


def test_colcon_test_runs_the_package_tests(workspace):
    ws, env = workspace
    run = subprocess.run([str(COLCON), 'test', '--pytest-args', 'test/test_layering.py',
                          'test/core/board/test_caster.py'], cwd=ws, env=env, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    result = subprocess.run([str(COLCON), 'test-result', '--all'], cwd=ws, env=env,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout
    assert '0 errors, 0 failures' in result.stdout and ' 0 tests' not in result.stdout
