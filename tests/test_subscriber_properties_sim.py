"""Property tests of the simulated world's subscriber cores (issue 28).

participant (odom, episode): guide_sim.participant's robot_pose and Participant;
virtual_human (wheel_cmd, episode): the command contract's executed_action and
VirtualHuman. Generated messages: no exception escapes, what they publish (hand
force, person pose, mocap, odom, motion, response) stays finite, a bad message is
refused with its reason or taken as a stop, and the next good one is served.
"""

from hypothesis import example, given
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
import numpy as np
import pytest

from guide_common import paper
from guide_common.command import CommandRefused, executed_action, judge_command
from guide_common.geometry import Pose2D
from guide_hppn.hppn_numpy import NumpyHppn
from guide_msgs.msg import EpisodeEvent
from guide_sim.participant import (
    MAX_ODOM_M,
    BadOdometry,
    Participant,
    episode_rng,
    participant_traits,
    robot_pose,
)
from guide_sim.virtual_human import VirtualHuman
from helpers.hppn_models import random_hppn, save_hppn
from helpers.msg_strategies import episode_events, finite, fuzz, odometries, wheel_commands


def participant_published(person, robot):
    """Return what participant publishes each step: hand force, torso and robot poses."""
    torso = person.torso_pose()
    return (person.hand_force_on_handle(robot), [torso.x_m, torso.y_m, torso.theta_rad],
            list(robot.relative(torso)))


NAN_ODOM, FAR_ODOM = Odometry(), Odometry()
NAN_ODOM.pose.pose.position.x = float('nan')
FAR_ODOM.pose.pose.position.y = 1.7976931348623157e308


@fuzz(60)
@given(st.lists(st.one_of(odometries(), episode_events()), min_size=1, max_size=6))
@example([NAN_ODOM])  # the person's pose was NaN for good
@example([NAN_ODOM, FAR_ODOM])  # the hand force came out NaN
def test_participant_refuses_a_non_finite_odom_and_walks_on_behind_the_next_good_one(msgs):
    """odom, episode: the person's force and poses stay finite; a bad odom is refused."""
    person = Participant(participant_traits(0, 0), episode_rng(0, 0, 2 ** 31 - 1))
    robot = None
    for msg in msgs:
        if isinstance(msg, EpisodeEvent):
            if msg.event == EpisodeEvent.START and robot is not None:
                person.rng = episode_rng(0, 0, msg.episode_id)
                person.reset(robot)
        else:
            pose = msg.pose.pose
            try:
                new = robot_pose(pose.position.x, pose.position.y, pose.orientation)
            except BadOdometry as err:
                q = pose.orientation
                bad = not finite(pose.position.x, pose.position.y, q.x, q.y, q.z, q.w)
                assert bad or max(abs(pose.position.x), abs(pose.position.y)) > MAX_ODOM_M
                assert ('non-finite' if bad else 'beyond') in str(err)
            else:
                if robot is None:
                    person.reset(new)
                robot = new
        if robot is not None:
            for _ in range(3):
                person.step(robot)
            assert finite(*participant_published(person, robot))
    robot = Pose2D(0.0, 0.0, 0.0)
    person.reset(robot)
    start = person.pose.x_m
    for k in range(40):
        robot = Pose2D(0.02 * k, 0.0, 0.0)
        person.step(robot)
    assert finite(*participant_published(person, robot)) and person.pose.x_m > start + 0.2


@pytest.fixture(scope='module')
def world_model(tmp_path_factory):
    return NumpyHppn.load(save_hppn(random_hppn(0), tmp_path_factory.mktemp('vh') / 'h.pt'))


def world_published(world):
    """Return what virtual_human publishes each step: force, poses, motion and the latent."""
    return world.force(), world.robot, world.human, world.motion, world.latent()


@fuzz(60)
@given(st.lists(st.one_of(wheel_commands(), episode_events()), min_size=1, max_size=6))
def test_virtual_human_steps_a_stop_for_a_refused_wheel_cmd_and_moves_on_the_next_good_one(
        world_model, msgs):
    """wheel_cmd, episode: the world moves as the driver would execute each command.

    A refused or stop command is a zero action that leaves the robot where it is;
    everything published stays finite; a good command afterwards moves the robot.
    """
    world = VirtualHuman(world_model, [0.0] * paper.RESPONSE_SIZE, [-0.7, 0.0, 0.0])
    for msg in msgs:
        if isinstance(msg, EpisodeEvent):
            if msg.event == EpisodeEvent.START:
                world.reset()
            assert finite(*world_published(world))
            continue
        action = executed_action(msg.left_wheel_radps, msg.right_wheel_radps, msg.stop_degree)
        try:
            verdict = judge_command(msg.left_wheel_radps, msg.right_wheel_radps,
                                    msg.stop_degree)
        except CommandRefused:
            verdict = None
        if verdict is None or verdict.stop:
            assert action.tolist() == [0.0, 0.0]
        else:
            assert np.array_equal(action, verdict.action)
        before = world.robot.copy()
        world.advance(action)
        assert finite(*world_published(world))
        if not action.any():
            assert np.array_equal(world.robot, before) and not world.motion.any()
    before = world.robot.copy()
    world.advance(executed_action(3.0, 3.5, 0.0))
    assert finite(*world_published(world)) and not np.array_equal(world.robot, before)
