"""Dataset reader edges: exact reasons, sampling and staleness boundaries, limits, aborts.

test_dataset_bad_input.py places one fault per episode; this file pins the boundaries a
bug there could move unseen (a sample exactly at the tolerance, a stream exactly at the
staleness limit, two moving commands, equal header stamps, a 20-byte depth message) and
the exact words of each reason. Bags are written message by message, so each test says
exactly what the bag holds.
"""

import json

import numpy as np
import pytest

from guide_common import bag_layout as layout
from guide_common.bag_writer import SessionWriter
from guide_common.dataset import (
    ReadLimits,
    Report,
    _stamp_text,
    find_bags,
    load_traits,
    read_bag,
    read_dataset,
)
from guide_common.depth_codec import COMPRESSED_DEPTH_FORMAT, encode_png
from guide_common.geometry import Pose2D
from guide_common.messages import MessageFactory

MS = 1_000_000
STEP = 250 * MS
T0 = 10_000 * MS
F = MessageFactory()
EV = F.store.types['guide_msgs/msg/EpisodeEvent']
SMALL = encode_png(np.full((60, 80), 800, np.uint16))
FULL = encode_png(np.full((480, 640), 800, np.uint16))


class Bag:
    """Messages of one session, written in the order given."""

    def __init__(self):
        self.messages = []

    def add(self, topic, t, msg):
        self.messages.append((topic, t, msg))

    def event(self, t, kind, ep=0, reason=''):
        self.add(layout.EPISODE, t, F.episode_event(t, kind, ep, 'P00', reason=reason))

    def command(self, t, left=4.0, right=3.5, stop=0.0, stamp=None):
        self.add(layout.WHEEL_CMD, t, F.wheel_command(t if stamp is None else stamp, left,
                                                      right, stop))

    def sensors(self, t, skip=(), force=(-2.0, 0.1), depth=(COMPRESSED_DEPTH_FORMAT, SMALL)):
        x = (t - T0) / 1e10
        if layout.MOCAP_ROBOT not in skip:
            self.add(layout.MOCAP_ROBOT, t, F.pose_stamped(t, Pose2D(x, 0.0, 0.0)))
        if layout.MOCAP_HUMAN not in skip:
            self.add(layout.MOCAP_HUMAN, t, F.pose_stamped(t, Pose2D(x - 0.7, 0.05, 0.0)))
        if layout.HANDLE_FORCE not in skip:
            self.add(layout.HANDLE_FORCE, t, F.wrench(t, force))
        if layout.DEPTH not in skip:
            msg = F.compressed_depth(t, depth[1])
            msg.format = depth[0]
            self.add(layout.DEPTH, t, msg)

    def episode(self, t, steps=4, ep=0, stop_event=True, skip=lambda k: (), command=None):
        """Append a START, steps steps of sensors and commands, a stop command and STOP."""
        self.event(t, EV.START, ep)
        for k in range(steps):
            self.sensors(t, skip(k))
            self.command(t, *(command(k) if command else ()))
            t += STEP
        self.sensors(t, skip(steps))
        self.command(t, 0.0, 0.0, 1.0)
        if stop_event:
            self.event(t, EV.STOP, ep)
        return t + 4 * STEP

    def write(self, path, topics=None):
        with SessionWriter(path, topics=topics) as w:
            for topic, t, msg in self.messages:
                w.write(topic, t, F.serialize(msg, topic))
        return path


def read(path, **kwargs):
    report = Report()
    episodes = list(read_bag(path, report=report, **kwargs))
    return episodes, report


def reason_of(report):
    ((_, _, reason),) = report.skipped
    return reason


def test_two_moving_commands_make_an_episode_and_one_does_not(tmp_path):
    bag = Bag()
    t = bag.episode(T0, steps=2)
    bag.episode(t, steps=1, ep=1)
    episodes, report = read(bag.write(tmp_path / 'b'))
    assert [e.episode_id for e in episodes] == [0] and episodes[0].steps == 2
    assert reason_of(report) == f'{tmp_path / "b"}: {layout.WHEEL_CMD}: fewer than two moving ' \
                                'commands'


