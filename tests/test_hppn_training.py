"""The trainers learn from bags, record what they learnt from, and the evaluation runs."""

import json
import subprocess

from guide_hppn.checkpoint import load_raw
from guide_hppn.evaluate import evaluate
from helpers.procs import executable


def test_vae_loss_falls_and_the_checkpoint_records_its_data(tiny_models):
    loss = tiny_models['vae_metrics']['train_loss']
    assert loss[-1] < 0.7 * loss[0]
    raw = load_raw(tiny_models['vae'], 'vae')
    assert raw['data']['participants'] == ['P00', 'P01']
    assert raw['data']['held_out'] == ['P02']
    assert raw['config']['train']['epochs'] == 4


def test_hppn_losses_fall_and_it_names_its_vae(tiny_models):
    m = tiny_models['hppn_metrics']
    assert m['robot_loss'][-1] < 0.7 * m['robot_loss'][0]
    assert m['human_loss'][-1] < 0.9 * m['human_loss'][0]
    assert m['windows'] > 50
    assert m['training'] == 'closed_loop' and m['closed_loop_loss'][-1] < m['closed_loop_loss'][0]
    raw = load_raw(tiny_models['hppn'], 'hppn')
    assert raw['data']['vae_sha256'] == load_raw(tiny_models['vae'], 'vae')['sha256']


def test_evaluation_writes_a_table_and_plots_for_held_out_participants(tiny_models, tmp_path):
    report = evaluate(tiny_models['hppn'], tiny_models['vae'], [str(tiny_models['data'])],
                      ['P02'], tmp_path)
    assert report['participants'] == ['P02'] and report['rollouts'] > 0
    assert set(report['table']) == {'hppn_open_loop', 'hppn_closed_loop', 'constant_velocity',
                                    'follow', 'delayed_follower'}
    assert (tmp_path / 'hppn_paths.png').stat().st_size > 1000
    assert '| hppn_closed_loop |' in (tmp_path / 'hppn_eval.md').read_text()
    assert json.loads((tmp_path / 'hppn_eval.json').read_text())['table']


def test_the_trainer_executables_run_from_the_command_line(tiny_models, tmp_path):
    data = str(tiny_models['data'])
    out = subprocess.run([executable('guide_hppn', 'train_vae'), '--data', data, '--out',
                          str(tmp_path / 'v.pt'), '--epochs', '1', '--no-progress'],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert 'train_vae:' in out.stdout and 'stopped by epoch cap at epoch 1' in out.stdout
    assert 'vae: step' in out.stdout, 'one log line per epoch when not on a terminal'
    out = subprocess.run([executable('guide_hppn', 'train_hppn'), '--data', data, '--vae',
                          str(tmp_path / 'v.pt'), '--out', str(tmp_path / 'h.pt'),
                          '--robot-epochs', '1', '--human-epochs', '1', '--no-progress'],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert load_raw(tmp_path / 'h.pt', 'hppn')['config']['train']['robot_epochs'] == 1
    assert 'stopped: robot epoch cap at epoch 1' in out.stdout.splitlines()[-1]


def test_numpy_and_torch_agree_on_the_trained_checkpoint(tiny_models):
    from helpers.hppn_models import disagreement_with_torch

    assert disagreement_with_torch(tiny_models['hppn'], steps=100) < 1e-4


def test_the_vae_trains_a_step_budget_at_any_number_of_frames(tiny_dataset, tmp_path):
    from guide_hppn.data import load_episodes, split_by_participant
    from guide_hppn.train_vae import TrainVaeConfig, train_vae

    episodes, _ = load_episodes([str(tiny_dataset)])
    train_eps, _ = split_by_participant(episodes, ['P02'])
    frames = sum(e.depth.shape[0] for e in train_eps)
    runs = {}
    for held_out in (['P02'], ['P01', 'P02']):
        runs[len(held_out)] = train_vae(TrainVaeConfig(
            [], str(tmp_path / f'vae{len(held_out)}.pt'), steps=7, batch=16,
            held_out=held_out, model={'latent': 16, 'channels': 4, 'kl_weight': 1e-3},
            validation_share=0.0, show_progress=False), episodes=episodes)
    assert runs[1]['frames'] == frames and runs[2]['frames'] < frames
    for m in runs.values():
        assert m['steps'] == 7
        assert len(m['train_loss']) == -(-7 // -(-m['frames'] // 16))
