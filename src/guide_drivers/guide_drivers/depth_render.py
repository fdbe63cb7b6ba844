"""Depth images of a person behind the robot, as the backward Xtion sees them.

The camera looks backward from the robot; the person is a torso (an elliptic
cylinder, ~0.23 x 0.125 m semi-axes for a median man), a head, two arms (one
of which reaches forward to the handle) and the floor. The sensor model adds
the structured-light noise sigma = 1.425e-6 * Z^2 (Z in mm; Khoshelham &
Elberink 2012), holes at depth edges (projector shadow) and random dropouts,
and reports 0 outside the 0.4-4.5 m range. Images are uint16 millimetres.
"""

from dataclasses import dataclass
import functools
import math

import numpy as np

from guide_common import paper


@dataclass(frozen=True)
class CameraModel:
    width_px: int = paper.DEPTH_WIDTH_PX
    height_px: int = paper.DEPTH_HEIGHT_PX
    hfov_rad: float = math.radians(58.0)
    x_m: float = 0.0
    """Camera position along the robot's x (on the mast over the base centre), m."""
    z_m: float = 1.15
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


@functools.lru_cache(maxsize=8)
def _rays(cam: CameraModel, step: int):
    """Per-column and per-row ray slopes, and the per-pixel ray directions (X, Y, 1)."""
    u = np.arange(0, cam.width_px, step, dtype=np.float64)
    v = np.arange(0, cam.height_px, step, dtype=np.float64)
    ax, ay = (u - cam.cx) / cam.focal_px, (v - cam.cy) / cam.focal_px
    dirs = np.stack(np.broadcast_arrays(ax[None, :], ay[:, None], np.ones((ay.size, 1))),
                    axis=-1)
    for a in (ax, ay, dirs):
        a.flags.writeable = False
    return ax, ay, dirs


