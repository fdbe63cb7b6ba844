"""CMA-ES on the HPPN simulator: it learns, it resumes exactly, its checkpoints are strict."""

import subprocess

import numpy as np
import pytest

from guide_common import paper
from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.vae import load_vae
from guide_policy import goal_paths, rewards
from guide_policy.policy import load_policy
from guide_policy.simulate import Generations, StartBank, run_generation, run_guide
from guide_policy.train_policy import TrainPolicyConfig, start_bank, train_policy


def executable(package, name):
    from ament_index_python.packages import get_package_prefix

    return f'{get_package_prefix(package)}/lib/{package}/{name}'


def _cfg(tiny_models, out, **kw):
    return TrainPolicyConfig([str(tiny_models['data'])], str(tiny_models['hppn']),
                             str(tiny_models['vae']), str(out), held_out=['P02'],
                             show_progress=False, patience=0, **kw)


@pytest.mark.parametrize('reward', ['g_only', 'g_plus_h', 'g_plus_f'])
def test_cma_es_raises_the_mean_reward(tiny_policies, reward):
    m = tiny_policies[reward]['metrics']
    assert m['generations'] == 8 and m['episodes'] == 8 * 32 * 16
    assert m['last_mean'] > m['first_mean'] + 50.0, m
    log = (tiny_policies[reward]['dir'] / 'cma_log.csv').read_text().splitlines()
    assert log[0].startswith('generation,best,mean') and len(log) == 9
    assert (tiny_policies[reward]['dir'] / 'convergence.png').stat().st_size > 1000


def test_a_resumed_run_ends_where_an_uninterrupted_one_does(tiny_models, tmp_path):
    whole = train_policy(_cfg(tiny_models, tmp_path / 'whole', generations=4, resume=False,
                              jobs=2))
    train_policy(_cfg(tiny_models, tmp_path / 'split', generations=4, resume=False, jobs=2),
                 stop_after=2)
    resumed = train_policy(_cfg(tiny_models, tmp_path / 'split', generations=4, resume=True,
                                jobs=2))
    assert resumed['generations'] == whole['generations'] == 4
    a = checkpoint.load_raw(tmp_path / 'whole' / 'policy.pt', 'policy')['state_dict']
    b = checkpoint.load_raw(tmp_path / 'split' / 'policy.pt', 'policy')['state_dict']
    for name in a:
        np.testing.assert_array_equal(a[name].numpy(), b[name].numpy())
    assert resumed['last_mean'] == whole['last_mean']


def test_a_policy_refuses_an_hppn_it_was_not_trained_on(tiny_policies, tiny_models, tmp_path):
    hppn = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    load_policy(tiny_policies['g_only']['path'], hppn)
    other = dict(hppn, sha256='0' * 64)
    with pytest.raises(CheckpointError, match='another HPPN'):
        load_policy(tiny_policies['g_only']['path'], other)
    with pytest.raises(CheckpointError, match="a 'hppn' checkpoint, expected 'policy'"):
        load_policy(tiny_models['hppn'])


def test_trained_policies_run_the_seven_paths_on_the_simulator(tiny_policies, tiny_models):
    hppn_ckpt = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    model = NumpyHppn(hppn_ckpt)
    bank, _ = start_bank(_cfg(tiny_models, 'unused'), load_vae(tiny_models['vae']))
    goals = goal_paths.user_test_paths()
    local = np.stack(list(goals.values()))
    guide = load_policy(tiny_policies['g_only']['path'], hppn_ckpt)
    scores, run, _ = run_guide(model, bank, guide, local, np.arange(len(local)) % len(bank))
    assert scores.frechet_m.shape == (7,) and np.all(np.isfinite(scores.frechet_m))
    assert np.all(run.length <= 100) and np.all(scores.sparc <= 0)


