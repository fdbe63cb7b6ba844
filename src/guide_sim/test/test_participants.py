"""Simulated participants differ, keep their own lateral offset, and lag the robot's turns."""

import numpy as np
import pytest

from guide_collect.random_guidance import GuidanceConfig, episode_actions, session_rng
from guide_sim.participant import participant_traits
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


def test_forces_are_those_of_guided_walking_on_random_guidance():
    config = GuidanceConfig()
    means = []
    for index in range(6):
        actions = episode_actions(session_rng(0, index), config)
        rel, _, _, force = run(index, actions)
        means.append(np.linalg.norm(force, axis=1).mean())
        assert -1.2 < rel[:, 0].mean() < -0.3, 'the follower stays behind the robot'
    assert 1.0 < np.median(means) < 10.0, means


@pytest.mark.parametrize('seed', [0, 1])
def test_random_guidance_follows_the_paper(seed):
    rng = session_rng(seed, 0)
    config = GuidanceConfig()
    for _ in range(20):
        actions = episode_actions(rng, config)
        assert 60 <= len(actions) <= 120
        assert actions.min() >= 2.5 and actions.max() <= 5.0
        changes = np.flatnonzero(np.any(np.diff(actions, axis=0) != 0, axis=1)) + 1
        holds = np.diff(np.concatenate([[0], changes]))
        assert holds.min() >= 4 and holds.max() <= 20
