"""Property tests of the data-collection subscribers (issue 28).

random_guidance subscribes the sensor topics and odom raw, only to know when each spoke;
bag_recorder writes every message's CDR bytes as received, through
guide_common.bag_writer.SessionWriter (both files have another owner now: driven here
as they are, not edited). Any bytes, of any length, at any log time: no exception
escapes, and what was received is what the bag holds, at its log time.
"""

import pathlib
import tempfile
import time

from hypothesis import HealthCheck, given
from hypothesis import strategies as st
import pytest
import rclpy
from rosbags.rosbag2 import Reader

from guide_collect.random_guidance_node import SENSOR_TOPICS, WATCHED_TOPICS, RandomGuidanceNode
from guide_common import bag_layout
from guide_common.bag_writer import SessionWriter
from helpers.msg_strategies import fuzz

PAYLOADS = st.one_of(st.binary(max_size=64), st.sampled_from((b'', b'\0' * 4, b'\xff' * 3)),
                     st.integers(0, 2_000_000).map(lambda n: bytes(range(256)) * (n // 256)))
"""Raw messages: empty, short, garbage and up to 2 MB (a depth image is 600 kB)."""


@pytest.fixture
def guidance_node(domain_id):
    rclpy.init(domain_id=domain_id)
    node = RandomGuidanceNode()
    yield node
    node.destroy_node()
    rclpy.shutdown()


@fuzz(30, HealthCheck.function_scoped_fixture)  # one node for every example
@given(st.lists(st.tuples(st.sampled_from(WATCHED_TOPICS), PAYLOADS), max_size=8))
def test_random_guidance_marks_a_stream_seen_on_any_bytes(guidance_node, msgs):
    """A raw message of any content is its stream's arrival, and nothing else."""
    guidance_node.watch.last_s.clear()
    before = time.monotonic()
    for topic, data in msgs:
        guidance_node.streams[topic].callback(data)
    sent = {topic for topic, _ in msgs}
    assert guidance_node._seen == sent
    assert set(guidance_node.watch.last_s) == sent
    assert all(t >= before for t in guidance_node.watch.last_s.values())
    assert set(guidance_node.watch.silent(time.monotonic())) == set(WATCHED_TOPICS) - sent
    silent = [t for t in SENSOR_TOPICS if t not in guidance_node._seen]
    missing = '; '.join(guidance_node._missing())
    assert all(t in missing for t in silent) and (silent or 'first message' not in missing)


@fuzz(15)
@given(st.sampled_from(('mcap', 'sqlite3')),
       st.lists(st.tuples(st.sampled_from(sorted(bag_layout.TOPICS)), PAYLOADS,
                          st.sampled_from((0, 1, 1, 10 ** 18, 2 ** 63 - 1, 5))), max_size=6))
def test_bag_recorder_writes_any_bytes_at_any_log_time_and_reads_back_the_same(storage, msgs):
    """What bag_recorder's callback writes (bytes, stamp from its clock) comes back as sent.

    Duplicated, out-of-order, zero and far stamps included; the bag is closed cleanly.
    """
    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'bag'
        with SessionWriter(path, storage) as writer:
            for topic, data, stamp_ns in msgs:
                writer.write(topic, stamp_ns, data)
        assert writer.messages == len(msgs)
        with Reader(path) as reader:
            back = [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]
    assert sorted(back) == sorted((topic, stamp_ns, data) for topic, data, stamp_ns in msgs)


@fuzz(10, HealthCheck.function_scoped_fixture)  # one domain for every example
@given(st.lists(st.tuples(st.sampled_from(sorted(bag_layout.TOPICS)), PAYLOADS), max_size=6))
def test_bag_recorders_callbacks_take_any_bytes_and_its_bag_holds_them(domain_id, msgs):
    """The recorder node's own callbacks, its flush policy included, take any bytes.

    No exception escapes; closed, its bag holds every message as received, and its counts
    say so.
    """
    from guide_collect.bag_recorder_node import BagRecorderNode

    with tempfile.TemporaryDirectory() as folder:
        path = pathlib.Path(folder) / 'bag'
        rclpy.init(domain_id=domain_id, args=['--ros-args', '-p', f'path:={path}'])
        try:
            node = BagRecorderNode()
            callbacks = {'/' + s.topic_name.lstrip('/'): s.callback for s in node.subscriptions}
            for topic, data in msgs:
                callbacks[topic](data)
            node.shutdown()
            node.destroy_node()
        finally:
            rclpy.shutdown()
        assert sum(node.counts.values()) == len(msgs)
        with Reader(path) as reader:
            back = [(c.topic, bytes(d)) for c, _, d in reader.messages()]
    assert sorted(back) == sorted((topic, data) for topic, data in msgs)