def test_train_policy_refuses_bad_arguments_in_one_line(tiny_models, tmp_path):
    cases = [(['--generations', '0'], '--generations must be at least 1'),
             (['--hppn', str(tiny_models['vae'])], "a 'vae' checkpoint, expected 'hppn'"),
             (['--data', str(tmp_path / 'none')], 'does not exist')]
    for extra, words in cases:
        args = {'--data': str(tiny_models['data']), '--hppn': str(tiny_models['hppn']),
                '--vae': str(tiny_models['vae']), '--out': str(tmp_path / 'o')}
        for k, v in zip(extra[::2], extra[1::2]):
            args[k] = v
        cmd = [executable('guide_policy', 'train_policy')]
        for k, v in args.items():
            cmd += [k, v]
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert out.returncode == 2, out.stderr
        assert 'Traceback' not in out.stderr and words in out.stderr, out.stderr
        assert out.stderr.strip().splitlines()[-1].startswith('train_policy: error:')


def test_a_generation_shared_over_workers_scores_every_episode_the_same(tiny_models):
    rng = np.random.default_rng(4)
    hppn = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    bank = StartBank(rng.normal(0, 0.3, size=(8, 18)), np.tile([-0.7, 0.0, 0.0], (8, 1)),
                     list(range(8)))
    params = rng.normal(0, 0.05, size=(5, paper.POLICY_PARAMS))
    goals = goal_paths.random_goal_paths(rng, 3)
    starts = rng.integers(0, 8, 3)
    with Generations(hppn, bank, jobs=1) as one, Generations(hppn, bank, jobs=2) as two:
        assert one.pool is None and two.pool is not None
        f1, s1 = one(params, goals, starts, 'g_plus_h')
        f2, s2 = two(params, goals, starts, 'g_plus_h')
    assert len(f1) == 5 and len(s1.time_s) == 15
    # The same episodes; float32 sums over other batch sizes round differently (~1e-6 m).
    for name in ('time_s', 'stopped', 'steps'):
        np.testing.assert_array_equal(getattr(s1, name), getattr(s2, name), err_msg=name)
    np.testing.assert_allclose(s2.frechet_m, s1.frechet_m, atol=1e-5)
    np.testing.assert_allclose(s2.sparc, s1.sparc, atol=1e-5)
    np.testing.assert_allclose(f2, f1, rtol=1e-7, atol=1e-5)
    np.testing.assert_allclose(s2.force_rms_n, s1.force_rms_n, rtol=1e-6)
    assert two.pool is None, 'the workers end with the context'
    with pytest.raises(ValueError, match='jobs'):
        Generations(hppn, bank, jobs=0)


def _small_generation(tiny_models, seed):
    """Return a float32 simulator, 6 random starts, 3 candidates, 4 goals and their starts."""
    rng = np.random.default_rng(seed)
    model = NumpyHppn(checkpoint.load_raw(tiny_models['hppn'], 'hppn'), np.float32)
    bank = StartBank(rng.normal(0, 0.3, size=(6, 18)), np.tile([-0.7, 0.0, 0.0], (6, 1)),
                     list(range(6)))
    params = rng.normal(0, 0.05, size=(3, paper.POLICY_PARAMS))
    goals, starts = goal_paths.random_goal_paths(rng, 4), rng.integers(0, 6, 4)
    return model, bank, params, goals, starts


def test_g_plus_f_scores_the_pull_the_simulator_predicts(tiny_models):
    """G + F's term is the RMS of the HPPN's predicted force over each episode's boundaries."""
    model, bank, params, goals, starts = _small_generation(tiny_models, 7)
    fit_f, scores, run = run_generation(model, bank, params, goals, starts, 'g_plus_f')
    fit_g, _, _ = run_generation(model, bank, params, goals, starts, 'g_only')
    force = run.response[..., :paper.FORCE_SIZE]
    by_hand = [np.sqrt(np.mean(np.sum(force[i, :n + 1] ** 2, axis=-1)))
               for i, n in enumerate(run.length)]
    np.testing.assert_allclose(scores.force_rms_n, by_hand, rtol=1e-9)
    assert np.all(scores.force_rms_n > 0.0), 'a person holding the handle pulls on it'
    per_candidate = scores.force_rms_n.reshape(3, 4).mean(axis=1)
    np.testing.assert_allclose(fit_f, fit_g - rewards.FORCE_WEIGHT * per_candidate,
                               rtol=1e-9)


