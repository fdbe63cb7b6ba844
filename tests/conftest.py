"""Fixtures for the workspace-level tests: an isolated ROS domain per test."""

import itertools
import os

import pytest

from helpers.procs import Launcher

_domains = itertools.count()


def _domain_id():
    """Pick a ROS_DOMAIN_ID for this test alone; parallel runs are told apart by pid."""
    worker = os.getpid() % 50
    return 1 + (worker * 4 + next(_domains)) % 200


@pytest.fixture
def domain_id():
    return _domain_id()


@pytest.fixture
def launcher(domain_id, tmp_path):
    launch = Launcher(domain_id, tmp_path)
    yield launch
    launch.close()


@pytest.fixture
def probe(domain_id):
    from helpers.ros_probe import RosProbe

    node = RosProbe(domain_id)
    yield node
    node.close()


@pytest.fixture(scope='session')
def tiny_dataset(tmp_path_factory):
    """Three simulated participants, two short episodes each, coarse depth."""
    from guide_sim.collect import collect
    from guide_sim.random_guidance import GuidanceConfig

    root = tmp_path_factory.mktemp('tiny_bags')
    collect(root, participants=3, episodes=2, seed=11, depth_step=8, show_progress=False,
            guidance=GuidanceConfig(episode_min_s=8.0, episode_max_s=10.0))
    return root


@pytest.fixture(scope='session')
def tiny_models(tiny_dataset, tmp_path_factory):
    """Train a tiny VAE and HPPN for a few epochs on the tiny dataset."""
    from guide_hppn.train_hppn import TrainHppnConfig, train_hppn
    from guide_hppn.train_vae import TrainVaeConfig, train_vae

    out = tmp_path_factory.mktemp('tiny_models')
    vae_metrics = train_vae(TrainVaeConfig(
        [str(tiny_dataset)], str(out / 'vae.pt'), epochs=4, batch=32, held_out=['P02'],
        model={'latent': 16, 'channels': 8, 'kl_weight': 1e-3}, show_progress=False))
    hppn_metrics = train_hppn(TrainHppnConfig(
        [str(tiny_dataset)], str(out / 'vae.pt'), str(out / 'hppn.pt'), robot_epochs=40,
        human_epochs=20, batch=64, held_out=['P02'], show_progress=False))
    return {'dir': out, 'vae': out / 'vae.pt', 'hppn': out / 'hppn.pt', 'data': tiny_dataset,
            'vae_metrics': vae_metrics, 'hppn_metrics': hppn_metrics}
