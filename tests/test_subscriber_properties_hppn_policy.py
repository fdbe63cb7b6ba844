"""Property tests of hppn_node's and policy_controller's subscriber cores (issue 28).

hppn_node (wheel_cmd, handle/force, camera/depth/image_raw, the depth-latent topic,
episode): guide_hppn.live's checks and LiveHppn; policy_controller (hppn/state,
hppn/response, goal_path): its message conversions and ControllerCore. Generated
messages: no exception escapes, nothing non-finite is published, a bad input is
refused with its reason (or ends the episode in a stop with its cause), and the next
good input is served.
"""

import math

from geometry_msgs.msg import Point, Pose, PoseStamped
from hypothesis import example, given
from hypothesis import strategies as st
from nav_msgs.msg import Odometry, Path
import numpy as np
import pytest
import torch

from guide_common.command import MAX_WHEEL_RADPS, CommandRefused, judge_command
from guide_hppn.depth_preprocess import downsample
from guide_hppn.hppn_node import _LatentFed
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.live import (
    DEPTH_SHAPE,
    MAX_HANDLE_FORCE_N,
    BadInput,
    LiveHppn,
    depth_image,
    depth_latent,
    hand_force,
    wheel_action,
)
from guide_hppn.vae import VAE, VaeConfig
from guide_msgs.msg import EpisodeEvent, HppnState, WheelCommand
from guide_policy import goal_paths, linear_policy
from guide_policy.classical import ClassicalGuide
from guide_policy.controller import ABORT, ERROR, START, STOP_COMMAND, WARN, ControllerCore
from guide_policy.policy import LinearGuide
from guide_policy.policy_controller_node import goal_xy, odom_pose_of, state_of
from helpers.hppn_models import random_hppn, save_hppn
from helpers.msg_strategies import (
    episode_events,
    finite,
    floats,
    fuzz,
    good_image,
    hppn_states,
    human_responses,
    images,
    odometries,
    paths,
    wheel_commands,
    wrenches,
)


@pytest.fixture(scope='module')
def hppn_parts(tmp_path_factory):
    torch.manual_seed(0)
    path = save_hppn(random_hppn(0), tmp_path_factory.mktemp('fuzz') / 'hppn.pt')
    return NumpyHppn.load(path), VAE(VaeConfig(channels=8)).eval()


def expect_image_ok(msg):
    return (msg.encoding == '16UC1' and not msg.is_bigendian and (msg.height, msg.width) ==
            DEPTH_SHAPE and msg.step == 2 * msg.width and len(msg.data) == msg.height * msg.step)


class HppnInputs:
    """What hppn_node keeps of its subscriptions between steps, ages in steps."""

    def __init__(self):
        self.action = self.force = self.depth = None
        self.ages = {'action': math.inf, 'force': math.inf, 'depth': math.inf}

    def take(self, msg, core):
        """Run one message through the node's check; return the refusal ('' if taken)."""
        refusal = ''
        if isinstance(msg, EpisodeEvent):
            if msg.event == EpisodeEvent.START:
                core.reset()
            return refusal
        if hasattr(msg, 'left_wheel_radps'):
            self.action, refusal = wheel_action(msg.left_wheel_radps, msg.right_wheel_radps,
                                                msg.stop_degree)
            self.ages['action'] = 0.0
            assert finite(self.action) and np.all(np.abs(self.action) <= MAX_WHEEL_RADPS)
            return refusal
        try:
            if hasattr(msg, 'wrench'):
                self.force = hand_force(msg.wrench.force.x, msg.wrench.force.y)
                self.ages['force'] = 0.0
            else:
                self.depth = depth_image(msg.height, msg.width, msg.encoding, msg.is_bigendian,
                                         msg.step, msg.data)
                self.ages['depth'] = 0.0
        except BadInput as err:
            if not hasattr(msg, 'wrench'):
                self.ages['depth'] = math.inf  # the node: a refused image is never fresh
            return str(err)
        return refusal

    def step(self, core):
        result = core.step(self.action, self.force, self.depth, self.ages['depth'],
                           self.ages['force'], self.ages['action'])
        for name in self.ages:
            self.ages[name] += 1.0
        return result


