"""One command, one machine, the same settings: the same bytes.

Each trainer runs twice on the tiny dataset into two folders and must write bit-identical
checkpoints (no wall-clock time kept, every random draw seeded); the user test twice
must write the same episodes. This is what lets a fresh clone's `make demo` regenerate
docs/results/demo.md number for number.
"""

from concurrent.futures import ProcessPoolExecutor
import hashlib
import json
import multiprocessing
import pathlib

from guide_eval.user_test import run_user_test


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _train_all(folder, data):
    """Run the three trainers in a fresh process, as the demo does (its own thread count)."""
    import os

    from guide_hppn.train_hppn import TrainHppnConfig, train_hppn
    from guide_hppn.train_vae import TrainVaeConfig, train_vae
    from guide_policy.train_policy import TrainPolicyConfig, train_policy

    os.chdir(folder)
    train_vae(TrainVaeConfig([data], 'runs/vae.pt', epochs=1, batch=32, held_out=['P02'],
                             model={'latent': 16, 'channels': 8, 'kl_weight': 1e-3},
                             show_progress=False))
    train_hppn(TrainHppnConfig([data], 'runs/vae.pt', 'runs/hppn.pt', robot_epochs=3,
                               human_epochs=2, batch=64, held_out=['P02'], show_progress=False))
    train_policy(TrainPolicyConfig([data], 'runs/hppn.pt', 'runs/vae.pt', 'runs/g_only',
                                   reward='g_only', generations=2, patience=0,
                                   held_out=['P02'], resume=False, show_progress=False))
    return [_digest(pathlib.Path(folder) / 'runs' / f)
            for f in ('vae.pt', 'hppn.pt', 'g_only/policy.pt')]


def test_the_trainers_write_the_same_bytes_twice(tiny_models, tmp_path):
    digests = []
    for run in ('a', 'b'):
        # Two clones: the same relative paths (a checkpoint names its inputs) in two folders,
        # each run in a process of its own.
        (tmp_path / run).mkdir()
        with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn')) as pool:
            digests.append(pool.submit(_train_all, str(tmp_path / run),
                                       str(tiny_models['data'])).result())
    assert digests[0] == digests[1]


def test_the_user_test_writes_the_same_episodes_twice(tiny_models, tiny_policies, tmp_path):
    policies = {k: str(v['path']) for k, v in tiny_policies.items()}
    texts = []
    for run in ('a', 'b'):
        run_user_test(tiny_models['hppn'], tiny_models['vae'], policies, tmp_path / run,
                      participants=2, trials=1, paths=['curve2'], jobs=2, show_progress=False)
        texts.append((tmp_path / run / 'episodes.json').read_text())
    assert texts[0] == texts[1]
    assert len(json.loads(texts[0])['episodes']) == 2 * len(policies)
