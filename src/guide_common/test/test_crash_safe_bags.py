"""Crash-safe session bags (issue 28, item 5), without ROS: the flush bound, kills and cuts.

A writer with a FlushPolicy has on disk, at every moment, every message up to its last
/episode event and every message older than period_s; a process killed with SIGKILL leaves
a bag the dataset reader reads back up to there, and so does a file cut at any byte. The
killed recorder itself, over DDS, is tests/test_recorder_crash.py.
"""

import os
import signal
import subprocess
import sys
import textwrap

from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from guide_common import bag_layout as layout
from guide_common.bag_recovery import Recovery, recoverable_mcap
from guide_common.bag_writer import RECORDER_FLUSH, FlushPolicy, SessionWriter, flush_due
from guide_common.dataset import Report, bag_participants, dataset_participants, read_bag
from guide_common.depth_codec import encode_png
from guide_common.geometry import Pose2D
from guide_common.messages import MessageFactory

F = MessageFactory()
EV = F.store.types['guide_msgs/msg/EpisodeEvent']
MS = 1_000_000
STEP_NS = 250 * MS
T0_NS = 10_000 * MS
DEPTH = encode_png(np.full((60, 80), 800, np.uint16))


def session(episodes=3, steps=12, gap_steps=4):
    """(topic, log time ns, CDR) of a session, episode by episode: a list per episode."""
    out, t = [], T0_NS
    for ep in range(episodes):
        msgs = [(layout.EPISODE, t, F.episode_event(t, EV.START, ep, 'P00'))]
        for k in range(steps + 1):
            x = 0.01 * (ep * 100 + k)
            msgs += [(layout.MOCAP_ROBOT, t, F.pose_stamped(t, Pose2D(x, 0.0, 0.0))),
                     (layout.MOCAP_HUMAN, t, F.pose_stamped(t, Pose2D(x - 0.7, 0.05, 0.0))),
                     (layout.HANDLE_FORCE, t, F.wrench(t, (-2.0, 0.1 * k))),
                     (layout.DEPTH, t, F.compressed_depth(t, DEPTH))]
            moving = k < steps
            msgs.append((layout.WHEEL_CMD, t, F.wheel_command(
                t, 4.0 if moving else 0.0, 3.5 if moving else 0.0, 0.0 if moving else 1.0)))
            t += STEP_NS if moving else 0
        msgs.append((layout.EPISODE, t, F.episode_event(t, EV.STOP, ep, 'P00')))
        out.append([(topic, t_ns, bytes(F.serialize(msg, topic))) for topic, t_ns, msg in msgs])
        t += gap_steps * STEP_NS
    return out


def on_disk(bag):
    """(topic, log time, bytes) of every message the bag's MCAP holds whole now."""
    return [(c.topic, t, bytes(d)) for c, t, d in Recovery(recoverable_mcap(bag)).records()]


# --- the flush rule --------------------------------------------------------------------------
def test_flush_is_due_at_an_episode_event_and_once_the_oldest_message_is_period_s_old():
    policy = FlushPolicy(period_s=1.0)
    assert not flush_due(policy, layout.EPISODE, None, 5 * 10 ** 9), 'nothing to flush'
    assert flush_due(policy, layout.EPISODE, 5 * 10 ** 9, 5 * 10 ** 9)
    assert not flush_due(policy, layout.DEPTH, 5 * 10 ** 9, 6 * 10 ** 9 - 1)
    assert flush_due(policy, layout.DEPTH, 5 * 10 ** 9, 6 * 10 ** 9)
    assert flush_due(policy, None, 5 * 10 ** 9, 6 * 10 ** 9), 'a timer tick'
    assert not flush_due(policy, None, 5 * 10 ** 9, 5 * 10 ** 9 + 1)
    assert RECORDER_FLUSH.topics == (layout.EPISODE,) and RECORDER_FLUSH.period_s == 1.0


