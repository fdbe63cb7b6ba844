"""Personalisation (#26): adapt_hppn and adapt_policy.

The personal values and the prior, the warm start, the provenance both record, and the
refusals of a foreign or already personalised model.
"""

import json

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
    # a second search into the same folder resumes only on the same HPPN
    assert tp.resume_state(run, pair.hppn.sha256) is not None
    with pytest.raises(ValueError, match='search on another HPPN'):
        tp.resume_state(run, 'f' * 64)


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


# --- the experiment (guide_eval.adaptation) -----------------------------------------------

def test_new_people_outside_the_ranges_are_outside_them():
    from guide_eval.user_test import test_traits
    from guide_sim.participant import NEW_KINDS

    for draw in ('new_development', 'new_confirmation'):
        people = [test_traits(draw, 0, i) for i in range(16)]
        for i, t in enumerate(people):
            kind = NEW_KINDS[i % len(NEW_KINDS)]
            if kind == 'in_range':
                assert abs(t.lateral_offset_m) <= 0.25 and 0.6 <= t.max_speed_mps <= 1.1
                assert 0.2 <= t.reaction_delay_s <= 0.5
            elif kind == 'far_side':
                assert abs(t.lateral_offset_m) >= 0.35
            elif kind == 'slow':
                assert t.max_speed_mps <= 0.5 and t.speed_tau_s >= 0.7
            elif kind == 'long_delay':
                assert t.reaction_delay_s >= 0.6
            elif kind == 'swaying':
                assert t.sway_amplitude_m >= 0.05
            else:
                assert abs(t.lateral_offset_m) >= 0.3 and t.reaction_delay_s >= 0.55
    dev = test_traits('new_development', 0, 1)
    conf = test_traits('new_confirmation', 0, 1)
    assert dev.participant_id == 'ND01' and conf.participant_id == 'NC01'
    assert dev.lateral_offset_m != conf.lateral_offset_m


@pytest.fixture(scope='module')
def tiny_person(tiny_models, tiny_policies, tmp_path_factory):
    """Run a far-side new person through the whole experiment at tiny sizes."""
    from guide_eval import adaptation as ad

    models = ad.Models(str(tiny_models['hppn']), str(tiny_models['vae']),
                       str(tiny_policies['g_only']['path']),
                       str(tiny_policies['g_plus_h']['path']))
    settings = ad.default_settings(curve=[1, 2], k=2, paths=['straight'], adapt_steps=10,
                                   generations=2, holdout_episodes=2)
    out = tmp_path_factory.mktemp('adaptation')
    result = ad.run_person(('development', 1, models, str(out), settings))
    return {'result': result, 'models': models, 'settings': settings, 'out': out}


def test_a_new_person_is_calibrated_adapted_and_tested(tiny_person):
    from guide_eval.user_test import run_participant

    r = tiny_person['result']
    assert r['person'] == 'ND01' and r['kind'] == 'far_side'
    assert set(r['hppn_errors']) == {'generic', 'k1', 'k2'}
    for errors in r['hppn_errors'].values():
        assert errors['1s'] > 0
    assert r['hppn_errors']['k1'] != r['hppn_errors']['generic']
    assert [r['adaptation'][k]['episodes'] for k in ('1', '2')] == [1, 2]
    assert r['guide']['generations'] == 2
    assert sorted(e['policy'] for e in r['episodes']) == ['baseline', 'g_only',
                                                          'g_only_personal']
    # common random numbers: the generic guide's episode is the user test's without the
    # personalised guide beside it
    m = tiny_person['models']
    alone = run_participant(('new_development', 0, 1, m.hppn, m.vae, {'g_only': m.g_only},
                             ['straight'], 1, 'blocks'))
    mine = next(e for e in r['episodes'] if e['policy'] == 'g_only')
    assert alone[0]['human_xy'] == mine['human_xy']
    folder = tiny_person['out'] / 'development' / 'ND01'
    personal = checkpoint.load_raw(folder / 'guide' / 'policy.pt', 'policy')['data']
    assert personal['person'] == 'ND01'
    assert personal['hppn_sha256'] == checkpoint.load_raw(folder / 'hppn_k2.pt',
                                                          'hppn')['sha256']


def test_a_finished_person_is_read_back_and_other_settings_redo_it(tiny_person, monkeypatch):
    from guide_eval import adaptation as ad

    def refuse(*args, **kwargs):
        raise AssertionError('a finished person was recorded again')
    monkeypatch.setattr(ad, '_record_sessions', refuse)
    again = ad.run_person(('development', 1, tiny_person['models'], str(tiny_person['out']),
                           tiny_person['settings']))
    assert json.dumps(again) == json.dumps(tiny_person['result'])
    with pytest.raises(AssertionError, match='recorded again'):
        ad.run_person(('development', 1, tiny_person['models'], str(tiny_person['out']),
                       {**tiny_person['settings'], 'generations': 3}))