def hppn_published(core):
    """Everything hppn/state and hppn/response would carry after an ok step."""
    return core.hidden(), core.pose, core.robot, core.response


HPPN_INPUTS = st.one_of(wheel_commands(), wrenches(floats(-1e4, 1e4)), images(),
                        episode_events(), st.just('step'))


@fuzz(40)
@given(st.lists(HPPN_INPUTS, min_size=1, max_size=8))
def test_hppn_node_refuses_bad_inputs_with_a_reason_and_never_publishes_a_non_finite_state(
        hppn_parts, msgs):
    """wheel_cmd, handle/force, camera/depth/image_raw, episode: refused as the checks say.

    A refused command is a zero action; a refused image is never fresh; every state
    an ok step publishes is finite; after it all, good inputs step fresh and ok.
    """
    core = LiveHppn(*hppn_parts)
    inputs = HppnInputs()
    for msg in msgs:
        if msg == 'step':
            result = inputs.step(core)
            if result.ok:
                assert finite(*hppn_published(core))
            continue
        refusal = inputs.take(msg, core)
        if isinstance(msg, EpisodeEvent):
            continue
        if hasattr(msg, 'left_wheel_radps'):
            try:
                expected = judge_command(msg.left_wheel_radps, msg.right_wheel_radps,
                                         msg.stop_degree).action
            except CommandRefused as err:
                assert refusal == f'{err}; taken as a stop' and not inputs.action.any()
            else:
                assert refusal == '' and np.array_equal(inputs.action, expected)
        elif hasattr(msg, 'wrench'):
            fx, fy = msg.wrench.force.x, msg.wrench.force.y
            assert bool(refusal) == (not finite(fx, fy)
                                     or max(abs(fx), abs(fy)) > MAX_HANDLE_FORCE_N)
        else:
            assert bool(refusal) == (not expect_image_ok(msg))
    for good in (WheelCommand(left_wheel_radps=3.0, right_wheel_radps=3.5), good_image()):
        assert inputs.take(good, core) == ''
    inputs.force, inputs.ages['force'] = np.array([-2.0, 0.5]), 0.0
    result = inputs.step(core)
    assert result.ok and not (result.depth_stale or result.force_stale or result.action_stale)
    assert finite(*hppn_published(core), core.rollout())


@fuzz(40)
@given(st.lists(human_responses(), min_size=1, max_size=6))
def test_hppn_node_steps_on_a_depth_latent_only_when_it_is_16_finite_values(hppn_parts, msgs):
    """The depth-latent topic (sim/depth_latent): a non-finite latent is refused, never fed.

    The step after it is depth_stale; what an ok step publishes is finite; a good
    latent afterwards is fresh again.
    """
    core = _LatentFed(*hppn_parts)
    size = core.latent_size
    latent = None
    for msg in msgs:
        try:
            latent, age = depth_latent(msg.depth_latent, size), 0.0
        except BadInput as err:
            assert not finite(msg.depth_latent) and 'non-finite' in str(err)
            age = math.inf
        result = core.step(np.array([3.0, 3.5]), np.zeros(2), latent, age, 0.0, 0.0)
        assert result.depth_stale == (age != 0.0)
        if result.ok:
            assert finite(*hppn_published(core))
    result = core.step(np.array([3.0, 3.5]), np.zeros(2), np.full(size, 0.1), 0.0, 0.0, 0.0)
    assert result.ok and not result.depth_stale and finite(*hppn_published(core))
    with pytest.raises(BadInput):
        depth_latent(np.zeros(size + 1), size)


# --- policy_controller -------------------------------------------------------------------
STRAIGHT = goal_paths.user_test_paths()['straight']
STEP_S, STALE_S = 0.25, 0.5
OFFSETS = (None, -1e6, -10.0, -0.6, -0.3, -0.1, 0.0, 0.0, 0.05, 0.2, 5.0, 1e6)
"""A state's stamp relative to the receiver's clock, s (None: the drawn stamp as it is)."""


def forward_guide():
    """Return a linear guide driving both wheels at one speed, never stopping by itself."""
    return LinearGuide(linear_policy.flatten(np.zeros((3, 176)), np.array([0.0, 0.0, -5.0])))


