"""The dataset reader refuses bad data: each fault is a skipped episode whose reason names it.

The bags are synthetic, written here with the session writer: write_bag writes whole
sessions, so each test places exactly one fault in one episode and checks that only that
episode is skipped, with a reason naming the bag, the topic and the time; Bag writes
message by message, so a test says exactly what the bag holds, for the boundaries (a sample
exactly at the tolerance, a stream exactly at the staleness limit, two moving commands,
equal header stamps, a 20-byte depth message) and the exact words of each reason. Reading
a whole dataset: its limits, its participant filter and its report.
"""

import json
import re

import cv2
import numpy as np
import pytest

from guide_common import bag_layout as layout
from guide_common import paper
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

STEP_NS = int(paper.STEP_S * 1e9)


START_NS = 10 * 10 ** 9


TIME = re.compile(r'\d+\.\d{3} s')


def depth_frame(shape=(60, 80)):
    return encode_png(np.full(shape, 800, np.uint16))


GOOD_DEPTH = depth_frame()


def write_bag(path, episodes=2, steps=12, command=None, depth=None, events=None, gap_steps=4):
    """Write a session; command(ep, k) -> (left, right, stop), depth(ep, k) -> (format, data).

    events(ep) -> (send START, send STOP) for each episode (default: both); steps is a
    number of steps or a function of the episode.
    """
    f = MessageFactory()
    t = START_NS
    ev = f.store.types['guide_msgs/msg/EpisodeEvent']
    with SessionWriter(path) as w:
        def state(ep, k, t):
            x = 0.01 * k
            w.write(layout.MOCAP_ROBOT, t, f.serialize(f.pose_stamped(t, Pose2D(x, 0.0, 0.0)),
                                                       layout.MOCAP_ROBOT))
            w.write(layout.MOCAP_HUMAN, t, f.serialize(
                f.pose_stamped(t, Pose2D(x - 0.7, 0.05, 0.0)), layout.MOCAP_HUMAN))
            w.write(layout.HANDLE_FORCE, t, f.serialize(f.wrench(t, (-2.0, 0.1)),
                                                        layout.HANDLE_FORCE))
            fmt, data = depth(ep, k) if depth else (COMPRESSED_DEPTH_FORMAT, GOOD_DEPTH)
            msg = f.compressed_depth(t, data)
            msg.format = fmt
            w.write(layout.DEPTH, t, f.serialize(msg, layout.DEPTH))

        for ep in range(episodes):
            start, stop = events(ep) if events else (True, True)
            if start:
                w.write(layout.EPISODE, t, f.serialize(f.episode_event(t, ev.START, ep, 'P00'),
                                                       layout.EPISODE))
            for k in range(steps(ep) if callable(steps) else steps):
                state(ep, k, t)
                left, right, stop_degree = command(ep, k) if command else (4.0, 3.5, 0.0)
                w.write(layout.WHEEL_CMD, t, f.serialize(
                    f.wheel_command(t, left, right, stop_degree), layout.WHEEL_CMD))
                t += STEP_NS
            state(ep, k + 1, t)
            w.write(layout.WHEEL_CMD, t, f.serialize(f.wheel_command(t, 0.0, 0.0, 1.0),
                                                     layout.WHEEL_CMD))
            if stop:
                w.write(layout.EPISODE, t, f.serialize(f.episode_event(t, ev.STOP, ep, 'P00'),
                                                       layout.EPISODE))
            t += gap_steps * STEP_NS
    return path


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


def read_episodes(path, **kwargs):
    """Return the episodes of the bag at path and the reader's report."""
    report = Report()
    episodes = list(read_bag(path, report=report, **kwargs))
    return episodes, report


def read(path, **kwargs):
    """Return the ids of the episodes read, the reader's report and the episodes."""
    episodes, report = read_episodes(path, **kwargs)
    return [e.episode_id for e in episodes], report, episodes


def only_skip(report, episode_id, *needles):
    """Assert that one episode was skipped, with a reason naming the bag, a time and needles."""
    ((bag, ep, reason),) = report.skipped
    assert ep == episode_id, reason
    assert bag in reason, reason
    assert TIME.search(reason), reason
    for needle in needles:
        assert needle in reason, reason
    return reason


def reason_of(report):
    ((_, _, reason),) = report.skipped
    return reason


