"""The trainers stop when they are done, on a validation split, and resume where they stopped."""

import math

import pytest
import torch

from guide_hppn import checkpoint, training
from guide_hppn.data import load_episodes, validation_split
from guide_hppn.training import EarlyStopping

SMALL_VAE = {'latent': 16, 'channels': 4, 'kl_weight': 1e-3}


def test_patience_stops_after_that_many_evaluations_without_a_relative_improvement():
    stopper = EarlyStopping(patience=2, min_improvement=0.1)
    assert stopper.update(1.0, 1) and not stopper.stop
    assert not stopper.update(0.95, 2), 'a 5 % fall is not the 10 % asked for'
    assert stopper.update(0.85, 3) and stopper.waited == 0, 'an improvement resets it'
    assert not stopper.update(float('nan'), 4) and not stopper.stop
    assert not stopper.update(0.9, 5) and stopper.stop
    assert (stopper.best, stopper.best_at) == (0.85, 3)


def test_patience_0_never_stops_and_the_state_round_trips():
    stopper = EarlyStopping(patience=0)
    assert not stopper.update(float('nan'), 0), 'a NaN is never the best'
    for k in range(1, 50):
        stopper.update(1.0, k)
    assert not stopper.stop and stopper.best_at == 1
    again = EarlyStopping(patience=0)
    again.load_state_dict(stopper.state_dict())
    assert again.state_dict() == stopper.state_dict()
    with pytest.raises(ValueError):
        EarlyStopping(patience=-1)


def test_the_batches_go_on_from_a_saved_step_as_if_never_stopped():
    def run(steps, state=None):
        loop = training.Batches(10, 4, 11, torch.Generator().manual_seed(3))
        if state is not None:
            loop.load_state_dict(state)
        taken = []
        for idx in loop:
            taken.append(idx.tolist())
            if len(taken) == steps:
                break
        return taken, loop.state_dict()

    whole, _ = run(11)
    for cut in (2, 3, 6):  # inside an epoch, at its end, inside a later one
        first, state = run(cut)
        rest, _ = run(11, state)
        assert first + rest == whole
    assert sorted(sum(whole[:3], [])) == list(range(10)), 'an epoch is a permutation'


def test_the_validation_split_is_drawn_from_the_training_participants_only(tiny_dataset):
    episodes, _ = load_episodes([str(tiny_dataset)], depth=False)
    for seed in range(6):
        split = validation_split(episodes, ['P02'], 0.5, seed)
        assert len(split) == 1 and 'P02' not in split
        assert split == validation_split(episodes, ['P02'], 0.5, seed), 'seeded'
    assert {p for s in range(6) for p in validation_split(episodes, [], 0.1, s)} <= {
        'P00', 'P01', 'P02'}
    assert validation_split(episodes, ['P01', 'P02'], 0.9, 0) == [], 'one left: it trains'
    assert validation_split(episodes, [], 0.99, 0) != ['P00', 'P01', 'P02']
    with pytest.raises(ValueError, match='held out'):
        validation_split(episodes, ['P02'], 0.1, 0, given=['P02'])


def test_a_partial_of_other_settings_or_unreadable_is_ignored_with_a_line(tmp_path):
    lines = []
    out = tmp_path / 'm.pt'
    training.Partial(out, {'steps': 5}, lines.append).save({'evaluations': 1, 'x': 2})
    assert training.Partial(out, {'steps': 5}, lines.append).load()['x'] == 2
    assert training.Partial(out, {'steps': 6}, lines.append).load() is None
    assert 'other settings (steps 5 now 6)' in lines[-1]
    (tmp_path / 'm.pt.partial').write_bytes(b'cut short')
    assert training.Partial(out, {'steps': 5}, lines.append).load() is None
    assert 'not a readable partial state' in lines[-1]


def _vae(episodes, out, **kw):
    from guide_hppn.train_vae import TrainVaeConfig, train_vae

    stop_after = kw.pop('stop_after', None)
    cfg = TrainVaeConfig([], str(out), batch=16, held_out=['P02'], validation_share=0.5,
                         model=SMALL_VAE, show_progress=False, **kw)
    return train_vae(cfg, episodes=episodes, stop_after=stop_after)


