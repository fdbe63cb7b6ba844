"""The checkpoint loader's parts on a tiny model: exact refusal messages and the torch.load call.

test_models.py covers the real models (a malicious pickle without side effect, the format
version, SHA-256, shapes); this file pins what those leave open: that torch.load is asked
for weights_only=True explicitly and onto the CPU, the messages of each check (the path,
the kind, which names), the float-field rules of a config, and a strict load.
"""

from dataclasses import dataclass
import pathlib

import pytest
import torch

from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError


@dataclass
class TinyConfig:
    width: int = 3
    scale: float = 0.5
    name: str = 'tiny'

    def __post_init__(self):
        if self.width > 8:
            raise ValueError('width above 8')


class Tiny(torch.nn.Module):

    def __init__(self, config: TinyConfig):
        super().__init__()
        self.config = config
        self.layer = torch.nn.Linear(2, config.width)


def tiny_ckpt(**model):
    net = Tiny(TinyConfig())
    state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    return {'format_version': checkpoint.FORMAT_VERSION, 'kind': 'tiny',
            'config': {'model': dict(model)}, 'state_dict': state,
            'sha256': checkpoint.tensors_digest(state), 'metrics': {}, 'data': {}}


def test_torch_load_is_asked_for_weights_only_on_the_cpu(tmp_path, monkeypatch):
    path = tmp_path / 't.pt'
    checkpoint.save(path, 'tiny', Tiny(TinyConfig()), {'model': {}})
    calls = []
    real = torch.load

    def spy(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(torch, 'load', spy)
    checkpoint.load_model(path, 'tiny', Tiny, TinyConfig)
    assert calls == [{'map_location': 'cpu', 'weights_only': True}]


@pytest.mark.parametrize('error, shown', [
    (ValueError('first line\nsecond line'), '(ValueError: first line)'),
    (RuntimeError(), '(RuntimeError: )'),
])
def test_an_unreadable_file_is_named_with_the_errors_type_and_first_line(tmp_path, monkeypatch,
                                                                         error, shown):
    path = tmp_path / 'bad.pt'
    path.write_bytes(b'x')

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(torch, 'load', fail)
    with pytest.raises(CheckpointError) as err:
        checkpoint.load_raw(path, 'tiny')
    assert str(err.value) == f'{path}: not a readable checkpoint {shown}'


def test_an_empty_file_is_an_eof_error_with_no_message(tmp_path):
    path = tmp_path / 'empty.pt'
    path.write_bytes(b'')
    with pytest.raises(CheckpointError) as err:
        checkpoint.load_raw(path, 'tiny')
    assert str(err.value) == f'{path}: not a readable checkpoint (EOFError: )'


def test_save_creates_missing_folders(tmp_path):
    path = tmp_path / 'a' / 'b' / 'c.pt'
    checkpoint.save(path, 'tiny', Tiny(TinyConfig()), {'model': {}})
    assert checkpoint.load_raw(path, 'tiny')['kind'] == 'tiny'


def test_the_digest_covers_the_shapes():
    flat = {'w': torch.zeros(2, 3)}
    assert checkpoint.tensors_digest(flat) != checkpoint.tensors_digest({'w': torch.zeros(3, 2)})
    assert checkpoint.tensors_digest(flat) == checkpoint.tensors_digest({'w': torch.zeros(2, 3)})


def test_verify_messages_name_the_default_path_the_kinds_and_the_entries():
    with pytest.raises(CheckpointError, match="^checkpoint: a 'tiny' checkpoint, expected 'vae'$"):
        checkpoint.verify(tiny_ckpt(), 'vae')
    bad = tiny_ckpt()
    bad['state_dict'] = {f'n{k}': k for k in range(6)}
    with pytest.raises(CheckpointError, match='^checkpoint: state_dict entries that are not '
                                              'tensors: n0, n1, n2, n3, n4$'):
        checkpoint.verify(bad, 'tiny')
    altered = tiny_ckpt()
    altered['sha256'] = '0' * 64
    with pytest.raises(CheckpointError, match='^checkpoint: weights do not match their SHA-256; '
                                              'the file was altered or damaged$'):
        checkpoint.verify(altered, 'tiny')


def test_model_config_takes_an_int_field_of_one():
    assert checkpoint.model_config(tiny_ckpt(width=1), 'tiny', TinyConfig).width == 1
    with pytest.raises(CheckpointError, match='^checkpoint: config width = 0, expected an int '
                                              '> 0$'):
        checkpoint.model_config(tiny_ckpt(width=0), 'tiny', TinyConfig)


def test_model_config_rules_for_float_and_other_fields():
    assert checkpoint.model_config(tiny_ckpt(scale=0.0), 'tiny', TinyConfig).scale == 0.0
    assert checkpoint.model_config(tiny_ckpt(scale=2), 'tiny', TinyConfig).scale == 2
    for value in (-0.5, True, '0.5', float('inf')):
        with pytest.raises(CheckpointError, match=f'^checkpoint: config scale = {value!r}, '
                                                  'expected a finite number >= 0$'):
            checkpoint.model_config(tiny_ckpt(scale=value), 'tiny', TinyConfig)
    with pytest.raises(CheckpointError, match='^checkpoint: config name = 3, expected str$'):
        checkpoint.model_config(tiny_ckpt(name=3), 'tiny', TinyConfig)
    assert checkpoint.model_config(tiny_ckpt(name='other'), 'tiny', TinyConfig).name == 'other'


def test_model_config_refusals_name_the_kind():
    with pytest.raises(CheckpointError, match='^checkpoint: config does not describe a tiny: '
                                              'unknown field\\(s\\) depth, extra$'):
        checkpoint.model_config(tiny_ckpt(extra=1, depth=2), 'tiny', TinyConfig)
    with pytest.raises(CheckpointError, match='^checkpoint: config does not describe a tiny: '
                                              'width above 8$'):
        checkpoint.model_config(tiny_ckpt(width=9), 'tiny', TinyConfig)
    for ckpt in ({}, {'config': {}}):
        with pytest.raises(CheckpointError, match='^checkpoint: config has no model section '
                                                  'describing a tiny$'):
            checkpoint.model_config(ckpt, 'tiny', TinyConfig)


def test_build_passes_the_kind_and_path_on():
    ckpt = tiny_ckpt()
    del ckpt['config']['model']
    with pytest.raises(CheckpointError, match='^checkpoint: config has no model section '
                                              'describing a tiny$'):
        checkpoint.build(ckpt, 'tiny', Tiny, TinyConfig)
    with pytest.raises(CheckpointError, match='^here.pt: config has no model section'):
        checkpoint.build(ckpt, 'tiny', Tiny, TinyConfig, pathlib.Path('here.pt'))

    def broken(config):
        raise RuntimeError('cannot build')

    with pytest.raises(CheckpointError, match='^checkpoint: config does not build a tiny: '
                                              'cannot build$'):
        checkpoint.build(tiny_ckpt(), 'tiny', broken, TinyConfig)
    model = checkpoint.build(tiny_ckpt(), 'tiny', Tiny, TinyConfig)
    assert not model.training


class Refusing(Tiny):

    def load_state_dict(self, state_dict, strict=True):
        raise RuntimeError('Error(s) in loading\n  one\n  two\n  three')


def test_a_failing_strict_load_is_refused_with_its_first_three_lines():
    with pytest.raises(CheckpointError, match='^checkpoint: weights do not fit the model built '
                                              'from its config: Error\\(s\\) in loading one '
                                              'two$'):
        checkpoint.build(tiny_ckpt(), 'tiny', Refusing, TinyConfig)
    with pytest.raises(CheckpointError, match='^x.pt: weights do not fit'):
        checkpoint.build(tiny_ckpt(), 'tiny', Refusing, TinyConfig, 'x.pt')


def test_load_into_is_strict():
    ckpt = tiny_ckpt()
    del ckpt['state_dict']['layer.bias']
    with pytest.raises(CheckpointError, match='^checkpoint: weights do not fit the model'):
        checkpoint.load_into(Tiny(TinyConfig()), ckpt)


def test_check_weights_lists_up_to_five_names_by_default_path():
    reference = {f'w{k}': torch.zeros(1) for k in range(6)}
    with pytest.raises(CheckpointError, match='^checkpoint: missing weights: w0, w1, w2, w3, '
                                              'w4$'):
        checkpoint.check_weights({}, reference)
    extra = dict(reference, **{f'x{k}': torch.zeros(1) for k in range(6)})
    with pytest.raises(CheckpointError, match='^checkpoint: unexpected weights: x0, x1, x2, x3, '
                                              'x4$'):
        checkpoint.check_weights(extra, reference)
