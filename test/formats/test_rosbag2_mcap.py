"""BagWriter/BagReader: read back by rosbags and by the strict mcap reader; damage handling."""
from __future__ import annotations

import json
import logging
import threading

import numpy as np
import pytest
import yaml
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Header, Metadata, Schema
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader

from skate_ros.core.errors import FormatError
from skate_ros.formats import cdr, msgdefs
from skate_ros.formats.rosbag2_mcap import BagReader, BagWriter, qos_profile_yaml
from skate_ros.formats.settings import McapParams, mcap_params


def _installed_hash(msg_type: str) -> str:
    """The RIHS01 hash in the installed distribution's type description (``<Type>.json``)."""
    name = msgdefs.full_name(msg_type)
    doc = json.loads(msgdefs.interface_file(name, '.json').read_text())
    return next(e['hash_string'] for e in doc['type_hashes'] if e['type_name'] == name)

STRING = 'std_msgs/msg/String'
WRENCH = 'geometry_msgs/msg/WrenchStamped'
T0 = 1_700_000_000_000_000_000
PERIOD_NS = 8_333_333  # 120 Hz


def _fill(bag: BagWriter, n: int = 300) -> list[tuple[str, bytes, int]]:
    bag.add_topic('/chat', STRING)
    bag.add_topic('/mocap/force', WRENCH, qos_profile_yaml(reliability='best_effort'))
    written = []
    for i in range(n):
        t = T0 + i * PERIOD_NS
        s = cdr.serialize(STRING, cdr.string_msg(f'frame {i}'))
        w = cdr.serialize(WRENCH, cdr.wrench_stamped(t, 'board', (0.0, float(i), 0.0)))
        bag.write('/chat', s, t, t - 1000)
        bag.write('/mocap/force', w, t + 1, t)
        written += [('/chat', s, t), ('/mocap/force', w, t + 1)]
    return written


def _strict_records(path):
    with open(path, 'rb') as f:
        return list(StreamReader(f, validate_crcs=True).records)


@pytest.fixture
def bag_dir(tmp_path):
    path = tmp_path / 'run1'
    with BagWriter(path) as bag:
        written = _fill(bag)
    return path, written


def test_directory_layout_and_metadata_yaml(bag_dir):
    path, written = bag_dir
    assert sorted(p.name for p in path.iterdir()) == ['metadata.yaml', 'run1_0.mcap']
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run1_0.mcap']
    assert info['message_count'] == len(written)
    assert info['starting_time']['nanoseconds_since_epoch'] == T0
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/chat']['message_count'] == 300
    assert topics['/mocap/force']['topic_metadata']['type_description_hash'] == \
        _installed_hash(WRENCH)
    assert topics['/mocap/force']['topic_metadata']['offered_qos_profiles'][0]['reliability'] \
        == 'best_effort'


def test_strict_mcap_reader_sees_rosbag2_records(bag_dir):
    path, written = bag_dir
    records = _strict_records(path / 'run1_0.mcap')
    header = next(r for r in records if isinstance(r, Header))
    assert header.profile == 'ros2'
    schemas = {r.name: r for r in records if isinstance(r, Schema)}
    assert schemas[WRENCH].encoding == 'ros2msg'
    assert schemas[WRENCH].data.decode() == msgdefs.schema_text(WRENCH)
    channels = {r.topic: r for r in records if isinstance(r, Channel)}
    assert channels['/chat'].message_encoding == 'cdr'
    assert channels['/chat'].metadata['topic_type_hash'] == _installed_hash(STRING)
    assert yaml.safe_load(channels['/chat'].metadata['offered_qos_profiles'])[0]['depth'] == 10
    meta = [r for r in records if isinstance(r, Metadata) and r.name == 'rosbag2']
    assert yaml.safe_load(meta[0].metadata['serialized_metadata'])['message_count'] == 600


def test_chunks_bounded_by_log_time_span(tmp_path):
    # 300 frames at 120 Hz = 2.5 s of log time; a 1 s span bound gives >= 3 chunks, each <= 1 s
    params = McapParams(chunk_size_bytes=10**8, chunk_max_span_s=1.0, compression='lz4',
                        ros_distro='kilted')
    with BagWriter(tmp_path / 'b.mcap', params) as bag:
        _fill(bag)
    chunks = [r for r in StreamReader(open(tmp_path / 'b.mcap', 'rb'), emit_chunks=True,
                                      validate_crcs=True).records if isinstance(r, Chunk)]
    assert len(chunks) >= 3
    assert all(c.compression == 'lz4' for c in chunks)
    assert max(c.message_end_time - c.message_start_time for c in chunks) <= 1_000_000_000


