"""The committed bags are what bags/make_bags.py writes with the current code.

The simulated session and both truth files are deterministic: they are regenerated and compared
byte for byte. The recorded graph is a live run (its timings differ run to run), so it is
checked for what makes it current: its topics carry exactly the types the graph publishes
today with today's schema text and type hashes, and it is a healthy run (no frames lost).
"""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from skate_ros.core.board.rider import RiderParams, simulate_session
from skate_ros.core.params import load_ros_parameters
from skate_ros.formats import cdr, msgdefs
from skate_ros.nodes.convert import TOPIC_TYPES
from skate_ros.nodes.node_params import graph_topics

ROOT = Path(__file__).resolve().parents[1]
BAGS = ROOT / 'bags'
REGENERATE = 'bags are out of date: run ./skate exec python bags/make_bags.py'

spec = importlib.util.spec_from_file_location('make_bags', BAGS / 'make_bags.py')
make_bags = importlib.util.module_from_spec(spec)
spec.loader.exec_module(make_bags)


def _files(directory: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())}


def test_session_bag_and_truth_regenerate_identically(tmp_path):
    out = make_bags.make_session(tmp_path)
    assert _files(out) == _files(BAGS / make_bags.SESSION), REGENERATE
    name = f'{make_bags.SESSION}.truth.json'
    assert (tmp_path / name).read_bytes() == (BAGS / name).read_bytes(), REGENERATE


def test_graph_truth_regenerates_identically():
    p = load_ros_parameters('demo.yaml', 'demo')
    sim = simulate_session(RiderParams.from_config(p['rider_config'], trial=p['trial'],
                                                   duration_s=make_bags.GRAPH_DURATION_S))
    committed = (BAGS / f'{make_bags.GRAPH}.truth.json').read_text()
    # the demo writes it (cli/jsonout: one line and a newline)
    assert json.dumps(sim.truth_dict()) == committed.rstrip('\n'), REGENERATE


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
