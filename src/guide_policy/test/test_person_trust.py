"""The person check: its verdicts, slower wheels, measured progress, the controller's reaction."""

import math

import numpy as np
import pytest

from guide_policy import goal_paths, linear_policy
from guide_policy.controller import OK, STOP, WARN, ControllerCore, State
from guide_policy.person_trust import (
    DISAGREES,
    NO_CAMERA,
    NOT_SEEN,
    TRUSTED,
    MeasuredProgress,
    TrustConfig,
    judge,
    slowed,
)
from guide_policy.policy import LinearGuide

STRAIGHT = goal_paths.user_test_paths()['straight']
BEHIND = (-0.7, 0.0)
"""Where a follower stands in base_link, m, and where the HPPN of these tests puts them."""


def test_verdicts():
    assert judge(BEHIND, None, False, 0.35).verdict == NO_CAMERA
    assert judge(BEHIND, None, True, 0.35).verdict == NOT_SEEN
    assert judge(BEHIND, [np.nan, 0.1], True, 0.35).verdict == NOT_SEEN
    near = judge(BEHIND, [-0.6, 0.2], True, 0.35)
    assert near.verdict == TRUSTED and near.gap_m == pytest.approx(math.hypot(0.1, 0.2))
    far = judge(BEHIND, [-0.7, 0.5], True, 0.35)
    assert far.verdict == DISAGREES and far.gap_m == pytest.approx(0.5) and not far.trusted
    assert judge(BEHIND, None, False, 0.35).trusted and near.trusted


def test_slower_wheels_keep_their_difference_inside_the_range():
    out = slowed([4.0, 5.0], 3.25, (2.5, 5.0))
    assert out.mean() == pytest.approx(3.25) and out[1] - out[0] == pytest.approx(1.0)
    assert slowed([2.6, 3.0], 3.25, (2.5, 5.0)) == pytest.approx([2.6, 3.0]), 'slow already'
    sharp = slowed([5.0, 2.5], 3.25, (2.5, 5.0))
    assert sharp == pytest.approx([4.0, 2.5]), 'the same turn, as sharp as the cap allows'


def test_measured_progress_takes_the_camera_where_it_sees_else_the_robot_less_its_lead():
    m = MeasuredProgress(STRAIGHT, lead_m=0.7)
    assert m.left_m == pytest.approx(4.0, abs=0.05)
    for x in np.arange(0.1, 2.01, 0.1):
        m.update(np.array([x, 0.0, 0.0]))
    assert m.left_m == pytest.approx(4.0 - (2.0 - 0.7), abs=0.05)
    m.update(np.array([2.0, 0.0, 0.0]), np.array([-0.3, 0.0]))
    assert m.left_m == pytest.approx(4.0 - 1.7, abs=0.05), 'the camera: nearer the robot'
    assert not m.robot_at_end()
    for x in np.arange(2.1, 4.01, 0.1):
        m.update(np.array([x, 0.0, 0.0]))
    assert m.robot_at_end()


def guide(stop_raw, wheel_raw=2.0):
    """Return a linear guide that drives fast on both wheels, its stop degree set by stop_raw."""
    w = np.zeros((3, 176))
    return LinearGuide(linear_policy.flatten(w, np.array([wheel_raw, wheel_raw, stop_raw])))


class Recording:
    """A guide that records the person pose it was given."""

    def __init__(self, inner):
        self.inner, self.seen = inner, []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def act(self, obs):
        self.seen.append(np.array(obs.human_pose[0]))
        return self.inner.act(obs)


def state(stamp_s, step, camera, robot=(0.0, 0.0, 0.0)):
    return State(stamp_s, step, np.zeros(144), np.array([*BEHIND, 0.0]), np.array(robot),
                 person_xy=None if camera is None else np.asarray(camera, float))


def started(core, camera):
    core.on_state(state(9.9, 50, camera), 9.9)
    return core.set_goal(STRAIGHT, 'goal_start', 10.0)


@pytest.mark.parametrize('camera', [[np.nan, np.nan], [-0.7, 0.9]],
                         ids=['not seen', 'seen elsewhere'])
def test_an_untrusted_estimate_guides_slower_and_refuses_an_early_stop(camera):
    core = ControllerCore(guide(stop_raw=5.0))
    first = started(core, camera)
    assert [e.kind for e in first.events] == [0], 'START only: the policy stop is refused'
    left, right, stop = first.command
    assert stop < 0.5 and 0.5 * (left + right) <= core.trust.slow_mean_radps + 1e-9
    assert first.level == WARN and 'not trusted' in first.message
    assert 'stop refused' in first.message and core.refused_stop_steps == 1
    assert core.judgement.verdict == (NOT_SEEN if np.isnan(camera[0]) else DISAGREES)
    assert core.episode_check['untrusted_steps'] == core.episode_check['judged_steps'] == 1


