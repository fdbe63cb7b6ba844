"""Simulated participants differ, keep their own lateral offset, and lag the robot's turns.

They set off a reaction delay after the robot, and their torso sways side to side while
walking, where the depth camera sees it.
"""

import dataclasses
import math

import numpy as np
import pytest

from guide_collect.random_guidance import GuidanceConfig, episode_actions, session_rng
from guide_common.geometry import Pose2D
from guide_sim.participant import Participant, participant_traits
from guide_sim.world import World


def run(index, actions, seed=0):
    world = World(participant_traits(seed, index), np.random.default_rng([seed, index]))
    world.start_episode()
    rel, robot_heading, human_heading, force = [], [], [], []
    for left, right in actions:
        world.robot.command(left, right)
        for _ in range(5):
            world.step()
        r = world.person_in_robot_frame()
        rel.append((r.x_m, r.y_m, r.theta_rad))
        robot_heading.append(world.robot.pose.theta_rad)
        human_heading.append(world.person.pose.theta_rad)
        force.append(world.handle.user_force_n())
    return (np.array(rel), np.unwrap(robot_heading), np.unwrap(human_heading),
            np.array(force))


def quiet_participant(delay_s, index=0):
    """Return a participant without noise, with the given reaction delay."""
    traits = dataclasses.replace(participant_traits(0, index), reaction_delay_s=delay_s,
                                 heading_drift_radps=0.0, speed_noise_mps=0.0)
    return Participant(traits, np.random.default_rng(0), dt_s=0.05)


def onset_step(person, speed_mps=0.6, steps=40):
    """Return the first step at which the person walks after the robot sets off at t = 0."""
    robot = Pose2D()
    person.reset(robot)
    for k in range(steps):
        robot = Pose2D(robot.x_m + speed_mps * person.dt_s, 0.0, 0.0)
        person.step(robot)
        if person.v_mps > 1e-6:
            return k
    raise AssertionError('the person never set off')


def walk(person, seconds=8.0, speed_mps=0.4):
    robot = Pose2D()
    person.reset(robot)
    sway = []
    for _ in range(int(seconds / person.dt_s)):
        robot = Pose2D(robot.x_m + speed_mps * person.dt_s, 0.0, 0.0)
        person.step(robot)
        sway.append(person.pose.relative(person.torso_pose())[1])
    return np.array(sway)


def test_traits_are_seeded_and_differ_between_people():
    assert participant_traits(0, 3) == participant_traits(0, 3)
    people = [participant_traits(0, i) for i in range(11)]
    assert len({p.lateral_offset_m for p in people}) == 11
    assert {np.sign(p.lateral_offset_m) for p in people} == {-1.0, 1.0}
    assert all(0.2 <= p.reaction_delay_s <= 0.5 for p in people)


def test_people_keep_their_own_lateral_offset_while_following_straight():
    straight = np.full((80, 2), 4.0)
    offsets = {}
    for index in range(11):
        traits = participant_traits(0, index)
        rel, *_ = run(index, straight)
        offsets[index] = (traits.lateral_offset_m, rel[20:, 1].mean())
    for offset, mean_y in offsets.values():
        if abs(offset) > 0.08:
            assert np.sign(mean_y) == -np.sign(offset), offsets
    mean_ys = [m for _, m in offsets.values()]
    assert max(mean_ys) - min(mean_ys) > 0.2


def test_the_person_turns_after_the_robot_does():
    actions = np.vstack([np.full((20, 2), 4.0), np.tile([[3.0, 5.0]], (30, 1))])
    for index in range(4):
        _, robot_heading, human_heading, _ = run(index, actions)
        turn = 20
        robot_turned = np.argmax(np.abs(robot_heading[turn:] - robot_heading[turn]) > 0.2)
        human_turned = np.argmax(np.abs(human_heading[turn:] - human_heading[turn]) > 0.2)
        assert human_turned > robot_turned, (index, robot_turned, human_turned)


@pytest.mark.parametrize('delay_s', [0.2, 0.35, 0.5])
def test_the_person_sets_off_a_reaction_delay_after_the_robot(delay_s):
    # Issue 16: with the reaction delay removed every test still passed.
    delay_steps = round(delay_s / 0.05)
    assert onset_step(quiet_participant(delay_s)) >= delay_steps - 1


def test_a_longer_reaction_delay_sets_off_later():
    assert onset_step(quiet_participant(0.5)) - onset_step(quiet_participant(0.2)) == 6


def test_forces_are_those_of_guided_walking_on_random_guidance():
    config = GuidanceConfig()
    means = []
    for index in range(6):
        actions = episode_actions(session_rng(0, index), config)
        rel, _, _, force = run(index, actions)
        means.append(np.linalg.norm(force, axis=1).mean())
        assert -1.2 < rel[:, 0].mean() < -0.3, 'the follower stays behind the robot'
    assert 1.0 < np.median(means) < 10.0, means




def test_the_torso_sways_side_to_side_while_walking():
    # Issue 16: with the torso sway removed every test still passed.
    person = quiet_participant(0.3)
    amplitude = person.traits.sway_amplitude_m
    sway = walk(person)
    assert np.abs(sway).max() == pytest.approx(amplitude, rel=0.1)
    assert sway.min() < -0.8 * amplitude and sway.max() > 0.8 * amplitude
    crossings = np.count_nonzero(np.diff(np.sign(sway)) != 0)
    assert 4 <= crossings <= 16, 'about one sway a stride, 0.4-0.6 Hz over 8 s'


def test_the_depth_camera_sees_the_sway():
    person = quiet_participant(0.3)
    robot = Pose2D(0.7, 0.0, 0.0)
    person.reset(robot)
    amplitude = person.traits.sway_amplitude_m
    torso_y = []
    for phase in (math.pi / 2, 3 * math.pi / 2):
        person.phase = phase
        torso_y.append(person.depth_scene(robot).cylinders[0].y_m)
    assert torso_y[0] - torso_y[1] == pytest.approx(2 * amplitude, rel=1e-6)