def test_a_comfort_weight_reaches_the_fitness(tiny_models):
    """The ablation's SPARC weight: G + H at 100 is G Only + 100 x each candidate's SPARC."""
    model, bank, params, goals, starts = _small_generation(tiny_models, 8)
    fit_h, scores, _ = run_generation(model, bank, params, goals, starts, 'g_plus_h',
                                      weight=100.0)
    fit_g, _, _ = run_generation(model, bank, params, goals, starts, 'g_only')
    sparc = scores.sparc.reshape(3, 4).mean(axis=1)
    assert np.any(sparc < 0), 'a candidate that walks has a SPARC below 0'
    np.testing.assert_allclose(fit_h, fit_g + 100.0 * sparc, rtol=1e-9)


def test_a_policy_trained_over_a_wider_wheel_range_carries_it(tiny_models, tmp_path):
    """The ablation's wheel range: CMA-ES maps into it and the checkpoint carries it.

    The guide loaded from it (the controller's, the user test's) commands inside it.
    """
    cfg = _cfg(tiny_models, tmp_path / 'wide', generations=1, resume=False, jobs=1,
               wheel_min_radps=1.0)
    train_policy(cfg)
    hppn_ckpt = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    guide = load_policy(tmp_path / 'wide' / 'policy.pt', hppn_ckpt)
    assert guide.wheels == (1.0, 5.0)
    rng = np.random.default_rng(9)
    model = NumpyHppn(hppn_ckpt, np.float32)
    bank = StartBank(rng.normal(0, 0.3, size=(4, 18)), np.tile([-0.7, 0.0, 0.0], (4, 1)),
                     list(range(4)))
    params = rng.normal(0, 0.5, size=(4, paper.POLICY_PARAMS))
    goals, starts = goal_paths.random_goal_paths(rng, 4), rng.integers(0, 4, 4)
    _, _, run = run_generation(model, bank, params, goals, starts, 'g_only',
                               wheels=(1.0, 5.0))
    acted = run.action[np.arange(run.action.shape[1])[None, :] < run.length[:, None]]
    assert acted.min() >= 1.0 and acted.max() <= 5.0
    assert acted.min() < 2.5, 'the wider range is used below the paper floor'
    with pytest.raises(ValueError, match='another run'):
        train_policy(_cfg(tiny_models, tmp_path / 'wide', generations=2, resume=True,
                          jobs=1))


def test_the_start_bank_reads_one_depth_frame_an_episode_and_is_the_same(tiny_models):
    """CMA-ES needs each episode's first frame: decoding one gives the bank all frames give."""
    from guide_hppn.data import load_episodes

    cfg = _cfg(tiny_models, 'unused')
    vae = load_vae(tiny_models['vae'])
    first, _ = load_episodes(cfg.data, depth_frames=1)
    every, _ = load_episodes(cfg.data)
    assert [len(e.depth) for e in first] == [1] * len(every)
    assert all(len(e.depth) == len(e.force) for e in every)
    for a, b in zip(first, every):
        np.testing.assert_array_equal(a.depth[0], b.depth[0])
        np.testing.assert_array_equal(a.action, b.action)
    bank, _ = start_bank(cfg, vae)  # what train_policy reads: one frame an episode
    full, _ = start_bank(cfg, vae, every)
    np.testing.assert_array_equal(bank.response, full.response)
    np.testing.assert_array_equal(bank.relative_pose, full.relative_pose)
