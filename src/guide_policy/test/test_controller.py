"""The policy controller's core: stops on stale, non-finite or missing input, ends episodes."""

import numpy as np
import pytest

from guide_common import command
from guide_policy import goal_paths, linear_policy
from guide_policy.controller import (
    ABORT,
    ERROR,
    OK,
    START,
    STOP,
    STOP_COMMAND,
    WARN,
    ControllerCore,
    State,
    StopAtEnd,
)
from guide_policy.policy import LinearGuide

STRAIGHT = goal_paths.user_test_paths()['straight']


def forward_guide(stop_raw=-5.0, wheel_raw=0.0):
    """Return a linear guide that drives both wheels at one speed and never stops by itself."""
    w = np.zeros((3, 176))
    b = np.array([wheel_raw, wheel_raw, stop_raw])
    return LinearGuide(linear_policy.flatten(w, b))


def state(stamp_s, step=1, human=(-0.7, 0.0, 0.0), robot=(0.0, 0.0, 0.0), hidden=None,
          **flags):
    hidden = np.zeros(144) if hidden is None else hidden
    return State(stamp_s, step, hidden, np.array(human, float), np.array(robot, float),
                 **flags)


def start_episode(core, now=10.0, only_start=True):
    core.on_state(state(now - 0.1, step=50), now - 0.1)
    decision = core.set_goal(STRAIGHT, 'goal_start', now)
    assert decision.events[0].kind == START
    assert len(decision.events) == 1 or not only_start
    return decision


def test_without_a_goal_every_decision_is_a_stop_once_a_step():
    core = ControllerCore(forward_guide())
    first = core.update(0.0)
    assert first.command == STOP_COMMAND and first.level == OK and 'no goal' in first.message
    assert core.update(0.1).command is None, 'not more often than once a step'
    assert core.update(0.3).command == STOP_COMMAND
    core.on_state(state(1.0, step=3), 1.0)
    assert core.update(1.3).command == STOP_COMMAND


def test_a_goal_starts_an_episode_and_acts_at_once_on_the_reset_state():
    core = ControllerCore(forward_guide())
    decision = start_episode(core)
    left, right, stop = decision.command
    assert left == pytest.approx(linear_policy.WHEEL_MID_RADPS) and left == right
    assert stop < 0.5
    # Goal placed at the person's predicted pose: it starts 0.7 m behind the robot.
    assert core.guide.goal[0, 0] == pytest.approx([-0.7, 0.0])


def test_a_goal_starts_at_the_persons_position_heading_the_robots_way():
    core = ControllerCore(forward_guide())
    core.on_state(state(10.0, step=50, human=np.array([-0.7, 0.1, 0.3])), 10.0)
    core.set_goal(goal_paths.user_test_paths()['straight'], 'goal_start', 10.0)
    goal = core.guide.goal[0]
    assert goal[0] == pytest.approx([-0.7, 0.1])
    # Straight ahead along the robot's x, not turned by the estimate's 0.3 rad.
    assert goal[-1] == pytest.approx([-0.7 + 4.0, 0.1], abs=0.06)
    # The goal as placed is what the viewers are sent (guidance/goal, episode frame).
    assert core.placed_goal[0] == pytest.approx([-0.7, 0.1])
    assert core.placed_goal[-1] == pytest.approx([-0.7 + 4.0, 0.1])
    # A state from before the reset is not acted on; one after it is.
    assert core.on_state(state(10.1, step=51), 10.1).command is None
    after = core.on_state(state(10.2, step=1), 10.2)
    assert after.command is not None and after.command[2] < 0.5
    assert core.phase == 'guiding'


def test_a_state_older_than_two_steps_stops_and_ends_the_episode():
    core = ControllerCore(forward_guide())
    start_episode(core)
    core.on_state(state(10.25, step=1), 10.25)
    held = core.update(10.7).command
    assert held is not None and held[2] < 0.5, 'a late state: the last command repeated'
    decision = core.update(10.76)
    assert decision.command == STOP_COMMAND and decision.level == WARN
    assert [e.kind for e in decision.events] == [ABORT] and 'older than' in decision.message
    # Fresh states again do not move the robot: a new goal is needed.
    assert core.on_state(state(11.0, step=2), 11.0).command in (None, STOP_COMMAND)


