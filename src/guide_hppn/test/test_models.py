"""VAE and HPPN shapes, sequence/step equivalence, checkpoint safety.

The checkpoint loader's parts also on a tiny model: torch.load asked for weights_only=True
explicitly and onto the CPU, the exact message of each check (the path, the kind, which
names), the field rules of a config, and a strict load.
"""

from dataclasses import dataclass
import pathlib
import pickle

import numpy as np
import pytest
import torch

from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError
from guide_hppn.checks import PairError, check_pair
from guide_hppn.depth_preprocess import HEIGHT, WIDTH, downsample
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.vae import VAE, VaeConfig, encode_frames, load_vae


def load_torch_hppn(path):
    """Load the torch HPPN of a checkpoint by the loader every torch model goes through."""
    return checkpoint.load_model(path, 'hppn', HPPN, HppnConfig)


def random_hppn(seed=0):
    torch.manual_seed(seed)
    model = HPPN(HppnConfig())
    g = torch.Generator().manual_seed(seed)
    for norm in (model.norm_action, model.norm_response, model.norm_motion, model.norm_pose,
                 model.norm_delta):
        norm.mean.copy_(torch.randn(norm.mean.shape, generator=g))
        norm.std.copy_(torch.rand(norm.std.shape, generator=g) + 0.5)
    return model.eval()


def save_hppn(model, path):
    checkpoint.save(path, 'hppn', model, {'model': model.config.as_dict()})
    return path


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


class Refusing(Tiny):

    def load_state_dict(self, state_dict, strict=True):
        raise RuntimeError('Error(s) in loading\n  one\n  two\n  three')


def test_downsample_averages_valid_pixels_only():
    img = np.zeros((480, 640), np.uint16)
    img[:8, :8] = 900
    img[0, 0] = 0
    img[8:16, :8] = 0
    small = downsample(img)
    assert small.shape == (HEIGHT, WIDTH) == (60, 80)
    assert small[0, 0] == pytest.approx(900 / 4500)
    assert small[1, 0] == 0.0
    assert downsample(img[::8, ::8]).shape == (60, 80)


def test_vae_shapes_and_loss():
    vae = VAE(VaeConfig(channels=8))
    x = torch.rand(3, 1, HEIGHT, WIDTH)
    mu, logvar = vae.encode(x)
    assert mu.shape == logvar.shape == (3, 16)
    assert vae.decode(mu).shape == x.shape
    loss, parts = vae.loss(x)
    assert torch.isfinite(loss) and set(parts) == {'recon', 'kl'}
    assert encode_frames(vae, x.numpy().astype(np.float16)).shape == (3, 16)


def test_hppn_sequence_equals_stepping_and_exposes_144_hidden_values():
    model = random_hppn()
    action = torch.rand(2, 7, 2) * 2.5 + 2.5
    response = torch.randn(2, 7, 18)
    with torch.no_grad():
        motion, pose, nxt, rs, hs = model.sequence(action, response)
        state = None
        for k in range(7):
            m, p, n, state = model.step(action[:, k], response[:, k], state)
            assert torch.allclose(m, motion[:, k], atol=1e-6)
            assert torch.allclose(p, pose[:, k], atol=1e-6)
            assert torch.allclose(n, nxt[:, k], atol=1e-6)
    hidden = HPPN.hidden_values(state)
    assert hidden.shape == (2, 144)
    assert torch.allclose(hidden[:, 8:16], state[0][0][1])       # robot layer 1
    assert torch.allclose(hidden[:, 16 + 64:], state[1][0][1])   # human layer 1


def test_checkpoint_round_trip_keeps_weights_config_and_metrics(tmp_path):
    vae = VAE(VaeConfig(channels=8))
    path = tmp_path / 'vae.pt'
    checkpoint.save(path, 'vae', vae, {'model': vae.config.as_dict()}, {'loss': [1.0, 0.5]},
                    {'bags': ['b']})
    loaded = load_vae(path)
    for a, b in zip(vae.state_dict().values(), loaded.state_dict().values()):
        assert torch.equal(a, b)
    raw = checkpoint.load_raw(path, 'vae')
    assert raw['metrics']['loss'] == [1.0, 0.5] and raw['data']['bags'] == ['b']


def test_save_creates_missing_folders(tmp_path):
    path = tmp_path / 'a' / 'b' / 'c.pt'
    checkpoint.save(path, 'tiny', Tiny(TinyConfig()), {'model': {}})
    assert checkpoint.load_raw(path, 'tiny')['kind'] == 'tiny'


