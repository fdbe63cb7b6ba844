"""VAE and HPPN shapes, sequence/step equivalence, checkpoint safety."""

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


def test_a_checkpoint_whose_shapes_do_not_match_its_config_is_refused(tmp_path):
    model = HPPN(HppnConfig(human_hidden=32))
    path = tmp_path / 'hppn.pt'
    checkpoint.save(path, 'hppn', model, {'model': HppnConfig().as_dict()})
    with pytest.raises(CheckpointError, match='has shape .* the config needs'):
        load_torch_hppn(path)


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
