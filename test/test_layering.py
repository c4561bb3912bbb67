"""The science layers must never import rclpy (they serve live, replay, batch and tests alike)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'skate_ros'
PLAIN_LAYERS = ['core', 'formats', 'natnet', 'qualisys', 'archive', 'wearable', 'process.py']
ROS_MODULES = ('rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'nav_msgs',
               'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces')


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split('.')[0])
    return names


@pytest.mark.parametrize('layer', PLAIN_LAYERS)
def test_plain_layers_do_not_import_ros(layer):
    path = PACKAGE / layer
    files = sorted(path.rglob('*.py')) if path.is_dir() else [path]
    assert files, f'no modules found under {layer}/'
    offenders = {str(f.relative_to(PACKAGE)): sorted(_imports(f) & set(ROS_MODULES))
                 for f in files if _imports(f) & set(ROS_MODULES)}
    assert not offenders, f'ROS imports in plain layers: {offenders}'
