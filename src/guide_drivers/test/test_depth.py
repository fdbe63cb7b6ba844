"""Depth rendering of a person behind the robot, and the compressedDepth codec.

The renderer is also checked against the pre-#13 one (guide_drivers.reference_pre13) on the
same seeds.
"""

import statistics

import numpy as np
import pytest

from guide_common.depth_codec import DepthCodecError, decode_png, encode_png
from guide_drivers.xtion.depth_render import (
    Body,
    Scene,
    SensorNoise,
    render_depth,
    render_scene,
    standard_normal_f32,
)


def centre_row(img):
    return img[img.shape[0] // 3]


def test_torso_depth_matches_its_distance_and_noise_grows_with_range():
    rng = np.random.default_rng(0)
    near = render_depth(-0.7, 0.0, 0.0, rng=rng, noise=None)
    assert centre_row(near)[320] == pytest.approx(700 - 125, abs=3)
    far = render_depth(-1.5, 0.0, 0.0, rng=rng, noise=None)
    assert centre_row(far)[320] == pytest.approx(1500 - 125, abs=3)
    noisy_near = [render_depth(-0.7, 0.0, 0.0, rng=rng)[160, 300:340] for _ in range(5)]
    noisy_far = [render_depth(-1.5, 0.0, 0.0, rng=rng)[160, 300:340] for _ in range(5)]
    spread = [np.std(np.array(x, dtype=float)[np.array(x) > 0]) for x in (noisy_near, noisy_far)]
    assert spread[1] > spread[0]


def test_lateral_offset_and_heading_change_the_image():
    a = render_depth(-0.8, 0.2, 0.0, noise=None)
    b = render_depth(-0.8, -0.2, 0.0, noise=None)
    c = render_depth(-0.8, 0.2, 0.5, noise=None)
    cols = [np.nonzero((centre_row(x) > 0) & (centre_row(x) < 1200))[0].mean() for x in (a, b)]
    assert cols[0] > 320 > cols[1]
    assert np.abs(a.astype(int) - c.astype(int)).mean() > 10


def test_sensor_model_has_holes_and_out_of_range_zeros():
    img = render_depth(-0.8, 0.0, 0.0, rng=np.random.default_rng(1))
    assert img.dtype == np.uint16 and img.shape == (480, 640)
    assert (img == 0).mean() > 0.05
    assert img.max() <= 4500


def test_step_renders_a_subsampled_image():
    assert render_depth(-0.8, 0.0, 0.0, step=8).shape == (60, 80)


def test_compressed_depth_round_trips_exactly():
    img = render_depth(-0.8, 0.1, 0.2, rng=np.random.default_rng(2))
    data = encode_png(img)
    assert len(data) < img.nbytes / 2
    assert np.array_equal(decode_png(data), img)


def test_codec_rejects_bad_input():
    with pytest.raises(DepthCodecError):
        encode_png(np.zeros((4, 4), dtype=np.float32))
    with pytest.raises(DepthCodecError):
        decode_png(b'\x00' * 12 + b'not a png at all')


# --- The #13 renderer against the pre-#13 one (reference_pre13), on the same seeds. ---------
POSES = [(-0.7, 0.0, 0.0), (-0.75, 0.1, 0.1), (-0.9, -0.2, -0.4), (-0.6, 0.15, 0.6),
         (-1.5, 0.0, 0.0), (-0.5, 0.3, 1.2), (-50.0, 0.0, 0.0)]


@pytest.mark.parametrize('step', [1, 8])
def test_new_renderer_draws_what_the_old_drew_without_noise(step):
    """Noiseless: every pixel within 1 mm of the old; <= 1 % differ (float32 at half a mm)."""
    from guide_drivers.reference_pre13 import OldBody, old_render_depth

    for pose in POSES:
        for hand_side in (1.0, -1.0):
            old = old_render_depth(*pose, body=OldBody(half_width_m=0.2), hand_side=hand_side,
                                   noise=None, step=step)
            new = render_depth(*pose, body=Body(half_width_m=0.2), hand_side=hand_side,
                               noise=None, step=step)
            diff = np.abs(old.astype(int) - new.astype(int))
            assert diff.max() <= 1, (pose, hand_side)
            assert (diff > 0).mean() <= 0.01, (pose, hand_side)


def test_new_renderer_noise_is_the_old_sensor_noise():
    """Same seeds, different draws: the frames differ only as two noise draws do.

    Where both frames have depth, (new - old) / (sqrt(2) sigma(Z)) has mean within
    0.05 and spread within 10 % of 1; the share of pixels with depth (holes, shadows,
    dropouts) agrees within 0.5 percentage points.
    """
    from guide_drivers.reference_pre13 import old_render_depth

    for k, pose in enumerate(POSES[:6]):
        old = old_render_depth(*pose, rng=np.random.default_rng(k)).astype(float)
        new = render_depth(*pose, rng=np.random.default_rng(k)).astype(float)
        both = (old > 0) & (new > 0)
        truth = render_depth(*pose, noise=None).astype(float)[both]
        sigma = SensorNoise().sigma_coeff_per_mm * truth ** 2
        z = (new[both] - old[both]) / np.sqrt(2.0 * sigma ** 2 + 2.0 / 12.0)  # + rounding
        assert abs(z.mean()) < 0.05, pose
        assert 0.9 < z.std() < 1.1, pose
        assert abs((old > 0).mean() - (new > 0).mean()) < 0.005, pose


def test_same_seed_same_frame():
    a = render_depth(-0.8, 0.1, 0.2, rng=np.random.default_rng(5))
    b = render_depth(-0.8, 0.1, 0.2, rng=np.random.default_rng(5))
    assert np.array_equal(a, b)


def test_table_normals_are_standard_normal():
    """The 16-bit inverse-CDF sampler: mean 0, sd 1, Kolmogorov distance < 0.005, tails at 4.33."""
    x = standard_normal_f32(np.random.default_rng(0), (400_000,)).astype(float)
    assert x.dtype == np.float64 and abs(x.mean()) < 0.01 and abs(x.std() - 1.0) < 0.01
    xs = np.sort(x)
    cdf = np.array([statistics.NormalDist().cdf(v) for v in xs[::997]])
    empirical = (np.arange(xs.size)[::997] + 0.5) / xs.size
    assert np.abs(cdf - empirical).max() < 0.005
    assert np.abs(x).max() < 4.34


def test_dropouts_are_bernoulli():
    from guide_drivers.xtion.depth_render import bernoulli_positions

    rng = np.random.default_rng(0)
    counts = [(bernoulli_positions(rng, 307_200, 0.005)).size for _ in range(50)]
    assert abs(np.mean(counts) - 1536) < 3 * np.sqrt(1536 / 50)
    positions = bernoulli_positions(rng, 1000, 0.3)
    assert np.all(np.diff(positions) > 0) and positions.max() < 1000


def test_a_scene_without_solids_is_the_floor():
    floor = render_scene(Scene(), noise=None)
    assert np.array_equal(floor, render_depth(-50.0, 0.0, 0.0, noise=None))
    assert np.all(floor[:240] == 0) and np.all(floor[-1] > 2000)
