"""The package's layers: the science never imports rclpy (it serves live, replay, batch and tests
alike), nothing outside the commands (skate_ros/cli) imports them, no import cycle, and no module
over 600 lines."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'skate_ros'
PLAIN_LAYERS = ['core', 'formats', 'natnet', 'qualisys', 'archive', 'view', 'wearable',
                'process.py']
ROS_MODULES = ('rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'nav_msgs',
               'diagnostic_msgs', 'rosgraph_msgs', 'builtin_interfaces', 'visualization_msgs')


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


# ------------------------------------------------------------------ the package's import graph
# Every import of every module, also those inside functions and under TYPE_CHECKING: a cycle or
# an upward import in the design is one whether or not Python meets it at run time.
MODULES = {('.'.join(p.relative_to(PACKAGE.parent).with_suffix('').parts[:-1])
            if p.name == '__init__.py' else
            '.'.join(p.relative_to(PACKAGE.parent).with_suffix('').parts)): p
           for p in sorted(PACKAGE.rglob('*.py'))}
MAX_LINES = 600                     # modules stay small, one subject each
CLI = 'skate_ros.cli'


def _module_imports(name: str) -> set[str]:
    """The skate_ros modules ``name`` imports: ``from pkg import sub`` names the submodule
    ``pkg.sub`` where there is one, else ``pkg``; relative imports resolved."""
    path = MODULES[name]
    package = name if path.name == '__init__.py' else name.rpartition('.')[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')[:len(package.split('.')) - node.level + 1]
                source = '.'.join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            for alias in node.names:
                sub = f'{source}.{alias.name}'
                out.add(sub if sub in MODULES else source)
    return {m for m in out if m in MODULES and m != name}


GRAPH = {name: _module_imports(name) for name in MODULES}


def _cycles() -> list[set[str]]:
    """The strongly connected components of more than one module (scipy's csgraph)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    names = sorted(GRAPH)
    index = {n: i for i, n in enumerate(names)}
    rows = [index[a] for a in names for _ in GRAPH[a]]
    cols = [index[b] for a in names for b in sorted(GRAPH[a])]
    adjacency = csr_matrix(([1] * len(rows), (rows, cols)), shape=(len(names), len(names)))
    _, labels = connected_components(adjacency, directed=True, connection='strong')
    groups: dict[int, set[str]] = {}
    for name, label in zip(names, labels):
        groups.setdefault(int(label), set()).add(name)
    return [g for g in groups.values() if len(g) > 1]


CYCLES = _cycles()


def test_the_import_graph_sees_relative_function_level_and_submodule_imports():
    # cli/warn_eval.py: `from ..formats import read_session` inside a function
    assert 'skate_ros.formats' in GRAPH['skate_ros.cli.warn_eval']
    # natnet/client.py: `from . import decoder, encoder` names the submodules
    assert {'skate_ros.natnet.decoder', 'skate_ros.natnet.encoder'} <= \
        GRAPH['skate_ros.natnet.client']
    assert 'skate_ros.core.errors' in GRAPH['skate_ros.core.wobble.evaluate']


@pytest.mark.parametrize('name', sorted(
    n for n in MODULES if n != CLI and not n.startswith(CLI + '.')))
def test_no_module_outside_the_commands_imports_them(name):
    """The commands (skate_ros/cli) sit on top: the library never climbs up to them."""
    up = sorted(m for m in GRAPH[name] if m == CLI or m.startswith(CLI + '.'))
    assert not up, f'{MODULES[name].relative_to(PACKAGE)} imports {up}'


@pytest.mark.parametrize('name', sorted(MODULES))
def test_no_module_is_in_an_import_cycle(name):
    cycle = next((sorted(c) for c in CYCLES if name in c), None)
    assert cycle is None, f'import cycle: {cycle}'


@pytest.mark.parametrize('name', sorted(MODULES))
def test_no_module_is_over_600_lines(name):
    lines = len(MODULES[name].read_text().splitlines())
    assert lines <= MAX_LINES, f'{MODULES[name].relative_to(PACKAGE)}: {lines} lines'
