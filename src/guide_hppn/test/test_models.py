"""VAE and HPPN shapes, sequence/step equivalence, numpy agreement, checkpoint safety."""

import pickle

import numpy as np
import pytest
import torch

from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError
from guide_hppn.depth_preprocess import HEIGHT, WIDTH, downsample
from guide_hppn.hppn import HPPN, HppnConfig, load_hppn
from guide_hppn.hppn_numpy import disagreement_with_torch
from guide_hppn.vae import VAE, VaeConfig, encode_frames, load_vae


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


def test_numpy_and_torch_agree_over_100_closed_loop_steps(tmp_path):
    path = save_hppn(random_hppn(3), tmp_path / 'hppn.pt')
    assert disagreement_with_torch(path, steps=100) < 1e-4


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


def test_tampered_weights_are_refused(tmp_path):
    path = save_hppn(random_hppn(), tmp_path / 'hppn.pt')
    ckpt = torch.load(path, weights_only=True)
    ckpt['state_dict']['robot.head.bias'] += 0.1
    torch.save(ckpt, path)
    with pytest.raises(CheckpointError, match='SHA-256'):
        load_hppn(path)


def test_a_checkpoint_whose_shapes_do_not_match_its_config_is_refused(tmp_path):
    model = HPPN(HppnConfig(human_hidden=32))
    path = tmp_path / 'hppn.pt'
    checkpoint.save(path, 'hppn', model, {'model': HppnConfig().as_dict()})
    with pytest.raises(CheckpointError, match='do not fit'):
        load_hppn(path)


@pytest.mark.filterwarnings('ignore:Detected pickle protocol')
def test_wrong_kind_missing_file_and_pickled_code_are_refused(tmp_path):
    vae = VAE(VaeConfig(channels=8))
    path = tmp_path / 'vae.pt'
    checkpoint.save(path, 'vae', vae, {'model': vae.config.as_dict()})
    with pytest.raises(CheckpointError, match="expected 'hppn'"):
        load_hppn(path)
    with pytest.raises(CheckpointError, match='no such checkpoint'):
        load_hppn(tmp_path / 'missing.pt')

    class Exploit:
        def __reduce__(self):
            return (print, ('this must never run',))

    evil = tmp_path / 'evil.pt'
    evil.write_bytes(pickle.dumps({'state_dict': Exploit()}))
    with pytest.raises(CheckpointError, match='not a readable checkpoint'):
        load_hppn(evil)


def test_linear_probe_scores_a_linear_relation_and_pools_the_position():
    from guide_hppn.probe import probe

    rng = np.random.default_rng(0)
    latents = rng.standard_normal((400, 16))
    poses = latents[:, :3] @ np.diag([0.05, 0.2, 0.3]) + np.array([-0.7, 0.0, 0.0])
    noisy = poses + rng.standard_normal(poses.shape) * np.array([0.05, 0.02, 0.03])
    scores = probe(latents[:200], noisy[:200], latents[200:], noisy[200:])
    assert scores['y_m'] > 0.9 and scores['theta_rad'] > 0.9
    assert scores['x_m'] < 0.7 < scores['position_2d'] < scores['y_m']
