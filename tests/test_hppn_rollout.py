"""The one batched HPPN rollout: batch = one at a time, float32 ~ float64, compaction."""

import numpy as np
import pytest

from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.rollout import Start, rollout, warm_start
from helpers.hppn_models import disagreement_with_torch, random_hppn, save_hppn


@pytest.fixture(scope='module')
def hppn_path(tmp_path_factory):
    return save_hppn(random_hppn(3), tmp_path_factory.mktemp('rollout') / 'hppn.pt')


def _starts(model, b, seed=0):
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.normal(size=(b, 2)), rng.uniform(-3, 3, b)])
    human = poses + np.array([-0.7, 0.05, 0.0])
    return Start.fresh(model, rng.normal(size=(b, 18)) * 0.1, poses, human)


class Counting:
    """A model wrapper that records the batch size of every step."""

    def __init__(self, model):
        self.model, self.sizes = model, []

    def __getattr__(self, name):
        return getattr(self.model, name)

    def step(self, action, response, state):
        self.sizes.append(len(action))
        return self.model.step(action, response, state)


def _policy(stop_at):
    """Turn left more the further right the person is; stop each episode at its own step."""
    def policy(k, index, hidden, robot, human, response):
        a = np.column_stack([3.5 + 0.2 * np.tanh(hidden[:, 0]), 3.5 + 0.2 * np.sin(robot[:, 2])])
        return a, stop_at[index] <= k
    return policy


def test_batched_rollout_equals_one_episode_at_a_time(hppn_path):
    model = NumpyHppn.load(hppn_path)
    b, steps = 6, 30
    start = _starts(model, b)
    stop_at = np.array([3, 30, 12, 0, 29, 17])
    batched = rollout(model, start, steps, policy=_policy(stop_at), keep_hidden=True)
    for i in range(b):
        one = rollout(model, start.select([i]), steps, policy=_policy(stop_at[[i]]),
                      keep_hidden=True)
        for name in ('robot_pose', 'human_pose', 'response', 'action', 'hidden'):
            np.testing.assert_allclose(getattr(batched, name)[i], getattr(one, name)[0],
                                       atol=1e-6, err_msg=name)
        assert batched.length[i] == one.length[0] == min(stop_at[i], steps)
    assert batched.stopped.tolist() == [True, False, True, True, True, True]


@pytest.mark.parametrize('kernel', ['numpy', 'torch'])
def test_float32_stays_within_1e4_of_float64_over_100_steps(tiny_models, kernel):
    m64 = NumpyHppn.load(tiny_models['hppn'])
    m32 = NumpyHppn.load(tiny_models['hppn'], np.float32, kernel)
    rng = np.random.default_rng(1)
    actions = rng.uniform(2.5, 5.0, size=(64, 100, 2))
    start = _starts(m64, 64)
    start32 = Start(m32.zero_state(64), start.response, start.robot_pose, start.human_pose)
    r64 = rollout(m64, start, 100, actions=actions)
    r32 = rollout(m32, start32, 100, actions=actions)
    for name in ('robot_pose', 'human_pose', 'response'):
        assert np.abs(getattr(r64, name) - getattr(r32, name)).max() < 1e-4, name


def test_the_torch_cell_kernel_is_the_numpy_step(hppn_path):
    numpy_kernel = NumpyHppn.load(hppn_path)
    torch_kernel = NumpyHppn.load(hppn_path, kernel='torch')
    # torch.lstm_cell on the 64-unit human LSTM; the 8-unit robot LSTM stays numpy.
    assert len(torch_kernel.human.torch_layers) == 2 and not torch_kernel.robot.torch_layers
    start = _starts(numpy_kernel, 8)
    policy = _policy(np.array([5, 40, 40, 2, 39, 17, 40, 40]))
    a = rollout(numpy_kernel, start, 40, policy=policy, keep_hidden=True)
    b = rollout(torch_kernel, start, 40, policy=policy, keep_hidden=True)
    for name in ('robot_pose', 'human_pose', 'response', 'hidden'):
        np.testing.assert_allclose(a.__dict__[name], b.__dict__[name], atol=1e-9, err_msg=name)
    with pytest.raises(ValueError, match='kernel'):
        NumpyHppn.load(hppn_path, kernel='cuda')


def test_ended_episodes_are_compacted_out_of_the_batch(hppn_path):
    model = Counting(NumpyHppn.load(hppn_path))
    start = _starts(model.model, 4)
    lengths = np.array([2, 5, 5, 9])
    run = rollout(model, start, 10, actions=np.full((4, 10, 2), 3.0), lengths=lengths)
    assert model.sizes == [4, 4, 3, 3, 3, 1, 1, 1, 1]
    assert run.length.tolist() == [2, 5, 5, 9]
    # An ended episode holds its last pose; the mask marks what it reached.
    assert np.all(run.human_pose[0, 2:] == run.human_pose[0, 2])
    assert run.mask()[0].tolist() == [True] * 3 + [False] * 8
    np.testing.assert_allclose(run.final.robot_pose, run.robot_pose[np.arange(4), lengths])


def test_open_loop_feeds_the_given_responses_and_warm_start_continues_the_episode(hppn_path):
    model = NumpyHppn.load(hppn_path)
    rng = np.random.default_rng(2)
    t = 12
    actions = rng.uniform(2.5, 5.0, size=(1, t, 2))
    resp = rng.normal(size=(1, t + 1, 18)) * 0.1
    poses = np.zeros((1, t + 1, 3))
    run = rollout(model, Start.fresh(model, resp[:, 0]), t, actions=actions, responses=resp)
    state = model.zero_state(1)
    for k in range(t):
        _, _, nxt, state = model.step(actions[:, k], resp[:, k], state)
    np.testing.assert_allclose(run.response[0, 1:], resp[0, 1:])
    # The warm start after 7 recorded steps then 5 more = 12 recorded steps straight.
    warm = warm_start(model, actions, resp, poses, poses, np.array([7]))
    rest = rollout(model, warm, t - 7, actions=actions[:, 7:], responses=resp[:, 7:])
    for (h1, c1), (h2, c2) in zip(rest.final.state, state):
        np.testing.assert_allclose(h1, h2, atol=1e-9)
        np.testing.assert_allclose(c1, c2, atol=1e-9)


def test_exactly_one_action_source_is_required(hppn_path):
    model = NumpyHppn.load(hppn_path)
    with pytest.raises(ValueError, match='exactly one action source'):
        rollout(model, _starts(model, 1), 3)


def test_numpy_and_torch_agree_over_100_closed_loop_steps(hppn_path):
    assert disagreement_with_torch(hppn_path, steps=100) < 1e-4
