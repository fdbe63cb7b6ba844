"""Block means drawn directly have the distribution of the full image's block means.

The VAE reads downsample(image); guide_sim.depth_blocks draws the same 60 x 80 values
without the image. Checked against full 640 x 480 renderings of the same scenes: exactly
equal without noise (geometry, shadows, range), and per block the same mean, spread and
chance of reading no depth with the sensor's noise, dropouts and range limits.
"""

import numpy as np
import pytest

from guide_drivers.xtion.depth_render import (
    CameraModel,
    SensorNoise,
    figure_scene,
    render_scene,
    scene_depth,
)
from guide_hppn.depth_preprocess import MAX_RANGE_MM, downsample
from guide_sim.depth_blocks import BLOCK_SHAPE, render_block_means, sense_block_means

SCENES = {'standing close (torso front 0.43 m)': (-0.55, -0.2, -0.3),
          'following (0.7 m)': (-0.7, 0.05, 0.1),
          'far to the side': (-1.6, 0.6, 0.5)}


@pytest.mark.parametrize('pose', SCENES.values(), ids=SCENES.keys())
def test_without_noise_the_blocks_are_the_images_block_means(pose):
    scene, cam = figure_scene(*pose), CameraModel()
    noise = SensorNoise(sigma_coeff_per_mm=0.0, dropout=0.0)
    image = downsample(render_scene(scene, cam, noise=noise, rng=np.random.default_rng(0)))
    blocks = render_block_means(scene, cam, noise=noise, rng=np.random.default_rng(0))
    assert blocks.shape == BLOCK_SHAPE and blocks.dtype == np.float32
    assert (image > 0).sum() > 1000
    np.testing.assert_array_equal(blocks > 0, image > 0)
    np.testing.assert_allclose(downsample(blocks), image, rtol=1e-6, atol=0)


@pytest.mark.parametrize('pose', SCENES.values(), ids=SCENES.keys())
def test_with_noise_each_block_has_the_images_distribution(pose):
    scene, cam, noise = figure_scene(*pose), CameraModel(), SensorNoise()
    n = 150
    rng = np.random.default_rng(1)
    image = np.array([downsample(render_scene(scene, cam, rng=rng)) for _ in range(n)])
    depth, box = scene_depth(scene, cam)
    blocks = np.array([downsample(sense_block_means(depth, box, cam, noise, rng))
                       for _ in range(n)]) * MAX_RANGE_MM
    image *= MAX_RANGE_MM
    # The chance that a block reads no depth (range limits, dropouts, shadows).
    assert np.abs((image == 0).mean(0) - (blocks == 0).mean(0)).max() < 0.2
    seen = (image > 0).all(0) & (blocks > 0).all(0)
    assert seen.sum() > 500
    se = np.sqrt((image.var(0) + blocks.var(0)) / n)[seen]
    z = (image.mean(0) - blocks.mean(0))[seen] / np.maximum(se, 1e-9)
    assert 0.85 < z.std() < 1.15, z.std()
    assert np.abs(z).max() < 6.0
    ratio = blocks.std(0)[seen] / image.std(0)[seen]
    assert 0.93 < np.median(ratio) < 1.07, np.median(ratio)


def test_the_noise_is_there():
    """Two draws differ by about what the sensor's noise gives a block."""
    scene, cam, noise = figure_scene(-0.7, 0.05, 0.1), CameraModel(), SensorNoise()
    depth, box = scene_depth(scene, cam)
    a = sense_block_means(depth, box, cam, noise, np.random.default_rng(2))
    b = sense_block_means(depth, box, cam, noise, np.random.default_rng(3))
    torso = (a > 0) & (b > 0) & (a < 800) & (b < 800)
    # sigma = 1.425e-6 z^2 mm per pixel, 64 pixels a block: ~0.09 mm at 0.6-0.8 m.
    spread = np.std((a - b)[torso]) / np.sqrt(2)
    assert 0.03 < spread < 0.2, spread
