"""Depth images of a person behind the robot, as the backward Xtion sees them.

The camera looks backward from the robot and sees a scene of simple solids
over the floor: a vertical elliptic cylinder (a torso) and spheres (a head,
arms as chains of spheres). figure_scene builds the person-shaped scene of a
Body at a pose (the person model, guide_sim.participant, gives each simulated
person's own); render_scene renders any scene. The sensor model adds the
structured-light noise sigma = 1.425e-6 * Z^2 (Z in mm; Khoshelham & Elberink
2012), holes at depth edges (projector shadow) and random dropouts, and
reports 0 outside the 0.4-4.5 m range. Images are uint16 millimetres.

Only the pixels that can hold depth cost anything: each solid is intersected
within its own image-space bounding box, and the sensor model runs on the
floor rows within range and the person's box (everything else is out of range
before any noise, so it reads 0).
"""

from dataclasses import dataclass, field
import functools
import math
import statistics

import numpy as np

from guide_common import paper, robot_description
from guide_common.compiled import compiled


@dataclass(frozen=True)
class CameraModel:
    width_px: int = paper.DEPTH_WIDTH_PX
    height_px: int = paper.DEPTH_HEIGHT_PX
    hfov_rad: float = math.radians(robot_description.CAMERA_HFOV_DEG)
    x_m: float = robot_description.CAMERA_XYZ_M[0]
    """Camera position along the robot's x (on the mast over the base centre), m."""
    z_m: float = robot_description.CAMERA_XYZ_M[2]
    """Camera height above the floor, m."""
    min_range_m: float = 0.4
    max_range_m: float = 4.5

    @property
    def focal_px(self) -> float:
        return (self.width_px / 2.0) / math.tan(self.hfov_rad / 2.0)

    @property
    def cx(self) -> float:
        return (self.width_px - 1) / 2.0

    @property
    def cy(self) -> float:
        return (self.height_px - 1) / 2.0


@dataclass(frozen=True)
class Body:
    """A standing figure's dimensions, m (defaults: a median man)."""

    half_width_m: float = 0.23
    half_depth_m: float = 0.125
    hip_z_m: float = 0.85
    shoulder_z_m: float = 1.45
    head_radius_m: float = 0.10
    arm_radius_m: float = 0.045


@dataclass(frozen=True)
class SensorNoise:
    sigma_coeff_per_mm: float = 1.425e-6
    dropout: float = 0.005
    shadow_px: int = 3


@dataclass(frozen=True)
class Cylinder:
    """A vertical elliptic cylinder in the robot frame (x forward, y left, z up), m, rad."""

    x_m: float
    y_m: float
    heading_rad: float
    """Direction of the half_depth_m axis."""
    half_width_m: float
    half_depth_m: float
    bottom_z_m: float
    top_z_m: float


@dataclass(frozen=True)
class Scene:
    """Solids in the robot frame in front of the floor: cylinders, and spheres (x, y, z, r), m."""

    cylinders: tuple = ()
    spheres: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))


ARM_SPHERES = 9
"""Spheres along each arm, shoulder to hand."""


def figure_scene(person_x_m: float, person_y_m: float, person_theta_rad: float,
                 body: Body = Body(), handle_xy_m=robot_description.HANDLE_MOUNT_XYZ_M[:2],
                 handle_z_m: float = robot_description.HANDLE_MOUNT_XYZ_M[2],
                 hand_side: float = 1.0, sway_m: float = 0.0) -> Scene:
    """Build the scene of a standing person at a pose in the robot frame.

    person_*: torso centre and heading in the robot frame (x forward, so a
    follower has x < 0). The hand on hand_side (+1: right) holds the handle at
    handle_xy_m, handle_z_m; the other arm hangs. sway_m moves the body to its
    left.
    """
    lat = np.array([-math.sin(person_theta_rad), math.cos(person_theta_rad)])
    centre = np.array([person_x_m, person_y_m]) + lat * sway_m
    torso = Cylinder(float(centre[0]), float(centre[1]), person_theta_rad, body.half_width_m,
                     body.half_depth_m, body.hip_z_m, body.shoulder_z_m)
    spheres = [(*centre, body.shoulder_z_m + 0.05 + body.head_radius_m, body.head_radius_m)]
    for side in (-1.0, 1.0):
        shoulder = np.array([*(centre - side * lat * (body.half_width_m - 0.03)),
                             body.shoulder_z_m - 0.05])
        if side == hand_side:
            hand = np.array([handle_xy_m[0], handle_xy_m[1], handle_z_m])
        else:
            hand = np.array([*(centre - side * lat * (body.half_width_m + 0.02)), 0.85])
        for s in np.linspace(0.0, 1.0, ARM_SPHERES):
            spheres.append((*(shoulder + s * (hand - shoulder)), body.arm_radius_m))
    return Scene((torso,), np.array(spheres))