@pytest.mark.parametrize('period_s', [0.0, -1.0, float('inf'), float('nan')])
def test_a_flush_period_must_be_finite_and_positive(period_s):
    with pytest.raises(ValueError, match='period_s must be finite and > 0'):
        FlushPolicy(period_s=period_s)


def test_the_writer_keeps_on_disk_all_up_to_each_episode_event_and_all_older_than_the_period(
        tmp_path):
    """After every write, the MCAP (read while the writer holds it open) holds the bound."""
    period_ns = int(RECORDER_FLUSH.period_s * 1e9)
    bag = tmp_path / 'b'
    written, last_event = [], 0
    with SessionWriter(bag, flush=RECORDER_FLUSH) as writer:
        assert (bag / 'metadata.yaml').exists(), 'a bag from the first second'
        assert on_disk(bag) == []
        for topic, t_ns, data in (m for ep in session(episodes=2) for m in ep):
            writer.write(topic, t_ns, data)
            written.append((topic, t_ns, data))
            if topic == layout.EPISODE:
                last_event = len(written)
            disk = on_disk(bag)
            assert disk == written[:len(disk)], 'what is on disk is what was written, in order'
            must = max(last_event, sum(1 for _, t, _ in written if t <= t_ns - period_ns))
            assert len(disk) >= must, f'{len(written) - len(disk)} messages only in memory ' \
                                      f'at {t_ns / 1e9:.3f} s'
            assert writer.flushed_messages == len(disk)
        assert on_disk(bag) == written[:last_event], 'the STOP is the last flush'
    with Reader(bag) as reader:
        assert reader.message_count == len(written), 'the clean close is as before'


def test_flush_if_due_flushes_a_quiet_bag(tmp_path):
    bag = tmp_path / 'b'
    with SessionWriter(bag, flush=RECORDER_FLUSH) as writer:
        writer.write(layout.ODOM, T0_NS, F.serialize(F.odometry(T0_NS, Pose2D(0, 0, 0), 0, 0),
                                                     layout.ODOM))
        writer.flush_if_due(T0_NS + 999 * MS)
        assert on_disk(bag) == []
        writer.flush_if_due(T0_NS + 1000 * MS)
        assert len(on_disk(bag)) == 1 and writer.flushed_messages == 1


def test_without_a_policy_the_writer_writes_as_rosbags_does(tmp_path):
    bag = tmp_path / 'b'
    with SessionWriter(bag) as writer:
        for topic, t_ns, data in session(episodes=1)[0]:
            writer.write(topic, t_ns, data)
        assert not (bag / 'metadata.yaml').exists() and on_disk(bag) == []


# --- a killed writer ---------------------------------------------------------------------------
KILLED_WRITER = textwrap.dedent("""
    import os, pickle, signal, sys
    from guide_common.bag_writer import RECORDER_FLUSH, SessionWriter

    episodes = pickle.load(open(sys.argv[3], 'rb'))
    writer = SessionWriter(sys.argv[1], sys.argv[2], flush=RECORDER_FLUSH).open()
    for topic, t_ns, data in [m for ep in episodes for m in ep]:
        writer.write(topic, t_ns, data)
    os.kill(os.getpid(), signal.SIGKILL)
""")


