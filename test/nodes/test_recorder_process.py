"""The recorder as its own process: SIGINT closes the bag cleanly; SIGKILL loses at most the
last chunk, metadata.yaml still counts what is on disk, and bag-repair makes a bag every tool
opens. On a full disk the recorder reports the error and the graph runs on."""
from __future__ import annotations

import signal
import subprocess
import time

import pytest
import yaml

from rclpy.parameter import Parameter

from skate_ros.formats import BagReader
from skate_ros.nodes.launch import start_node
from skate_ros.nodes.mocap_bridge import MocapBridge
from skate_ros.nodes.runner import SpinningGraph

from ros_helpers import rider_config, wait_for


def record_in_a_process(ros, tmp_path, sig) -> tuple:
    cfg = rider_config(tmp_path, duration_s=3.0)
    proc = start_node('recorder', {'output_dir': str(tmp_path), 'bag_name': 'rec'},
                      log_path=str(tmp_path / 'recorder.log'))
    try:
        with SpinningGraph(ros) as graph:
            bridge = graph.add(MocapBridge(context=ros, parameter_overrides=[
                Parameter('rider_config', value=cfg), Parameter('wait_for_subscribers', value=1),
                Parameter('wait_for_subscribers_timeout_s', value=30.0)]))
            assert wait_for(lambda: bridge.finished, 40.0)
            time.sleep(1.5)  # > the writer's 1 s chunk span: all but the open chunk on disk
            published = bridge.published
            proc.send_signal(sig)
            proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    return published, BagReader(tmp_path / 'rec')


def test_sigint_closes_the_bag_with_every_frame(ros, tmp_path):
    published, reader = record_in_a_process(ros, tmp_path, signal.SIGINT)
    assert published == 361
    assert reader.damage is None
    assert reader.topics['/mocap/markers'].message_count == published


def test_sigkill_loses_at_most_the_last_chunk(ros, tmp_path):
    published, reader = record_in_a_process(ros, tmp_path, signal.SIGKILL)
    got = reader.topics['/mocap/markers'].message_count if '/mocap/markers' in reader.topics else 0
    # chunks close at 1 s of log time (config/formats.yaml): the open chunk holds < 1 s + the
    # 1.5 s wait after the last frame, so every frame older than the open chunk is on disk
    assert got >= published - 120
    assert reader.damage is not None  # no footer: the reader says so and reads what is there


def test_after_sigkill_metadata_counts_and_repair_opens_everywhere(ros, tmp_path):
    published, reader = record_in_a_process(ros, tmp_path, signal.SIGKILL)
    bag = tmp_path / 'rec'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    # rewritten every metadata_period_s (2 s, config/recorder.yaml): it counts the chunks on
    # disk at the last rewrite, which is at most what the file holds
    assert 0 < counts['/mocap/markers'] <= reader.topics['/mocap/markers'].message_count
    from rosbags.highlevel import AnyReader
    with pytest.raises(Exception):  # no summary: rosbags refuses the killed bag as it is
        with AnyReader([bag]) as r:
            list(r.messages())
    from skate_ros.formats.bag_repair import repair_bag
    report = repair_bag(bag, tmp_path / 'fixed')
    fixed = tmp_path / 'fixed'
    with AnyReader([fixed]) as r:
        conn = next(c for c in r.connections if c.topic == '/mocap/markers')
        clouds = [r.deserialize(raw, conn.msgtype) for _, _, raw in r.messages([conn])]
    assert len(clouds) == report.messages['/mocap/markers'] == \
        reader.topics['/mocap/markers'].message_count
    assert len(clouds) >= published - 120  # as for the killed bag: the open chunk at most
    from mcap.reader import make_reader
    from mcap.stream_reader import StreamReader
    mcap = fixed / 'fixed_0.mcap'
    with open(mcap, 'rb') as f:
        strict = sum(1 for rec in StreamReader(f, validate_crcs=True).records
                     if type(rec).__name__ == 'Message')
    with open(mcap, 'rb') as f:
        indexed = make_reader(f, validate_crcs=True)
        n = sum(1 for _ in indexed.iter_messages(log_time_order=True))
        assert indexed.get_summary().statistics.message_count == n == strict
    assert BagReader(fixed).damage is None


@pytest.fixture
def tiny_disk(tmp_path):
    """A 256 KiB tmpfs for the bag: a real ENOSPC (mounting needs root, as on the test
    machine)."""
    mount = tmp_path / 'disk'
    mount.mkdir()
    result = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=256k', 'tmpfs', str(mount)],
                            capture_output=True, text=True)
    if result.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here ({result.stderr.strip()}): no real full disk')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], check=False)


def test_a_full_disk_is_reported_and_the_graph_keeps_running(ros, tmp_path, tiny_disk):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import PointCloud2
    from skate_ros.nodes.recorder import Recorder
    from ros_helpers import Collector
    cfg = rider_config(tmp_path, duration_s=30.0)  # runs past the disk filling up
    with SpinningGraph(ros) as graph:
        sink = graph.add(Collector(ros, {'/diagnostics': DiagnosticArray,
                                         '/mocap/markers': PointCloud2}))
        recorder = graph.add(Recorder(context=ros, parameter_overrides=[
            Parameter('output_dir', value=str(tiny_disk)), Parameter('bag_name', value='rec')]))
        graph.add(MocapBridge(context=ros, parameter_overrides=[
            Parameter('rider_config', value=cfg), Parameter('wait_for_subscribers', value=2),
            Parameter('wait_for_subscribers_timeout_s', value=30.0)]))

        def recorder_errors():
            return [s for m in sink.messages['/diagnostics'] for s in m.status
                    if s.name == 'recorder' and s.level == b'\x02']
        # 256 KiB hold a few seconds of the graph's topics
        assert wait_for(lambda: recorder_errors(), 60.0), recorder.counts
        error = recorder_errors()[0]
        values = {kv.key: kv.value for kv in error.values}
        assert 'No space left on device' in values['error'] and values['bag'].endswith('rec')
        assert recorder.writer.closed
        frames_at_error = sink.count('/mocap/markers')
        # the graph runs on: frames keep flowing, the recorder keeps reporting, and drops
        assert wait_for(lambda: sink.count('/mocap/markers') > frames_at_error + 120, 10.0)
        assert wait_for(lambda: len(recorder_errors()) >= 2 and recorder.dropped > 0, 5.0)
    reader = BagReader(tiny_disk / 'rec')  # what reached the disk reads up to the damage
    assert reader.topics['/mocap/markers'].message_count > 0
