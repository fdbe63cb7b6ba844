"""The dataset reader refuses bad data: each fault is a skipped episode whose reason names it.

The bags are synthetic (written here with the session writer), so each test places exactly
one fault in one episode and checks that only that episode is skipped, with a reason naming
the bag, the topic and the time.
"""

import re

import cv2
import numpy as np
import pytest

from guide_common import bag_layout as layout
from guide_common import paper
from guide_common.bag_writer import SessionWriter
from guide_common.dataset import ReadLimits, Report, read_bag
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


def read(path, **kwargs):
    report = Report()
    episodes = list(read_bag(path, report=report, **kwargs))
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


def test_a_clean_synthetic_session_reads_back_whole(tmp_path):
    ids, report, episodes = read(write_bag(tmp_path / 'clean'))
    assert ids == [0, 1] and not report.skipped
    assert all(e.steps == 12 and e.depth.shape == (13, 60, 80) for e in episodes)
    assert np.allclose(np.diff(episodes[0].time_s), paper.STEP_S)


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


def test_an_episode_without_stop_at_the_end_of_the_bag_is_not_kept(tmp_path):
    bag = write_bag(tmp_path / 'cut', episodes=3, events=lambda ep: (True, ep != 2))
    ids, report, _ = read(bag)
    assert ids == [0, 1]
    only_skip(report, 2, layout.EPISODE, 'never stopped')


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
