"""Where the person stands, from the backward depth camera alone: no learning.

The input is what the VAE reads (depth_preprocess.downsample: the 8 x 8 block means of
the 640 x 480 image, 60 x 80, in units of MAX_RANGE_MM). Each block with depth is
back-projected through the Xtion's pinhole (robot_description: mounted at CAMERA_XYZ_M,
looking backward, CAMERA_HFOV_DEG wide) to a point in base_link; the blocks at torso
height (TORSO_BAND_M, above the hand on the handle, below the head) on the nearest
surface (within NEAR_DEPTH_M of the depth most of them have) are the torso's front. Its
two sides give the person's y (one side and the torso's half width where the image's
edge cuts the other off); its median x, less the depth of the torso behind its front
(fit_offsets on recorded bags), the person's x.

Fewer than MIN_BLOCKS such blocks means "person not seen": the result is NaN, and a
caller must not act on it as a position.
"""

from dataclasses import dataclass
import math

import numpy as np

from guide_common import paper, robot_description
from guide_hppn.depth_preprocess import FACTOR, HEIGHT, MAX_RANGE_MM, WIDTH

TORSO_BAND_M = (1.25, 1.42)
"""Heights of the points taken as the torso, m: over the handle hand (0.85 m) and the
arm's first part, under the shoulders (~1.45 m) and the head."""
NEAR_DEPTH_M = 0.2
"""Torso blocks lie within this depth of the depth most blocks have, m (a torso is
~0.25 m deep, its front half faces the camera)."""
MAX_DEPTH_M = 2.5
"""Farther than this nobody holds the handle, m."""
EDGE_PERCENTILES = (3.0, 97.0)
"""The torso's sides: these percentiles of its blocks' lateral positions (not the extremes,
which a stray block moves)."""
MIN_BLOCKS = 6
"""Fewer torso blocks than this: not seen (a torso at 0.7 m covers ~200)."""


@dataclass(frozen=True)
class Offsets:
    """What to add to the torso front's median to get the torso centre, m (base_link)."""

    x_m: float = -0.125
    """The front is nearer the camera than the centre by about half the torso's depth."""
    y_m: float = 0.0
    half_width_m: float = 0.2
    """The torso's half width as the blocks show it (shoulders 0.18-0.25 m)."""


@dataclass(frozen=True)
class _Rays:
    ax: np.ndarray
    ay: np.ndarray


def _rays() -> _Rays:
    """Per-block ray slopes (X/Z right, Y/Z down) through the block centres."""
    focal = (paper.DEPTH_WIDTH_PX / 2.0) / math.tan(
        math.radians(robot_description.CAMERA_HFOV_DEG) / 2.0)
    cx, cy = (paper.DEPTH_WIDTH_PX - 1) / 2.0, (paper.DEPTH_HEIGHT_PX - 1) / 2.0
    u = FACTOR * np.arange(WIDTH) + (FACTOR - 1) / 2.0
    v = FACTOR * np.arange(HEIGHT) + (FACTOR - 1) / 2.0
    return _Rays((u - cx) / focal, (v - cy) / focal)


_RAYS = _rays()


def torso_blocks(grid):
    """Return the torso's front points (n, 2), m, base_link, and their columns (n,).

    grid: one 60 x 80 input grid (depth_preprocess.downsample).
    """
    grid = np.asarray(grid, dtype=np.float64)
    if grid.shape != (HEIGHT, WIDTH):
        raise ValueError(f'depth grid must be {HEIGHT} x {WIDTH}, got {grid.shape}')
    z = grid * (MAX_RANGE_MM / 1000.0)
    cam_x, _, cam_z = robot_description.CAMERA_XYZ_M
    height = cam_z - z * _RAYS.ay[:, None]
    lo, hi = TORSO_BAND_M
    take = np.isfinite(z) & (z > 0) & (z <= MAX_DEPTH_M) & (height >= lo) & (height <= hi)
    if not take.any():
        return np.zeros((0, 2)), np.zeros(0, np.int64)
    # The torso is the surface most blocks lie on; the arm to the handle is nearer, and
    # thinner.
    bins = np.floor(z[take] / NEAR_DEPTH_M * 2.0)
    values, counts = np.unique(bins, return_counts=True)
    mode_m = (values[np.argmax(counts)] + 0.5) * NEAR_DEPTH_M / 2.0
    take &= np.abs(z - mode_m) <= NEAR_DEPTH_M
    rows, cols = np.nonzero(take)
    depth = z[rows, cols]
    # Camera frame: Z backward from the robot (its -x), X to the robot's left (+y).
    return np.stack([cam_x - depth, depth * _RAYS.ax[cols]], axis=1), cols


def person_position(grid, offsets: Offsets = Offsets()):
    """Return the person's torso centre (x, y), m, base_link, and the blocks it rests on.

    y is the middle of the torso's two sides; where the image's edge cuts one side off
    (a person well to the side, or close), the other side less the half width. x is the
    front's median plus the offset. (nan, nan) and the count when fewer than MIN_BLOCKS
    blocks show a torso.
    """
    points, cols = torso_blocks(grid)
    if len(points) < MIN_BLOCKS:
        return np.full(2, np.nan), len(points)
    right_m, left_m = np.percentile(points[:, 1], EDGE_PERCENTILES)
    cut_right, cut_left = bool((cols == 0).any()), bool((cols == WIDTH - 1).any())
    if cut_left and not cut_right:
        y = right_m + offsets.half_width_m
    elif cut_right and not cut_left:
        y = left_m - offsets.half_width_m
    else:
        y = 0.5 * (left_m + right_m)
    centre = np.array([np.median(points[:, 0]) + offsets.x_m, y + offsets.y_m])
    return centre, len(points)


def fit_offsets(episodes, every: int = 1, half_width=Offsets.half_width_m):
    """Fit Offsets on recorded episodes: the mean of true torso minus measured, m.

    episodes: guide_common.dataset episodes with depth as input grids and
    relative_pose (the person in the robot frame, from motion capture). Returns
    (Offsets, facts): the residual sd, the frames used and the share seen.
    """
    measured, true = [], []
    frames = 0
    for ep in episodes:
        for k in range(0, len(ep.depth), every):
            frames += 1
            xy, _ = person_position(ep.depth[k], Offsets(0.0, 0.0, half_width))
            if np.all(np.isfinite(xy)):
                measured.append(xy)
                true.append(ep.relative_pose[k, :2])
    if not measured:
        raise ValueError('no frame of these episodes shows a torso')
    diff = np.asarray(true) - np.asarray(measured)
    mean = diff.mean(axis=0)
    facts = {'frames': frames, 'seen_share': len(measured) / frames,
             'offset_m': mean.tolist(), 'residual_sd_m': diff.std(axis=0).tolist()}
    return Offsets(float(mean[0]), float(mean[1]), half_width), facts
