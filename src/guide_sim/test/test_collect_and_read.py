"""Offline sessions written as rosbag2 bags read back into episodes; bad input is caught."""

import pathlib
import shutil
import time

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from guide_collect.random_guidance import GuidanceConfig
from guide_common import bag_layout as layout
from guide_common import paper
from guide_common.bag_writer import SessionWriter
from guide_common.dataset import DatasetError, Report, find_bags, load_traits, read_dataset
from guide_sim.collect import EncodeAhead, collect, collect_session

SHORT = GuidanceConfig(episode_min_s=4.0, episode_max_s=5.0)


@pytest.fixture(scope='module')
def session(tmp_path_factory):
    path = tmp_path_factory.mktemp('bags') / 'P00'
    summary = collect_session(path, seed=3, participant_index=0, episodes=3, depth_step=8,
                              guidance=SHORT)
    return path, summary


def rewrite(src, dst, edit):
    """Copy a bag message by message; edit(topic, t_ns, raw, episode) returns raw or None."""
    store = layout.typestore()
    episode = -1
    with Reader(src) as reader, SessionWriter(dst) as writer:
        for conn, t_ns, raw in reader.messages():
            if conn.topic == layout.EPISODE:
                msg = store.deserialize_cdr(raw, conn.msgtype)
                if msg.event == msg.START:
                    episode = msg.episode_id
            out = edit(conn.topic, t_ns, raw, episode)
            if out is not None:
                writer.write(conn.topic, t_ns, out)
    return dst


def test_a_written_session_reads_back_step_for_step(session):
    path, summary = session
    report = Report()
    episodes = list(read_dataset(path, report=report))
    assert [e.episode_id for e in episodes] == [0, 1, 2] and not report.skipped
    assert report.steps == summary.steps
    for e in episodes:
        assert e.participant_id == 'P00'
        assert e.action.shape == (e.steps, 2) and 16 <= e.steps <= 20
        assert e.relative_pose.shape == e.force.shape[:1] + (3,)
        assert e.depth.shape == (e.steps + 1, 60, 80) and e.depth.dtype == np.uint16
        assert np.allclose(np.diff(e.time_s), paper.STEP_S)
        assert np.all((e.action >= 2.5) & (e.action <= 5.0))
        # Once the motors are up to speed, a step's motion is the commanded one.
        k = e.steps - 1
        if np.allclose(e.action[k], e.action[k - 1]):
            v = paper.WHEEL_RADIUS_M * e.action[k].mean()
            assert np.hypot(*e.robot_motion[k, :2]) == pytest.approx(v * paper.STEP_S, rel=0.05)
        assert np.all(e.relative_pose[:, 0] < 0), 'the person walks behind the robot'


def bag_messages(path):
    with Reader(path) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_encoding_ahead_in_a_thread_writes_the_same_bag(tmp_path):
    kwargs = {'seed': 3, 'participant_index': 2, 'episodes': 2, 'depth_step': 8,
              'guidance': SHORT}
    collect_session(tmp_path / 'inline', encode_ahead=0, **kwargs)
    collect_session(tmp_path / 'ahead', encode_ahead=4, **kwargs)
    inline, ahead = bag_messages(tmp_path / 'inline'), bag_messages(tmp_path / 'ahead')
    assert len(inline) > 100 and ahead == inline


class Sink:
    """Stands in for a SessionWriter: keeps what reaches the bag, in order."""

    def __init__(self):
        self.written, self.bytes = [], 0

    def write(self, topic, stamp_ns, data):
        self.written.append((topic, stamp_ns, data))
        self.bytes += len(data)


def slow(data, seconds):
    def make():
        time.sleep(seconds)
        return data
    return make


def test_encode_ahead_keeps_write_order_and_bounds_the_frames_waiting():
    sink = Sink()
    writer = EncodeAhead(sink, ahead=2)
    expected = []
    for k in range(8):
        writer.encode('/depth', k, slow(b'frame%d' % k, 0.02 * (k % 3)))
        writer.write('/odom', k, b'odom%d' % k)
        expected += [('/depth', k, b'frame%d' % k), ('/odom', k, b'odom%d' % k)]
        assert writer.frames <= 2
        assert sink.written == expected[:len(sink.written)]
    writer.close()
    assert sink.written == expected and writer.bytes == sum(len(d) for *_, d in expected)


def test_encode_ahead_writes_what_is_queued_when_the_session_fails():
    sink = Sink()
    writer = EncodeAhead(sink, ahead=4)
    with pytest.raises(RuntimeError):
        try:
            writer.encode('/depth', 0, slow(b'last frame', 0.1))
            writer.write('/odom', 0, b'odom')
            raise RuntimeError('the world broke')
        finally:
            writer.close()
    assert sink.written == [('/depth', 0, b'last frame'), ('/odom', 0, b'odom')]


def test_sqlite3_storage_reads_the_same(tmp_path):
    path = tmp_path / 'P01'
    collect_session(path, seed=3, participant_index=1, episodes=1, storage='sqlite3',
                    depth_step=8, guidance=SHORT)
    assert list(path.glob('*.db3'))
    (episode,) = read_dataset(path)
    assert episode.steps > 10


