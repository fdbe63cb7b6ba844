"""Personalisation (#26): adapt_hppn and adapt_policy.

The personal values and the prior, the warm start, the provenance both record, and the
refusals of a foreign or already personalised model.
"""

import numpy as np
import pytest
import torch

from guide_hppn import checkpoint, checks
from guide_hppn.adapt_hppn import AdaptHppnConfig, adapt_hppn, bag_digest, personal_names
from guide_hppn.hppn import HPPN, HppnConfig
from guide_policy import adapt_policy as ap
from guide_policy import train_policy as tp
from guide_policy.policy import LinearGuide, load_policy, save_linear

PERSON = 'P02'
"""The tiny dataset's held-out participant: the generic models never saw them."""


def _adapt(tiny_models, out, **changes):
    settings = {'generic': str(tiny_models['hppn']), 'vae': str(tiny_models['vae']),
                'data': [str(tiny_models['data'])], 'out': str(out), 'participant': PERSON,
                'steps': 60}
    settings.update(changes)
    return adapt_hppn(AdaptHppnConfig(**settings))


@pytest.fixture(scope='module')
def personalised(tiny_models, tmp_path_factory):
    out = tmp_path_factory.mktemp('adapted') / 'hppn_P02.pt'
    return {'path': out, 'metrics': _adapt(tiny_models, out)}


def test_only_the_personal_values_move_and_the_person_s_error_falls(tiny_models, personalised):
    generic = checkpoint.load_raw(tiny_models['hppn'], 'hppn')['state_dict']
    mine = checkpoint.load_raw(personalised['path'], 'hppn')['state_dict']
    names = set(personal_names(HPPN(HppnConfig())))
    assert names == {'human.lstm.bias_ih_l0', 'human.lstm.bias_ih_l1', 'human.head.weight',
                     'human.head.bias'}
    assert set(mine) == set(generic)
    for name in generic:
        same = torch.equal(mine[name], generic[name])
        assert same != (name in names), name
    m = personalised['metrics']
    assert m['person'] == PERSON and m['episodes'] == 2
    assert m['personal_values'] == 2 * 4 * 64 + 64 * 21 + 21
    assert m['loss_after'] < 0.95 * m['loss_before']


def test_the_personalised_hppn_records_its_generic_model_and_the_person_s_bags(
        tiny_models, personalised):
    ckpt = checkpoint.load_raw(personalised['path'], 'hppn')
    generic = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    data = ckpt['data']
    assert data['generic_sha256'] == generic['sha256'] != ckpt['sha256']
    assert data['person'] == PERSON and data['participants'] == [PERSON]
    assert len(data['person_bags']) == 1 and PERSON in data['person_bags'][0]
    assert data['person_bags_sha256'] == [bag_digest(data['person_bags'][0])]
    assert ckpt['config']['adapt']['personal'] == personal_names(HPPN(HppnConfig()))
    # it loads wherever the generic model does: with its VAE, as the live float64 HPPN
    pair = checks.check_pair(personalised['path'], tiny_models['vae'])
    assert pair.hppn.model.config == HppnConfig()


def test_the_prior_holds_the_personal_values_near_the_generic_ones(tiny_models, tmp_path):
    free = _adapt(tiny_models, tmp_path / 'free.pt', prior_weight=0.0, steps=25)
    held = _adapt(tiny_models, tmp_path / 'held.pt', prior_weight=1e4, steps=25)
    assert held['prior_distance'] < 0.05 * free['prior_distance']


def test_adapt_hppn_refuses_a_personalised_generic_and_an_ambiguous_person(
        tiny_models, personalised, tmp_path):
    with pytest.raises(checkpoint.CheckpointError, match='already personalised'):
        _adapt(tiny_models, tmp_path / 'again.pt', generic=str(personalised['path']))
    with pytest.raises(ValueError, match='holds 3 people'):
        _adapt(tiny_models, tmp_path / 'who.pt', participant='')


