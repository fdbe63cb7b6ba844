"""Depth images to the VAE's input: 8x smaller, in units of the sensor's range.

640 x 480 -> 80 x 60 by averaging each 8 x 8 block over its valid pixels (0 means
no depth). At the 0.6-0.9 m where a follower's torso sits one input pixel is
about 1 cm, well under the torso's 0.4 m width, and the VAE works on 4,800
values instead of 307,200, which keeps training on two CPU cores practical.
"""

import numpy as np
import torch
from torch.nn import functional

from guide_common import paper

FACTOR = 8
MAX_RANGE_MM = 4500.0
HEIGHT = paper.DEPTH_HEIGHT_PX // FACTOR
WIDTH = paper.DEPTH_WIDTH_PX // FACTOR


def downsample(depth_mm: np.ndarray, factor: int | None = None) -> np.ndarray:
    """uint16 mm (H, W) -> float32 (H/f, W/f) in [0, 1]; 0 where a block has no depth.

    Images already rendered at a coarser step (H < 480) are reduced by the factor
    that lands on the same 60 x 80 grid; a 60 x 80 image (the simulated camera's block
    means in float32 mm, guide_sim.depth_blocks) is only scaled. The block sums run as
    torch sum pools (a 640 x 480 frame in ~0.8 ms against ~2 ms as numpy reshaped sums, most of
    the live step); they are sums of integers below 2**24, exact in float32, and
    the mean is then taken in float64 and rounded once to float32.
    """
    if factor is None:
        factor = max(1, depth_mm.shape[0] // HEIGHT)
    h, w = depth_mm.shape[0] // factor, depth_mm.shape[1] // factor
    if factor == 1:  # already block means: the same arithmetic without the pools
        mm = np.asarray(depth_mm[:h, :w], dtype=np.float32).astype(np.float64)
        mean = np.where(mm > 0, mm, 0.0)
        return np.clip(mean / MAX_RANGE_MM, 0.0, 1.0).astype(np.float32)
    mm = torch.from_numpy(np.ascontiguousarray(depth_mm[:h * factor, :w * factor],
                                               dtype=np.float32))[None]
    with torch.no_grad():
        total = functional.avg_pool2d(mm, factor, divisor_override=1)[0].double()
        count = functional.avg_pool2d((mm > 0).to(torch.float32), factor,
                                      divisor_override=1)[0].double()
        mean = torch.where(count > 0, total / count.clamp_min(1.0), 0.0)
        return (mean / MAX_RANGE_MM).clamp_(0.0, 1.0).to(torch.float32).numpy()
