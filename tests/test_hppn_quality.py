"""The trained HPPN beats the baselines, simulates plausibly, and its latent sees the person.

On held-out simulated participants it beats both baselines at 2 s and 5 s, runs
closed-loop as a plausible simulator for 100 steps, and its depth latent carries
the person's position.

A small version of the demo (10 participants, coarse depth, few epochs): a couple of
minutes on two cores. The demo reports the same figures at a larger size.
"""

import numpy as np
import pytest

from guide_hppn.data import load_episodes, split_by_participant
from guide_hppn.evaluate import evaluate
from guide_hppn.train_hppn import TrainHppnConfig, train_hppn
from guide_hppn.train_vae import TrainVaeConfig, train_vae
from guide_sim.collect import collect
from guide_sim.random_guidance import GuidanceConfig

HELD_OUT = ['P08', 'P09']


@pytest.fixture(scope='module')
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp('quality')
    collect(root / 'bags', participants=10, episodes=3, seed=21, depth_step=8,
            show_progress=False, jobs=2,
            guidance=GuidanceConfig(episode_min_s=15.0, episode_max_s=20.0))
    episodes, _ = load_episodes([root / 'bags'])
    train_vae(TrainVaeConfig([], str(root / 'vae.pt'), epochs=12, held_out=HELD_OUT,
                             show_progress=False), episodes=episodes)
    train_hppn(TrainHppnConfig([], str(root / 'vae.pt'), str(root / 'hppn.pt'),
                               robot_epochs=60, human_epochs=30, held_out=HELD_OUT,
                               show_progress=False), episodes=episodes)
    train_eps, test_eps = split_by_participant(episodes, HELD_OUT)
    result = evaluate(root / 'hppn.pt', root / 'vae.pt', None, HELD_OUT, root / 'eval',
                      episodes=test_eps, probe_train_episodes=train_eps)
    print((root / 'eval' / 'hppn_eval.md').read_text())
    return result


@pytest.mark.parametrize('horizon', ['2s', '5s'])
def test_hppn_beats_both_baselines_on_held_out_participants(report, horizon):
    table = report['table']
    hppn = table['hppn_closed_loop'][horizon]['position_m']
    for baseline in ('constant_velocity', 'follow'):
        assert hppn < table[baseline][horizon]['position_m'], (horizon, baseline, table)
    assert table['hppn_open_loop'][horizon]['position_m'] <= hppn + 0.02


def test_closed_loop_person_stays_plausible_for_100_steps(report):
    cl = report['closed_loop']
    assert cl['finite'] and cl['steps'] == 100
    assert 0.2 < cl['distance_min_m'] and cl['distance_max_m'] < 1.6
    assert cl['share_ahead_of_robot'] < 0.02, 'the simulated person never walks through it'


def test_depth_latent_carries_the_position_and_heading(report):
    r2 = report['latent_probe_r2']
    assert r2['y_m'] >= 0.8 and r2['position_2d'] >= 0.8, r2
    assert r2['theta_rad'] >= 0.7, r2
    assert np.isfinite(list(r2.values())).all()