@functools.lru_cache(maxsize=8)
def _rays(cam: CameraModel, step: int):
    """Per-column and per-row ray slopes (X/Z, Y/Z), and the floor's depth per row, m."""
    u = np.arange(0, cam.width_px, step, dtype=np.float64)
    v = np.arange(0, cam.height_px, step, dtype=np.float64)
    ax, ay = (u - cam.cx) / cam.focal_px, (v - cam.cy) / cam.focal_px
    with np.errstate(divide='ignore'):
        floor_z = np.where(ay > 1e-6, cam.z_m / ay, np.inf)
    for a in (ax, ay, floor_z):
        a.flags.writeable = False
    return ax, ay, floor_z


def floor_depth_m(cam: CameraModel, step: int = 1) -> np.ndarray:
    """Return the floor's depth (m) on each row rendered at step (inf above the horizon)."""
    return _rays(cam, step)[2]


@functools.lru_cache(maxsize=8)
def _ray_sq(cam: CameraModel, step: int):
    """Squared length of each pixel's ray (ax, ay, 1)."""
    ax, ay, _ = _rays(cam, step)
    out = (ay * ay + 1.0)[:, None] + (ax * ax)[None, :]
    out.flags.writeable = False
    return out


class _Box:
    """The union of image rectangles [r0, r1) x [c0, c1) that solids touched."""

    def __init__(self):
        self.r0 = self.c0 = 1 << 30
        self.r1 = self.c1 = -1

    def add(self, r0, r1, c0, c1):
        self.r0, self.r1 = min(self.r0, r0), max(self.r1, r1)
        self.c0, self.c1 = min(self.c0, c0), max(self.c1, c1)

    @property
    def empty(self):
        return self.r1 <= self.r0 or self.c1 <= self.c0


def _render_cylinder(depth, box, cyl: Cylinder, cam, ax, ay):
    # Camera frame: Z forward (robot -x), X right (robot +y), Y down. In the
    # horizontal plane a ray is (X, Z) = t * (ax, 1), t being the depth Z.
    c_cam = np.array([cyl.y_m, cam.x_m - cyl.x_m])
    lat_cam = np.array([math.cos(cyl.heading_rad), math.sin(cyl.heading_rad)])
    fwd_cam = np.array([math.sin(cyl.heading_rad), -math.cos(cyl.heading_rad)])
    d = np.stack([ax, np.ones_like(ax)], axis=1)
    rel = -c_cam
    du, dv = d @ lat_cam / cyl.half_width_m, d @ fwd_cam / cyl.half_depth_m
    ou, ov = rel @ lat_cam / cyl.half_width_m, rel @ fwd_cam / cyl.half_depth_m
    a = du * du + dv * dv
    b = 2.0 * (du * ou + dv * ov)
    c = ou * ou + ov * ov - 1.0
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid='ignore'):
        t_hit = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
    hit = np.nonzero(np.isfinite(t_hit) & (t_hit > 0))[0]
    if hit.size == 0:
        return
    c0, c1 = int(hit[0]), int(hit[-1]) + 1
    t = t_hit[c0:c1]
    t = np.where(t > 0, t, np.inf)
    # Each column sees the cylinder on the rows where its height z - t * ay lies
    # within [bottom, top]: one run of rows, as the height falls with the row.
    r_lo = _first_row(ay, t, cam.z_m, lambda h: h <= cyl.top_z_m)
    r_hi = _first_row(ay, t, cam.z_m, lambda h: h < cyl.bottom_z_m)
    r0, r1 = int(r_lo.min()), int(r_hi.max())
    if r1 <= r0:
        return
    t32 = t.astype(np.float32)[None, :]
    # Rows that every column sees on the cylinder need no mask (near, that is all).
    full_lo, full_hi = int(r_lo.max()), int(r_hi.min())
    if full_hi > full_lo:
        block = depth[full_lo:full_hi, c0:c1]
        np.minimum(block, t32, out=block)
        bands = ((r0, full_lo), (full_hi, r1))
    else:
        bands = ((r0, r1),)
    for b0, b1 in bands:
        if b1 > b0:
            rows = np.arange(b0, b1, dtype=np.int32)[:, None]
            inside = (rows >= r_lo[None, :]) & (rows < r_hi[None, :])
            block = depth[b0:b1, c0:c1]
            np.minimum(block, t32, out=block, where=inside)
    box.add(r0, r1, c0, c1)