def saved_random_hppn(tmp_path):
    """Save a random HPPN to tmp_path/hppn.pt; return the path and the dict read back."""
    path = save_hppn(random_hppn(), tmp_path / 'hppn.pt')
    return path, torch.load(path, weights_only=True)


def test_tampered_weights_are_refused(tmp_path):
    path, ckpt = saved_random_hppn(tmp_path)
    ckpt['state_dict']['robot.head.bias'] += 0.1
    torch.save(ckpt, path)
    with pytest.raises(CheckpointError, match='SHA-256'):
        load_torch_hppn(path)


def test_the_digest_covers_the_shapes():
    flat = {'w': torch.zeros(2, 3)}
    assert checkpoint.tensors_digest(flat) != checkpoint.tensors_digest({'w': torch.zeros(3, 2)})
    assert checkpoint.tensors_digest(flat) == checkpoint.tensors_digest({'w': torch.zeros(2, 3)})


def test_a_checkpoint_whose_shapes_do_not_match_its_config_is_refused(tmp_path):
    model = HPPN(HppnConfig(human_hidden=32))
    path = tmp_path / 'hppn.pt'
    checkpoint.save(path, 'hppn', model, {'model': HppnConfig().as_dict()})
    with pytest.raises(CheckpointError, match='has shape .* the config needs'):
        load_torch_hppn(path)


def test_a_model_config_takes_an_int_field_of_one():
    assert checkpoint.model_config(tiny_ckpt(width=1), 'tiny', TinyConfig).width == 1
    with pytest.raises(CheckpointError, match='^checkpoint: config width = 0, expected an int '
                                              '> 0$'):
        checkpoint.model_config(tiny_ckpt(width=0), 'tiny', TinyConfig)


def test_a_model_configs_floats_are_finite_and_non_negative_and_other_fields_typed():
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


def resave(ckpt, path):
    """Save an edited checkpoint with a matching SHA-256, so only the edit can be refused."""
    ckpt['sha256'] = checkpoint.tensors_digest(ckpt['state_dict'])
    torch.save(ckpt, path)
    return path


def test_wrong_kind_and_missing_file_are_refused(tmp_path):
    vae = VAE(VaeConfig(channels=8))
    path = tmp_path / 'vae.pt'
    checkpoint.save(path, 'vae', vae, {'model': vae.config.as_dict()})
    with pytest.raises(CheckpointError, match="expected 'hppn'"):
        load_torch_hppn(path)
    with pytest.raises(CheckpointError, match="expected 'hppn'"):
        NumpyHppn.load(path)
    with pytest.raises(CheckpointError, match='no such checkpoint'):
        load_torch_hppn(tmp_path / 'missing.pt')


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


@pytest.mark.filterwarnings('ignore:Detected pickle protocol')
@pytest.mark.parametrize('container', ['raw_pickle', 'torch_zip'])
@pytest.mark.parametrize('loader', ['torch', 'numpy', 'vae'])
def test_a_malicious_pickle_is_refused_without_running_its_payload(tmp_path, container,
                                                                   loader):
    marker = tmp_path / 'payload_ran'

    class Exploit:
        def __reduce__(self):
            return (open, (str(marker), 'w'))

    evil = tmp_path / 'evil.pt'
    payload = {'format_version': 1, 'kind': 'hppn', 'state_dict': Exploit()}
    if container == 'raw_pickle':
        evil.write_bytes(pickle.dumps(payload))
    else:
        torch.save(payload, evil)
    assert not marker.exists()
    load = {'torch': load_torch_hppn, 'numpy': NumpyHppn.load, 'vae': load_vae}[loader]
    with pytest.raises(CheckpointError, match='not a readable checkpoint'):
        load(evil)
    assert not marker.exists(), 'loading the checkpoint ran its pickled code'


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


def _shrink(sd, name):
    sd[name] = sd[name][:-1].clone()


def _set(sd, name, index, value):
    sd[name] = sd[name].clone()
    sd[name].view(-1)[index] = value