def stamp_at(t):
    from builtin_interfaces.msg import Time

    t = max(t, 0.0)
    return Time(sec=int(t), nanosec=min(int(round((t - int(t)) * 1e9)), 999_999_999))


def good_state(t, step):
    msg = HppnState(step=step, human_x_m=-0.7)
    msg.header.stamp = stamp_at(t)
    return msg


def goal_path(xy, frame_id='goal_start'):
    path = Path()
    path.header.frame_id = frame_id
    path.poses = [PoseStamped(pose=Pose(position=Point(x=float(x), y=float(y)))) for x, y in xy]
    return path


def check_command(command):
    if command is None:
        return
    left, right, stop = command
    assert finite(left, right, stop), 'wheel_cmd is finite'
    assert abs(left) <= MAX_WHEEL_RADPS and abs(right) <= MAX_WHEEL_RADPS and 0 <= stop <= 1


def moving(command):
    return command is not None and command != STOP_COMMAND and command[2] <= 0.5


POLICY_EVENTS = st.one_of(
    st.tuples(st.just('state'), hppn_states(), st.one_of(st.none(), human_responses()),
              st.sampled_from(OFFSETS)),
    st.tuples(st.just('goal'), paths()),
    st.tuples(st.just('wait'), st.sampled_from((0.05, 0.25, 0.3, 0.6, 2.0))))


@fuzz(100)
@given(st.lists(POLICY_EVENTS, min_size=1, max_size=10))
@example([('state', good_state(0.0, 50), None, 1e6), ('goal', goal_path(STRAIGHT)),
          ('wait', 0.25), ('state', good_state(0.0, 1), None, 1e6), ('wait', 0.6)])
@example([('state', good_state(0.0, 50), None, 0.0), ('goal', goal_path([(0, 0), (1e6, 0)]))])
def test_policy_controller_moves_only_on_a_recent_finite_state_and_recovers(events):
    """hppn/state, hppn/response, goal_path: every wheel_cmd is finite and in range.

    The robot moves only within stale_steps of a state's arrival, whatever its stamp;
    a non-finite state while guiding aborts with a stop at ERROR; a refused goal is a
    stop; afterwards a good goal and state start and drive an episode again.
    """
    core = ControllerCore(forward_guide(), STEP_S, stale_steps=2)
    now, arrived = 100.0, -math.inf
    for event in events:
        was_guiding = core.phase == 'guiding'
        if event[0] == 'state':
            _, msg, resp, offset = event
            if offset is not None:
                msg.header.stamp = stamp_at(now + offset)
                if resp is not None:
                    resp.header.stamp = msg.header.stamp
            state = state_of(msg, resp)
            decision = core.on_state(state, now)
            if state.finite():
                arrived = now
            elif was_guiding:
                assert decision.command == STOP_COMMAND and decision.level == ERROR
                assert [e.kind for e in decision.events] == [ABORT]
        elif event[0] == 'goal':
            msg = event[1]
            decision = core.set_goal(goal_xy(msg), msg.header.frame_id, now)
            if decision.message.startswith('refused goal'):
                assert decision.command == STOP_COMMAND and decision.level == WARN
        else:
            now += event[1]
            decision = core.update(now)
        check_command(decision.command)
        if moving(decision.command):
            assert now - arrived <= STALE_S, 'moving on a state older than stale_steps'
    now += 1.0
    core.on_state(state_of(good_state(now, 50), None), now)
    decision = core.set_goal(STRAIGHT, 'goal_start', now)
    assert START in [e.kind for e in decision.events] and moving(decision.command)
    now += STEP_S
    assert moving(core.on_state(state_of(good_state(now, 1), None), now).command)


def test_a_state_from_the_future_is_not_recent():
    """A clock ahead by 1e6 s kept a guided robot moving with no state arriving at all."""
    core = ControllerCore(forward_guide(), STEP_S, stale_steps=2)
    core.on_state(state_of(good_state(100.0, 50), None), 100.0)
    assert moving(core.set_goal(STRAIGHT, 'goal_start', 100.0).command)
    decision = core.on_state(state_of(good_state(100.0 + 1e6, 1), None), 100.25)
    assert not moving(decision.command)
    assert not core.state_recent(100.25)


