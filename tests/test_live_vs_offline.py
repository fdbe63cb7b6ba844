"""The live DDS graph and the offline collector record the same session.

Six processes (driver, handle, camera with simulated devices, participant,
recorder, random guidance) record a bag over DDS; the offline collector writes
one with the same seed and participant. rosbags reads both; their topics,
types and per-step values agree within the timing tolerance of DDS delivery.
"""

import signal

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rosbags.rosbag2 import Reader

from guide_collect.random_guidance import GuidanceConfig
from guide_common import bag_layout
from guide_common.dataset import Report, read_dataset
from guide_sim.collect import collect_session
from helpers.procs import wait_for

SEED, PARTICIPANT, EPISODES = 4, 2, 2
GUIDANCE = GuidanceConfig(episode_min_s=5.0, episode_max_s=6.0)


LATE_SHARE = 0.05
"""Share of a live episode's steps (at least one) that may miss the per-step tolerance: on a
loaded machine a control step that ran late splits its motion over two steps (a fresh-tree
run under make test's two workers: one step of 42 at 0.030 m live, 0.073 m offline)."""


def _assert_close_but_late_steps(live, offline, atol, late_atol):
    """Assert live within atol of offline at all but LATE_SHARE of the steps, late_atol there."""
    off = np.abs(np.asarray(live) - np.asarray(offline))
    off = off.reshape(len(off), -1).max(axis=1)
    late = np.nonzero(off > atol)[0]
    assert len(late) <= max(1, int(LATE_SHARE * len(off))), (late, off[late])
    assert off.max() <= late_atol, (late, off[late])


def test_live_and_offline_sessions_match(launcher, tmp_path):
    live_bag, offline_bag = tmp_path / 'live', tmp_path / 'offline'
    session = launcher.run_node('guide_sim', 'live_session', args=[
        str(live_bag), '--seed', str(SEED), '--participant', str(PARTICIPANT), '--episodes',
        str(EPISODES), '--episode-min-s', '5', '--episode-max-s', '6', '--rest-s', '1'])
    assert session.popen.wait(180) == 0, session.text()
    assert 'bag closed' in session.text()
    collect_session(offline_bag, SEED, PARTICIPANT, EPISODES, depth_step=1, guidance=GUIDANCE)

    for bag in (live_bag, offline_bag):
        with Reader(bag) as reader:
            assert {c.topic: c.msgtype for c in reader.connections} == bag_layout.TOPICS
    report = Report()
    live = {e.episode_id: e for e in read_dataset(live_bag, report=report)}
    offline = {e.episode_id: e for e in read_dataset(offline_bag)}
    assert not report.skipped, report.summary()
    assert sorted(live) == sorted(offline) == list(range(EPISODES))
    for k in live:
        a, b = live[k], offline[k]
        assert a.steps == b.steps
        np.testing.assert_array_equal(a.action, b.action)
        assert a.depth.shape == b.depth.shape == (a.steps + 1, 480, 640)
        _assert_close_but_late_steps(a.robot_motion[:, :2], b.robot_motion[:, :2], 0.03, 0.1)
        _assert_close_but_late_steps(a.robot_motion[:, 2], b.robot_motion[:, 2], 0.05, 0.15)
        np.testing.assert_allclose(a.relative_pose[1:, :2], b.relative_pose[1:, :2], atol=0.12)
        assert np.abs(a.relative_pose[1:, 2] - b.relative_pose[1:, 2]).mean() < 0.25
        assert np.abs(a.force[1:] - b.force[1:]).mean() < 2.0
        assert np.abs(b.force[1:]).mean() > 1.0, 'the comparison is not between zeros'


def test_recorder_closes_its_bag_on_sigterm(launcher, probe, tmp_path):
    bag = tmp_path / 'rec'
    diagnostics = probe.record(DiagnosticArray, '/diagnostics')
    recorder = launcher.run_node('guide_collect', 'bag_recorder', params={'path': str(bag)})
    recorder.wait_line(f'recording {len(bag_layout.TOPICS)} topics')
    driver = launcher.run_node('guide_drivers', 'stella_b2_driver', params={'backend': 'sim'})
    driver.wait_line('connected to the B2')

    def odom_recorded():
        return any(s.name == 'bag_recorder: bag' and kv.key == '/odom' and int(kv.value) > 5
                   for a in diagnostics for s in a.status for kv in s.values)
    wait_for(odom_recorded, what='odometry to reach the bag')
    recorder.signal(signal.SIGTERM)
    assert recorder.popen.wait(30) == 0
    recorder.wait_line('bag closed')
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/odom'] > 0