# --- sessions and episodes ------------------------------------------------------------
def test_a_clean_synthetic_session_reads_back_whole(tmp_path):
    ids, report, episodes = read(write_bag(tmp_path / 'clean'))
    assert ids == [0, 1] and not report.skipped
    assert all(e.steps == 12 and e.depth.shape == (13, 60, 80) for e in episodes)
    assert np.allclose(np.diff(episodes[0].time_s), paper.STEP_S)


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


def test_two_moving_commands_make_an_episode_and_one_does_not(tmp_path):
    bag = Bag()
    t = bag.episode(T0, steps=2)
    bag.episode(t, steps=1, ep=1)
    episodes, report = read_episodes(bag.write(tmp_path / 'b'))
    assert [e.episode_id for e in episodes] == [0] and episodes[0].steps == 2
    assert reason_of(report) == f'{tmp_path / "b"}: {layout.WHEEL_CMD}: fewer than two moving ' \
                                'commands'


def test_an_episode_without_stop_at_the_end_of_the_bag_is_not_kept(tmp_path):
    bag = write_bag(tmp_path / 'cut', episodes=3, events=lambda ep: (True, ep != 2))
    ids, report, _ = read(bag)
    assert ids == [0, 1]
    only_skip(report, 2, layout.EPISODE, 'never stopped')


def test_a_bag_cut_short_says_so(tmp_path):
    bag = Bag()
    bag.episode(T0, stop_event=False)
    _, report = read_episodes(bag.write(tmp_path / 'b'))
    assert reason_of(report) == (f'{tmp_path / "b"}: {layout.EPISODE} after START at 10.000 s: '
                                 'the episode never stopped (recording cut short?)')


def test_start_followed_by_start_drops_the_first_and_keeps_nothing_of_it(tmp_path):
    bag = write_bag(tmp_path / 'restart', episodes=3, events=lambda ep: (True, ep != 0))
    ids, report, episodes = read(bag)
    assert ids == [1, 2]
    only_skip(report, 0, layout.EPISODE, 'no STOP before the next START')
    # Nothing of episode 0 leaks into episode 1: it holds its own 12 steps only.
    assert episodes[0].steps == 12 and episodes[0].time_s[-1] == pytest.approx(3.0)


def test_stop_without_start_is_ignored(tmp_path):
    bag = write_bag(tmp_path / 'orphan', episodes=2, events=lambda ep: (ep != 0, True))
    ids, report, _ = read(bag)
    assert ids == [1] and not report.skipped


def test_an_abort_skips_its_episode_and_reading_goes_on(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START, 0)
    for k in range(3):
        bag.sensors(T0 + k * STEP)
        bag.command(T0 + k * STEP)
    bag.event(T0 + 3 * STEP, EV.ABORT, 0, reason='operator stop')
    bag.episode(T0 + 8 * STEP, ep=1)
    episodes, report = read_episodes(bag.write(tmp_path / 'b'))
    assert [e.episode_id for e in episodes] == [1]
    assert reason_of(report) == f'{tmp_path / "b"}: {layout.EPISODE} at 10.750 s: aborted: ' \
                                'operator stop'
    assert report.skipped[0][:2] == (str(tmp_path / 'b'), 0)


def test_motion_after_a_stop_names_the_first_stop(tmp_path):
    stops = {1: (0.0, 0.0, 1.0), 2: (0.0, 0.0, 0.9)}
    bag = Bag()
    bag.episode(T0, steps=5, command=lambda k: stops.get(k, (4.0, 3.5, 0.0)))
    episodes, report = read_episodes(bag.write(tmp_path / 'b'))
    assert reason_of(report).endswith(f'{layout.WHEEL_CMD} at 10.750 s: motion after a stop '
                                      'command at 10.250 s inside the episode (a step would '
                                      'span the stop)')


def test_an_episode_longer_than_the_maximum_is_dropped_as_soon_as_it_exceeds_it(tmp_path):
    # Episode 0 never stops and runs 10 s; the maximum is 4 s; episode 1 takes 3 s.
    bag = write_bag(tmp_path / 'long', episodes=2, steps=lambda ep: 40 if ep == 0 else 12,
                    events=lambda ep: (True, ep != 0))
    report = Report()
    reader = read_bag(bag, report=report, limits=ReadLimits(max_episode_s=4.0))
    first = next(reader)
    assert first.episode_id == 1
    reason = only_skip(report, 0, 'no STOP 4 s after START')
    dropped_at = float(reason.split(' at ')[1].split(' s')[0])
    assert dropped_at <= START_NS / 1e9 + 4.0 + paper.STEP_S, 'dropped at the limit, not later'
    assert list(reader) == []


