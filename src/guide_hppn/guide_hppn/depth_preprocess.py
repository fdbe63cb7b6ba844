"""Depth images to the VAE's input: 8x smaller, in units of the sensor's range.

640 x 480 -> 80 x 60 by averaging each 8 x 8 block over its valid pixels (0 means
no depth). At the 0.6-0.9 m where a follower's torso sits one input pixel is
about 1 cm, well under the torso's 0.4 m width, and the VAE works on 4,800
values instead of 307,200, which keeps training on two CPU cores practical.
"""

import numpy as np

from guide_common import paper

FACTOR = 8
MAX_RANGE_MM = 4500.0
HEIGHT = paper.DEPTH_HEIGHT_PX // FACTOR
WIDTH = paper.DEPTH_WIDTH_PX // FACTOR


def downsample(depth_mm: np.ndarray, factor: int | None = None) -> np.ndarray:
    """uint16 mm (H, W) -> float32 (H/f, W/f) in [0, 1]; 0 where a block has no depth.

    Images already rendered at a coarser step (H < 480) are reduced by the factor
    that lands on the same 60 x 80 grid.
    """
    if factor is None:
        factor = max(1, depth_mm.shape[0] // HEIGHT)
    h, w = depth_mm.shape[0] // factor, depth_mm.shape[1] // factor
    blocks = depth_mm[:h * factor, :w * factor].astype(np.float32).reshape(h, factor, w, factor)
    valid = blocks > 0
    count = valid.sum(axis=(1, 3))
    total = np.where(valid, blocks, 0.0).sum(axis=(1, 3))
    with np.errstate(invalid='ignore', divide='ignore'):
        mean = np.where(count > 0, total / np.maximum(count, 1), 0.0)
    return np.clip(mean / MAX_RANGE_MM, 0.0, 1.0).astype(np.float32)