def test_a_refused_stop_goes_on_slower_even_with_the_estimate_trusted():
    core = ControllerCore(guide(stop_raw=5.0))
    decision = started(core, [-0.65, 0.05])
    assert [e.kind for e in decision.events] == [0]
    left, right, stop = decision.command
    assert stop < 0.5 and 0.5 * (left + right) <= core.trust.slow_mean_radps + 1e-9
    assert decision.level == WARN and 'stop refused' in decision.message
    assert 'slower' in decision.message and 'not trusted' not in decision.message
    assert core.judgement.verdict == TRUSTED and core.episode_check['untrusted_steps'] == 0
    assert core.episode_check['refused_stop_steps'] == 1


def test_with_the_whole_goal_ahead_and_a_forward_guide_nothing_changes():
    core = ControllerCore(guide(stop_raw=-5.0))
    decision = started(core, [-0.65, 0.05])
    assert decision.level == OK and 'stop refused' not in decision.message
    assert 0.5 * sum(decision.command[:2]) > core.trust.slow_mean_radps + 0.2


def test_without_a_camera_or_with_the_check_off_the_policy_stop_stands():
    for core, camera in ((ControllerCore(guide(stop_raw=5.0)), None),
                         (ControllerCore(guide(stop_raw=5.0), person_check=False),
                          [np.nan, np.nan])):
        decision = started(core, camera)
        assert [e.kind for e in decision.events] == [0, STOP]
        assert 'policy stop' in decision.events[-1].reason
        assert core.refused_stop_steps == 0


def walk(core, camera, until_x, stop_when=None):
    """Step the robot 0.1 m a step along x until until_x or an episode end; return (x, ends)."""
    t, step, x, ends = 10.0, 0, 0.0, []
    while not ends and x < until_x - 1e-9:
        t, step, x = t + 0.25, step + 1, x + 0.1
        if stop_when is not None and x >= stop_when - 1e-9:
            core.guide.b[..., 2] = 5.0  # from here on the policy says stop
        decision = core.on_state(state(t, step, camera, robot=(x, 0.0, 0.0)), t)
        ends = [e for e in decision.events if e.kind != 0]
        assert ends or decision.level == WARN, 'not seen: every step a WARN'
    return x, ends


def test_an_unseen_person_ends_at_the_goals_end_not_before():
    core = ControllerCore(guide(stop_raw=-5.0))
    started(core, [np.nan, np.nan])
    x, ends = walk(core, [np.nan, np.nan], 8.0)
    assert [e.kind for e in ends] == [STOP] and ends[0].reason == "goal's end reached"
    # The goal starts where the person stood, 0.7 m behind the robot; the HPPN's person
    # stays 0.7 m behind, so its progress is the robot's x.
    assert x == pytest.approx(4.0 - goal_paths.END_TOLERANCE_M, abs=0.11)


def test_a_stop_with_under_stop_left_m_ahead_stands():
    core = ControllerCore(guide(stop_raw=-5.0))
    started(core, [np.nan, np.nan])
    x, ends = walk(core, [np.nan, np.nan], 8.0, stop_when=3.1)
    assert x == pytest.approx(3.1) and [e.kind for e in ends] == [STOP]
    assert 'policy stop' in ends[0].reason and core.episode_check['refused_stop_steps'] == 0


def test_with_the_robot_at_the_goals_end_no_stop_is_refused():
    """stop_left_m under lead_m: the measurement never gets there; the robot's end does."""
    core = ControllerCore(guide(stop_raw=5.0), trust=TrustConfig(stop_left_m=0.5))
    started(core, [np.nan, np.nan])
    x, ends = walk(core, [np.nan, np.nan], 8.0)
    assert [e.kind for e in ends] == [STOP] and 'policy stop' in ends[0].reason
    # The robot at the goal's end: 0.7 m (its lead) + x past the goal's start.
    assert 0.7 + x == pytest.approx(4.0 - goal_paths.END_TOLERANCE_M, abs=0.11)
    assert core.episode_check['refused_stop_steps'] >= 30
    assert core.measured.left_m > 0.5, 'the measurement alone would have refused it'


def test_a_disagreeing_camera_puts_the_person_where_it_sees_them():
    recording = Recording(guide(stop_raw=-5.0))
    core = ControllerCore(recording)
    started(core, [-0.7, 0.9])
    core.on_state(state(10.25, 1, [-0.7, 0.9], robot=(0.1, 0.0, 0.0)), 10.25)
    assert recording.seen[-1][:2] == pytest.approx([0.1 - 0.7, 0.9])
    core.on_state(state(10.5, 2, [-0.7, 0.1], robot=(0.2, 0.0, 0.0)), 10.5)
    assert recording.seen[-1][:2] == pytest.approx([0.2 - 0.7, 0.0]), 'trusted: the HPPN'


def test_bad_thresholds_are_refused():
    with pytest.raises(ValueError):
        TrustConfig(agree_m=0.0)
    with pytest.raises(ValueError):
        TrustConfig(stop_left_m=-1.0)