def test_a_stopped_episode_longer_than_the_maximum_is_dropped_too(tmp_path):
    bag = write_bag(tmp_path / 'long', episodes=2, steps=12)
    ids, report, _ = read(bag, limits=ReadLimits(max_episode_s=2.0))
    assert ids == [] and len(report.skipped) == 2


def test_an_episode_of_exactly_the_maximum_length_is_kept(tmp_path):
    bag = Bag()
    bag.episode(T0, steps=4)                         # START at 10 s, STOP at exactly 11 s
    episodes, report = read_episodes(bag.write(tmp_path / 'a'),
                                     limits=ReadLimits(max_episode_s=1.0))
    assert len(episodes) == 1 and not report.skipped
    late = Bag()
    late.episode(T0, steps=4, stop_event=False)
    late.event(T0 + 4 * STEP + 1, EV.STOP)           # one nanosecond past the maximum
    episodes, report = read_episodes(late.write(tmp_path / 'b'),
                                     limits=ReadLimits(max_episode_s=1.0))
    assert episodes == [] and 'no STOP 1 s after START' in reason_of(report)


def test_equal_header_stamps_are_steps_out_of_order(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(4):
        bag.sensors(T0 + k * STEP)
        bag.command(T0 + k * STEP, stamp=T0 + min(k, 2) * STEP)
    bag.sensors(T0 + 4 * STEP)
    bag.command(T0 + 4 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 4 * STEP, EV.STOP)
    episodes, report = read_episodes(bag.write(tmp_path / 'b'))
    assert episodes == []
    assert reason_of(report).endswith(f'{layout.WHEEL_CMD} steps out of order: header stamp '
                                      '10.500 s follows 10.500 s')


def test_header_stamps_one_nanosecond_apart_are_in_order(tmp_path):
    bag = Bag()
    bag.event(T0, EV.START)
    for k in range(4):
        bag.sensors(T0 + k * STEP)
        bag.command(T0 + k * STEP, stamp=T0 + k)
    bag.sensors(T0 + 4 * STEP)
    bag.command(T0 + 4 * STEP, 0.0, 0.0, 1.0)
    bag.event(T0 + 4 * STEP, EV.STOP)
    episodes, report = read_episodes(bag.write(tmp_path / 'b'))
    assert len(episodes) == 1 and not report.skipped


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


def test_a_truncated_bag_is_read_up_to_its_cut_and_reported(tmp_path):
    """Without a flush policy the whole episode is one chunk: nothing of it is whole."""
    bag = Bag()
    bag.episode(T0, steps=8)
    path = bag.write(tmp_path / 'b')
    (mcap,) = path.glob('*.mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    episodes, report = read_episodes(path)
    assert episodes == [] and report.skipped == []
    ((bag_name, what),) = report.recovered
    assert bag_name == str(path) and what.startswith('0 messages; the MCAP ends without its '
                                                      'summary, inside a record'), what


# --- depth ---------------------------------------------------------------------------
def test_the_full_camera_size_is_accepted(tmp_path):
    full = depth_frame((480, 640))
    ids, report, _ = read(write_bag(tmp_path / 'full', episodes=1, steps=3,
                                    depth=lambda ep, k: (COMPRESSED_DEPTH_FORMAT, full)))
    assert ids == [0] and not report.skipped


def three_channel_png():
    ok, png = cv2.imencode('.png', np.full((60, 80, 3), 800, np.uint16))
    assert ok
    return GOOD_DEPTH[:12] + png.tobytes()


def corrupt_header():
    return (7).to_bytes(4, 'little') + GOOD_DEPTH[4:]


DEPTH_FAULTS = {
    # every frame of the episode at half size: consistent, but not what the camera records
    'half_size': (lambda k: (COMPRESSED_DEPTH_FORMAT, depth_frame((30, 40))), 'image 40 x 30'),
    'half_camera_size': (lambda k: (COMPRESSED_DEPTH_FORMAT, depth_frame((240, 320))),
                         'image 320 x 240'),
    'one_frame_other_size': (lambda k: (COMPRESSED_DEPTH_FORMAT, depth_frame((480, 640))
                                        if k == 5 else GOOD_DEPTH), 'inside an episode'),
    'three_channels': (lambda k: (COMPRESSED_DEPTH_FORMAT, three_channel_png()),
                       '3-channel'),
    'corrupt_header': (lambda k: (COMPRESSED_DEPTH_FORMAT, corrupt_header() if k == 3
                                  else GOOD_DEPTH), 'corrupt compressedDepth header'),
    'no_header': (lambda k: (COMPRESSED_DEPTH_FORMAT, GOOD_DEPTH[12:]),
                  'corrupt compressedDepth header'),
    'nan_header': (lambda k: (COMPRESSED_DEPTH_FORMAT, GOOD_DEPTH[:4] + b'\x00\x00\xc0\x7f'
                              + GOOD_DEPTH[8:]), 'corrupt compressedDepth header'),
    'foreign_format': (lambda k: ('16UC1; compressedDepth rvl', GOOD_DEPTH), "format '16UC1"),
    'plain_png_format': (lambda k: ('png', GOOD_DEPTH), "format 'png'"),
    'eight_bit_png': (lambda k: (COMPRESSED_DEPTH_FORMAT, GOOD_DEPTH[:12] + cv2.imencode(
        '.png', np.full((60, 80), 8, np.uint8))[1].tobytes()), 'not a 16-bit PNG'),
}


@pytest.mark.parametrize('fault', sorted(DEPTH_FAULTS))
def test_wrong_depth_skips_the_episode_with_a_reason(tmp_path, fault):
    make, needle = DEPTH_FAULTS[fault]
    bag = write_bag(tmp_path / fault, depth=lambda ep, k: make(k) if ep == 1 else
                    (COMPRESSED_DEPTH_FORMAT, GOOD_DEPTH))
    ids, report, _ = read(bag)
    assert ids == [0]
    only_skip(report, 1, layout.DEPTH, needle)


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
    episodes, report = read_episodes(bag.write(tmp_path / 'b'))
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
    _, report = read_episodes(bag.write(tmp_path / 'b'))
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
    return read_episodes(bag.write(tmp_path / 'b'))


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


def test_depth_checks_do_not_apply_when_depth_is_not_read(tmp_path):
    bag = write_bag(tmp_path / 'half', depth=lambda ep, k: (COMPRESSED_DEPTH_FORMAT,
                                                            depth_frame((30, 40))))
    ids, report, _ = read(bag, depth_transform=False)
    assert ids == [0, 1] and not report.skipped


def test_other_depth_sizes_are_accepted_when_configured(tmp_path):
    bag = write_bag(tmp_path / 'half', depth=lambda ep, k: (COMPRESSED_DEPTH_FORMAT,
                                                            depth_frame((30, 40))))
    ids, report, _ = read(bag, limits=ReadLimits(depth_shapes=((30, 40),)))
    assert ids == [0, 1] and not report.skipped


# --- sampling the streams -------------------------------------------------------------
def test_a_stream_missing_from_an_episode_is_named_even_without_depth(tmp_path):
    bag = Bag()
    bag.episode(T0, skip=lambda k: (layout.MOCAP_HUMAN,))
    episodes, report = read_episodes(bag.write(tmp_path / 'b'), depth_transform=False)
    assert episodes == []
    assert reason_of(report).endswith(f'no {layout.MOCAP_HUMAN} messages in the episode')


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
    return read_episodes(bag.write(tmp_path / 'b'))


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


@pytest.mark.parametrize('topic', [layout.MOCAP_ROBOT, layout.MOCAP_HUMAN, layout.DEPTH])
def test_each_stream_that_drops_out_is_named(tmp_path, topic):
    bag = Bag()
    bag.episode(T0, steps=4, skip=lambda k: (topic,) if 1 <= k <= 3 else ())
    _, report = read_episodes(bag.write(tmp_path / 'b'))
    assert reason_of(report).endswith(f'{topic} dropped out: 0.75 s without a message at '
                                      '10.750 s')


def test_a_stream_that_starts_late_is_named_with_the_first_boundary(tmp_path):
    extra = [(T0 + STEP + 50 * MS, (1.0, 0.0)), (T0 + 4 * STEP, (2.0, 0.0))]
    _, report = sampled_episode(tmp_path, extra)
    assert reason_of(report).endswith(f'{layout.HANDLE_FORCE} has no message before 10.000 s')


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
    _, report = read_episodes(bag.write(tmp_path / 'b'))
    assert reason_of(report).endswith(f'non-finite {layout.MOCAP_ROBOT} value at 10.500 s')


# --- commands and limits --------------------------------------------------------------
NAN = float('nan')


COMMAND_FAULTS = {
    # a NaN stop degree used to drop the step silently: the step before then spanned 0.5 s
    'nan_stop_degree': ((4.0, 3.5, NAN), 'non-finite command'),
    'inf_wheel': ((float('inf'), 3.5, 0.0), 'non-finite command'),
    'nan_wheel': ((4.0, NAN, 0.0), 'non-finite command'),
    'negative_stop_degree': ((4.0, 3.5, -0.1), 'stop_degree -0.1 outside [0, 1]'),
    'stop_degree_above_one': ((4.0, 3.5, 1.5), 'stop_degree 1.5 outside [0, 1]'),
    'wheel_40_radps': ((40.0, 3.5, 0.0), 'out-of-range command (left=40.000'),
    'right_wheel_over_limit': ((4.0, 10.01, 0.0), 'limit 10.0 rad/s'),
    'left_wheel_reverse_over_limit': ((-10.5, 3.5, 0.0), 'limit 10.0 rad/s'),
    'stop_then_motion': ((0.0, 0.0, 1.0), 'motion after a stop command'),
}


@pytest.mark.parametrize('fault', sorted(COMMAND_FAULTS))
def test_commands_the_driver_would_refuse_skip_the_episode(tmp_path, fault):
    bad, needle = COMMAND_FAULTS[fault]
    bag = write_bag(tmp_path / fault, command=lambda ep, k: bad if (ep, k) == (0, 5)
                    else (4.0, 3.5, 0.0))
    ids, report, _ = read(bag)
    assert ids == [1]
    reason = only_skip(report, 0, layout.WHEEL_CMD, needle)
    assert f'{(START_NS + 5 * STEP_NS) / 1e9:.3f} s' in reason, 'the time of the bad command'


def test_commands_at_the_limits_are_kept(tmp_path):
    bag = write_bag(tmp_path / 'edge', command=lambda ep, k: (5.0, -5.0, 0.5) if k == 3
                    else (4.0, 3.5, 0.0))
    ids, report, episodes = read(bag)
    assert ids == [0, 1] and not report.skipped
    assert tuple(episodes[0].action[3]) == (5.0, -5.0)


def test_a_command_the_driver_clamps_is_read_as_the_speed_it_executed(tmp_path):
    bag = write_bag(tmp_path / 'fast', command=lambda ep, k: (7.0, -9.5, 0.0))
    ids, report, episodes = read(bag)
    assert ids == [0, 1] and not report.skipped
    assert all(tuple(row) == (5.0, -5.0) for ep in episodes for row in ep.action)


@pytest.mark.parametrize('bad', [{'max_episode_s': -1.0}, {'max_episode_s': float('inf')},
                                 {'depth_shapes': ()}, {'depth_shapes': ((0, 80),)}])
def test_nonsense_limits_are_refused(bad):
    with pytest.raises(ValueError):
        ReadLimits(**bad)


def test_read_limits_refuse_values_out_of_bounds_by_name():
    assert ReadLimits(max_episode_s=0.5).max_episode_s == 0.5
    assert ReadLimits(depth_shapes=[[1, 80], (60.0, 1)]).depth_shapes == ((1, 80), (60, 1))
    with pytest.raises(ValueError, match='^max_episode_s must be finite and > 0, not 0.0$'):
        ReadLimits(max_episode_s=0.0)
    with pytest.raises(ValueError, match=r'^depth_shapes must be \(height, width\) pairs, not '
                                         r'\(\(0, 80\),\)$'):
        ReadLimits(depth_shapes=((0, 80),))


# --- the report and whole datasets ----------------------------------------------------
def test_times_are_written_in_seconds_to_the_millisecond():
    assert _stamp_text(1_700_000_000_123_000_000) == '1700000000.123 s'


def test_the_report_counts_every_episode_and_step(tmp_path):
    bag = Bag()
    t = bag.episode(T0, steps=3)
    bag.episode(t, steps=5, ep=1)
    _, report = read_episodes(bag.write(tmp_path / 'b'))
    assert (report.episodes, report.steps) == (2, 8)


def test_report_summary_lists_each_skip_on_its_own_line():
    report = Report(episodes=2, steps=30)
    report.skip('a', 1, 'why one')
    report.skip('b', 4, 'why two')
    assert report.summary() == ('2 episodes (30 steps) read, 2 skipped\n'
                                '  skipped a episode 1: why one\n'
                                '  skipped b episode 4: why two')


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


def test_bag_and_dataset_participants_come_from_the_list_or_the_episode_events(tmp_path):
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
