"""The pinned requirements: every pin is used, the runtime set is setup.py's install_requires
and package.xml declares the runtime dependencies."""
from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# distribution -> how the tree uses it: a module it imports, or a tool it runs
USE = {'numpy': 'numpy', 'scipy': 'scipy', 'numba': 'numba', 'filterpy': 'filterpy', 'sympy': 'sympy',
       'mcap': 'mcap', 'rosbags': 'rosbags', 'ezc3d': 'ezc3d', 'pyyaml': 'yaml',
       'matplotlib': 'matplotlib', 'mujoco': 'mujoco', 'pytest': 'pytest',
       'pytest-timeout': 'timeout =', 'pytest-xdist': '--dist loadscope',
       'execnet': '--dist loadscope',   # xdist's transport, pinned with it
       'natnet': 'natnet', 'mcap-ros2-support': 'mcap_ros2',
       'colcon-core': 'colcon', 'colcon-ros': 'colcon', 'qtm-rt': 'qtm_rt',
       'distributed': 'distributed', 'pyarrow': 'pyarrow', 'hypothesis': 'hypothesis',
       'pyserial': 'serial', 'cobs': 'cobs'}
# package.xml keys of the runtime distributions (rosdep system keys, or pip keys)
ROSDEP = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'numba': 'python3-numba', 'sympy': 'python3-sympy',
          'pyyaml': 'python3-yaml', 'matplotlib': 'python3-matplotlib',
          'filterpy': 'python3-filterpy-pip', 'mcap': 'python3-mcap-pip',
          'rosbags': 'python3-rosbags-pip', 'ezc3d': 'python3-ezc3d-pip',
          'mujoco': 'python3-mujoco-pip', 'qtm-rt': 'python3-qtm-rt-pip',
          'distributed': 'python3-distributed-pip',
          'pyarrow': 'python3-pyarrow-pip',
          'pyserial': 'python3-serial', 'cobs': 'python3-cobs-pip'}


def pins(name: str) -> dict[str, str]:
    out = {}
    for line in (ROOT / name).read_text().splitlines():
        line = line.split('#')[0].strip()
        if line:
            dist, version = line.split('==')
            out[dist.lower()] = version
    return out


def _tree_text() -> str:
    parts = []
    for pattern in ('skate_ros/**/*.py', 'test/**/*.py', 'benchmarks/*.py', 'pytest.ini',
                    'skate'):
        parts += [p.read_text() for p in ROOT.glob(pattern) if p.name != 'test_requirements.py']
    return '\n'.join(parts)


def test_every_pin_is_used():
    text = _tree_text()
    for dist in {**pins('requirements.txt'), **pins('requirements-test.txt')}:
        assert dist in USE, f'{dist}: say in USE how the tree uses it'
        use = USE[dist]
        found = (use in text if not use.isidentifier()
                 else re.search(rf'^\s*(import|from) {use}\b|importorskip\(.{use}', text, re.M)
                 or (use == 'colcon' and "'colcon'" in text))
        assert found, f'{dist} is pinned but never used'


def test_runtime_pins_are_install_requires():
    tree = ast.parse((ROOT / 'setup.py').read_text())
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and getattr(n.func, 'id', '') == 'setup')
    kw = {k.arg: ast.literal_eval(k.value) for k in call.keywords
          if k.arg in ('install_requires', 'extras_require')}
    # optional features (extras such as 'mujoco') are runtime too; 'test' is the test pins
    runtime = kw['install_requires'] + [d for name, deps in kw['extras_require'].items()
                                        if name not in ('test', 'view') for d in deps]
    assert {d.lower() for d in runtime} == set(pins('requirements.txt'))
    assert set(kw['extras_require']['test']) == set(pins('requirements-test.txt'))
    # the viewer's extra is pinned apart (a large wheel the demo does not need)
    assert set(kw['extras_require']['view']) <= set(pins('requirements-view.txt'))
    assert not set(pins('requirements-view.txt')) & set(pins('requirements.txt'))


def test_package_xml_declares_the_runtime():
    root = ET.parse(ROOT / 'package.xml').getroot()
    deps = {e.text for e in root.iter('exec_depend')}
    undeclared = {d for d in pins('requirements.txt') if ROSDEP.get(d) not in deps}
    assert not undeclared, f'package.xml lacks (add the key to ROSDEP here too): {undeclared}'
    # the ROS packages the nodes import
    ros = {'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'geometry_msgs',
           'sensor_msgs', 'nav_msgs', 'diagnostic_msgs', 'rosgraph_msgs', 'visualization_msgs'}
    assert ros <= deps
    imported = set(re.findall(r'^from (\w+)\.msg import', _tree_text(), re.M))
    assert imported <= ros, imported - ros


def test_both_distributions_pin_the_same_ros_packages():
    kilted = {d.removeprefix('ros-') for d in pins('requirements-kilted.txt')}
    jazzy = {d.removeprefix('ros-jazzy-') for d in pins('requirements-jazzy.txt')}
    assert kilted == jazzy
    assert pins('requirements-jazzy.txt')['ros-jazzy-rclpy'] == '7.1.6'
