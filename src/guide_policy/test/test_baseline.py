"""The supervised baseline: model, target movements, run-time stop, checkpoints, training."""

import math

import numpy as np
import pytest
import torch

from guide_common import paper
from guide_common.dataset import Episode
from guide_common.geometry import compose_poses
from guide_hppn import checkpoint, training
from guide_hppn.checkpoint import CheckpointError
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.vae import VAE, VaeConfig
from guide_policy import goal_paths, policy
from guide_policy.baseline import (
    STOP_GRACE_STEPS,
    Baseline,
    BaselineConfig,
    BaselineGuide,
    NumpyBaseline,
    target_movements,
)
from guide_policy.train_baseline import (
    TrainBaselineConfig,
    _latent_keep,
    _stop_loss,
    decision_windows,
    train_baseline,
)

STEP_M = paper.BASELINE_TARGET_SPEED_MPS * paper.STEP_S


def _observation(batch, rng):
    return policy.Observation(
        hidden=np.zeros((batch, paper.HIDDEN_SIZE)), human_pose=np.zeros((batch, 3)),
        response=rng.normal(size=(batch, paper.RESPONSE_SIZE)),
        action=rng.uniform(paper.COLLECT_WHEEL_MIN_RADPS, paper.COLLECT_WHEEL_MAX_RADPS,
                           size=(batch, 2)))


