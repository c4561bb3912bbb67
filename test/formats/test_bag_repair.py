"""bag-repair: a complete, indexed bag from what a damaged one still holds, read back by
rosbags, the strict mcap reader (CRCs) and the indexed reader; and the writer on a full disk."""
from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from rosbags.highlevel import AnyReader

from skate_ros.core.errors import FormatError
from skate_ros.formats import BagReader, BagWriter, write_session
from skate_ros.formats.bag_repair import repair_bag

from formats.session_factory import make_session


@pytest.fixture
def bag(tmp_path):
    """A 20 s session bag (2400 frames + force: about 12 chunks at the 1 s chunk span)."""
    path = tmp_path / 'src'
    write_session(make_session(n=2400), path)
    return path


def chunk_offsets(mcap_path: Path) -> list[tuple[int, int]]:
    """(start, end) byte ranges of the chunk records, from the strict reader's records."""
    out = []
    with open(mcap_path, 'rb') as f:
        reader = StreamReader(f, emit_chunks=True)
        pos = 8
        for rec in reader.records:
            end = f.tell()
            if isinstance(rec, Chunk):
                out.append((pos, end))
            pos = end
    return out


def read_everywhere(bag: Path) -> dict[str, int]:
    """Messages per topic as rosbags reads them; the strict and indexed mcap readers must
    agree and the summary must count them."""
    with AnyReader([bag]) as reader:
        counts: dict[str, int] = {}
        for conn, _, _ in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    mcap = next(bag.glob('*.mcap'))
    with open(mcap, 'rb') as f:
        n_strict = sum(1 for r in StreamReader(f, validate_crcs=True).records
                       if type(r).__name__ == 'Message')
    with open(mcap, 'rb') as f:
        reader = make_reader(f, validate_crcs=True)
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        stats = reader.get_summary().statistics
    assert n_strict == len(times) == stats.message_count == sum(counts.values())
    assert times == sorted(times)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == sum(counts.values())
    assert {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']} == counts
    return counts


def test_a_truncated_bag_is_repaired_with_every_whole_chunk(bag, tmp_path):
    mcap = bag / 'src_0.mcap'
    chunks = chunk_offsets(mcap)
    data = mcap.read_bytes()
    cut = (chunks[6][0] + chunks[6][1]) // 2  # mid-chunk, as a SIGKILL leaves it
    mcap.write_bytes(data[:cut])
    damaged = BagReader(bag)
    assert damaged.damage is not None
    expected = [(m.topic, m.log_time_ns, m.data) for m in damaged.messages()]
    with pytest.raises(Exception):  # the tools refuse the damaged file as it is
        with AnyReader([bag]) as reader:
            list(reader.messages())
    report = repair_bag(bag, tmp_path / 'fixed')
    assert report.chunks == 6 and report.lost_chunks == [] and len(report.stopped) == 1
    counts = read_everywhere(tmp_path / 'fixed')
    got = [(m.topic, m.log_time_ns, m.data) for m in BagReader(tmp_path / 'fixed').messages()]
    assert got == expected  # the reader's own recovery is the oracle: the same messages
    assert counts['/mocap/markers'] > 600


def test_a_corrupt_chunk_is_skipped_and_the_rest_kept(bag, tmp_path):
    mcap = bag / 'src_0.mcap'
    chunks = chunk_offsets(mcap)
    data = bytearray(mcap.read_bytes())
    start, end = chunks[3]
    data[(start + end) // 2] ^= 0xFF  # one bit pattern inside chunk 3's compressed records
    mcap.write_bytes(bytes(data))
    before = BagReader(bag)
    report = repair_bag(bag, tmp_path / 'fixed')
    assert len(report.lost_chunks) == 1 and 'chunk at byte' in report.lost_chunks[0]
    assert report.chunks == len(chunks) - 1 and report.stopped == []
    counts = read_everywhere(tmp_path / 'fixed')
    # the damage-tolerant reader stops at chunk 3; the repair also keeps the chunks after it
    assert sum(counts.values()) > before.message_count
    assert BagReader(tmp_path / 'fixed').custom_data == BagReader(bag).custom_data


def test_repair_refuses_what_it_cannot_do(bag, tmp_path):
    with pytest.raises(FormatError, match='must not replace its source'):
        repair_bag(bag, bag)
    (tmp_path / 'x.mcap').write_bytes(b'not mcap at all')
    with pytest.raises(FormatError, match='not an MCAP file'):
        repair_bag(tmp_path / 'x.mcap')
    with pytest.raises(FormatError, match='does not exist'):
        repair_bag(tmp_path / 'nothing')


def test_the_cli_repairs_a_single_mcap_file(tmp_path):
    path = tmp_path / 's.mcap'
    write_session(make_session(n=600), path)
    path.write_bytes(path.read_bytes()[:-2000])  # footer and summary gone
    result = subprocess.run([sys.executable, '-m', 'skate_ros.cli.main', 'bag-repair',
                             str(path)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    out = tmp_path / 's.repaired.mcap'
    assert f'-> {out}' in result.stdout
    assert BagReader(out).damage is None and BagReader(out).message_count > 0


@pytest.fixture
def tiny_disk(tmp_path):
    """A 192 KiB tmpfs: a real ENOSPC (needs root, as the test machine has)."""
    mount = tmp_path / 'disk'
    mount.mkdir()
    result = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=192k', 'tmpfs', str(mount)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here ({result.stderr.strip()}): no real full disk')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], check=False)


def test_the_writer_on_a_full_disk_fails_cleanly(tiny_disk):
    import errno
    from skate_ros.formats import cdr
    w = BagWriter(tiny_disk / 'bag')
    w.add_topic('/x', 'std_msgs/msg/String')
    rng = random.Random(1)  # random text: zstd cannot shrink it much below half
    payloads = [cdr.serialize('std_msgs/msg/String',
                              cdr.string_msg(''.join(rng.choices('0123456789abcdef', k=4000))))
                for _ in range(16)]
    with pytest.raises(FormatError, match='No space left on device'):
        for i in range(1000):  # 4 MB of messages for a 192 KiB disk
            w.write('/x', payloads[i % 16], 10**9 + i * 10**6)
            if i % 10 == 0:
                w.update_metadata()  # what the recorder does on its timer
    assert w.error_errno == errno.ENOSPC
    with pytest.raises(FormatError, match='stopped after a write error'):
        w.write('/x', payloads[0], 2 * 10**9)
    w.close()  # closes what can be closed, raises nothing more
    assert w.closed
    meta = yaml.safe_load((tiny_disk / 'bag' / 'metadata.yaml').read_text())
    # metadata.yaml (from the last update that fit on the disk) counts messages that are on
    # the disk: the reader finds at least as many
    written = meta['rosbag2_bagfile_information']['message_count']
    assert 0 < written <= BagReader(tiny_disk / 'bag').message_count