@pytest.mark.parametrize('flag', ['depth_stale', 'force_stale'])
def test_a_state_stepped_on_stale_depth_or_force_mid_episode_stops_and_aborts(flag):
    core = ControllerCore(forward_guide())
    start_episode(core)
    moving = core.on_state(state(10.25, step=1), 10.25).command
    assert moving is not None and moving[2] < 0.5
    decision = core.on_state(state(10.5, step=2, **{flag: True}), 10.5)
    assert decision.command == STOP_COMMAND and decision.level == WARN
    assert [e.kind for e in decision.events] == [ABORT]
    assert f'stale input: {flag.split("_")[0]}' in decision.message


@pytest.mark.parametrize('where', ['hidden', 'human', 'robot'])
def test_a_non_finite_state_stops_with_an_error(where):
    core = ControllerCore(forward_guide())
    start_episode(core)
    bad = {'hidden': {'hidden': np.r_[np.nan, np.zeros(143)]},
           'human': {'human': (np.inf, 0.0, 0.0)}, 'robot': {'robot': (0.0, np.nan, 0.0)}}
    decision = core.on_state(state(10.25, step=1, **bad[where]), 10.25)
    assert decision.command == STOP_COMMAND and decision.level == ERROR
    assert [e.kind for e in decision.events] == [ABORT]


def test_a_non_finite_policy_output_stops():
    guide = forward_guide()
    guide.b = guide.b * np.nan
    core = ControllerCore(guide)
    decision = start_episode(core, only_start=False)
    assert decision.command == STOP_COMMAND and decision.events[-1].kind in (STOP, ABORT)


def test_the_policy_stop_ends_the_episode():
    core = ControllerCore(forward_guide(stop_raw=5.0))
    decision = start_episode(core, only_start=False)
    assert decision.command == STOP_COMMAND
    assert [e.kind for e in decision.events] == [START, STOP]
    assert 'policy stop' in decision.events[-1].reason


def test_the_goals_end_stops_the_episode():
    core = ControllerCore(forward_guide())
    start_episode(core)
    # The person (in the episode frame) walks along the goal, which starts 0.7 m behind.
    t, reason = 10.0, None
    for k in range(1, 80):
        t += 0.25
        decision = core.on_state(state(t, step=k, robot=(0.1 * k, 0.0, 0.0)), t)
        if decision.events:
            reason = decision.events[-1]
            break
    assert reason is not None and reason.kind == STOP and 'end reached' in reason.reason
    assert decision.command == STOP_COMMAND
    assert 0.1 * k >= 4.0 - goal_paths.END_TOLERANCE_M - 1e-6, 'progress from the start'


def test_the_step_cap_stops_the_episode():
    core = ControllerCore(forward_guide(), max_steps=5)
    start_episode(core)
    events = []
    for k in range(1, 10):
        events += core.on_state(state(10.0 + 0.25 * k, step=k), 10.0 + 0.25 * k).events
    assert [e.kind for e in events] == [STOP] and 'step cap' in events[0].reason


class _FastGuide:
    """A guide that asks for more than the base executes (a policy that maps past the range)."""

    def __init__(self, wheels):
        self.inner, self.wheels = forward_guide(), np.asarray(wheels, float)

    def reset(self, goal_xy):
        self.inner.reset(goal_xy)

    def reached_end(self):
        return self.inner.reached_end()

    def act(self, obs):
        _, stop, points = self.inner.act(obs)
        return self.wheels[None], stop, points


def test_commands_never_exceed_what_the_base_executes():
    decision = start_episode(ControllerCore(_FastGuide([9.0, -7.0])))
    assert decision.command[:2] == (command.MAX_WHEEL_RADPS, -command.MAX_WHEEL_RADPS)


def test_goals_in_other_frames_or_malformed_are_refused():
    core = ControllerCore(forward_guide())
    core.on_state(state(1.0), 1.0)
    for xy, frame in [(STRAIGHT, 'map'), (STRAIGHT[:1], 'goal_start'),
                      (np.array([[0, 0], [np.nan, 1.0]]), 'goal_start')]:
        decision = core.set_goal(xy, frame, 1.0)
        assert decision.command == STOP_COMMAND and decision.level == WARN
        assert 'refused goal' in decision.message and not decision.events