WEIGHT_FAULTS = {
    'human_head_shape': (lambda sd: _shrink(sd, 'human.head.weight'),
                         'human.head.weight has shape (20, 64), the config needs (21, 64)'),
    'robot_head_bias_shape': (lambda sd: sd.update({'robot.head.bias': torch.zeros(4)}),
                              'robot.head.bias has shape (4,)'),
    'normaliser_shape': (lambda sd: sd.update({'norm_response.mean': torch.zeros(1)}),
                         'norm_response.mean has shape (1,), the config needs (18,)'),
    'normaliser_std_shape': (lambda sd: _shrink(sd, 'norm_pose.std'), 'norm_pose.std'),
    'missing_key': (lambda sd: sd.pop('norm_delta.std'), 'missing weights: norm_delta.std'),
    'missing_lstm_layer': (lambda sd: sd.pop('human.lstm.weight_ih_l1'),
                           'missing weights: human.lstm.weight_ih_l1'),
    'unexpected_key': (lambda sd: sd.update({'human.extra.weight': torch.zeros(3)}),
                       'unexpected weights: human.extra.weight'),
    'nan_weight': (lambda sd: _set(sd, 'human.lstm.weight_hh_l1', 7, float('nan')),
                   'human.lstm.weight_hh_l1 holds 1 non-finite values'),
    'inf_bias': (lambda sd: _set(sd, 'robot.lstm.bias_ih_l0', 0, float('inf')),
                 'robot.lstm.bias_ih_l0 holds 1 non-finite'),
    'nan_normaliser': (lambda sd: _set(sd, 'norm_pose.mean', 2, float('nan')),
                       'norm_pose.mean holds 1 non-finite'),
    'zero_std': (lambda sd: _set(sd, 'norm_action.std', 1, 0.0),
                 'norm_action.std (a normaliser std) has values <= 0'),
    'negative_std': (lambda sd: _set(sd, 'norm_delta.std', 4, -1.0), 'norm_delta.std'),
    'wrong_dtype': (lambda sd: sd.update({'robot.head.bias': sd['robot.head.bias'].double()}),
                    'robot.head.bias is torch.float64, expected torch.float32'),
}


def assert_refused(loader, bad, message):
    """Check that the torch or numpy loader refuses bad with a CheckpointError naming it, why."""
    load = {'torch': load_torch_hppn, 'numpy': NumpyHppn.load}[loader]
    with pytest.raises(CheckpointError) as err:
        load(bad)
    assert str(bad) in str(err.value) and message in str(err.value), str(err.value)


@pytest.mark.parametrize('loader', ['torch', 'numpy'])
@pytest.mark.parametrize('fault', sorted(WEIGHT_FAULTS))
def test_the_strict_loader_names_what_is_wrong_with_the_weights(tmp_path, loader, fault):
    edit, message = WEIGHT_FAULTS[fault]
    path, ckpt = saved_random_hppn(tmp_path)
    edit(ckpt['state_dict'])
    bad = resave(ckpt, tmp_path / f'{fault}.pt')
    assert_refused(loader, bad, message)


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


def _config(ckpt, **changes):
    ckpt['config']['model'].update(changes)


CKPT_FAULTS = {
    'zero_layers': (lambda c: _config(c, layers=0), 'config layers = 0, expected an int > 0'),
    'negative_hidden': (lambda c: _config(c, human_hidden=-64), 'config human_hidden = -64'),
    'string_latent': (lambda c: _config(c, latent='16'), "config latent = '16'"),
    'float_hidden': (lambda c: _config(c, robot_hidden=8.0), 'config robot_hidden = 8.0'),
    'bool_layers': (lambda c: _config(c, layers=True), 'config layers = True'),
    'unknown_field': (lambda c: _config(c, dropout=0.5), 'unknown field(s) dropout'),
    'no_model_config': (lambda c: c['config'].pop('model'), 'config has no model section'),
    'config_not_a_dict': (lambda c: c.update({'config': ['model']}), "'config' is missing"),
    'latent_mismatch': (lambda c: _config(c, latent=8), 'the config needs'),
    'format_version_2': (lambda c: c.update({'format_version': 2}),
                         'format version 2, expected 1'),
    'no_format_version': (lambda c: c.pop('format_version'), 'format version None, expected 1'),
    'not_a_tensor': (lambda c: c['state_dict'].update({'robot.head.bias': 3}),
                     'not tensors: robot.head.bias'),
    'no_state_dict': (lambda c: c.pop('state_dict'), 'not a guide checkpoint'),
}


@pytest.mark.parametrize('loader', ['torch', 'numpy'])
@pytest.mark.parametrize('fault', sorted(CKPT_FAULTS))
def test_the_strict_loader_names_what_is_wrong_with_the_checkpoint(tmp_path, loader, fault):
    edit, message = CKPT_FAULTS[fault]
    path, ckpt = saved_random_hppn(tmp_path)
    edit(ckpt)
    bad = tmp_path / f'{fault}.pt'
    if isinstance(ckpt.get('state_dict'), dict) and all(
            isinstance(v, torch.Tensor) for v in ckpt['state_dict'].values()):
        resave(ckpt, bad)
    else:
        torch.save(ckpt, bad)
    assert_refused(loader, bad, message)


