"""The committed bags are what bags/make_bags.py writes with the current code.

The simulated session and both truth files are deterministic: they are regenerated and compared
with the committed ones, their structure exactly (files, topics, types, schemas, message counts,
integer stamps, sequence numbers, strings, integers) and their floats to ``REL`` of each series'
scale (numpy and numba pick SIMD kernels by CPU, so the last bits of a double are not the same on
every machine). The recorded graph is a live run (its timings differ run to run), so it is
checked for what makes it current: its topics carry exactly the types the graph publishes
today with today's schema text and type hashes, and it is a healthy run (no frames lost).
"""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader

from numeric_trees import assert_trees_close
from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.params import load_ros_parameters
from skate_ros.formats import cdr, msgdefs
from skate_ros.nodes.convert import TOPIC_TYPES
from skate_ros.nodes.node_params import graph_topics

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
REGENERATE = 'bags are out of date: run ./skate exec python bags/make_bags.py'
AT = f'{REGENERATE}; at $'
# Another CPU moves a regenerated double by a few ulp (measured: 2e-16 of a series' scale with
# numpy's AVX-512 kernels off, NPY_DISABLE_CPU_FEATURES=X86_V4, and numba built for Haswell).
# 1e-9 of the scale is 1e-6 of the 0.5 mm marker noise on positions of a few metres (asserted
# below), so any change of the simulation still fails.
REL = 1e-9
# sensor_msgs/PointField datatype codes -> numpy (little-endian)
POINT_FIELD_TYPES = {1: 'i1', 2: 'u1', 3: '<i2', 4: '<u2', 5: '<i4', 6: '<u4', 7: '<f4', 8: '<f8'}

spec = importlib.util.spec_from_file_location('make_bags', BAGS / 'make_bags.py')
make_bags = importlib.util.module_from_spec(spec)
spec.loader.exec_module(make_bags)


def _leaves(obj: Any, path: str) -> list[tuple[str, Any]]:
    """A decoded message as (field path, value) leaves; a point cloud's data as its points'
    fields (the floats inside its bytes)."""
    if hasattr(obj, '__dataclass_fields__'):
        if hasattr(obj, 'point_step') and hasattr(obj, 'fields'):
            dtype = np.dtype({'names': [f.name for f in obj.fields],
                              'formats': [POINT_FIELD_TYPES[f.datatype] for f in obj.fields],
                              'offsets': [f.offset for f in obj.fields],
                              'itemsize': obj.point_step})
            points = np.frombuffer(obj.data.tobytes(), dtype=dtype)
            rest = [(name, getattr(obj, name)) for name in obj.__dataclass_fields__
                    if name != 'data']
            return [leaf for name, value in rest for leaf in _leaves(value, f'{path}.{name}')] \
                + [(f'{path}.data.{name}', points[name].copy()) for name in dtype.names]
        return [leaf for name in obj.__dataclass_fields__
                for leaf in _leaves(getattr(obj, name), f'{path}.{name}')]
    if isinstance(obj, list):
        return [leaf for i, v in enumerate(obj) for leaf in _leaves(v, f'{path}[{i}]')]
    return [(path, obj)]


def _bag_tree(directory: Path) -> dict[str, Any]:
    """What a bag directory holds, as a tree: file names, metadata.yaml, the MCAP's header,
    schemas, channels, statistics and metadata records exactly as read, and per topic each
    message's times and sequence number, its field paths, and each field as one series."""
    tree: dict[str, Any] = {'files': sorted(p.name for p in directory.iterdir()),
                            'metadata.yaml': (directory / 'metadata.yaml').read_text()}
    for mcap_path in sorted(directory.glob('*.mcap')):
        with mcap_path.open('rb') as f:
            reader = make_reader(f)
            header, summary = reader.get_header(), reader.get_summary()
            topics: dict[str, Any] = {}
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                topic = topics.setdefault(channel.topic, {'times': [], 'paths': [],
                                                          'series': {}})
                topic['times'].append((message.sequence, message.log_time,
                                       message.publish_time))
                leaves = _leaves(cdr.deserialize(schema.name, message.data), 'msg')
                topic['paths'].append(tuple(p for p, _ in leaves))
                for p, value in leaves:
                    topic['series'].setdefault(p, []).append(value)
            for topic in topics.values():   # point fields: one array over all the messages
                topic['series'] = {p: np.concatenate(v) if isinstance(v[0], np.ndarray) else v
                                   for p, v in topic['series'].items()}
            tree[mcap_path.name] = {
                'header': (header.profile, header.library),
                'schemas': sorted((s.id, s.name, s.encoding, s.data)
                                  for s in summary.schemas.values()),
                'channels': sorted((c.id, c.topic, c.message_encoding, c.schema_id,
                                    sorted(c.metadata.items()))
                                   for c in summary.channels.values()),
                'statistics': repr(summary.statistics),
                'metadata': [(m.name, sorted(m.metadata.items()))
                             for m in reader.iter_metadata()],
                'attachments': [a.name for a in reader.iter_attachments()],
                'topics': topics}
    return tree