def test_equal_header_stamps_are_steps_out_of_order(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(4):
        bag.sensors(T0 + k * STEP)
        bag.command(T0 + k * STEP, stamp=T0 + min(k, 2) * STEP)
    bag.sensors(T0 + 4 * STEP)
    bag.command(T0 + 4 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 4 * STEP, EV.STOP)
    episodes, report = read(bag.write(tmp_path / 'b'))
    assert episodes == []
    assert reason_of(report).endswith(f'{layout.WHEEL_CMD} steps out of order: header stamp '
                                      '10.500 s follows 10.500 s')


def test_an_abort_skips_its_episode_and_reading_goes_on(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START, 0)
    for k in range(3):
        bag.sensors(T0 + k * STEP)
        bag.command(T0 + k * STEP)
    bag.event(T0 + 3 * STEP, EV.ABORT, 0, reason='operator stop')
    bag.episode(T0 + 8 * STEP, ep=1)
    episodes, report = read(bag.write(tmp_path / 'b'))
    assert [e.episode_id for e in episodes] == [1]
    assert reason_of(report) == f'{tmp_path / "b"}: {layout.EPISODE} at 10.750 s: aborted: ' \
                                'operator stop'
    assert report.skipped[0][:2] == (str(tmp_path / 'b'), 0)


def test_a_stream_missing_from_an_episode_is_named_even_without_depth(tmp_path):
    bag = Bag()
    bag.episode(T0, skip=lambda k: (layout.MOCAP_HUMAN,))
    episodes, report = read(bag.write(tmp_path / 'b'), depth_transform=False)
    assert episodes == []
    assert reason_of(report).endswith(f'no {layout.MOCAP_HUMAN} messages in the episode')


def test_motion_after_a_stop_names_the_first_stop(tmp_path):
    stops = {1: (0.0, 0.0, 1.0), 2: (0.0, 0.0, 0.9)}
    bag = Bag()
    bag.episode(T0, steps=5, command=lambda k: stops.get(k, (4.0, 3.5, 0.0)))
    episodes, report = read(bag.write(tmp_path / 'b'))
    assert reason_of(report).endswith(f'{layout.WHEEL_CMD} at 10.750 s: motion after a stop '
                                      'command at 10.250 s inside the episode (a step would '
                                      'span the stop)')


@pytest.mark.parametrize('data, words', [
    (SMALL[:19], 'compressedDepth data too short (19 bytes)'),
    (SMALL[:10], 'compressedDepth data too short (10 bytes)'),
    (SMALL[:12] + b'\x89PNG\r\n\x1a\x00' + SMALL[20:], 'corrupt compressedDepth header (no PNG '
                                                        'after it)'),
])
def test_short_or_signature_less_depth_is_named(tmp_path, data, words):
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(3):
        bag.sensors(T0 + k * STEP, depth=(COMPRESSED_DEPTH_FORMAT, data if k == 1 else SMALL))
        bag.command(T0 + k * STEP)
    bag.sensors(T0 + 3 * STEP)
    bag.command(T0 + 3 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 3 * STEP, EV.STOP)
    episodes, report = read(bag.write(tmp_path / 'b'))
    assert reason_of(report).endswith(f'{layout.DEPTH} at 10.250 s: {words}')


def test_a_twenty_byte_depth_message_passes_the_header_check(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(3):
        bag.sensors(T0 + k * STEP, depth=(COMPRESSED_DEPTH_FORMAT, SMALL[:20] if k == 1
                                          else SMALL))
        bag.command(T0 + k * STEP)
    bag.sensors(T0 + 3 * STEP)
    bag.command(T0 + 3 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 3 * STEP, EV.STOP)
    _, report = read(bag.write(tmp_path / 'b'))
    assert 'too short' not in reason_of(report) and f'{layout.DEPTH} at 10.250 s' in \
        reason_of(report)


def depth_episode(tmp_path, frames):
    bag = Bag()
    bag.event(T0, EV.START)
    for k, data in enumerate(frames):
        bag.sensors(T0 + k * STEP, depth=(COMPRESSED_DEPTH_FORMAT, data))
        bag.command(T0 + k * STEP)
    bag.sensors(T0 + len(frames) * STEP)
    bag.command(T0 + len(frames) * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + len(frames) * STEP, EV.STOP)
    return read(bag.write(tmp_path / 'b'))


def test_depth_size_reasons_give_width_by_height(tmp_path):
    _, report = depth_episode(tmp_path, [SMALL, FULL, SMALL])
    assert reason_of(report).endswith(f'{layout.DEPTH} at 10.250 s: image 640 x 480 inside an '
                                      'episode of 80 x 60')
    odd = encode_png(np.full((30, 40), 800, np.uint16))
    _, report = depth_episode(tmp_path / 'odd', [odd, odd])
    assert reason_of(report).endswith('image 40 x 30, expected 640 x 480, 80 x 60')


def test_a_three_channel_image_is_named(tmp_path):
    import cv2

    png = cv2.imencode('.png', np.full((60, 80, 3), 800, np.uint16))[1].tobytes()
    _, report = depth_episode(tmp_path, [SMALL, SMALL[:12] + png])
    assert reason_of(report).endswith('a 3-channel image, expected one channel (16UC1)')


def sampled_episode(tmp_path, extra, skip=()):
    """One 4-step episode with force sampled from `extra` (t, force) messages only."""
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(4):
        bag.sensors(T0 + k * STEP, skip=(layout.HANDLE_FORCE,) + tuple(skip))
        bag.command(T0 + k * STEP)
    for t, force in extra:
        bag.add(layout.HANDLE_FORCE, t, F.wrench(t, force))
    bag.sensors(T0 + 4 * STEP, skip=(layout.HANDLE_FORCE,))
    bag.command(T0 + 4 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 4 * STEP, EV.STOP)
    bag.messages.sort(key=lambda m: m[1])
    return read(bag.write(tmp_path / 'b'))


def test_a_sample_exactly_at_the_tolerance_is_taken(tmp_path):
    extra = [(T0 + k * STEP, (float(k), 0.0)) for k in range(5)]
    extra.append((T0 + 2 * STEP + 60 * MS, (9.0, 0.0)))
    episodes, report = sampled_episode(tmp_path, extra)
    assert not report.skipped
    assert episodes[0].force[:, 0].tolist() == [0.0, 1.0, 9.0, 3.0, 4.0]


def test_a_stream_exactly_at_the_staleness_limit_is_kept(tmp_path):
    extra = [(T0, (1.0, 0.0)), (T0 + 3 * STEP - 600 * MS, (2.0, 0.0)),
             (T0 + 4 * STEP, (3.0, 0.0))]
    episodes, report = sampled_episode(tmp_path, extra)
    assert not report.skipped and episodes[0].force[:, 0].tolist() == [1.0, 2.0, 2.0, 2.0, 3.0]


def test_a_drop_out_names_its_length_and_time(tmp_path):
    _, report = sampled_episode(tmp_path, [(T0 + 4 * STEP - 1_005_000_001, (1.0, 0.0))])
    assert reason_of(report).endswith(f'{layout.HANDLE_FORCE} dropped out: 1.01 s without a '
                                      'message at 11.000 s')


def test_a_stream_that_starts_late_is_named_with_the_first_boundary(tmp_path):
    extra = [(T0 + STEP + 50 * MS, (1.0, 0.0)), (T0 + 4 * STEP, (2.0, 0.0))]
    _, report = sampled_episode(tmp_path, extra)
    assert reason_of(report).endswith(f'{layout.HANDLE_FORCE} has no message before 10.000 s')


def test_read_dataset_passes_its_limits_and_filters_participants(tmp_path):
    bag = Bag()
    bag.episode(T0)
    bag.write(tmp_path / 'one' / 'b')
    report = Report()
    assert list(read_dataset(tmp_path, report=report, limits=ReadLimits(depth_shapes=((1, 1),)))) \
        == [] and len(report.skipped) == 1
    assert [e.participant_id for e in read_dataset(tmp_path, participants={'P00'})] == ['P00']
    assert list(read_dataset(tmp_path, participants={'P01'})) == []
    assert find_bags(tmp_path / 'one' / 'b') == [tmp_path / 'one' / 'b']


def test_read_dataset_names_every_root_without_bags(tmp_path):
    (tmp_path / 'a').mkdir()
    (tmp_path / 'b').mkdir()
    with pytest.raises(Exception, match=f'^no rosbag2 bags under {tmp_path / "a"}, '
                                        f'{tmp_path / "b"}$'):
        list(read_dataset([tmp_path / 'a', tmp_path / 'b']))


def test_load_traits_is_none_without_a_participants_file(tmp_path):
    assert load_traits(tmp_path) is None
    (tmp_path / 'participants.json').write_text(json.dumps({'participants': {}}))
    assert load_traits(tmp_path) == {'participants': {}}


def test_read_limits_bounds_and_messages():
    assert ReadLimits(max_episode_s=0.5).max_episode_s == 0.5
    assert ReadLimits(depth_shapes=[[1, 80], (60.0, 1)]).depth_shapes == ((1, 80), (60, 1))
    with pytest.raises(ValueError, match='^max_episode_s must be finite and > 0, not 0.0$'):
        ReadLimits(max_episode_s=0.0)
    with pytest.raises(ValueError, match=r'^depth_shapes must be \(height, width\) pairs, not '
                                         r'\(\(0, 80\),\)$'):
        ReadLimits(depth_shapes=((0, 80),))


def test_report_summary_lists_each_skip_on_its_own_line():
    report = Report(episodes=2, steps=30)
    report.skip('a', 1, 'why one')
    report.skip('b', 4, 'why two')
    assert report.summary() == ('2 episodes (30 steps) read, 2 skipped\n'
                                '  skipped a episode 1: why one\n'
                                '  skipped b episode 4: why two')


def test_an_episode_reads_back_as_written(tmp_path):
    bag = Bag()
    bag.episode(T0, steps=4)
    path = bag.write(tmp_path / 'b')
    report = Report()
    (e,) = read_bag(path, report=report)
    assert (e.bag, e.participant_id, e.episode_id, e.steps) == (str(path), 'P00', 0, 4)
    assert (report.episodes, report.steps) == (1, 4)
    assert e.action.tolist() == [[4.0, 3.5]] * 4
    assert e.time_s.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    np.testing.assert_allclose(e.robot_motion, [[0.025, 0.0, 0.0]] * 4, atol=1e-12)
    np.testing.assert_allclose(e.relative_pose, [[-0.7, 0.05, 0.0]] * 5, atol=1e-12)
    np.testing.assert_allclose(e.force, [[-2.0, 0.1]] * 5)
    np.testing.assert_allclose(e.robot_pose[:, 0], 0.025 * np.arange(5), atol=1e-12)
    np.testing.assert_allclose(e.human_pose[:, :2], [[0.025 * k - 0.7, 0.05] for k in range(5)],
                               atol=1e-12)
    assert e.depth.shape == (5, 60, 80) and e.depth.dtype == np.uint16
    (small,) = read_bag(path, depth_transform=lambda im: im[:2, :3].astype(np.float32))
    assert small.depth.shape == (5, 2, 3) and small.depth.dtype == np.float32
    (none,) = read_bag(path, depth_transform=False)
    assert none.depth is None


def test_a_folder_that_is_not_a_bag_cannot_be_opened(tmp_path):
    (tmp_path / 'x').mkdir()
    (tmp_path / 'x' / 'metadata.yaml').write_text('not: a bag')
    with pytest.raises(Exception, match=f'^{tmp_path / "x"}: cannot open the bag \\(\\w+Error: '):
        list(read_bag(tmp_path / 'x'))


def test_a_bag_without_episodes_is_not_a_session(tmp_path):
    bag = Bag()
    bag.sensors(T0, skip=(layout.DEPTH,))
    topics = {t: layout.TOPICS[t] for t in (layout.MOCAP_ROBOT, layout.MOCAP_HUMAN,
                                            layout.HANDLE_FORCE)}
    with pytest.raises(Exception, match=f'^{tmp_path / "b"}: not a guide session bag: no '
                                        f'{layout.EPISODE}, {layout.WHEEL_CMD}$'):
        list(read_bag(bag.write(tmp_path / 'b', topics)))


def test_a_truncated_bag_cannot_be_opened(tmp_path):
    bag = Bag()
    bag.episode(T0, steps=8)
    path = bag.write(tmp_path / 'b')
    (mcap,) = path.glob('*.mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    with pytest.raises(Exception, match=f'^{path}: cannot open the bag '):
        list(read_bag(path))


def test_times_are_written_in_seconds_to_the_millisecond():
    assert _stamp_text(1_700_000_000_123_000_000) == '1700000000.123 s'


def test_an_episode_of_exactly_the_maximum_length_is_kept(tmp_path):
    bag = Bag()
    bag.episode(T0, steps=4)                         # START at 10 s, STOP at exactly 11 s
    episodes, report = read(bag.write(tmp_path / 'a'), limits=ReadLimits(max_episode_s=1.0))
    assert len(episodes) == 1 and not report.skipped
    late = Bag()
    late.episode(T0, steps=4, stop_event=False)
    late.event(T0 + 4 * STEP + 1, EV.STOP)           # one nanosecond past the maximum
    episodes, report = read(late.write(tmp_path / 'b'), limits=ReadLimits(max_episode_s=1.0))
    assert episodes == [] and 'no STOP 1 s after START' in reason_of(report)


def test_the_report_counts_every_episode_and_step(tmp_path):
    bag = Bag()
    t = bag.episode(T0, steps=3)
    bag.episode(t, steps=5, ep=1)
    _, report = read(bag.write(tmp_path / 'b'))
    assert (report.episodes, report.steps) == (2, 8)


def test_a_bag_cut_short_says_so(tmp_path):
    bag = Bag()
    bag.episode(T0, stop_event=False)
    _, report = read(bag.write(tmp_path / 'b'))
    assert reason_of(report) == (f'{tmp_path / "b"}: {layout.EPISODE} after START at 10.000 s: '
                                 'the episode never stopped (recording cut short?)')


def test_a_non_finite_pose_names_its_topic_and_time(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(4):
        bag.sensors(T0 + k * STEP)
        if k == 2:
            bag.add(layout.MOCAP_ROBOT, T0 + k * STEP,
                    F.pose_stamped(T0 + k * STEP, Pose2D(float('nan'), 0.0, 0.0)))
        bag.command(T0 + k * STEP)
    bag.sensors(T0 + 4 * STEP)
    bag.command(T0 + 4 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 4 * STEP, EV.STOP)
    _, report = read(bag.write(tmp_path / 'b'))
    assert reason_of(report).endswith(f'non-finite {layout.MOCAP_ROBOT} value at 10.500 s')


@pytest.mark.parametrize('topic', [layout.MOCAP_ROBOT, layout.MOCAP_HUMAN, layout.DEPTH])
def test_each_stream_that_drops_out_is_named(tmp_path, topic):
    bag = Bag()
    bag.episode(T0, steps=4, skip=lambda k: (topic,) if 1 <= k <= 3 else ())
    _, report = read(bag.write(tmp_path / 'b'))
    assert reason_of(report).endswith(f'{topic} dropped out: 0.75 s without a message at '
                                      '10.750 s')


def test_header_stamps_one_nanosecond_apart_are_in_order(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(4):
        bag.sensors(T0 + k * STEP)
        bag.command(T0 + k * STEP, stamp=T0 + k)
    bag.sensors(T0 + 4 * STEP)
    bag.command(T0 + 4 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 4 * STEP, EV.STOP)
    episodes, report = read(bag.write(tmp_path / 'b'))
    assert len(episodes) == 1 and not report.skipped


def collected(tmp_path, ids, listed=('P00', 'P01')):
    """Write a collected dataset: one bag per id, participants.json listing `listed`."""
    for pid in ids:
        bag = Bag()
        bag.add(layout.EPISODE, T0, F.episode_event(T0, EV.START, 0, pid))
        for k in range(3):
            bag.sensors(T0 + k * STEP)
            bag.command(T0 + k * STEP)
        bag.sensors(T0 + 3 * STEP)
        bag.command(T0 + 3 * STEP, 0.0, 0.0, 1.0)
        bag.add(layout.EPISODE, T0 + 3 * STEP, F.episode_event(T0 + 3 * STEP, EV.STOP, 0, pid))
        bag.write(tmp_path / pid)
    (tmp_path / 'participants.json').write_text(json.dumps(
        {'participants': {pid: {} for pid in listed}}))


def test_collected_participant_is_a_listed_bag_name(tmp_path):
    from guide_common.dataset import collected_participant

    collected(tmp_path, ['P00', 'P02'])
    listed = {}
    assert collected_participant(tmp_path / 'P00', listed) == 'P00'
    assert listed == {tmp_path: {'P00', 'P01'}}
    assert collected_participant(tmp_path / 'P02', listed) is None, 'not listed'
    assert collected_participant(tmp_path / 'P00') == 'P00'
    (tmp_path / 'participants.json').write_text('[1, 2]')
    assert collected_participant(tmp_path / 'P00') is None
    (tmp_path / 'participants.json').write_text(json.dumps({'participants': ['P00']}))
    assert collected_participant(tmp_path / 'P00') is None, 'not a dict of traits'


def test_bag_and_dataset_participants(tmp_path):
    from guide_common.dataset import DatasetError, bag_participants, dataset_participants

    collected(tmp_path / 'set', ['P00', 'P01'])
    live = tmp_path / 'live'
    live.mkdir()
    collected(live, ['P05', 'P03'], listed=())
    assert bag_participants(tmp_path / 'set' / 'P01') == {'P01'}
    assert bag_participants(live / 'P05') == {'P05'}, 'read from its /episode events'
    assert dataset_participants([tmp_path / 'set', live]) == {
        'P00': [tmp_path / 'set' / 'P00'], 'P01': [tmp_path / 'set' / 'P01'],
        'P03': [live / 'P03'], 'P05': [live / 'P05']}
    assert list(dataset_participants(live)) == ['P03', 'P05']
    (tmp_path / 'empty').mkdir()
    with pytest.raises(DatasetError, match=f'^no rosbag2 bags under {tmp_path / "empty"}$'):
        dataset_participants(tmp_path / 'empty')
    (live / 'P05' / 'metadata.yaml').write_text('not: a bag')
    with pytest.raises(DatasetError, match=f'^{live / "P05"}: cannot read the bag \\(\\w+'):
        bag_participants(live / 'P05')


def test_read_dataset_filters_collected_bags_before_opening_them(tmp_path):
    collected(tmp_path, ['P00', 'P01'])
    (tmp_path / 'P01' / 'metadata.yaml').write_text('not: a bag')   # never opened for P00
    episodes = list(read_dataset(tmp_path, participants=['P00'], show_progress=False))
    assert [e.participant_id for e in episodes] == ['P00']
    with pytest.raises(Exception, match='cannot open the bag'):
        list(read_dataset(tmp_path, show_progress=False))


def test_over_bags_shows_progress_only_on_a_terminal(monkeypatch, capsys):
    import sys

    from guide_common.dataset import _over_bags

    assert list(_over_bags([1, 2], True)) == [1, 2]
    monkeypatch.setattr(sys.stderr, 'isatty', lambda: True)
    assert list(_over_bags([1, 2], False)) == [1, 2]
    assert capsys.readouterr().err == ''
    assert list(_over_bags([1, 2], True)) == [1, 2]
    assert 'reading bags' in capsys.readouterr().err