def _episode(rng, participant, episode_id, steps=48, lag=2):
    """Return a random-guidance-like episode whose person follows the wheels `lag` steps late."""
    holds = np.repeat(rng.uniform(paper.COLLECT_WHEEL_MIN_RADPS, paper.COLLECT_WHEEL_MAX_RADPS,
                                  size=(steps // 6 + 1, 2)), 6, axis=0)[:steps]
    late = np.concatenate([np.full((lag, 2), 3.75), holds[:steps - lag]])
    forward = 0.02 * late.mean(axis=1) + 0.005 * rng.normal(size=steps)
    turn = 0.08 * (late[:, 1] - late[:, 0])
    motion = np.stack([forward, np.zeros(steps), turn], axis=1)
    human = np.zeros((steps + 1, 3))
    for k in range(steps):
        human[k + 1] = compose_poses(human[k], motion[k])
    return Episode(
        bag='synthetic', participant_id=participant, episode_id=episode_id,
        action=holds.astype(np.float32), robot_motion=np.zeros((steps, 3)),
        relative_pose=np.zeros((steps + 1, 3)),
        force=rng.normal(size=(steps + 1, 2)).astype(np.float32),
        depth=rng.uniform(0, 1, size=(steps + 1, 60, 80)).astype(np.float16),
        robot_pose=np.zeros((steps + 1, 3)), human_pose=human,
        time_s=np.arange(steps + 1) * paper.STEP_S)


@pytest.fixture(scope='module')
def trained(tmp_path_factory):
    """Train a baseline on 8 synthetic episodes of 4 participants, P03 held out."""
    out = tmp_path_factory.mktemp('baseline')
    torch.manual_seed(0)
    vae_cfg = VaeConfig(channels=4)
    checkpoint.save(out / 'vae.pt', 'vae', VAE(vae_cfg), {'model': vae_cfg.as_dict()})
    checkpoint.save(out / 'hppn.pt', 'hppn', HPPN(), {'model': HppnConfig().as_dict()})
    rng = np.random.default_rng(3)
    episodes = [_episode(rng, f'P{p:02d}', e) for p in range(4) for e in range(2)]
    cfg = TrainBaselineConfig(['synthetic'], str(out / 'vae.pt'), str(out / 'baseline.pt'),
                              epochs=25, batch=32, window=10, held_out=['P03'],
                              show_progress=False, hppn=str(out / 'hppn.pt'), lead=2)
    metrics = train_baseline(cfg, episodes)
    return {'dir': out, 'metrics': metrics, 'cfg': cfg, 'episodes': episodes,
            'path': out / 'baseline.pt', 'hppn': out / 'hppn.pt'}


def test_model_shapes_and_step_matches_sequence():
    model = Baseline(BaselineConfig())
    assert model.lstm.num_layers == paper.BASELINE_LSTMS == 4
    assert model.lstm.hidden_size == paper.BASELINE_LSTM_HIDDEN == 8
    assert model.lstm.input_size == 2 + paper.RESPONSE_SIZE + 3 == 23
    b, t = 3, 5
    g = torch.Generator().manual_seed(0)
    a, r, m = (torch.randn(b, t, n, generator=g) for n in (2, 18, 3))
    with torch.no_grad():
        raw, (h, c) = model(a, r, m)
        assert raw.shape == (b, t, 3) and h.shape == c.shape == (4, b, 8)
        state = None
        for k in range(t):
            step, state = model.step(a[:, k], r[:, k], m[:, k], state)
            assert step.shape == (b, 3)
            assert torch.allclose(step, raw[:, k], atol=1e-6)


def test_numpy_step_matches_the_torch_model():
    torch.manual_seed(2)
    model = Baseline(BaselineConfig())
    with torch.no_grad():
        model.norm_input.mean.normal_()
        model.norm_input.std.uniform_(0.5, 2.0)
    net = NumpyBaseline(model)
    g = torch.Generator().manual_seed(1)
    a, r, m = (torch.randn(4, 6, n, generator=g, dtype=torch.float64) for n in (2, 18, 3))
    with torch.no_grad():
        raw, _ = model(a.float(), r.float(), m.float())
    state = net.initial_state(4)
    for k in range(6):
        step, state = net.step(a[:, k].numpy(), r[:, k].numpy(), m[:, k].numpy(), state)
        assert np.allclose(step, raw[:, k].numpy(), atol=1e-5)


def test_target_movements_of_a_straight_4m_path():
    path = goal_paths.user_test_paths()['straight']
    moves = target_movements(path, paper.BASELINE_TARGET_SPEED_MPS, paper.STEP_S)
    assert len(moves) == math.ceil(4.0 / 0.09) == 45
    assert np.allclose(np.hypot(moves[:, 0], moves[:, 1]), 0.09, atol=1e-9)
    assert np.allclose(moves[:, 1:], 0.0, atol=1e-9)
    assert np.isclose(STEP_M, 0.09)


def test_target_movements_follow_a_bend_in_any_frame():
    path = goal_paths.user_test_paths()['curve1']
    moves = target_movements(path)
    assert len(moves) == 45
    step = np.hypot(moves[:, 0], moves[:, 1])
    assert np.all(step <= 0.09 + 1e-9) and np.all(step > 0.0899)  # chords of 0.09 m arcs
    assert np.isclose(moves[:, 2].sum(), np.pi / 2, atol=1e-3)  # the path's own turn
    assert np.all(moves[:, 2] >= -1e-9)
    placed = goal_paths.place(path, np.array([1.0, -2.0, 2.5]))
    padded = np.concatenate([placed, np.repeat(placed[-1:], 7, axis=0)])  # a padded goal
    assert np.allclose(target_movements(padded), moves, atol=1e-9)
    assert len(target_movements(path[:101])) == math.ceil(2.0 / 0.09)
    with pytest.raises(ValueError):
        target_movements(path[:, :1])


def _two_goals():
    paths = goal_paths.user_test_paths()
    long_goal = goal_paths.place(paths['curve2'], np.array([0.5, 0.2, 0.3]))
    short_goal = goal_paths.place(np.concatenate([paths['straight'][:101],
                                                  np.repeat(paths['straight'][100:101], 100,
                                                            axis=0)]),
                                  np.array([-1.0, 0.0, -1.0]))
    return np.stack([long_goal, short_goal])


def test_the_stop_is_the_model_output_and_reached_end_only_bounds_it(baseline_with_stop_bias):
    """A model that never says stop runs its sequence, the lead and the grace, then ends."""
    guide = baseline_with_stop_bias(-30.0, lead=3)
    guide.reset(_two_goals())
    expected = np.array([45, 23])  # ceil(4 / 0.09), ceil(2 / 0.09) target movements
    assert np.array_equal(guide.steps, expected)
    assert np.array_equal(guide.max_steps, expected + 3 + STOP_GRACE_STEPS)
    rng = np.random.default_rng(0)
    for k in range(1, 60):
        wheels, stop, extra = guide.act(_observation(2, rng))
        assert extra is None and wheels.shape == (2, 2) and stop.shape == (2,)
        assert np.all(wheels >= paper.COLLECT_WHEEL_MIN_RADPS)
        assert np.all(wheels <= paper.COLLECT_WHEEL_MAX_RADPS)
        assert np.array_equal(stop, np.zeros(2))
        assert np.array_equal(guide.reached_end(), k >= guide.max_steps)
    guide = baseline_with_stop_bias(30.0)
    guide.reset(_two_goals())
    wheels, stop, _ = guide.act(_observation(2, rng))
    assert np.array_equal(stop, np.ones(2)) and not guide.reached_end().any()
    assert np.all(wheels == paper.COLLECT_WHEEL_MIN_RADPS)
    assert guide.name == 'baseline'


def test_zero_targets_follow_the_sequence(baseline_with_stop_bias):
    """After its target movements the model is fed zero movement, as in its end windows."""
    guide = baseline_with_stop_bias(-30.0)
    fed = []
    real_step = guide.net.step
    guide.net.step = lambda a, r, m, s: (fed.append(m.copy()), real_step(a, r, m, s))[1]
    guide.reset(_two_goals()[1:])
    for _ in range(30):
        guide.act(_observation(1, np.random.default_rng(1)))
    fed = np.concatenate(fed)
    assert np.allclose(fed[:23], target_movements(_two_goals()[1]))
    assert np.all(fed[23:] == 0.0)


def test_guide_stops_on_non_finite_input():
    guide = BaselineGuide(Baseline(BaselineConfig()))
    guide.reset(goal_paths.user_test_paths()['straight'][None])
    obs = _observation(1, np.random.default_rng(0))
    obs.response[0, 3] = np.nan
    wheels, stop, _ = guide.act(obs)
    assert stop[0] == 1.0 and np.all(np.isfinite(wheels))
    assert np.all(wheels <= paper.COLLECT_WHEEL_MAX_RADPS)


def test_training_loss_decreases_and_held_out_is_excluded(trained):
    m = trained['metrics']
    assert m['loss'][-1] < 0.5 * m['loss'][0]
    assert m['lead_steps'] == 2 and m['windows'] > 0
    assert 'held_out_rmse_radps' in m
    assert m['train_rmse_radps'] < m['train_hold_rmse_radps']
    ckpt = checkpoint.load_raw(trained['path'], 'policy')
    data = ckpt['data']
    assert data['held_out'] == ['P03'] and len(data['validation']) == 1
    assert sorted(data['participants'] + data['validation']) == ['P00', 'P01', 'P02']
    assert m['validation'] == data['validation']
    assert len(m['validation_rmse_radps']) == len(m['loss'])
    assert m['stop']['reason'] in training.STOP_REASONS
    assert data['hppn_sha256'] == checkpoint.load_raw(trained['hppn'], 'hppn')['sha256']
    assert data['vae_sha256'] == checkpoint.load_raw(trained['cfg'].vae, 'vae')['sha256']
    assert ckpt['config']['model']['type'] == 'baseline'
    assert ckpt['config']['train']['epochs'] == 25


def test_the_linear_regression_recovers_a_linear_rule_and_is_reported(trained):
    """Targets made linear in the inputs are fitted exactly; the trainer reports its RMSE."""
    from guide_policy.train_baseline import linear_regression, linear_rmse

    rng = np.random.default_rng(3)
    w = {'action': rng.uniform(2.5, 5.0, (40, 6, 2)), 'response': rng.normal(0, 1, (40, 6, 18)),
         'movement': rng.normal(0, 0.05, (40, 6, 3))}
    x = np.concatenate([w['action'], w['response'], w['movement']], -1)
    true = rng.normal(0, 0.3, (23, 2))
    w['target'] = x @ true + 3.75
    w['act_mask'] = np.ones((40, 6))
    w['act_mask'][:, -1] = 0.0  # an end window's stop decision: no action target
    w['target'][:, -1] = 1e3
    weights = linear_regression(w)
    assert np.allclose(weights[:-1], true, atol=1e-3) and np.allclose(weights[-1], 3.75,
                                                                       atol=1e-2)
    assert linear_rmse(weights, w) < 1e-3
    w['target'][:, :-1] += rng.normal(0, 0.2, w['target'][:, :-1].shape)
    assert linear_rmse(linear_regression(w), w) == pytest.approx(0.2, rel=0.15)
    m = trained['metrics']
    assert 0 < m['train_linear_rmse_radps'] and 0 < m['held_out_linear_rmse_radps']


def test_decision_windows_pair_each_action_with_the_later_movement(trained):
    episode = trained['episodes'][0]
    latent = np.zeros((episode.steps + 1, 16), np.float32)
    w = decision_windows([episode], [latent], window=5, lead=2, ends=False)
    # window 0 covers decisions k = 1..5: current action a[k-1], target a[k], movement k + 2
    assert np.array_equal(w['action'][0], episode.action[0:5])
    assert np.array_equal(w['target'][0], episode.action[1:6])
    assert len(w['action']) == episode.steps - 5 - 2
    moved = compose_poses(episode.human_pose[3], w['movement'][0, 0])
    assert np.allclose(moved, episode.human_pose[4], atol=1e-5)
    assert not w['stop'].any() and w['act_mask'].all()


def test_the_end_window_teaches_the_stop_at_the_recorded_end(trained):
    """Decisions T - W + 1 .. T; zero movement past the recording; stop 1 only at T."""
    episode = trained['episodes'][0]
    t = episode.steps
    latent = np.zeros((t + 1, 16), np.float32)
    plain = decision_windows([episode], [latent], window=5, lead=2, ends=False)
    w = decision_windows([episode], [latent], window=5, lead=2)
    assert len(w['action']) == len(plain['action']) + 1
    end = {k: v[-1] for k, v in w.items()}
    assert np.array_equal(end['stop'], [0, 0, 0, 0, 1])
    assert np.array_equal(end['act_mask'], [1, 1, 1, 1, 0])
    assert np.array_equal(end['action'], episode.action[t - 5:t])
    assert np.array_equal(end['target'][:4], episode.action[t - 4:t])
    assert np.all(end['movement'][2:] == 0.0) and np.any(end['movement'][:2] != 0.0)
    assert np.allclose(end['response'][:, :2], episode.force[t - 4:t + 1])


def test_the_stop_loss_weighs_the_stops_as_much_as_the_rest():
    target = torch.zeros(4, 10)
    target[:, -1] = 1.0
    right = torch.where(target > 0, 20.0, -20.0)
    assert float(_stop_loss(right, target)) < 1e-6
    wrong_stop = right.clone()
    wrong_stop[:, -1] = 0.0  # every stop at probability 0.5: log 2 on 4 of 40 decisions
    assert float(_stop_loss(wrong_stop, target)) == pytest.approx(math.log(2) / 2, rel=1e-4)
    wrong_go = right.clone()
    wrong_go[:, :-1] = 0.0  # every other decision at 0.5
    assert float(_stop_loss(wrong_go, target)) == pytest.approx(math.log(2) / 2, rel=1e-4)
    assert float(_stop_loss(torch.zeros(2, 3), torch.zeros(2, 3))) == pytest.approx(
        math.log(2) / 2, rel=1e-4)


def test_latent_dropout_removes_the_whole_latent_of_a_decision():
    torch.manual_seed(0)
    keep = _latent_keep((200, 20), 0.5, 'cpu')
    assert keep.shape == (200, 20, 1) and set(keep.unique().tolist()) == {0.0, 2.0}
    assert 0.45 < float((keep == 0).float().mean()) < 0.55
    assert _latent_keep((2, 3), 0.0, 'cpu') is None
    model = Baseline(BaselineConfig())
    g = torch.Generator().manual_seed(1)
    a, r, m = (torch.randn(2, 6, n, generator=g) for n in (2, 18, 3))
    other = r.clone()
    other[..., 2:] = torch.randn(2, 6, 16, generator=g)
    drop = torch.zeros(2, 6, 1)
    with torch.no_grad():
        same = [model(a, x, m, latent_keep=drop)[0] for x in (r, other)]
        moved = [model(a, x, m)[0] for x in (r, other)]
    assert torch.equal(same[0], same[1]) and not torch.equal(moved[0], moved[1])


def test_the_trained_baseline_stops_itself_near_the_recorded_end(trained):
    """On held-out episodes fed whole, its stop output falls within 2 steps of T."""
    m = trained['metrics']
    offsets = np.asarray(m['held_out_stop_offset_steps'])
    assert len(offsets) == 2  # P03's episodes
    assert m['held_out_stop_within_share'] == np.mean(np.abs(offsets) <= 2)
    assert m['held_out_stop_within_share'] == 1.0, offsets


def test_checkpoint_round_trip_through_load_policy(trained):
    hppn_ckpt = checkpoint.load_raw(trained['hppn'], 'hppn')
    guide = policy.load_policy(trained['path'], hppn_ckpt)
    assert isinstance(guide, BaselineGuide) and guide.name == 'baseline'
    ckpt = checkpoint.load_raw(trained['path'], 'policy')
    for name, value in guide.model.state_dict().items():
        assert torch.equal(value, ckpt['state_dict'][name])
    assert guide.model.config.lead_steps == 2
    goal = goal_paths.user_test_paths()['straight'][None]
    again = BaselineGuide.from_checkpoint(ckpt, trained['path'])
    guide.reset(goal)
    again.reset(goal)
    obs = _observation(1, np.random.default_rng(2))
    assert np.array_equal(guide.act(obs)[0], again.act(obs)[0])


def test_refuses_wrong_checkpoints(trained, tmp_path):
    ckpt = checkpoint.load_raw(trained['path'], 'policy')
    path = trained['path']

    def variant(**config_model):
        bad = dict(ckpt)
        bad['config'] = {**ckpt['config'], 'model': {**ckpt['config']['model'],
                                                     **config_model}}
        return bad

    with pytest.raises(CheckpointError, match='type'):
        BaselineGuide.from_checkpoint(variant(type='linear'), path)
    with pytest.raises(CheckpointError, match='unknown'):
        BaselineGuide.from_checkpoint(variant(extra=1), path)
    with pytest.raises(CheckpointError, match='shape'):
        BaselineGuide.from_checkpoint(variant(hidden=16), path)
    with pytest.raises(CheckpointError):
        BaselineGuide.from_checkpoint(variant(target_speed_mps=0.0), path)
    with pytest.raises(CheckpointError, match='expected'):
        BaselineGuide.from_checkpoint({**ckpt, 'kind': 'hppn'}, path)
    tampered = {**ckpt, 'state_dict': {k: v.clone() for k, v in ckpt['state_dict'].items()}}
    tampered['state_dict']['head.bias'] += 1.0
    with pytest.raises(CheckpointError, match='SHA-256'):
        BaselineGuide.from_checkpoint(tampered, path)
    other = tmp_path / 'other_hppn.pt'
    torch.manual_seed(5)
    checkpoint.save(other, 'hppn', HPPN(), {'model': HppnConfig().as_dict()})
    with pytest.raises(CheckpointError, match='another HPPN'):
        policy.load_policy(path, checkpoint.load_raw(other, 'hppn'))


def test_training_requires_the_paired_hppn(trained, tmp_path):
    cfg = trained['cfg']
    with pytest.raises(ValueError, match='hppn'):
        train_baseline(TrainBaselineConfig(cfg.data, cfg.vae, str(tmp_path / 'b.pt'),
                                           epochs=1, show_progress=False),
                       trained['episodes'])