def test_a_goal_too_long_to_resample_is_refused_not_a_memory_blow_up():
    """A goal_path point at 1e6 m made the core resample 5e7 points (1e308: OverflowError)."""
    core = ControllerCore(forward_guide(), STEP_S, stale_steps=2)
    core.on_state(state_of(good_state(100.0, 50), None), 100.0)
    for far in (1e6, 1e308):
        msg = goal_path([(0.0, 0.0), (far, 0.0), (-far, 0.0)])
        decision = core.set_goal(goal_xy(msg), 'goal_start', 100.0)
        assert decision.command == STOP_COMMAND and 'at most 100 m' in decision.message
    assert core.phase == 'idle'


@pytest.mark.parametrize('force', [(1e300, 0.0), (0.0, -1001.0)])
def test_a_handle_force_no_device_reads_is_refused_before_the_hppn_overflows(force):
    """At 1e300 N the HPPN's arithmetic overflowed and it reset with an ERROR every step."""
    with pytest.raises(BadInput, match='beyond 1000 N'):
        hand_force(*force)
    assert hand_force(40.0, -40.0) == pytest.approx([40.0, -40.0])


CLASSICAL_EVENTS = st.one_of(
    st.tuples(st.just('state'), hppn_states(), st.sampled_from(OFFSETS)),
    st.tuples(st.just('depth'), images()),
    st.tuples(st.just('odom'), odometries()),
    st.tuples(st.just('goal'), paths()),
    st.tuples(st.just('wait'), st.sampled_from((0.05, 0.25, 0.3, 0.6, 2.0))))


@fuzz(60)
@given(st.lists(CLASSICAL_EVENTS, min_size=1, max_size=10))
@example([('odom', Odometry()), ('depth', good_image()), ('state', good_state(0.0, 50), 0.0),
          ('goal', goal_path(STRAIGHT)), ('wait', 0.25), ('state', good_state(0.0, 1), 0.0),
          ('wait', 0.6), ('state', good_state(0.0, 2), 0.0)])
def test_the_classical_guide_moves_only_on_a_recent_state_and_fresh_odometry(events):
    """camera/depth/image_raw and odom beside hppn/state, as policy_controller takes them.

    Images go through the node's depth_image and the guide's own detector; odometry
    through odom_pose_of; a detection or odometry older than stale_steps is not passed
    (the node's rule). Every wheel_cmd is finite and in range; the robot moves only on a
    recent state that came with fresh, finite odometry; a detection is two finite values
    or "not seen".
    """
    guide = ClassicalGuide()
    core = ControllerCore(guide, STEP_S, stale_steps=2)
    now, arrived, person, odom = 100.0, -math.inf, None, None
    person_t = odom_t = -math.inf
    odom_ok = False
    for event in events:
        decision = None
        if event[0] == 'depth':
            msg = event[1]
            try:
                image = depth_image(msg.height, msg.width, msg.encoding, msg.is_bigendian,
                                    msg.step, msg.data)
            except BadInput:
                person = None
            else:
                person, person_t = guide.see(downsample(image)), now
                assert person.shape == (2,) and (finite(person) or np.all(np.isnan(person)))
        elif event[0] == 'odom':
            odom, odom_t = odom_pose_of(event[1]), now
            assert odom is None or (odom.shape == (3,) and finite(odom))
        elif event[0] == 'state':
            _, msg, offset = event
            if offset is not None:
                msg.header.stamp = stamp_at(now + offset)
            fresh_odom = odom if now - odom_t <= STALE_S else None
            fresh_person = person if now - person_t <= STALE_S else None
            state = state_of(msg, None, fresh_person, fresh_odom)
            decision = core.on_state(state, now)
            if state.finite():
                arrived, odom_ok = now, fresh_odom is not None
        elif event[0] == 'goal':
            msg = event[1]
            decision = core.set_goal(goal_xy(msg), msg.header.frame_id, now)
        else:
            now += event[1]
            decision = core.update(now)
        if decision is not None:
            check_command(decision.command)
            if moving(decision.command):
                assert now - arrived <= STALE_S, 'moving on a state older than stale_steps'
                assert odom_ok, 'moving without fresh odometry'
