"""The recorder as its own process: SIGINT closes the bag cleanly; SIGKILL loses at most the
last chunk and the bag still reads up to the damage."""
from __future__ import annotations

import signal
import time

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