def test_session_bag_and_truth_regenerate_as_committed(tmp_path):
    out = make_bags.make_session(tmp_path)
    assert_trees_close(_bag_tree(out), _bag_tree(BAGS / make_bags.SESSION), REL, AT)
    name = f'{make_bags.SESSION}.truth.json'
    committed = json.loads((BAGS / name).read_text())
    assert_trees_close(json.loads((tmp_path / name).read_text()), committed, REL, AT)
    # the tolerance stays far below the noise the session carries
    position_scale = max(np.abs(committed['trajectory'][k]).max() for k in ('x_m', 'y_m'))
    assert REL * position_scale < 1e-3 * committed['marker_noise_m']


def test_graph_truth_regenerates_as_committed():
    p = load_ros_parameters('demo.yaml', 'demo')
    sim = simulate_session(RiderParams.from_config(p['rider_config'], trial=p['trial'],
                                                   duration_s=make_bags.GRAPH_DURATION_S))
    committed = (BAGS / f'{make_bags.GRAPH}.truth.json').read_text()
    # the demo writes it (cli/jsonout: one line and a newline); read back as the file is
    assert committed.endswith('}\n') and committed.count('\n') == 1, REGENERATE
    assert_trees_close(json.loads(json.dumps(sim.truth_dict())), json.loads(committed), REL, AT)


@pytest.fixture(scope='module')
def graph_bag():
    path = BAGS / make_bags.GRAPH / f'{make_bags.GRAPH}_0.mcap'
    with path.open('rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        counts = dict(summary.statistics.channel_message_counts)
        channels = {c.topic: (c, summary.schemas[c.schema_id], counts.get(c.id, 0))
                    for c in summary.channels.values()}
    return channels


def test_graph_bag_has_the_current_topics_types_and_schemas(graph_bag):
    names = graph_topics()
    expected = {names[key]: TOPIC_TYPES[key] for key in names if key != 'clock'}
    # and the estimator's band-passed inputs (config/estimator_node.yaml, docs/TOPICS.md)
    denoised = load_ros_parameters('estimator_node.yaml')['denoised_topics']
    expected[denoised['wheel_angles']] = TOPIC_TYPES['wheel_angles']
    expected[denoised['force']] = TOPIC_TYPES['force']
    # and the row summary beside /board/sine_fit (config/estimator_node.yaml, docs/TOPICS.md)
    expected[load_ros_parameters('estimator_node.yaml')['summary_topic']] = \
        TOPIC_TYPES['sine_fit']
    # and the warning's compact form for firmware (config/wobble_monitor.yaml, docs/WEARABLE.md)
    compact = load_ros_parameters('wobble_monitor.yaml')['compact_topics']
    expected[compact['level']] = 'std_msgs/msg/UInt8'
    expected[compact['time_to_wobble']] = 'std_msgs/msg/Float32'
    recorded = {topic: schema.name for topic, (_, schema, _) in graph_bag.items()}
    assert recorded == expected, REGENERATE
    for topic, (channel, schema, _) in graph_bag.items():
        assert schema.data.decode() == msgdefs.schema_text(schema.name), (topic, REGENERATE)
        assert channel.metadata['topic_type_hash'] == \
            cdr.typestore().hash_rihs01(schema.name), (topic, REGENERATE)


def test_graph_bag_is_a_healthy_run(graph_bag):
    """A bag recorded on an overloaded machine (frames lost, estimates behind) is no fixture."""
    topics = graph_topics()
    frames = round(make_bags.GRAPH_DURATION_S * 120) + 1
    published = graph_bag[topics['markers']][2]
    assert published >= 0.99 * frames, (published, frames)
    assert graph_bag[topics['odometry']][2] >= 0.99 * published


def test_no_run_summary_is_committed():
    """The demo's summary is that run's measurement (this machine's timings), not a fixture:
    make_bags.py removes it, and no absolute path of the machine that recorded it remains."""
    assert not (BAGS / f'{make_bags.GRAPH}.summary.json').exists()
    text = (BAGS / make_bags.GRAPH / 'metadata.yaml').read_text()
    assert str(ROOT) not in text and '/work/' not in text and '/home/' not in text
