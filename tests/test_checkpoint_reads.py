"""Each command reads each checkpoint it uses once and hands what it read on (issue 22).

Every checkpoint read goes through torch.load; the tests count its calls per file while a
command's main() runs in this process (jobs 1, so no worker reads behind the count).
"""

import collections
import pathlib

import pytest
import torch


@pytest.fixture
def reads(monkeypatch):
    """Count torch.load calls per resolved path while the test runs."""
    counts = collections.Counter()
    real = torch.load

    def counting(f, *args, **kwargs):
        counts[pathlib.Path(f).resolve()] += 1
        return real(f, *args, **kwargs)

    monkeypatch.setattr(torch, 'load', counting)
    return counts


def _once_each(reads, *paths):
    assert {p: reads[pathlib.Path(p).resolve()] for p in paths} == dict.fromkeys(paths, 1), \
        dict(reads)


def _policy_args(tiny_models, out, *extra):
    return ['--data', str(tiny_models['data']), '--hppn', str(tiny_models['hppn']),
            '--vae', str(tiny_models['vae']), '--out', str(out), '--held-out', 'P02',
            '--population', '4', '--paths', '2', '--jobs', '1', '--no-progress', *extra]


def test_train_policy_reads_the_hppn_the_vae_and_its_state_once(tiny_models, tmp_path,
                                                               reads, capsys):
    from guide_policy.train_policy import STATE, main

    out = tmp_path / 'policy'
    main(_policy_args(tiny_models, out, '--generations', '1'))
    _once_each(reads, tiny_models['hppn'], tiny_models['vae'])
    assert reads[(out / STATE).resolve()] == 0
    reads.clear()
    main(_policy_args(tiny_models, out, '--generations', '2'))
    _once_each(reads, tiny_models['hppn'], tiny_models['vae'], out / STATE)
    assert '2 generations' in capsys.readouterr().out


def test_train_baseline_reads_the_hppn_and_the_vae_once(tiny_models, tmp_path, reads):
    from guide_policy.train_baseline import main

    main(['--data', str(tiny_models['data']), '--hppn', str(tiny_models['hppn']),
          '--vae', str(tiny_models['vae']), '--out', str(tmp_path / 'b.pt'),
          '--held-out', 'P02', '--epochs', '1', '--no-progress'])
    _once_each(reads, tiny_models['hppn'], tiny_models['vae'])


def test_train_hppn_reads_the_vae_once(tiny_models, tmp_path, reads):
    from guide_hppn.train_hppn import main

    main(['--data', str(tiny_models['data']), '--vae', str(tiny_models['vae']),
          '--out', str(tmp_path / 'h.pt'), '--robot-epochs', '1', '--human-epochs', '1',
          '--closed-loop-epochs', '1', '--no-progress'])
    _once_each(reads, tiny_models['vae'])


def test_evaluate_hppn_reads_the_hppn_and_the_vae_once(tiny_models, tmp_path, reads, capsys):
    from guide_hppn.evaluate import main

    main(['--data', str(tiny_models['data']), '--hppn', str(tiny_models['hppn']),
          '--vae', str(tiny_models['vae']), '--participants', 'P02', '--out', str(tmp_path),
          '--probe-episodes', '0'])
    _once_each(reads, tiny_models['hppn'], tiny_models['vae'])