def test_collect_writes_a_dataset_with_its_participants(tmp_path):
    summary = collect(tmp_path, participants=2, episodes=1, seed=5, depth_step=8,
                      show_progress=False)
    assert summary.episodes == 2 and summary.frames > 0 and summary.bytes > 0
    assert [b.name for b in find_bags(tmp_path)] == ['P00', 'P01']
    assert set(load_traits(tmp_path)['participants']) == {'P00', 'P01'}
    assert 'episodes/s' in summary.line()


def test_a_truncated_bag_is_read_up_to_its_cut_and_reported(session, tmp_path):
    path, _ = session
    broken = tmp_path / 'truncated'
    shutil.copytree(path, broken)
    (mcap,) = broken.glob('*.mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    report = Report()
    whole = {e.episode_id: e for e in read_dataset(path, show_progress=False)}
    for e in read_dataset(broken, report=report, show_progress=False):
        assert np.array_equal(e.action, whole[e.episode_id].action)
    ((bag, what),) = report.recovered
    assert bag == str(broken) and 'the MCAP ends without its summary' in what, what
    assert all('truncated: the recorder stopped mid-episode' in why
               for _, _, why in report.skipped), report.summary()


def test_corrupted_bag_raises_an_error_naming_it(session, tmp_path):
    path, _ = session
    broken = tmp_path / 'corrupted'
    shutil.copytree(path, broken)
    (mcap,) = broken.glob('*.mcap')
    data = bytearray(mcap.read_bytes())
    data[:64] = b'\x00' * 64
    mcap.write_bytes(bytes(data))
    with pytest.raises(DatasetError) as err:
        list(read_dataset(broken))
    assert str(broken) in str(err.value)


def test_not_a_bag_is_an_error(tmp_path):
    with pytest.raises(DatasetError, match='no rosbag2 bags'):
        list(read_dataset(tmp_path))


def test_episode_with_a_dropped_topic_is_skipped_and_reported(session, tmp_path):
    path, _ = session
    bag = rewrite(path, tmp_path / 'dropped', lambda topic, t, raw, ep: None
                  if topic == layout.HANDLE_FORCE and ep == 1 else raw)
    report = Report()
    episodes = list(read_dataset(bag, report=report))
    assert [e.episode_id for e in episodes] == [0, 2]
    ((bag_name, episode_id, reason),) = report.skipped
    assert episode_id == 1 and layout.HANDLE_FORCE in reason and str(bag) in reason
    assert '1 skipped' in report.summary()


def test_stream_dropping_out_mid_episode_is_skipped(session, tmp_path):
    path, _ = session
    first = {}

    def edit(topic, t, raw, ep):
        if topic == layout.MOCAP_HUMAN and ep == 0:
            first.setdefault('t', t)
            if t > first['t'] + 2_000_000_000:
                return None
        return raw

    report = Report()
    episodes = list(read_dataset(rewrite(path, tmp_path / 'dropout', edit), report=report))
    assert [e.episode_id for e in episodes] == [1, 2]
    assert 'dropped out' in report.skipped[0][2] and layout.MOCAP_HUMAN in report.skipped[0][2]


def test_nan_and_out_of_order_steps_are_skipped(session, tmp_path):
    path, _ = session
    store = layout.typestore()
    count = {'n': 0}

    def edit(topic, t, raw, ep):
        if topic == layout.HANDLE_FORCE and ep == 0:
            msg = store.deserialize_cdr(raw, layout.TOPICS[topic])
            msg.wrench.force.x = float('nan')
            return store.serialize_cdr(msg, layout.TOPICS[topic])
        if topic == layout.WHEEL_CMD and ep == 2:
            count['n'] += 1
            if count['n'] == 5:
                msg = store.deserialize_cdr(raw, layout.TOPICS[topic])
                msg.header.stamp.sec -= 10
                return store.serialize_cdr(msg, layout.TOPICS[topic])
        return raw

    report = Report()
    episodes = list(read_dataset(rewrite(path, tmp_path / 'bad', edit), report=report))
    assert [e.episode_id for e in episodes] == [1]
    reasons = {ep: why for _, ep, why in report.skipped}
    assert 'non-finite' in reasons[0] and layout.HANDLE_FORCE in reasons[0]
    assert 'out of order' in reasons[2]


def test_depth_can_be_skipped_or_reduced_while_reading(session):
    path, _ = session
    (e0, *_) = read_dataset(path, depth_transform=False)
    assert e0.depth is None
    (e1, *_) = read_dataset(path, depth_transform=lambda img: img.mean(keepdims=True))
    assert e1.depth.shape == (e1.steps + 1, 1, 1)


def test_bag_metadata_lists_every_session_topic(session):
    path, _ = session
    with Reader(path) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == layout.TOPICS
    assert isinstance(path, pathlib.Path)


def test_the_committed_sample_session_still_reads():
    sample = pathlib.Path(__file__).resolve().parents[3] / 'bags' / 'sample'
    report = Report()
    episodes = list(read_dataset(sample, report=report))
    assert [e.episode_id for e in episodes] == [0, 1] and not report.skipped
    assert all(e.participant_id == 'P00' and e.steps >= 32 for e in episodes)
    assert load_traits(sample)['participants']['P00']['participant_id'] == 'P00'
