"""Depth rendering of a person behind the robot, and the compressedDepth codec."""

import numpy as np
import pytest

from guide_common.depth_codec import DepthCodecError, decode_png, encode_png
from guide_drivers.depth_render import render_depth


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