def _first_row(ay, t, z_m, below):
    """Return, per column of depths t, the first row whose height z_m - t * ay is `below`.

    ay is sorted, so the height falls with the row and the rows that pass the
    threshold test `below` are a tail; a bisection over the row index,
    vectorised over columns, finds where it starts with the very expression
    the test is about (rows.size where no row passes, or t is not finite).
    """
    n = ay.size
    lo = np.zeros(t.size, dtype=np.int64)
    hi = np.where(np.isfinite(t), n, 0)
    lo[hi == 0] = n
    hi[hi == 0] = n
    while True:
        active = lo < hi
        if not active.any():
            return lo
        mid = np.minimum((lo + hi) // 2, n - 1)
        passes = below(z_m - t * ay[mid])
        hi = np.where(active & passes, mid, hi)
        lo = np.where(active & ~passes, mid + 1, lo)


def _render_spheres(depth, box, spheres, cam, ax, ay, ray_sq):
    if len(spheres) == 0:
        return
    spheres = np.asarray(spheres, dtype=np.float64)
    radius = spheres[:, 3]
    sc = np.stack([spheres[:, 1], cam.z_m - spheres[:, 2], cam.x_m - spheres[:, 0]], axis=1)
    ahead = sc[:, 2] > 0.05
    z_safe = np.where(ahead, sc[:, 2], 1.0)
    # A sphere is drawn within the 1.5 r / Z square around its centre's projection,
    proj_u, proj_v = sc[:, 0] / z_safe, sc[:, 1] / z_safe
    ang = radius / z_safe * 1.5
    near = sc[:, 2] - radius
    bounds = [proj_u - ang, proj_u + ang, proj_v - ang, proj_v + ang]
    # Exact extents of the sphere's image: the slopes a of the planes X = a Z (and
    # Y = a Z) tangent to it, (Xc Zc -+ r sqrt(Xc^2 + Zc^2 - r^2)) / (Zc^2 - r^2),
    # widened by a hair so that rounding never trims a pixel the sphere covers.
    zr = sc[:, 2] ** 2 - radius ** 2
    outside = (near > 0) & (zr > 0)
    with np.errstate(divide='ignore', invalid='ignore'):
        for k, axis in ((0, 0), (2, 1)):
            c = sc[:, axis]
            root = radius * np.sqrt(np.maximum(c * c + zr, 0.0))
            lo, hi = (c * sc[:, 2] - root) / zr, (c * sc[:, 2] + root) / zr
            slack = 1e-9 * (1.0 + np.abs(lo) + np.abs(hi))
            bounds[k] = np.where(outside, np.maximum(bounds[k], lo - slack), bounds[k])
            bounds[k + 1] = np.where(outside, np.minimum(bounds[k + 1], hi + slack),
                                     bounds[k + 1])
    c0 = np.searchsorted(ax, bounds[0], 'right')
    c1 = np.searchsorted(ax, bounds[1], 'left')
    r0 = np.searchsorted(ay, bounds[2], 'right')
    r1 = np.searchsorted(ay, bounds[3], 'left')
    cq = np.einsum('ij,ij->i', sc, sc) - radius * radius
    drawn = np.zeros(len(spheres), dtype=np.bool_)
    _draw_spheres(depth, ax, ay, ray_sq, sc, cq, near, ahead, r0, r1, c0, c1, drawn)
    for i in np.nonzero(drawn)[0].tolist():
        box.add(int(r0[i]), int(r1[i]), int(c0[i]), int(c1[i]))


def _draw_spheres(depth, ax, ay, ray_sq, sc, cq, near, ahead, r0, r1, c0, c1, drawn):
    # Ray (ax, ay, 1) * t meets sphere i where aq t^2 - 2 bq t + cq = 0; where it
    # misses, the depth keeps what was there. float64: in float32
    # the silhouette moves by a pixel here and there. A sphere behind everything
    # already in its rectangle is skipped (and does not widen the box).
    for i in range(sc.shape[0]):
        if not ahead[i] or c1[i] <= c0[i] or r1[i] <= r0[i]:
            continue
        deepest = -np.inf
        for r in range(r0[i], r1[i]):
            for c in range(c0[i], c1[i]):
                deepest = max(deepest, depth[r, c])
        if deepest <= near[i]:
            continue
        drawn[i] = True
        x, y, z = sc[i, 0], sc[i, 1], sc[i, 2]
        hidden = near[i] - 1e-9  # nothing of the sphere is nearer (rounding aside)
        for r in range(r0[i], r1[i]):
            row = ay[r] * y + z
            for c in range(c0[i], c1[i]):
                if depth[r, c] <= hidden:
                    continue
                bq = row + ax[c] * x
                aq = ray_sq[r, c]
                disc = bq * bq - aq * cq[i]
                if not disc >= 0.0:
                    continue  # the ray misses
                t = (bq - np.sqrt(disc)) / aq
                if t < depth[r, c]:
                    depth[r, c] = np.float32(t)


_draw_spheres = compiled(_draw_spheres)


def scene_depth(scene: Scene, cam: CameraModel = CameraModel(), step: int = 1):
    """Noiseless depth (m, float32, inf where a ray meets nothing) and the solids' box.

    The box is (r0, r1, c0, c1), the rows and columns outside which only floor
    and sky show, or None when no solid is in view.
    """
    ax, ay, floor_z = _rays(cam, step)
    depth = np.empty((ay.size, ax.size), dtype=np.float32)
    depth[:] = floor_z[:, None]
    box = _Box()
    # Solids are intersected in float64 and kept as float32 (0.5 um at 4.5 m).
    for cyl in scene.cylinders:
        _render_cylinder(depth, box, cyl, cam, ax, ay)
    _render_spheres(depth, box, scene.spheres, cam, ax, ay, _ray_sq(cam, step))
    return depth, (None if box.empty else (box.r0, box.r1, box.c0, box.c1))


def render_scene(scene: Scene, cam: CameraModel = CameraModel(),
                 noise: SensorNoise | None = SensorNoise(), rng=None, step: int = 1):
    """Render a uint16 depth image (mm) of a scene; step > 1 renders every step-th pixel."""
    rng = rng if rng is not None else np.random.default_rng()
    depth, box = scene_depth(scene, cam, step)
    shadow_px = max(1, noise.shadow_px // step) if noise else 0
    return sense(depth, box, cam, noise, rng, shadow_px, _rays(cam, step)[2])


def render_depth(person_x_m: float, person_y_m: float, person_theta_rad: float,
                 cam: CameraModel = CameraModel(), body: Body = Body(),
                 handle_xy_m=robot_description.HANDLE_MOUNT_XYZ_M[:2],
                 handle_z_m: float = robot_description.HANDLE_MOUNT_XYZ_M[2],
                 hand_side: float = 1.0, sway_m: float = 0.0,
                 noise: SensorNoise | None = SensorNoise(), rng=None, step: int = 1):
    """Render a uint16 depth image (mm) of a person at a pose in the robot frame.

    person_*: torso centre and heading in the robot frame (x forward, so a
    follower has x < 0). hand_side +1: the right hand holds the handle.
    step > 1 renders every step-th pixel (for fast tests and training).
    """
    scene = figure_scene(person_x_m, person_y_m, person_theta_rad, body, handle_xy_m,
                         handle_z_m, hand_side, sway_m)
    return render_scene(scene, cam, noise, rng, step)


def sense(depth_m, box, cam: CameraModel, noise: SensorNoise | None, rng, shadow_px: int,
          floor_z_m):
    """Apply the sensor model to a noiseless depth image (m): noise, shadows, dropouts, range.

    box (r0, r1, c0, c1) bounds every pixel that is not floor or sky, floor_z_m is
    the floor's depth per row; pixels outside the range before noise read 0,
    so only the floor rows within range and the box are computed. Random draws,
    in order: normals for the floor rows, normals for the box above them, then
    the dropout positions.
    """
    rows, cols = depth_m.shape
    out = np.zeros((rows, cols), dtype=np.uint16)
    lo_m, hi_m = cam.min_range_m, cam.max_range_m
    # Floor depth falls with the row (the bottom row is the nearest floor).
    in_range = np.nonzero(floor_z_m <= hi_m)[0]
    first_floor = int(in_range[0]) if in_range.size else rows
    regions = [(slice(first_floor, rows), slice(0, cols))]
    if box is not None and box[0] < first_floor:
        regions.append((slice(box[0], min(box[1], first_floor)), slice(box[2], box[3])))
    lo_mm, hi_mm = np.float32(lo_m * 1000.0), np.float32(hi_m * 1000.0)
    for region in regions:
        d = depth_m[region]
        if d.size == 0:
            continue
        valid = d >= lo_m
        valid &= d <= hi_m
        z = d * np.float32(1000.0)
        if noise is not None:
            n = standard_normal_f32(rng, d.shape)
            n *= np.float32(noise.sigma_coeff_per_mm)
            n *= z
            n *= z
            with np.errstate(invalid='ignore'):  # inf (sky) + inf * noise
                z += n
        with np.errstate(invalid='ignore'):
            valid &= z >= lo_mm
            valid &= z <= hi_mm
        np.rint(z, out=z)
        np.copyto(z, 0.0, where=~valid)
        out[region] = z
    if noise is None:
        return out
    shadow = shadow_mask(depth_m, box, shadow_px)
    if shadow is not None:
        np.copyto(out[shadow[0]], 0, where=shadow[1])
    if noise.dropout > 0:
        out.reshape(-1)[bernoulli_positions(rng, out.size, noise.dropout)] = 0
    return out


def shadow_mask(depth_m, box, shadow_px: int):
    """Return (region, mask) of the pixels the projector's shadow blanks, or None.

    Pixels just right of a jump to a farther surface (> 0.15 m) lose depth, shadow_px
    of them. Rows outside the solids' box are floor or sky, constant along the row: no
    jumps there, so region (a pair of slices) is the box widened by the shadow.
    """
    if not shadow_px or box is None:
        return None
    c0, c1 = max(0, box[2] - 1), min(depth_m.shape[1], box[3] + shadow_px)
    mask = np.zeros((box[1] - box[0], c1 - c0), dtype=np.bool_)
    _shadow(depth_m, box[0], c0, shadow_px, mask)
    return (slice(box[0], box[1]), slice(c0, c1)), mask


def _shadow(depth_m, r0, c0, shadow_px, mask):
    # Sky reads 99 m (anything beyond the person does: a jump only needs the near side).
    far = np.float32(99.0)
    for i in range(mask.shape[0]):
        left = min(depth_m[r0 + i, c0], far)
        since = shadow_px  # columns since the last jump
        for j in range(1, mask.shape[1]):
            d = min(depth_m[r0 + i, c0 + j], far)
            if d - left > 0.15:
                since = 0
            else:
                since += 1
            mask[i, j] = since < shadow_px
            left = d


_shadow = compiled(_shadow)


NORMAL_TABLE_BITS = 16


@functools.lru_cache(maxsize=1)
def _normal_quantiles() -> np.ndarray:
    """Return the standard normal's medians of 2^16 equal-probability bins."""
    inv_cdf = statistics.NormalDist().inv_cdf
    size = 1 << NORMAL_TABLE_BITS
    table = np.array([inv_cdf((i + 0.5) / size) for i in range(size)], dtype=np.float32)
    table.flags.writeable = False
    return table


def normal_table_bound() -> float:
    """Return the largest |sample| standard_normal_f32 can draw (about 4.33)."""
    return float(_normal_quantiles()[-1])


def standard_normal_f32(rng: np.random.Generator, shape) -> np.ndarray:
    """Draw standard normal float32 samples by inverse CDF from 16 random bits each.

    About 4x faster than Generator.standard_normal here. Each sample is the
    median of one of 2^16 equally likely bins, so its CDF
    equals the normal's at every bin edge: the Kolmogorov distance to the
    normal is at most 2^-16 (1.5e-5), far below what the ~3e5 pixels of a
    frame can show, and the tails stop at +-4.33 sigma (the normal goes beyond
    with probability 1.5e-5).
    """
    count = int(np.prod(shape))
    bits = np.frombuffer(rng.bytes(2 * count), dtype='<u2')
    return _normal_quantiles().take(bits).reshape(shape)


def bernoulli_positions(rng, n: int, p: float) -> np.ndarray:
    """Return the indices in [0, n) where Bernoulli(p) trials succeed (geometric gaps)."""
    expected = n * p
    batch = int(expected + 6.0 * math.sqrt(expected) + 16)
    positions = np.cumsum(rng.geometric(p, size=batch)) - 1
    while positions[-1] < n:
        more = np.cumsum(rng.geometric(p, size=batch)) + positions[-1]
        positions = np.concatenate([positions, more])
    return positions[positions < n]
