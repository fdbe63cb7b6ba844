"""The user test's episodes: the robot's view only, and common random numbers across policies.

- No world truth reaches a guide: an episode's sensor readings replayed into a fresh
  live HPPN and controller core, with no world at all, give the same commands and the
  same end; and the world's relative-pose truth can be removed without changing anything.
- Common random numbers: a policy's episodes are bit-identical whichever other
  policies run beside it, and in whatever order.
- Every stream a run draws from has a seed of its own (no two generate the same state).
"""

import numpy as np
import pytest

from guide_common.streams import SEED_LENGTH, Population, Purpose, StreamKey, training
from guide_eval import user_test
from guide_eval.user_test import guide_episode, run_participant, run_streams, stream


def _live(tiny_models):
    from guide_hppn.checks import check_pair

    pair = check_pair(str(tiny_models['hppn']), str(tiny_models['vae']))
    return pair, user_test.live_core(pair)


class Recording:
    """Wraps the robot's sensors: keeps every reading and every command."""

    def __init__(self, sensors):
        self.sensors, self.readings, self.commands = sensors, [], []

    def read(self):
        force, depth = self.sensors.read()
        self.readings.append((np.array(force), depth.copy()))
        return force, depth

    def execute(self, command):
        self.commands.append(command)
        self.sensors.execute(command)


class Replay:
    """Sensors without a world: the recorded readings, in order."""

    def __init__(self, readings):
        self.readings, self.commands = list(readings), []

    def read(self):
        return self.readings.pop(0)

    def execute(self, command):
        self.commands.append(command)


def _episode(tiny_models, tiny_policies, monkeypatch=None, sensors_wrap=Recording):
    from guide_drivers.xtion.depth_render import CameraModel
    from guide_policy import goal_paths
    from guide_policy.controller import ControllerCore
    from guide_policy.policy import load_policy
    from guide_sim.world import World

    pair, live = _live(tiny_models)
    guide = load_policy(tiny_policies['g_only']['path'], pair.hppn.ckpt)
    traits = user_test.test_traits('development', 0, 1)
    streams = {p: stream('development', 0, 1, p, 2, 1)
               for p in (Purpose.WORLD, Purpose.GAIT, Purpose.DEPTH_NOISE)}
    world = World(traits, streams[Purpose.WORLD])
    world.start_episode(streams[Purpose.GAIT])
    sensors = sensors_wrap(user_test.WorldSensors(world, CameraModel(),
                                                  streams[Purpose.DEPTH_NOISE]))
    goal = goal_paths.user_test_paths()['curve1']
    guided = guide_episode(sensors, live, ControllerCore(guide), goal)
    return pair, guide, goal, sensors, guided


def test_a_guide_acts_on_the_robots_sensors_alone(tiny_models, tiny_policies, monkeypatch):
    from guide_policy.controller import ControllerCore
    from guide_sim.world import World

    def no_truth(self):
        raise AssertionError('the guide asked for the true relative pose')

    monkeypatch.setattr(World, 'person_in_robot_frame', no_truth)
    pair, guide, goal, recorded, guided = _episode(tiny_models, tiny_policies)
    assert guided.steps > 3
    assert recorded.commands[user_test.PRE_ROLL_STEPS:] == guided.commands
    _, live = _live(tiny_models)
    replay = Replay(recorded.readings)
    again = guide_episode(replay, live, ControllerCore(guide), goal)
    assert again.commands == guided.commands
    assert again.stop_reason == guided.stop_reason
    np.testing.assert_array_equal(again.start_estimate, guided.start_estimate)
    assert not replay.readings, 'the replay read fewer steps than the episode'


def test_the_start_is_the_hppns_estimate_not_the_truth(tiny_models, tiny_policies):
    _, _, _, sensors, guided = _episode(tiny_models, tiny_policies)
    from guide_common.geometry import relative_poses

    assert guided.start_estimate.shape == (3,)
    start = user_test.PRE_ROLL_STEPS
    truth = relative_poses(np.array(sensors.sensors.robot_poses[start]),
                           np.array(sensors.sensors.human_poses[start]))
    assert not np.allclose(guided.start_estimate, truth)
    # An estimate of a person behind the robot, within a metre of the truth.
    assert guided.start_estimate[0] < 0
    assert np.hypot(*(guided.start_estimate[:2] - truth[:2])) < 1.0


def _run(tiny_models, tiny_policies, names, paths=('curve1', 'straight')):
    policies = {n: str(tiny_policies[n]['path']) for n in names}
    return run_participant(('development', 0, 0, str(tiny_models['hppn']),
                            str(tiny_models['vae']), policies, list(paths), 1, 'blocks'))


def test_a_policys_episodes_do_not_depend_on_the_other_policies(tiny_models, tiny_policies):
    both = _run(tiny_models, tiny_policies, ['g_only', 'g_plus_h'])
    alone = _run(tiny_models, tiny_policies, ['g_only'])
    mine = sorted((e for e in both if e['policy'] == 'g_only'), key=lambda e: e['path'])
    assert [e['path'] for e in mine] == ['curve1', 'straight']
    assert mine == sorted(alone, key=lambda e: e['path'])
    other = sorted((e for e in both if e['policy'] == 'g_plus_h'), key=lambda e: e['path'])
    # The same person on the same path and trial starts the same under both policies.
    for a, b in zip(mine, other):
        assert a['start_relative_pose'] == b['start_relative_pose']
        assert a['human_xy'][0] == b['human_xy'][0]