def test_the_vae_stops_on_its_validation_patience_and_keeps_its_best(tiny_dataset, tmp_path,
                                                                     capsys):
    episodes, _ = load_episodes([str(tiny_dataset)])
    # lr 0.05 saturates a 4-channel VAE within a few epochs: the validation loss stalls
    m = _vae(episodes, tmp_path / 'v.pt', epochs=60, lr=0.05, patience=2)
    assert m['stop']['reason'] == 'patience' and m['stop']['epoch'] < 60
    assert m['stop']['best_validation_loss'] == min(m['validation_loss'])
    assert len(m['validation_loss']) == m['stop']['epoch'], 'once an epoch'
    assert 'vae: step' in capsys.readouterr().out, 'a log line per epoch off a terminal'
    raw = checkpoint.load_raw(tmp_path / 'v.pt', 'vae')
    assert raw['data']['participants'] == ['P01'] and raw['data']['validation'] == ['P00']
    assert raw['data']['held_out'] == ['P02'] and not (tmp_path / 'v.pt.partial').exists()


def test_an_interrupted_vae_resumes_to_the_uninterrupted_result(tiny_dataset, tmp_path,
                                                                 capsys):
    episodes, _ = load_episodes([str(tiny_dataset)])
    settings = {'steps': 12, 'eval_every': 3, 'patience': 2}
    whole = _vae(episodes, tmp_path / 'whole.pt', **settings)
    with pytest.raises(training.Interrupted):
        _vae(episodes, tmp_path / 'cut.pt', stop_after=2, **settings)  # at step 6 of 12
    assert (tmp_path / 'cut.pt.partial').exists()
    with pytest.raises(training.Interrupted):  # resumed at step 6, cut again at step 9
        _vae(episodes, tmp_path / 'cut.pt', stop_after=3, **settings)
    assert 'after 2 evaluations' in capsys.readouterr().out
    resumed = _vae(episodes, tmp_path / 'cut.pt', **settings)
    assert 'after 3 evaluations' in capsys.readouterr().out
    assert not (tmp_path / 'cut.pt.partial').exists()
    a, b = (checkpoint.load_raw(tmp_path / f'{n}.pt', 'vae') for n in ('whole', 'cut'))
    assert a['sha256'] == b['sha256'] and a['metrics'] == b['metrics']
    assert {k: v for k, v in whole.items() if k != 'seconds'} == \
        {k: v for k, v in resumed.items() if k != 'seconds'}
    assert whole['stop']['reason'] in training.STOP_REASONS


def test_an_interrupted_hppn_resumes_to_the_uninterrupted_result(tiny_models, tmp_path,
                                                                  capsys):
    from guide_hppn.train_hppn import TrainHppnConfig, train_hppn

    episodes, _ = load_episodes([str(tiny_models['data'])])

    def run(name, stop_after=None):
        cfg = TrainHppnConfig([], str(tiny_models['vae']), str(tmp_path / name),
                              robot_epochs=3, human_epochs=3, closed_loop_epochs=2,
                              batch=64, held_out=['P02'], validation_share=0.5,
                              response_noise=0.05, show_progress=False)
        return train_hppn(cfg, episodes=episodes, stop_after=stop_after)

    whole = run('whole.pt')
    with pytest.raises(training.Interrupted):
        run('cut.pt', stop_after=4)  # inside the teacher-forced human stage
    assert 'resuming' not in capsys.readouterr().out
    resumed = run('cut.pt')
    assert 'resuming from' in capsys.readouterr().out
    a, b = (checkpoint.load_raw(tmp_path / n, 'hppn') for n in ('whole.pt', 'cut.pt'))
    assert a['sha256'] == b['sha256'] and a['metrics'] == b['metrics']
    assert resumed['stop'].keys() == {'robot', 'human', 'closed_loop'}
    assert all(s['reason'] in training.STOP_REASONS for s in whole['stop'].values())
    assert whole['validation'] == ['P00'] and len(whole['validation_position_m']) == 5
    assert all(math.isfinite(v) for v in whole['validation_loss']['human'])


def test_an_interrupted_baseline_resumes_to_the_uninterrupted_result(tiny_models, tmp_path):
    from guide_policy.train_baseline import TrainBaselineConfig, train_baseline

    episodes, _ = load_episodes([str(tiny_models['data'])])

    def run(name, stop_after=None):
        cfg = TrainBaselineConfig([], str(tiny_models['vae']), str(tmp_path / name), epochs=3,
                                  held_out=['P02'], hppn=str(tiny_models['hppn']),
                                  show_progress=False)
        return train_baseline(cfg, episodes=episodes, stop_after=stop_after)

    run('whole.pt')
    with pytest.raises(training.Interrupted):
        run('cut.pt', stop_after=1)
    run('cut.pt')
    a, b = (checkpoint.load_raw(tmp_path / n, 'policy') for n in ('whole.pt', 'cut.pt'))
    assert a['sha256'] == b['sha256'] and a['metrics'] == b['metrics']
    assert not (tmp_path / 'cut.pt.partial').exists()