def render_depth(person_x_m: float, person_y_m: float, person_theta_rad: float,
                 cam: CameraModel = CameraModel(), body: Body = Body(),
                 handle_xy_m=(-0.25, 0.0), handle_z_m: float = 0.85, hand_side: float = 1.0,
                 sway_m: float = 0.0,
                 noise: SensorNoise | None = SensorNoise(), rng=None, step: int = 1):
    """Render a uint16 depth image (mm) of a person at a pose in the robot frame.

    person_*: torso centre and heading in the robot frame (x forward, so a
    follower has x < 0). hand_side +1: the right hand holds the handle.
    step > 1 renders every step-th pixel (for fast tests and training).
    """
    rng = rng if rng is not None else np.random.default_rng()
    ax, ay, ray_dirs = _rays(cam, step)
    rows, cols = ay.size, ax.size
    # Camera frame: Z forward (robot -x), X right (robot +y), Y down.
    depth = np.full((rows, cols), np.inf)
    # Floor: Y = cam.z_m at Z = cam.z_m / ay for rays that look down.
    with np.errstate(divide='ignore'):
        floor_z = np.where(ay > 1e-6, cam.z_m / ay, np.inf)
    depth = np.minimum(depth, np.broadcast_to(floor_z[:, None], depth.shape))

    # Person centre in the camera frame.
    heading = person_theta_rad
    # The person's lateral axis (their left) in the robot frame, mapped to the camera plane.
    lat = np.array([-math.sin(heading), math.cos(heading)])
    fwd = np.array([math.cos(heading), math.sin(heading)])

    def to_cam(robot_xy):
        return np.array([robot_xy[1], cam.x_m - robot_xy[0]])  # (X, Z)

    centre = np.array([person_x_m, person_y_m]) + lat * sway_m
    c_cam = to_cam(centre)
    lat_cam = np.array([lat[1], -lat[0]])
    fwd_cam = np.array([fwd[1], -fwd[0]])

    # Torso: elliptic cylinder, vertical. Ray (X, Z) = t * (ax, 1) in the horizontal plane.
    d = np.stack([ax, np.ones_like(ax)], axis=1)
    rel = -c_cam
    du, dv = d @ lat_cam / body.half_width_m, d @ fwd_cam / body.half_depth_m
    ou, ov = rel @ lat_cam / body.half_width_m, rel @ fwd_cam / body.half_depth_m
    a = du * du + dv * dv
    b = 2.0 * (du * ou + dv * ov)
    c = ou * ou + ov * ov - 1.0
    disc = b * b - 4.0 * a * c
    with np.errstate(invalid='ignore'):
        t_hit = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a), np.inf)
    t_hit = np.where(t_hit > 0, t_hit, np.inf)
    y_world = cam.z_m - t_hit[None, :] * ay[:, None]
    torso = (y_world >= body.hip_z_m) & (y_world <= body.shoulder_z_m)
    depth = np.where(torso, np.minimum(depth, t_hit[None, :]), depth)

    # Spheres: head and arm segments.
    spheres = []
    head_c = np.array([*centre, body.shoulder_z_m + 0.05 + body.head_radius_m])
    spheres.append((head_c, body.head_radius_m))
    for side in (-1.0, 1.0):
        shoulder = np.array([*(centre - side * lat * (body.half_width_m - 0.03)),
                             body.shoulder_z_m - 0.05])
        if side == hand_side:
            hand = np.array([handle_xy_m[0], handle_xy_m[1], handle_z_m])
        else:
            hand = np.array([*(centre - side * lat * (body.half_width_m + 0.02)), 0.85])
        for s in np.linspace(0.0, 1.0, 9):
            spheres.append((shoulder + s * (hand - shoulder), body.arm_radius_m))
    for centre3, radius in spheres:
        sc = np.array([centre3[1], cam.z_m - centre3[2], cam.x_m - centre3[0]])
        if sc[2] <= 0.05:
            continue
        # Bounding test in image space keeps this cheap.
        proj_u, proj_v = sc[0] / sc[2], sc[1] / sc[2]
        ang = radius / sc[2] * 1.5
        cols_in = np.nonzero(np.abs(ax - proj_u) < ang)[0]
        rows_in = np.nonzero(np.abs(ay - proj_v) < ang)[0]
        if cols_in.size == 0 or rows_in.size == 0:
            continue
        sub = ray_dirs[rows_in[0]:rows_in[-1] + 1, cols_in[0]:cols_in[-1] + 1]
        bq = sub @ sc
        aq = np.einsum('ijk,ijk->ij', sub, sub)
        cq = sc @ sc - radius * radius
        dq = bq * bq - aq * cq
        with np.errstate(invalid='ignore'):
            tq = np.where(dq >= 0, (bq - np.sqrt(np.maximum(dq, 0))) / aq, np.inf)
        block = depth[rows_in[0]:rows_in[-1] + 1, cols_in[0]:cols_in[-1] + 1]
        np.minimum(block, tq, out=block)

    return _sense(depth, cam, noise, rng, max(1, noise.shadow_px // step) if noise else 0)


def _sense(depth_m, cam: CameraModel, noise, rng, shadow_px):
    depth_m = np.where(np.isfinite(depth_m), depth_m, 99.0)
    z_mm = depth_m * 1000.0
    valid = (depth_m >= cam.min_range_m) & (depth_m <= cam.max_range_m)
    if noise is not None:
        z_mm = z_mm + (rng.standard_normal(z_mm.shape, dtype=np.float32)
                       * noise.sigma_coeff_per_mm * z_mm ** 2)
        # Projector shadow: pixels just right of a jump to a farther surface lose depth.
        if shadow_px:
            jump = np.zeros_like(valid)
            jump[:, 1:] = (depth_m[:, 1:] - depth_m[:, :-1]) > 0.15
            shadow = jump.copy()
            for k in range(1, shadow_px):
                shadow[:, k:] |= jump[:, :-k]
            valid &= ~shadow
        valid &= rng.random(z_mm.shape, dtype=np.float32) >= noise.dropout
    valid &= (z_mm >= cam.min_range_m * 1000.0) & (z_mm <= cam.max_range_m * 1000.0)
    out = np.where(valid, np.clip(np.round(z_mm), 1, 65535), 0)
    return out.astype(np.uint16)