def test_the_adapt_hppn_command_refuses_a_foreign_vae(tiny_models, tmp_path, capsys):
    from guide_hppn.adapt_hppn import main
    from guide_hppn.vae import VAE, VaeConfig

    other = tmp_path / 'other_vae.pt'
    checkpoint.save(other, 'vae', VAE(VaeConfig(latent=16, channels=8)),
                    {'model': {'latent': 16, 'channels': 8}})
    with pytest.raises(SystemExit) as stop:
        main(['--generic', str(tiny_models['hppn']), '--vae', str(other), '--data',
              str(tiny_models['data'] / PERSON), '--out', str(tmp_path / 'x.pt')])
    assert stop.value.code == 2
    assert 'trained on the latents of another VAE' in capsys.readouterr().err


def _adapt_policy_config(tiny_models, tiny_policies, personalised, out, **changes):
    settings = {'generic': str(tiny_policies['g_only']['path']),
                'hppn': str(personalised['path']), 'vae': str(tiny_models['vae']),
                'data': [str(tiny_models['data'])], 'out': str(out), 'generations': 3,
                'jobs': 1, 'show_progress': False}
    settings.update(changes)
    return ap.AdaptPolicyConfig(**settings)


def test_adapt_policy_starts_at_the_generic_guide_and_records_the_person(
        tiny_models, tiny_policies, personalised, tmp_path):
    cfg = _adapt_policy_config(tiny_models, tiny_policies, personalised, tmp_path / 'mine')
    pair = checks.check_pair(cfg.hppn, cfg.vae)
    generic_ckpt = checkpoint.load_raw(cfg.generic, 'policy')
    run = ap.training_config(cfg, generic_ckpt, pair.hppn.ckpt)
    generic = load_policy(cfg.generic)
    np.testing.assert_array_equal(tp.initial_params(run), generic.params)
    assert run.reward == 'g_only' and run.held_out == ['P00', 'P01'] and run.patience == 0
    assert run.sigma == pytest.approx(generic_ckpt['metrics']['last']['sigma'])
    metrics = ap.adapt_policy(cfg, pair=pair)
    assert metrics['generations'] == 3
    path = tmp_path / 'mine' / tp.CHECKPOINT
    data = checkpoint.load_raw(path, 'policy')['data']
    assert data['hppn_sha256'] == pair.hppn.sha256
    assert data['init_sha256'] == generic_ckpt['sha256']
    assert data['generic_hppn_sha256'] == generic_ckpt['data']['hppn_sha256']
    assert data['person'] == PERSON and data['participants'] == [PERSON]
    mine = load_policy(path, hppn_ckpt=pair.hppn.ckpt)
    assert isinstance(mine, LinearGuide) and mine.name == 'g_only'
    assert 0 < np.abs(mine.params - generic.params).max() < 1.0
    with pytest.raises(checkpoint.CheckpointError, match='another HPPN'):
        load_policy(cfg.generic, hppn_ckpt=pair.hppn.ckpt)


def test_adapt_policy_refuses_a_foreign_generic_guide_and_a_generic_hppn(
        tiny_models, tiny_policies, personalised, tmp_path):
    foreign = tmp_path / 'foreign.pt'
    save_linear(foreign, np.zeros(531), {'train': {'reward': 'g_only'}}, {'last': {'sigma': 0.1}},
                data={'hppn_sha256': 'f' * 64})
    cfg = _adapt_policy_config(tiny_models, tiny_policies, personalised, tmp_path / 'a',
                               generic=str(foreign))
    with pytest.raises(ap.AdaptError, match='foreign generic guide'):
        ap.adapt_policy(cfg)
    cfg = _adapt_policy_config(tiny_models, tiny_policies, personalised, tmp_path / 'b',
                               hppn=str(tiny_models['hppn']))
    with pytest.raises(ap.AdaptError, match='not personalised'):
        ap.adapt_policy(cfg)
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()


def test_the_adapt_policy_command_names_the_foreign_guide(
        tiny_models, tiny_policies, personalised, tmp_path, capsys):
    foreign = tmp_path / 'foreign.pt'
    save_linear(foreign, np.zeros(531), {'train': {'reward': 'g_only'}}, {'last': {'sigma': 0.1}},
                data={'hppn_sha256': 'f' * 64})
    with pytest.raises(SystemExit) as stop:
        ap.main(['--generic', str(foreign), '--hppn', str(personalised['path']), '--vae',
                 str(tiny_models['vae']), '--data', str(tiny_models['data']), '--out',
                 str(tmp_path / 'out')])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert 'adapt_policy: error:' in err and 'foreign generic guide' in err