def _training_keys(seed, participants=13, episodes=140):
    from guide_sim.participant_node import BEFORE_FIRST_EPISODE

    keys = []
    for i in range(participants):
        keys += [StreamKey(Population.TRAINING, seed, i, p) for p in
                 (Purpose.TRAITS, Purpose.WORLD, Purpose.DEPTH_NOISE, Purpose.GUIDANCE)]
        keys += [StreamKey(Population.TRAINING, seed, i, Purpose.GAIT, trial=e + 1)
                 for e in (*range(episodes), BEFORE_FIRST_EPISODE)]
    return keys


def test_every_stream_of_a_run_has_its_own_seed():
    keys = []
    for run in range(3):
        keys += _training_keys(run)
        for population in user_test.POPULATIONS:
            keys += run_streams(population, run, participants=8, paths=7, trials=3)
    vectors = [k.vector() for k in keys]
    assert all(len(v) == SEED_LENGTH and v[-1] != 0 for v in vectors)
    assert len(set(vectors)) == len(vectors)
    states = {np.random.SeedSequence(v).generate_state(4).tobytes() for v in vectors}
    assert len(states) == len(vectors)


def test_the_training_streams_are_the_ones_collection_draws():
    from guide_collect.random_guidance import session_rng
    from guide_sim.participant import episode_rng, participant_traits

    assert session_rng(2, 5).random() == training(2, 5, Purpose.GUIDANCE).random()
    assert episode_rng(2, 5, 0).random() == training(2, 5, Purpose.GAIT, 0).random()
    # The collisions are gone: world != episode 0, episode 0 of P00 != traits of P01.
    assert training(0, 0, Purpose.WORLD).random() != episode_rng(0, 0, 0).random()
    assert participant_traits(0, 1) != participant_traits(0, 0)


def test_the_populations_are_apart():
    dev = [user_test.test_traits('development', 0, i) for i in range(8)]
    conf = [user_test.test_traits('confirmation', 0, i) for i in range(8)]
    later = [user_test.test_traits('confirmation', 1, i) for i in range(8)]
    assert [t.participant_id for t in dev] == [f'T{i:02d}' for i in range(8)]
    assert [t.participant_id for t in conf] == [f'C{i:02d}' for i in range(8)]
    as_values = [lambda ts: {tuple(sorted((k, v) for k, v in t.as_dict().items()
                                          if k != 'participant_id')) for t in ts}]
    d, c, c1 = (as_values[0](x) for x in (dev, conf, later))
    assert not d & c and not c & c1 and len(d) == len(c) == 8


class Scripted:
    """A guide that drives on and stops (degree 0.9) or reaches the end at given steps."""

    def __init__(self, stop_at=None, end_at=None):
        self.stop_at, self.end_at, self.k = stop_at, end_at, 0

    def reset(self, goal_xy):
        self.k = 0

    def act(self, obs):
        self.k += 1
        return np.full((1, 2), 3.0), np.array([0.9 if self.k == self.stop_at else 0.1]), None

    def reached_end(self):
        return np.array([self.k == self.end_at])


class StillSensors:
    """A person who is never seen: zero force, no depth in any block."""

    def __init__(self):
        self.commands = []

    def read(self):
        from guide_sim.depth_blocks import BLOCK_SHAPE

        return np.zeros(2), np.zeros(BLOCK_SHAPE, np.float32)

    def execute(self, command):
        self.commands.append(command)


@pytest.mark.parametrize('guide, max_steps, code, steps', [
    (Scripted(stop_at=4), 100, 'policy', 3),
    (Scripted(end_at=3), 100, 'goal_end', 2),
    (Scripted(), 5, 'step_cap', 5),
])
def test_every_end_of_an_episode_has_its_code(tiny_models, guide, max_steps, code, steps):
    from guide_policy import goal_paths
    from guide_policy.controller import ControllerCore

    _, live = _live(tiny_models)
    sensors = StillSensors()
    # No one in these sensors' depth: the person check would refuse the scripted stops
    # (test_person_trust has that); the subject here is the codes.
    guided = guide_episode(sensors, live, ControllerCore(guide, max_steps=max_steps,
                                                         person_check=False),
                           goal_paths.user_test_paths()['straight'])
    assert guided.stop_reason == code
    assert guided.steps == steps
    assert sensors.commands[user_test.PRE_ROLL_STEPS:] == guided.commands
    assert all(c[:2] == (3.0, 3.0) for c in guided.commands)


def test_an_unknown_stop_reason_is_an_error():
    with pytest.raises(ValueError, match='unknown controller stop reason'):
        user_test.stop_code('the operator sneezed')


def test_the_enumeration_holds_every_stream_the_code_draws(tiny_models, tiny_policies,
                                                           monkeypatch, tmp_path):
    from guide_collect.random_guidance import GuidanceConfig
    from guide_common import streams
    from guide_sim.collect import collect_session

    drawn, real = [], streams.generator

    def recording(key):
        drawn.append(key)
        return real(key)

    monkeypatch.setattr(streams, 'generator', recording)
    monkeypatch.setattr(user_test, 'generator', recording)
    _run(tiny_models, tiny_policies, ['g_only'])
    user_test.latent_agreement(str(tiny_models['vae']), 'development', 0, frames=2)
    collect_session(tmp_path / 'P01', 4, 1, 2, depth_step=8,
                    guidance=GuidanceConfig(episode_min_s=8.0, episode_max_s=10.0))
    enumerated = set(run_streams('development', 0, participants=8, paths=7, trials=3))
    enumerated |= set(_training_keys(4, participants=2, episodes=2))
    purposes = {k.purpose for k in drawn}
    assert {Purpose.TRAITS, Purpose.WORLD, Purpose.GAIT, Purpose.DEPTH_NOISE,
            Purpose.SCHEDULE, Purpose.GUIDANCE, Purpose.MEASUREMENT} <= purposes
    assert set(drawn) <= enumerated, set(drawn) - enumerated