def test_default_chunks_hold_at_most_a_second_of_a_dozen_topics(tmp_path):
    # the load the chunks are sized for: 12 topics at 120 Hz, ~250 B each, for 2.5 s
    payload = cdr.serialize(STRING, cdr.string_msg('x' * 240))
    with BagWriter(tmp_path / 'b.mcap') as bag:
        for k in range(12):
            bag.add_topic(f'/t{k}', STRING)
        for i in range(300):
            for k in range(12):
                bag.write(f'/t{k}', payload, T0 + i * PERIOD_NS)
    chunks = [r for r in StreamReader(open(tmp_path / 'b.mcap', 'rb'), emit_chunks=True,
                                      validate_crcs=True).records if isinstance(r, Chunk)]
    assert len(chunks) >= 3
    assert max(c.message_end_time - c.message_start_time for c in chunks) <= 1_000_000_000
    assert all(c.compression == mcap_params().compression for c in chunks)


def test_rosbags_reads_directory_and_bare_file(bag_dir, tmp_path):
    path, written = bag_dir
    bare = tmp_path / 'single.mcap'
    with BagWriter(bare) as bag:
        _fill(bag, 50)
    assert not (tmp_path / 'metadata.yaml').exists()
    for target, n in ((path, 600), (bare, 100)):
        with AnyReader([target]) as reader:
            got = [(c.topic, bytes(raw), t) for c, t, raw in reader.messages()]
            assert len(got) == n
            for c, _, raw in reader.messages():
                reader.deserialize(raw, c.msgtype)
            if target.is_dir():  # rosbags takes the hash from metadata.yaml, not the channel
                digests = {c.topic: c.digest for c in reader.connections}
                assert digests['/chat'] == _installed_hash(STRING)
    with Rosbag2Reader(path) as reader:
        assert reader.message_count == 600
        got = sorted((c.topic, bytes(raw), t) for c, t, raw in reader.messages())
    assert got == sorted(written)


def test_reader_round_trip_in_log_time_order(bag_dir):
    path, written = bag_dir
    reader = BagReader(path)
    assert reader.damage is None
    assert {n: (t.msg_type, t.message_count) for n, t in reader.topics.items()} == \
        {'/chat': (STRING, 300), '/mocap/force': (WRENCH, 300)}
    msgs = list(reader.messages())
    assert [m.log_time_ns for m in msgs] == sorted(m.log_time_ns for m in msgs)
    assert [(m.topic, m.data, m.log_time_ns) for m in msgs] == written
    assert msgs[0].publish_time_ns == T0 - 1000
    assert len(list(reader.messages(['/chat']))) == 300
    # the directory's single file read directly gives the same
    assert len(list(BagReader(path / 'run1_0.mcap').messages())) == 600


def test_out_of_order_writes_come_back_sorted(tmp_path):
    with BagWriter(tmp_path / 'b') as bag:
        bag.add_topic('/chat', STRING)
        for t in (5, 3, 9, 1):
            bag.write('/chat', cdr.serialize(STRING, cdr.string_msg(str(t))), T0 + t)
    assert [m.log_time_ns - T0 for m in BagReader(tmp_path / 'b').messages()] == [1, 3, 5, 9]


def test_concurrent_writes_lose_nothing(tmp_path):
    n_threads, n_each = 4, 250
    with BagWriter(tmp_path / 'b') as bag:
        for k in range(n_threads):
            bag.add_topic(f'/t{k}', STRING)

        def work(k):
            for i in range(n_each):
                bag.write(f'/t{k}', cdr.serialize(STRING, cdr.string_msg(f'{k}:{i}')),
                          T0 + i * PERIOD_NS)

        threads = [threading.Thread(target=work, args=(k,)) for k in range(n_threads)]
        for th in threads:
            th.start()
        for th in threads:
            th.join()
    reader = BagReader(tmp_path / 'b')
    got = sorted(cdr.deserialize(STRING, m.data).data for m in reader.messages())
    assert got == sorted(f'{k}:{i}' for k in range(n_threads) for i in range(n_each))
    _strict_records(tmp_path / 'b' / 'b_0.mcap')  # raises on any CRC or framing error


