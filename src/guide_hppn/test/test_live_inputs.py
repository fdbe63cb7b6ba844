"""The live core's input checks: malformed depth and refused commands are never fresh input."""

import numpy as np
import pytest
import torch

from guide_hppn import checkpoint
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.live import DEPTH_SHAPE, BadInput, LiveHppn, depth_image
from guide_hppn.vae import VAE, VaeConfig

H, W = DEPTH_SHAPE
GOOD = np.arange(H * W, dtype='<u2').reshape(H, W) % 4000


def image(height=H, width=W, encoding='16UC1', is_bigendian=0, step=None, data=None):
    if data is None:
        data = (np.arange(height * width, dtype='<u2') % 4000).tobytes()
    return (height, width, encoding, is_bigendian, 2 * width if step is None else step, data)


def test_a_good_depth_image_is_read_little_endian():
    out = depth_image(*image(data=GOOD.tobytes()))
    assert out.shape == (480, 640) and out.dtype == np.uint16
    assert np.array_equal(out, GOOD)
    assert out.flags.writeable, 'a copy, not a view of the message buffer'


BAD_IMAGES = {
    'short_data': (image(data=GOOD.tobytes()[:-2]), '614398 data bytes, expected 480 x 1280'),
    'long_data': (image(data=GOOD.tobytes() + b'\0\0'), '614402 data bytes'),
    'no_data': (image(data=b''), '0 data bytes'),
    'half_size': (image(240, 320), 'size 320 x 240, expected 640 x 480'),
    'transposed': (image(640, 480), 'size 480 x 640, expected 640 x 480'),
    'empty': (image(0, 0, data=b''), 'size 0 x 0'),
    'big_endian': (image(is_bigendian=1), 'big-endian'),
    'padded_rows': (image(step=1300, data=bytes(480 * 1300)), 'row step 1300 bytes'),
    'eight_bit': (image(encoding='8UC1'), "encoding '8UC1'"),
    'float_depth': (image(encoding='32FC1'), "encoding '32FC1'"),
}


@pytest.mark.parametrize('fault', sorted(BAD_IMAGES))
def test_a_malformed_depth_image_is_refused_with_its_reason(fault):
    args, reason = BAD_IMAGES[fault]
    with pytest.raises(BadInput) as err:
        depth_image(*args)
    assert reason in str(err.value)


@pytest.fixture(scope='module')
def core(tmp_path_factory):
    torch.manual_seed(0)
    model = HPPN(HppnConfig()).eval()
    path = tmp_path_factory.mktemp('live') / 'hppn.pt'
    checkpoint.save(path, 'hppn', model, {'model': model.config.as_dict()})
    return LiveHppn(NumpyHppn.load(path), VAE(VaeConfig(channels=8)).eval())


def test_fresh_inputs_are_used_and_flagged_fresh(core):
    core.reset()
    result = core.step([4.0, 3.5], [-3.0, 0.1], GOOD, 0.4, 0.4, 0.4)
    assert result.ok and not (result.depth_stale or result.force_stale or result.action_stale)
    assert core.action.tolist() == [4.0, 3.5] and core.force.tolist() == [-3.0, 0.1]
    assert np.abs(core.latent).max() > 0
    # exactly stale_steps old is still fresh
    assert not core.step([4.0, 3.5], [-3.0, 0.1], GOOD, 2.0, 2.0, 2.0).action_stale


def test_an_action_older_than_two_steps_is_a_stop_not_the_last_command(core):
    core.reset()
    core.step([4.0, 3.5], [-3.0, 0.1], GOOD, 0.0, 0.0, 0.0)
    result = core.step([4.0, 3.5], [-3.0, 0.1], GOOD, 0.0, 0.0, 2.01)
    assert result.ok and result.action_stale and not result.depth_stale
    assert core.action.tolist() == [0.0, 0.0], 'the driver has stopped: zero action'
    path = core.rollout()
    assert path.shape == (8, 3) and np.all(np.isfinite(path))
    for action, age in ((None, 0.0), ([np.nan, 1.0], 0.0), ([4.0, 3.5], np.inf),
                        ([4.0, 3.5], np.nan)):
        result = core.step(action, [-3.0, 0.1], GOOD, 0.0, 0.0, age)
        assert result.action_stale and core.action.tolist() == [0.0, 0.0]


@pytest.mark.parametrize('depth', [None, GOOD[::2, ::2], GOOD.astype(np.float32),
                                   GOOD[None], np.zeros((480, 640, 3), np.uint16)])
def test_depth_that_is_not_a_480_by_640_uint16_image_is_stale_and_the_latent_held(core, depth):
    core.reset()
    core.step([4.0, 3.5], [-3.0, 0.1], GOOD, 0.0, 0.0, 0.0)
    held = core.latent.copy()
    result = core.step([4.0, 3.5], [-3.0, 0.1], depth, 0.0, 0.0, 0.0)
    assert result.ok and result.depth_stale and not result.action_stale
    assert np.array_equal(core.latent, held)


def test_old_or_non_finite_force_is_stale_and_held(core):
    core.reset()
    core.step([4.0, 3.5], [-3.0, 0.1], GOOD, 0.0, 0.0, 0.0)
    for force, age in (([-3.0, 0.1], 3.0), ([np.nan, 0.0], 0.0), (None, 0.0)):
        result = core.step([4.0, 3.5], force, GOOD, 0.0, age, 0.0)
        assert result.force_stale and core.force.tolist() == [-3.0, 0.1]
