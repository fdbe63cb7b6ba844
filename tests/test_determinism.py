"""One command, one machine, the same settings: the same bytes.

Each trainer runs twice on the tiny dataset into two folders and must write bit-identical
checkpoints (no wall-clock time kept, every random draw seeded); the user test twice
must write the same episodes. This is what lets a fresh clone's `make demo` regenerate
docs/results/demo.md number for number.
"""

import hashlib
import json
import pathlib

from guide_eval.user_test import run_user_test


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_the_trainers_write_the_same_bytes_twice(tiny_models, tmp_path, monkeypatch):
    from guide_hppn.train_hppn import TrainHppnConfig, train_hppn
    from guide_hppn.train_vae import TrainVaeConfig, train_vae
    from guide_policy.train_policy import TrainPolicyConfig, train_policy

    data = tiny_models['data']
    digests = []
    for run in ('a', 'b'):
        # Two clones: the same relative paths (a checkpoint names its inputs) in two folders.
        (tmp_path / run).mkdir()
        monkeypatch.chdir(tmp_path / run)
        out = pathlib.Path('runs')
        train_vae(TrainVaeConfig([str(data)], str(out / 'vae.pt'), epochs=1, batch=32,
                                 held_out=['P02'], model={'latent': 16, 'channels': 8,
                                                          'kl_weight': 1e-3},
                                 show_progress=False))
        train_hppn(TrainHppnConfig([str(data)], str(out / 'vae.pt'), str(out / 'hppn.pt'),
                                   robot_epochs=3, human_epochs=2, batch=64, held_out=['P02'],
                                   show_progress=False))
        train_policy(TrainPolicyConfig([str(data)], str(out / 'hppn.pt'), str(out / 'vae.pt'),
                                       str(out / 'g_only'), reward='g_only', generations=2,
                                       patience=0, held_out=['P02'], resume=False,
                                       show_progress=False))
        digests.append([_digest(out / f) for f in ('vae.pt', 'hppn.pt', 'g_only/policy.pt')])
    assert digests[0] == digests[1]


def test_the_user_test_writes_the_same_episodes_twice(tiny_models, tiny_policies, tmp_path):
    policies = {k: str(v['path']) for k, v in tiny_policies.items()}
    texts = []
    for run in ('a', 'b'):
        run_user_test(tiny_models['hppn'], tiny_models['vae'], policies, tmp_path / run,
                      participants=2, trials=1, paths=['curve2'], jobs=2, show_progress=False)
        texts.append((tmp_path / run / 'episodes.json').read_text())
    assert texts[0] == texts[1]
    assert len(json.loads(texts[0])['episodes']) == 4