@pytest.mark.parametrize('fraction', [0.02, 0.3, 0.55, 0.8, 0.97, 0.999])
def test_truncated_file_reads_up_to_the_damage(bag_dir, tmp_path, fraction, caplog):
    path, written = bag_dir
    data = (path / 'run1_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:max(9, int(len(data) * fraction))])
    with pytest.raises(Exception):  # the strict reader refuses it (struct.error / EndOfFile)
        _strict_records(cut)
    with caplog.at_level(logging.WARNING):
        reader = BagReader(cut)
    assert reader.damage is not None and 'cut.mcap' in reader.damage
    assert 'damaged or truncated' in caplog.text
    msgs = list(reader.messages())
    # a prefix of what was written, in order: complete chunks only, nothing invented
    assert [(m.topic, m.data, m.log_time_ns) for m in msgs] == written[:len(msgs)]
    assert reader.message_count == len(msgs)
    if fraction >= 0.8:
        assert len(msgs) > 0


def test_crash_loses_at_most_the_open_chunk(tmp_path):
    # No close(): what is on disk after each completed chunk must be readable.
    bag = BagWriter(tmp_path / 'crash')
    written = _fill(bag, 300)
    on_disk = (tmp_path / 'crash' / 'crash_0.mcap').read_bytes()
    (tmp_path / 'copy.mcap').write_bytes(on_disk)
    reader = BagReader(tmp_path / 'copy.mcap')
    n = len(list(reader.messages()))
    # 2.5 s written with a 1 s span bound: at most the last ~1 s (240 messages) is missing
    assert len(written) - n <= 2 * 120
    assert reader.damage is not None
    bag.close()


def test_corrupt_chunk_is_reported(bag_dir, tmp_path):
    path, written = bag_dir
    data = bytearray((path / 'run1_0.mcap').read_bytes())
    with open(path / 'run1_0.mcap', 'rb') as f:
        chunk = SeekingReader(f).get_summary().chunk_indexes[1]
    data[chunk.chunk_start_offset + chunk.chunk_length - 10] ^= 0xFF  # inside its compressed data
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    reader = BagReader(bad)
    assert reader.damage is not None and 'damaged' in reader.damage
    msgs = list(reader.messages())
    assert 0 < len(msgs) < 600  # the first chunk survives, nothing from the bad one on
    assert [(m.topic, m.data, m.log_time_ns) for m in msgs] == written[:len(msgs)]


@pytest.mark.parametrize('content', [b'', b'hello world, not an mcap', bytes(range(256)) * 4])
def test_garbage_is_a_format_error(tmp_path, content):
    p = tmp_path / 'garbage.mcap'
    p.write_bytes(content)
    with pytest.raises(FormatError, match='not an MCAP file'):
        BagReader(p)


def test_writer_errors(tmp_path):
    with BagWriter(tmp_path / 'b') as bag:
        bag.add_topic('/chat', STRING)
        bag.add_topic('/chat', STRING)  # same type again: fine
        with pytest.raises(FormatError, match='already added'):
            bag.add_topic('/chat', WRENCH)
        with pytest.raises(FormatError, match='was not added'):
            bag.write('/nope', b'', T0)
        with pytest.raises(FormatError, match='uint64'):
            bag.write('/chat', b'', -1)
    with pytest.raises(FormatError, match='closed'):
        bag.write('/chat', b'', T0)
    with pytest.raises(FormatError, match='not empty'):
        BagWriter(tmp_path / 'b')
    with pytest.raises(FormatError, match='does not exist'):
        BagReader(tmp_path / 'missing')


def test_deserialize_refuses_truncated_cdr():
    data = cdr.serialize(WRENCH, cdr.wrench_stamped(T0, 'board', (1.0, 2.0, 3.0)))
    with pytest.raises(FormatError, match='cannot deserialize'):
        cdr.deserialize(WRENCH, data[:20])
    assert np.isfinite(cdr.deserialize(WRENCH, data).wrench.force.y)
