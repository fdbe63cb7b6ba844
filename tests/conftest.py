"""Fixtures for the workspace-level tests: an isolated ROS domain per test."""

import fcntl
import itertools
import os
import pickle
import shutil
import tempfile

import pytest

from helpers.procs import Launcher

DOMAIN_IDS = range(1, 201)
"""ROS domains the tests may use (Fast DDS maps each to its own ports)."""


_next = itertools.count(100 * int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0')[2:] or 0))
"""Where this process's next claim starts: pytest-xdist workers (make test runs two) start
100 ids apart, so one worker does not take a domain the other's last test just left."""

SLOW_FIRST = ('test_hppn_quality.py', 'test_soak.py', 'test_hppn_node.py',
              'test_closed_loop_ros.py', 'test_determinism.py', 'test_depth_dds.py')
"""The longest test files (their fixtures and tests together), run first: with make test's
two workers, one file per worker at a time, a long file started last would run alone."""


def pytest_collection_modifyitems(items):
    """Put SLOW_FIRST's files first, in that order; the rest keep theirs."""
    def rank(item):
        name = os.path.basename(str(item.fspath))
        return SLOW_FIRST.index(name) if name in SLOW_FIRST else len(SLOW_FIRST)
    items.sort(key=rank)


def _claim_domain():
    """Lock a ROS_DOMAIN_ID no other test on this machine holds, in this run or a parallel one.

    Successive tests start the search at successive ids, so a test never shares a domain
    with the processes of the one before it, even while they are still going away.
    """
    start = next(_next)
    ids = list(DOMAIN_IDS)
    for k in range(len(ids)):
        domain = ids[(start + k) % len(ids)]
        path = os.path.join(tempfile.gettempdir(), f'guide-ros-domain-{domain}.lock')
        handle = open(path, 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError('every ROS domain id for tests is in use')


@pytest.fixture
def domain_id():
    domain, lock = _claim_domain()
    yield domain
    lock.close()


@pytest.fixture
def launcher(domain_id, tmp_path):
    launch = Launcher(domain_id, tmp_path)
    yield launch
    launch.close()


@pytest.fixture
def b2(tmp_path):
    """Yield the simulated Stella B2 controller on a real pseudo-terminal, closed after."""
    from guide_drivers.stella_b2.sim_controller import SimB2Controller

    with SimB2Controller(link_path=str(tmp_path / 'stella_b2')) as controller:
        yield controller


@pytest.fixture
def probe(domain_id):
    from helpers.ros_probe import RosProbe

    node = RosProbe(domain_id)
    yield node
    node.close()


def shared(tmp_path_factory, name, build):
    """Return build(folder) made once per test run, by whichever worker asks for it first.

    Under pytest-xdist each worker is its own process with its own session fixtures, so
    make test's two workers each trained the tiny models (~50 s of one core each). The
    first worker to ask builds into a folder beside the workers' own temporary folders,
    under a file lock, and pickles what it returns; a later one (waiting on the lock while
    the build runs) reads that back. Without xdist, it is built in this run's folder.
    """
    if os.environ.get('PYTEST_XDIST_WORKER') is None:
        return build(tmp_path_factory.mktemp(name))
    root = tmp_path_factory.getbasetemp().parent / 'shared'
    root.mkdir(exist_ok=True)
    folder, made = root / name, root / f'{name}.pickle'
    with open(root / f'{name}.lock', 'w') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if made.is_file():
            return pickle.loads(made.read_bytes())
        shutil.rmtree(folder, ignore_errors=True)
        folder.mkdir()
        value = build(folder)
        made.write_bytes(pickle.dumps(value))
        return value


@pytest.fixture(scope='session')
def tiny_dataset(tmp_path_factory):
    """Three simulated participants, two short episodes each, coarse depth."""
    from guide_collect.random_guidance import GuidanceConfig
    from guide_sim.collect import collect

    def build(root):
        collect(root, participants=3, episodes=2, seed=11, depth_step=8, show_progress=False,
                guidance=GuidanceConfig(episode_min_s=8.0, episode_max_s=10.0))
        return root

    return shared(tmp_path_factory, 'tiny_bags', build)


@pytest.fixture(scope='session')
def tiny_models(tiny_dataset, tmp_path_factory):
    """Train a tiny VAE and HPPN for a few epochs on the tiny dataset.

    No validation split (validation_share 0): both train on P00 and P01 to their epochs,
    as the paper does (test_training_stops covers stopping on a validation split).
    """
    from guide_hppn.train_hppn import TrainHppnConfig, train_hppn
    from guide_hppn.train_vae import TrainVaeConfig, train_vae

    def build(out):
        vae_metrics = train_vae(TrainVaeConfig(
            [str(tiny_dataset)], str(out / 'vae.pt'), epochs=4, batch=32, held_out=['P02'],
            validation_share=0.0, model={'latent': 16, 'channels': 8, 'kl_weight': 1e-3},
            show_progress=False))
        hppn_metrics = train_hppn(TrainHppnConfig(
            [str(tiny_dataset)], str(out / 'vae.pt'), str(out / 'hppn.pt'), robot_epochs=40,
            human_epochs=20, batch=64, held_out=['P02'], validation_share=0.0,
            show_progress=False))
        return {'dir': out, 'vae': out / 'vae.pt', 'hppn': out / 'hppn.pt',
                'data': tiny_dataset, 'vae_metrics': vae_metrics, 'hppn_metrics': hppn_metrics}

    return shared(tmp_path_factory, 'tiny_models', build)


@pytest.fixture(scope='session')
def tiny_policies(tiny_models, tmp_path_factory):
    """G Only, G + H and G + F linear policies: a few CMA-ES generations on the tiny HPPN."""
    from guide_policy.train_policy import TrainPolicyConfig, train_policy

    def build(out):
        result = {}
        for reward in ('g_only', 'g_plus_h', 'g_plus_f'):
            metrics = train_policy(TrainPolicyConfig(
                [str(tiny_models['data'])], str(tiny_models['hppn']), str(tiny_models['vae']),
                str(out / reward), reward=reward, generations=8, patience=0,
                held_out=['P02'], resume=False, show_progress=False))
            result[reward] = {'path': out / reward / 'policy.pt', 'metrics': metrics,
                              'dir': out / reward}
        return result

    return shared(tmp_path_factory, 'tiny_policies', build)
