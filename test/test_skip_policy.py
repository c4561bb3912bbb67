"""The CI rule of test/skip_policy.py, run on a throw-away test file in a real pytest."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent

CASES = '''
import pytest

def test_missing_module():
    pytest.importorskip('skate_ros_no_such_module')

def test_missing_tool():
    pytest.skip('colcon is not installed in this environment')

def test_environment_skip():
    pytest.skip('multicast not available on loopback here')
'''
MODULE_LEVEL = ("import pytest\npytest.importorskip('skate_ros_no_such_module')\n\n"
                "def test_x():\n    pass\n")


def _run(tmp_path: Path, ci: str | None) -> str:
    (tmp_path / 'test_cases.py').write_text(CASES)
    (tmp_path / 'test_module_level.py').write_text(MODULE_LEVEL)
    env = {k: v for k, v in os.environ.items() if k != 'CI'}
    if ci is not None:
        env['CI'] = ci
    env['PYTHONPATH'] = str(HERE)
    out = subprocess.run([sys.executable, '-m', 'pytest', '-p', 'skip_policy', '-p',
                          'no:cacheprovider', '-rA', '-q', '--continue-on-collection-errors',
                          '-c', os.devnull, str(tmp_path)],
                         capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    return out.stdout


def test_outside_ci_dependency_skips_stay_skips(tmp_path):
    out = _run(tmp_path, 'false')
    assert '4 skipped' in out and 'failed' not in out, out


def test_in_ci_a_missing_dependency_fails(tmp_path):
    out = _run(tmp_path, 'true')
    # the two dependency skips and the module-level importorskip fail; the environment skip
    # (not a dependency) stays a skip
    assert 'test_cases.py::test_missing_module - CI=true' in out, out
    assert 'test_cases.py::test_missing_tool - CI=true' in out, out
    assert 'SKIPPED' in out and 'multicast not available' in out, out
    assert '2 failed, 1 skipped, 1 error' in out, out
