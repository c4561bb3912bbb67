"""`skate-ros view BAG --save FILE.rrd` as a user runs it, read back through Rerun's own
dataframe API: every pane's entities are there, the speed is the bag's odometry, every warning
level change is there at its stamp; and the bad inputs a user meets."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from skate_ros.formats import BagReader, cdr
from skate_ros.nodes.node_params import graph_topics

rr = pytest.importorskip('rerun')   # the extra 'view' (./skate test installs it)
pytest.importorskip('datafusion')   # Rerun's dataframe API runs on it

from rerun.chunk import RrdReader  # noqa: E402

from skate_ros.core.board.drawing import LEVEL_NAMES  # noqa: E402
from skate_ros.view import layout  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
GRAPH_BAG = ROOT / 'bags' / 'graph_trial5'
SESSION_BAG = ROOT / 'bags' / 'session_trial5'      # the mocap topics only
TOPICS = graph_topics()


def view(*args: str, env: dict | None = None, timeout: float = 600.0):
    """The command as a user types it (no display: the tests' machines have none)."""
    base = {k: v for k, v in os.environ.items() if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
    return subprocess.run([sys.executable, '-m', 'skate_ros.cli.main', 'view', *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env={**base, **(env or {})})


def read(rrd: Path, entity: str, index: str = 'stamp'):
    """The rows of ``entity`` on ``index`` (a pyarrow table), through Rerun's dataframe API."""
    store = RrdReader(rrd).stream().collect()
    return store.reader(index=index, contents=f'/{entity}').to_arrow_table()


def stamps_of(table) -> list[int]:
    import pyarrow as pa
    return table.column('stamp').cast(pa.int64()).to_pylist()


@pytest.fixture(scope='module')
def graph_rrd(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp('view') / 'out.rrd'
    done = view(str(GRAPH_BAG), '--save', str(out))
    assert done.returncode == 0, done.stderr
    assert out.is_file() and f'recording written to {out}' in done.stdout
    return out


def _bag(topic: str):
    return [cdr.deserialize(m.msg_type, m.data) for m in BagReader(GRAPH_BAG).messages([topic])]


def test_every_pane_of_the_blueprint_is_filled_from_a_full_bag(graph_rrd):
    store = RrdReader(graph_rrd).stream().collect()
    present = {c.entity_path.lstrip('/') for c in store.schema() if hasattr(c, 'entity_path')}
    missing = set(layout.entity_paths(with_truth=True)) - present   # the truth JSON is beside
    assert not missing, sorted(missing)
    assert not any(p.startswith(layout.NOTES) for p in present)     # nothing said missing


def test_the_speed_series_is_the_bags_odometry(graph_rrd):
    odometry = _bag(TOPICS['odometry'])
    expected = {cdr.stamp_ns(m.header.stamp): m.twist.twist.linear.x for m in odometry}
    table = read(graph_rrd, layout.SPEED)
    got = dict(zip(stamps_of(table),
                   [v[0] for v in table.column(f'/{layout.SPEED}:Scalars:scalars').to_pylist()]))
    assert sorted(got) == sorted(expected)         # every frame, at its own stamp (integer ns)
    keys = sorted(expected)
    # float64 in, float64 out through Arrow: only a conversion could differ, and 1e-12
    # relative is far below the speed's resolution (the EKF's sigma is ~1e-2 m/s)
    np.testing.assert_allclose([got[k] for k in keys], [expected[k] for k in keys],
                               rtol=1e-12, atol=1e-15)


def test_every_warning_level_change_is_there_at_its_stamp(graph_rrd):
    changes, last = [], None
    for msg in _bag(TOPICS['rider_warning']):
        level = int(msg.status[0].level)
        if level != last:
            changes.append((cdr.stamp_ns(msg.header.stamp), LEVEL_NAMES[level]))
            last = level
    assert len(changes) >= 2                        # the bag goes OK, then STALE at its end
    table = read(graph_rrd, layout.WARNING_EVENTS)
    texts = [t[0] for t in table.column(f'/{layout.WARNING_EVENTS}:TextLog:text').to_pylist()]
    logged = list(zip(stamps_of(table), texts))
    assert len(logged) == len(changes)
    for (stamp, name), (got_stamp, text) in zip(changes, logged):
        assert got_stamp == stamp and text.startswith(f'rider warning {name}'), (text, name)
    # and the band: a point at every message's stamp (the dataframe has a row per stamp: the
    # repeated STALE messages carry the last frame's stamp)
    levels = read(graph_rrd, layout.WARNING_LEVEL)
    expected = {cdr.stamp_ns(m.header.stamp): int(m.status[0].level)
                for m in _bag(TOPICS['rider_warning'])}
    got = dict(zip(stamps_of(levels), [v[0] for v in levels.column(
        f'/{layout.WARNING_LEVEL}:Scalars:scalars').to_pylist()]))
    assert got == {k: float(v) for k, v in expected.items()}   # small integers, exact


def test_a_bag_of_markers_only_shows_them_and_names_what_is_missing(tmp_path):
    out = tmp_path / 'markers.rrd'
    done = view(str(SESSION_BAG), '--save', str(out))
    assert done.returncode == 0, done.stderr
    for pane in ('speed', 'table1', 'warning', 'events'):
        assert f'"{layout.PANES[pane][0]}"' in done.stderr, (pane, done.stderr)
    assert TOPICS['sine_fit'] in done.stderr and TOPICS['rider_warning'] in done.stderr
    markers = read(out, layout.MARKERS)
    assert markers.num_rows == BagReader(SESSION_BAG).topics[TOPICS['markers']].message_count
    note = read(out, f'{layout.NOTES}/speed', index=None)
    text = note.column(f'/{layout.NOTES}/speed:TextDocument:text').to_pylist()[0][0]
    assert TOPICS['odometry'] in text and TOPICS['wobble_margins'] in text


def test_without_a_display_or_web_it_says_what_to_use(tmp_path):
    done = view(str(GRAPH_BAG), timeout=300.0)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and '--web' in lines[0] and '--save' in lines[0], done.stderr


def test_a_port_in_use_is_named(tmp_path):
    with socket.socket() as held:
        held.bind(('127.0.0.1', 0))
        held.listen(1)
        port = held.getsockname()[1]
        done = view(str(GRAPH_BAG), '--web', '--port', str(port), timeout=300.0)
    assert done.returncode == 2
    assert f'port {port}' in done.stderr and 'in use' in done.stderr, done.stderr
    assert 'Traceback' not in done.stderr