def test_a_goal_in_the_episode_frame_is_taken_as_is():
    core = ControllerCore(forward_guide())
    core.on_state(state(1.0), 1.0)
    core.set_goal(STRAIGHT + 1.0, 'hppn_episode', 1.0)
    assert core.guide.goal[0, 0] == pytest.approx([1.0, 1.0])


def test_a_goal_waits_for_a_fresh_state_and_an_empty_goal_cancels():
    core = ControllerCore(forward_guide())
    decision = core.set_goal(STRAIGHT, '', 1.0)
    assert decision.command == STOP_COMMAND and not decision.events
    assert core.phase == 'pending'
    decision = core.on_state(state(1.2, step=9), 1.2)
    assert [e.kind for e in decision.events] == [START]
    decision = core.set_goal(np.zeros((0, 2)), '', 1.3)
    assert decision.command == STOP_COMMAND and [e.kind for e in decision.events] == [STOP]


def test_a_goal_waits_while_the_hppn_steps_on_stale_depth_or_force():
    core = ControllerCore(forward_guide())
    core.set_goal(STRAIGHT, '', 1.0)
    decision = core.on_state(state(1.2, step=9, force_stale=True), 1.2)
    assert decision.level == WARN and 'stale force' in decision.message
    assert not decision.events and core.phase == 'pending'
    decision = core.on_state(state(1.45, step=10), 1.45)
    assert [e.kind for e in decision.events] == [START]


def test_start_is_resent_then_the_episode_aborts_when_hppn_node_never_resets():
    core = ControllerCore(forward_guide(), start_timeout_s=1.0, start_retries=2)
    start_episode(core)
    kinds = []
    t = 10.0
    while t < 16.0 and core.phase == 'starting':
        t += 0.05
        kinds += [(e.kind, e.reason) for e in core.update(t).events]
    assert kinds[:2] == [(START, 'resent'), (START, 'resent')]
    assert kinds[-1][0] == ABORT and 'did not reset' in kinds[-1][1]


def test_stop_at_end_wraps_a_guide_for_the_offline_simulator():
    guide = StopAtEnd(forward_guide())
    guide.reset(goal_paths.place(STRAIGHT, np.zeros(3))[None])
    _, stop, _ = guide.act(_obs(np.array([[0.0, 0.0, 0.0]])))
    assert stop[0] < 0.5
    for x in np.arange(0.3, 4.5, 0.3):
        _, stop, _ = guide.act(_obs(np.array([[x, 0.0, 0.0]])))
    assert stop[0] == 1.0


def _obs(pose):
    from guide_policy.policy import Observation

    return Observation(np.zeros((1, 144)), pose, np.zeros((1, 18)), np.zeros((1, 2)))


def _run_to_the_end(core, steps=120):
    start_episode(core)
    t = 10.0
    for k in range(1, steps):
        t += 0.25
        decision = core.on_state(state(t, step=k), t)
        if decision.events:
            return k, decision
    return None, None


def test_the_baselines_own_stop_is_a_policy_stop_and_its_bound_the_goals_end(
        baseline_with_stop_bias):
    """Its stop output ends the episode as a policy stop; without one, its bound ends it.

    The bound: the 45 target movements of the 4 m straight, the lead (3) and the grace,
    then the goal's end (OK), never the step cap, with the robot still the person's
    distance behind: the HPPN state here never moves, so only the baseline's count ends it.
    """
    from guide_policy.baseline import STOP_GRACE_STEPS

    decision = start_episode(ControllerCore(baseline_with_stop_bias(30.0)), only_start=False)
    assert [e.kind for e in decision.events] == [START, STOP]
    assert 'policy stop' in decision.events[-1].reason
    assert decision.command == STOP_COMMAND
    k, decision = _run_to_the_end(ControllerCore(baseline_with_stop_bias(-30.0)))
    assert decision is not None, 'the bound never ended the episode'
    (event,) = decision.events
    assert event.kind == STOP and decision.level == OK and "goal's end" in event.reason
    assert k == 45 + 3 + STOP_GRACE_STEPS - 1  # the first act came with START
    assert decision.command == STOP_COMMAND