def test_a_checkpoint_dict_given_to_numpy_hppn_is_checked_too(tmp_path):
    path = save_hppn(random_hppn(), tmp_path / 'hppn.pt')
    ckpt = checkpoint.load_raw(path, 'hppn')
    NumpyHppn(ckpt, np.float32)
    ckpt['state_dict']['norm_motion.std'] = torch.zeros(3)
    with pytest.raises(CheckpointError, match='SHA-256'):
        NumpyHppn(ckpt)
    ckpt['sha256'] = checkpoint.tensors_digest(ckpt['state_dict'])
    with pytest.raises(CheckpointError, match='hppn_live.pt: norm_motion.std'):
        NumpyHppn(ckpt, source='hppn_live.pt')


def test_a_vae_with_non_finite_weights_is_refused(tmp_path):
    vae = VAE(VaeConfig(channels=8))
    path = tmp_path / 'vae.pt'
    checkpoint.save(path, 'vae', vae, {'model': vae.config.as_dict()})
    ckpt = torch.load(path, weights_only=True)
    name = next(iter(ckpt['state_dict']))
    _set(ckpt['state_dict'], name, 0, float('nan'))
    with pytest.raises(CheckpointError, match=f'{name} holds 1 non-finite'):
        load_vae(resave(ckpt, path))


def _pair(tmp_path, vae_sha256):
    vae = VAE(VaeConfig(channels=8))
    vae_path = tmp_path / 'vae.pt'
    checkpoint.save(vae_path, 'vae', vae, {'model': vae.config.as_dict()})
    model = random_hppn()
    data = {} if vae_sha256 is None else {
        'vae_sha256': checkpoint.load_raw(vae_path, 'vae')['sha256'] if vae_sha256 == 'own'
        else vae_sha256}
    hppn_path = tmp_path / 'hppn.pt'
    checkpoint.save(hppn_path, 'hppn', model, {'model': model.config.as_dict()}, data=data)
    return hppn_path, vae_path


def test_check_pair_accepts_the_vae_the_hppn_was_trained_on(tmp_path):
    hppn_path, vae_path = _pair(tmp_path, 'own')
    pair = check_pair(hppn_path, vae_path)
    assert pair.hppn.model.config.latent == pair.vae.model.config.latent == 16
    assert pair.hppn.ckpt['sha256'] == checkpoint.load_raw(hppn_path, 'hppn')['sha256']
    assert pair.vae.sha256 == pair.hppn.ckpt['data']['vae_sha256']


@pytest.mark.parametrize('recorded, message', [(None, 'records no VAE SHA-256'),
                                               ('', 'records no VAE SHA-256'),
                                               ('0' * 64, 'latents of another VAE')])
def test_check_pair_refuses_an_hppn_not_tied_to_the_vae(tmp_path, recorded, message):
    with pytest.raises(PairError, match=message) as err:
        check_pair(*_pair(tmp_path, recorded))
    assert err.value.part is None


def test_check_pair_names_the_checkpoint_that_is_unusable(tmp_path):
    hppn_path, vae_path = _pair(tmp_path, 'own')
    with pytest.raises(PairError, match="a 'vae' checkpoint, expected 'hppn'") as err:
        check_pair(vae_path, vae_path)
    assert err.value.part == 'hppn'
    with pytest.raises(PairError, match="a 'hppn' checkpoint, expected 'vae'") as err:
        check_pair(hppn_path, hppn_path)
    assert err.value.part == 'vae'


def test_linear_probe_scores_a_linear_relation_and_pools_the_position():
    from guide_hppn.probe import probe

    rng = np.random.default_rng(0)
    latents = rng.standard_normal((400, 16))
    poses = latents[:, :3] @ np.diag([0.05, 0.2, 0.3]) + np.array([-0.7, 0.0, 0.0])
    noisy = poses + rng.standard_normal(poses.shape) * np.array([0.05, 0.02, 0.03])
    scores = probe(latents[:200], noisy[:200], latents[200:], noisy[200:])
    assert scores['y_m'] > 0.9 and scores['theta_rad'] > 0.9
    assert scores['x_m'] < 0.7 < scores['position_2d'] < scores['y_m']