def kill_while_writing(tmp_path, storage, episodes):
    """Write episodes in a process that SIGKILLs itself after the last write; return the bag."""
    import pickle

    script, data, bag = tmp_path / 'w.py', tmp_path / 'msgs.pkl', tmp_path / 'killed'
    script.write_text(KILLED_WRITER)
    data.write_bytes(pickle.dumps(episodes))
    proc = subprocess.run([sys.executable, str(script), str(bag), storage, str(data)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    return bag


def test_a_killed_writer_leaves_the_episodes_before_the_kill_whole(tmp_path):
    whole, in_progress = session(episodes=3), session(episodes=4)[3][:40]
    bag = kill_while_writing(tmp_path, 'mcap', whole + [in_progress])
    with pytest.raises(Exception, match='File end magic is invalid'):
        Reader(bag).open()
    report = Report()
    episodes = list(read_bag(bag, report=report))
    assert [e.episode_id for e in episodes] == [0, 1, 2]
    assert all(e.steps == 12 and e.depth.shape == (13, 60, 80) for e in episodes)
    ((_, ep, reason),) = report.skipped
    assert ep == 3 and 'truncated: the recorder stopped mid-episode' in reason, reason
    ((_, recovered),) = report.recovered
    assert 'the MCAP ends without its summary' in recovered, recovered

    expected = [m for ep in whole for m in ep]
    second = []
    with open(recoverable_mcap(bag), 'rb') as handle:
        try:
            for _, channel, msg in NonSeekingReader(handle).iter_messages(log_time_order=False):
                second.append((channel.topic, msg.log_time, msg.data))
        except McapError:  # the mcap library's reader stops at the end without a footer
            pass
    assert second[:len(expected)] == expected, 'the mcap library reads the same records'
    assert len(second) < len(expected) + len(in_progress)
    assert bag_participants(bag) == {'P00'}
    assert dataset_participants(tmp_path) == {'P00': [bag]}


def test_a_killed_sqlite3_writer_keeps_what_it_committed(tmp_path):
    whole, in_progress = session(episodes=2), session(episodes=3)[2][:40]
    bag = kill_while_writing(tmp_path, 'sqlite3', whole + [in_progress])
    report = Report()
    assert [e.episode_id for e in read_bag(bag, report=report)] == [0, 1]
    ((_, ep, reason),) = report.skipped
    assert ep == 2 and 'never stopped' in reason, reason


# --- a file cut anywhere -----------------------------------------------------------------------
def test_a_bag_cut_at_any_byte_reads_back_a_prefix_of_whole_episodes(tmp_path):
    """Cut a crash-safe MCAP at many bytes (and at each side of every STOP's flush)."""
    bag = tmp_path / 'b'
    stop_spans = []  # (file size before, after) the flush at each STOP
    with SessionWriter(bag, flush=RECORDER_FLUSH) as writer:
        mcap = writer._writer.storage.path
        for ep in session(episodes=3):
            for topic, t_ns, data in ep[:-1]:
                writer.write(topic, t_ns, data)
            writer.flush()
            before = mcap.stat().st_size
            writer.write(*ep[-1])
            stop_spans.append((before, mcap.stat().st_size))
    whole = {e.episode_id: e for e in read_bag(bag)}
    data = mcap.read_bytes()
    cuts = set(np.linspace(0, len(data) - 1, 40).astype(int)) | {
        c + d for span in stop_spans for c in span for d in (-1, 0, 1)}
    seen = set()
    for cut in sorted(c for c in cuts if 0 <= c < len(data)):
        mcap.write_bytes(data[:cut])
        report = Report()
        episodes = list(read_bag(bag, report=report))
        ids = [e.episode_id for e in episodes]
        least = sum(after <= cut for _, after in stop_spans)
        most = sum(before < cut for before, _ in stop_spans)
        assert ids == list(range(len(ids))) and least <= len(ids) <= most, (cut, ids)
        for e in episodes:
            assert np.array_equal(e.action, whole[e.episode_id].action)
            assert np.array_equal(e.depth, whole[e.episode_id].depth)
        assert all('truncated: the recorder stopped mid-episode' in why
                   for _, _, why in report.skipped), report.summary()
        ((_, recovered),) = report.recovered
        assert 'the MCAP ends without its summary' in recovered, (cut, recovered)
        seen.add((len(ids), len(report.skipped)))
    assert {(0, 0), (0, 1), (1, 1), (2, 1), (3, 0)} <= seen, 'cuts in every part of the file'
    os.remove(bag / 'metadata.yaml')
    mcap.write_bytes(data[:stop_spans[1][1]])
    assert [e.episode_id for e in read_bag(bag)] == [0, 1], 'no metadata.yaml: read too'