def _synthetic(person, kind, generic_m, personal_m, hppn_generic, hppn_personal, rng):
    episodes = []
    for policy, frechet in (('baseline', generic_m + 0.3), ('g_only', generic_m),
                            ('g_only_personal', personal_m)):
        for path in range(3):
            f = frechet + rng.normal(0, 0.01)
            episodes.append({'participant': person, 'policy': policy, 'path': str(path),
                             'frechet_m': f, 'sparc': -2.0, 'time_s': 12.0, 'stopped': True,
                             'human_xy': [[0, 0], [4, 0]], 'goal_xy': [[0, 0], [4, 0]]})
    errors = {h: hppn_generic * s for h, s in (('1s', 0.2), ('2s', 0.4), ('5s', 1), ('10s', 2))}
    mine = {h: hppn_personal * s for h, s in (('1s', 0.2), ('2s', 0.4), ('5s', 1), ('10s', 2))}
    return {'person': person, 'kind': kind, 'settings': {'k': 5, 'curve': [5]},
            'hppn_errors': {'generic': errors, 'k5': mine}, 'episodes': episodes}


def test_the_report_finds_only_the_planted_effects():
    from guide_eval import adaptation as ad

    rng = np.random.default_rng(3)
    results = [_synthetic(f'X{i}', 'far_side', 0.8 + 0.05 * i, 0.6 + 0.05 * i,
                          1.0 + 0.1 * i, 0.5 + 0.05 * i + rng.normal(0, 0.02), rng)
               for i in range(6)]
    results += [_synthetic(f'I{i}', 'in_range', 0.4 + 0.03 * i, 0.4 + 0.03 * i
                           + rng.normal(0, 0.005), 0.6, 0.6, rng) for i in range(5)]
    rep = ad.evaluate(results)
    assert [c['met'] for c in rep['criteria']] == [True] * 5
    assert rep['criteria'][2]['value'] == pytest.approx(0.5, abs=0.05)
    # the personalised guide worse inside by more than the margin: not non-inferior
    worse = results[:6] + [_synthetic(f'I{i}', 'in_range', 0.4, 0.5 + rng.normal(0, 0.005),
                                      0.6, 0.6, rng) for i in range(5)]
    rep = ad.evaluate(worse)
    assert rep['criteria'][4]['met'] is False
    # no effect outside: neither personalised finding holds
    flat = [_synthetic(f'X{i}', 'slow', 0.8 + 0.05 * i, 0.8 + 0.05 * i + rng.normal(0, 0.01),
                       1.0, 1.0 + rng.normal(0, 0.01), rng) for i in range(6)] + results[6:]
    rep = ad.evaluate(flat)
    met = {c['check']: c['met'] for c in rep['criteria']}
    assert [met[k] for k in met if 'personalised' in k and 'outside' in k] == [False, False]
    text = ad.markdown({'development': rep})
    assert '### The checks of #26, as measured' in text
    assert '| slow | g_only_personal | 18 |' in text and '| far_side |' not in text


def test_noninferiority_is_the_one_sided_paired_test_against_the_margin():
    from scipy import stats

    from guide_eval import report

    rng = np.random.default_rng(5)
    y = rng.uniform(0.3, 0.6, 8)
    x = y + 0.02 + rng.normal(0, 0.01, 8)
    records = [{'participant': f'P{i}', 'policy': p, 'frechet_m': v}
               for i in range(8) for p, v in (('a', x[i]), ('b', y[i]))]
    spec = report.Finding('ni', 'a not worse than b', 'noninferiority', 'frechet_m', 'a', 'b',
                          '', margin=0.05)
    row = report.evaluate_family(records, {'a', 'b'}, (spec,))[0]
    assert row['p_t'] == pytest.approx(stats.ttest_rel(x - 0.05, y, alternative='less').pvalue)
    assert row['mean_diff'] == pytest.approx(np.mean(x - y)) and row['mean_diff'] > 0
    assert row['holds'] and row['ci90'][1] < 0.05
    worse = [dict(r, frechet_m=r['frechet_m'] + 0.06) if r['policy'] == 'a' else r
             for r in records]
    assert not report.evaluate_family(worse, {'a', 'b'}, (spec,))[0]['holds']


def test_the_sessions_of_new_people_have_streams_of_their_own():
    from guide_common.streams import Purpose
    from guide_eval import adaptation as ad
    from guide_eval.user_test import run_streams, stream_key

    seen = {}
    for population in ad.DRAWS.values():
        keys = run_streams(population, 0, ad.PEOPLE, 7, 3)
        for i in range(ad.PEOPLE):
            for slot, count in ((ad.CALIBRATION_SLOT, max(ad.CURVE)),
                                (ad.HOLDOUT_SLOT, ad.HOLDOUT_EPISODES)):
                keys += [stream_key(population, 0, i, p, slot) for p in
                         (Purpose.WORLD, Purpose.GUIDANCE, Purpose.DEPTH_NOISE)]
                keys += [stream_key(population, 0, i, Purpose.GAIT, slot, e + 1)
                         for e in range(count)]
        for key in keys:
            vector = key.vector()
            assert vector not in seen or seen[vector] == key, (key, seen[vector])
            seen[vector] = key
    calibration = ad.session_stream('new_development', 0, 3, ad.CALIBRATION_SLOT)
    holdout = ad.session_stream('new_development', 0, 3, ad.HOLDOUT_SLOT)
    assert calibration(Purpose.GUIDANCE).random() != holdout(Purpose.GUIDANCE).random()
    assert calibration(Purpose.GAIT, 0).random() != calibration(Purpose.GAIT, 1).random()
