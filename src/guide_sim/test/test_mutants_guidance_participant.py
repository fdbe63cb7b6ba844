"""Random guidance as the paper draws it, and the participant's reaction delay and torso sway.

Issue 16: holds drawn from [4, 20) (20 never occurring), every episode at the maximum
length, every participant given the same guidance, min and max swapped (caught only by a
numpy crash), and a participant without reaction delay or torso sway all passed the tests.
"""

import dataclasses
import math

import numpy as np
import pytest

from guide_collect.random_guidance import GuidanceConfig, episode_actions, session_rng
from guide_common import paper
from guide_common.geometry import Pose2D
from guide_sim.participant import Participant, participant_traits


def holds_of(actions):
    """Return the lengths of the runs of equal wheel pairs, the last (cut-off) one left out."""
    changes = np.flatnonzero(np.any(np.diff(actions, axis=0) != 0, axis=1)) + 1
    return np.diff(np.concatenate([[0], changes]))


def test_guidance_config_defaults_are_the_papers_figures():
    c = GuidanceConfig()
    assert (c.wheel_min_radps, c.wheel_max_radps) == (2.5, 5.0)
    assert (c.hold_min_steps, c.hold_max_steps) == (4, 20)
    assert (c.episode_min_s, c.episode_max_s) == (15.0, 30.0)
    assert c.step_s == paper.STEP_S == 0.25


def test_holds_cover_4_to_20_steps_inclusive():
    rng = session_rng(0, 0)
    holds = np.concatenate([holds_of(episode_actions(rng)) for _ in range(150)])
    assert holds.min() == 4 and holds.max() == 20
    assert set(range(4, 21)) <= set(holds.tolist())


def test_episode_lengths_spread_over_15_to_30_s():
    rng = session_rng(0, 1)
    lengths = np.array([len(episode_actions(rng)) for _ in range(200)])
    assert lengths.min() >= 60 and lengths.max() <= 120
    assert lengths.min() < 66 and lengths.max() > 114 and len(set(lengths.tolist())) > 30


def test_left_and_right_are_drawn_apart_over_the_whole_range():
    actions = np.concatenate([episode_actions(session_rng(3, 0)) for _ in range(3)])
    assert np.all(actions[:, 0] != actions[:, 1])
    assert actions.min() >= 2.5 and actions.max() <= 5.0
    assert actions.min() < 2.7 and actions.max() > 4.8


def test_every_participant_and_seed_gets_their_own_guidance():
    first = {(seed, index): episode_actions(session_rng(seed, index))
             for seed in (0, 1) for index in range(4)}
    keys = list(first)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            assert not np.array_equal(first[a][:4], first[b][:4]), (a, b)


def test_a_session_is_reproducible_from_its_seed():
    a = [episode_actions(session_rng(7, 2)) for _ in range(2)]
    b = [episode_actions(session_rng(7, 2)) for _ in range(2)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert session_rng(7, 2).random() == np.random.default_rng([7, 2, 7]).random()


def test_episodes_follow_the_documented_draws():
    """Duration, then (hold, pair) draws until the steps are filled; nothing more is drawn."""
    config = GuidanceConfig()
    rng, ref = session_rng(5, 1), session_rng(5, 1)
    for _ in range(30):
        got = episode_actions(rng, config)
        steps = int(round(ref.uniform(15.0, 30.0) / 0.25))
        want, k = [], 0
        while k < steps:
            hold = int(ref.integers(4, 21))
            want += [ref.uniform(2.5, 5.0, size=2)] * hold
            k += hold
        np.testing.assert_array_equal(got, np.array(want[:steps]))


def test_a_narrow_config_is_obeyed():
    config = GuidanceConfig(wheel_min_radps=3.0, wheel_max_radps=3.5, hold_min_steps=2,
                            hold_max_steps=3, episode_min_s=2.0, episode_max_s=2.5)
    rng = np.random.default_rng(0)
    holds = []
    for _ in range(50):
        actions = episode_actions(rng, config)
        assert 8 <= len(actions) <= 10
        assert actions.min() >= 3.0 and actions.max() <= 3.5
        holds += holds_of(actions)[:-1].tolist()
    assert set(holds) == {2, 3}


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


@pytest.mark.parametrize('delay_s', [0.2, 0.35, 0.5])
def test_the_person_sets_off_a_reaction_delay_after_the_robot(delay_s):
    # Issue 16: with the reaction delay removed every test still passed.
    delay_steps = round(delay_s / 0.05)
    assert onset_step(quiet_participant(delay_s)) >= delay_steps - 1


def test_a_longer_reaction_delay_sets_off_later():
    assert onset_step(quiet_participant(0.5)) - onset_step(quiet_participant(0.2)) == 6


def walk(person, seconds=8.0, speed_mps=0.4):
    robot = Pose2D()
    person.reset(robot)
    sway = []
    for _ in range(int(seconds / person.dt_s)):
        robot = Pose2D(robot.x_m + speed_mps * person.dt_s, 0.0, 0.0)
        person.step(robot)
        sway.append(person.pose.relative(person.torso_pose())[1])
    return np.array(sway)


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
