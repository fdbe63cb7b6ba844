"""The backward camera's depth as the VAE reads it, drawn without the 640 x 480 image.

The VAE reads each 8 x 8 block's mean over its valid pixels (guide_hppn.depth_preprocess)
of the sensor's image (guide_drivers.xtion.depth_render: noise, shadows, dropouts, range).
Most of a frame's cost is that image's per-pixel noise and the reduction after it, yet a
block's mean needs only three sums of the noiseless depth: of the pixels that survive,
their depth and their noise variance. render_block_means draws the same block means from
the same distribution at a fraction of the cost:

- the noiseless depth is rendered at full resolution (scene_depth), so the blocks see the
  silhouette exactly as the full image does;
- shadows and dropouts blank the same pixels as in the image (same rules, same rates);
- a pixel whose depth plus any noise the sensor can draw (the normal table stops at
  +-4.33 sigma) stays inside the 0.4-4.5 m range, and whose noise is wide enough that
  rounding to whole millimetres is unbiased enough (sigma >= MIN_SIGMA_MM), is summed: it adds
  its depth, its variance sigma^2 and the 1/12 mm^2 of rounding to its block, and each
  block then draws one normal of that summed variance;
- the few others (floor near 4.5 m, anything nearer than ~0.46 m) are sensed pixel by
  pixel as the image does it, validity and rounding included.

Random draws, in order: the dropout positions, one normal per block, the normals of the
uncertain pixels. The output is float32 millimetres (60, 80), 0 where no pixel is valid:
what depth_preprocess.downsample makes of the image before its scaling, which is what
LiveHppn reads when built with depth_shape=BLOCK_SHAPE. The user test checks the latents
against full renderings in every report (guide_eval.user_test.latent_agreement).
"""

import numpy as np

from guide_common.compiled import compiled
from guide_drivers.xtion.depth_render import (
    CameraModel,
    SensorNoise,
    bernoulli_positions,
    floor_depth_m,
    normal_table_bound,
    scene_depth,
    shadow_mask,
    standard_normal_f32,
)
from guide_hppn.depth_preprocess import FACTOR, HEIGHT, WIDTH

BLOCK_SHAPE = (HEIGHT, WIDTH)
"""(rows, columns) of the block means: the VAE's 60 x 80 input."""
ROUNDING_VARIANCE_MM2 = 1.0 / 12.0
"""Variance of rounding a noisy depth to whole millimetres (uniform on +-0.5 mm)."""
MARGIN_MM = 1.0
"""Slack on the range test of a certainly valid pixel, for float32 rounding."""
MIN_SIGMA_MM = 0.3
"""Noise below which a pixel is sensed on its own (nearer than ~0.46 m): rounding a
normal of sd sigma to whole millimetres is biased by up to exp(-2 pi^2 sigma^2) / pi mm,
0.11 mm at 0.23 mm (0.4 m) and 0.05 mm here. Left out, that bias moved the latents by
1.11x the sensor's own noise floor; with it, 0.94x (48 user-test scenes, the demo's VAE)."""


def _block_sums(depth_m, blanked, region, factor, lo_m, hi_m, lo_mm, hi_mm, coeff, bound,
                min_sigma, sums, variance, counts, uncertain):
    # region (first solid row, first floor row in range, solids' first and last column + 1):
    # everything outside it is beyond the range before any noise.
    rows, cols = depth_m.shape
    k = 0
    thousand = np.float32(1000.0)
    for r in range(min(region[0], region[1]), rows):
        br = r // factor
        c_lo, c_hi = (0, cols) if r >= region[1] else (region[2], region[3])
        for c in range(c_lo, c_hi):
            d = depth_m[r, c]
            if blanked[r, c] or not (d >= lo_m and d <= hi_m):
                continue
            z = d * thousand
            sigma = coeff * z * z
            if sigma >= min_sigma and z - bound * sigma >= lo_mm and \
                    z + bound * sigma <= hi_mm:
                bc = c // factor
                sums[br, bc] += z
                variance[br, bc] += np.float64(sigma) * sigma
                counts[br, bc] += 1
            else:
                uncertain[k] = r * cols + c
                k += 1
    return k


_block_sums = compiled(_block_sums)


def _sense_pixels(depth_flat_m, pixels, normals, cols, factor, coeff, lo_mm, hi_mm, sums,
                  counts):
    # The image's own arithmetic (depth_render.sense), float32, pixel by pixel.
    thousand = np.float32(1000.0)
    for i in range(pixels.size):
        z = depth_flat_m[pixels[i]] * thousand
        z = z + normals[i] * coeff * z * z
        if z >= lo_mm and z <= hi_mm:
            r, c = pixels[i] // cols, pixels[i] % cols
            sums[r // factor, c // factor] += np.rint(z)
            counts[r // factor, c // factor] += 1


_sense_pixels = compiled(_sense_pixels)


def sense_block_means(depth_m, box, cam: CameraModel, noise: SensorNoise, rng,
                      factor: int = FACTOR, min_sigma_mm: float = MIN_SIGMA_MM) -> np.ndarray:
    """Return the valid-pixel block means (float32 mm) of the sensed image of depth_m (m)."""
    rows, cols = depth_m.shape
    blanked = np.zeros((rows, cols), dtype=np.bool_)
    shadow = shadow_mask(depth_m, box, noise.shadow_px)
    if shadow is not None:
        blanked[shadow[0]] |= shadow[1]
    if noise.dropout > 0:
        blanked.reshape(-1)[bernoulli_positions(rng, blanked.size, noise.dropout)] = True
    shape = (rows // factor, cols // factor)
    sums, variance = np.zeros(shape), np.zeros(shape)
    counts = np.zeros(shape, dtype=np.int64)
    uncertain = np.empty(rows * cols, dtype=np.int64)
    lo_mm, hi_mm = cam.min_range_m * 1000.0, cam.max_range_m * 1000.0
    floor = np.nonzero(floor_depth_m(cam) <= cam.max_range_m)[0]
    first_floor = int(floor[0]) if floor.size else rows
    region = np.array((rows, first_floor, 0, 0) if box is None else
                      (box[0], first_floor, box[2], box[3]), dtype=np.int64)
    k = _block_sums(np.ascontiguousarray(depth_m, dtype=np.float32), blanked, region, factor,
                    np.float32(cam.min_range_m), np.float32(cam.max_range_m),
                    lo_mm + MARGIN_MM, hi_mm - MARGIN_MM, np.float32(noise.sigma_coeff_per_mm),
                    normal_table_bound(), min_sigma_mm, sums, variance, counts, uncertain)
    sums += rng.standard_normal(shape) * np.sqrt(variance + counts * ROUNDING_VARIANCE_MM2)
    if k:
        _sense_pixels(depth_m.reshape(-1), uncertain[:k], standard_normal_f32(rng, (k,)), cols,
                      factor, np.float32(noise.sigma_coeff_per_mm), np.float32(lo_mm),
                      np.float32(hi_mm), sums, counts)
    means = np.divide(sums, counts, out=np.zeros(shape), where=counts > 0)
    return means.astype(np.float32)


def render_block_means(scene, cam: CameraModel = CameraModel(),
                       noise: SensorNoise = SensorNoise(), rng=None) -> np.ndarray:
    """Render a scene's block means (float32 mm, BLOCK_SHAPE) as the full image would give."""
    rng = rng if rng is not None else np.random.default_rng()
    depth, box = scene_depth(scene, cam, 1)
    return sense_block_means(depth, box, cam, noise, rng)
