"""The simulated devices as they were before issue 13, kept to check the new ones against.

old_render_depth is the pre-#13 depth renderer (full-image geometry, full-image
noise draws); OldSimulatedOmega7 and old_handle_advance are the pre-#13
simulated handle (semi-implicit Euler at 0.5 ms substeps) and the world's
Python spring loop at haptic_dt_s. No node uses them: the tests
(test_depth, test_devices, guide_sim's test_collect_equivalence through
guide_sim.collect_pre13) and bench/bench_collect.py compare the product's
models with these on the same seeds. Written once and left as it was: it is
the reference, so it shares no code with what it checks.
"""

from dataclasses import dataclass
import functools
import math
import threading

import numpy as np

from guide_drivers.omega7.device import MAX_FORCE_N
from guide_drivers.xtion.depth_render import CameraModel


@dataclass(frozen=True)
class OldBody:
    half_width_m: float = 0.23
    half_depth_m: float = 0.125
    hip_z_m: float = 0.85
    shoulder_z_m: float = 1.45
    head_radius_m: float = 0.10
    arm_radius_m: float = 0.045


@dataclass(frozen=True)
class OldSensorNoise:
    sigma_coeff_per_mm: float = 1.425e-6
    dropout: float = 0.005
    shadow_px: int = 3


@functools.lru_cache(maxsize=8)
def _old_rays(cam: CameraModel, step: int):
    """Per-column and per-row ray slopes, and the per-pixel ray directions (X, Y, 1)."""
    u = np.arange(0, cam.width_px, step, dtype=np.float64)
    v = np.arange(0, cam.height_px, step, dtype=np.float64)
    ax, ay = (u - cam.cx) / cam.focal_px, (v - cam.cy) / cam.focal_px
    dirs = np.stack(np.broadcast_arrays(ax[None, :], ay[:, None], np.ones((ay.size, 1))),
                    axis=-1)
    for a in (ax, ay, dirs):
        a.flags.writeable = False
    return ax, ay, dirs


def old_render_depth(person_x_m: float, person_y_m: float, person_theta_rad: float,
                 cam: CameraModel = CameraModel(), body: OldBody = OldBody(),
                 handle_xy_m=(-0.25, 0.0), handle_z_m: float = 0.85, hand_side: float = 1.0,
                 sway_m: float = 0.0,
                 noise: OldSensorNoise | None = OldSensorNoise(), rng=None, step: int = 1):
    """Render a uint16 depth image (mm) of a person at a pose in the robot frame.

    person_*: torso centre and heading in the robot frame (x forward, so a
    follower has x < 0). hand_side +1: the right hand holds the handle.
    step > 1 renders every step-th pixel (for fast tests and training).
    """
    rng = rng if rng is not None else np.random.default_rng()
    ax, ay, ray_dirs = _old_rays(cam, step)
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

    depth = _old_torso(depth, ax, ay, c_cam, lat_cam, fwd_cam, cam, body)
    spheres = _old_spheres(centre, lat, body, hand_side, handle_xy_m, handle_z_m)
    _old_draw_spheres(depth, spheres, ax, ay, ray_dirs, cam)
    return _old_sense(depth, cam, noise, rng, max(1, noise.shadow_px // step) if noise else 0)


def _old_torso(depth, ax, ay, c_cam, lat_cam, fwd_cam, cam, body):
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
    return depth


def _old_spheres(centre, lat, body, hand_side, handle_xy_m, handle_z_m):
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
    return spheres


def _old_draw_spheres(depth, spheres, ax, ay, ray_dirs, cam):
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


def _old_sense(depth_m, cam: CameraModel, noise, rng, shadow_px):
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

class OldSimulatedOmega7:
    """A handle of mass mass_kg in a box workspace, pushed by hand_force_n.

    Integrates its own dynamics whenever the haptic loop reads or writes it,
    so the node's loop timing is the simulation's timing, as with a real device.
    """

    def __init__(self, mass_kg: float = 0.3, damping_nspm: float = 3.0,
                 workspace_m: float = 0.08, max_force_n: float = MAX_FORCE_N,
                 clock=None):
        import time

        self.mass_kg = mass_kg
        self.damping_nspm = damping_nspm
        self.workspace_m = workspace_m
        self.max_force_n = max_force_n
        self._clock = clock or time.monotonic
        self._lock = threading.Lock()
        self._p = np.zeros(3)
        self._v = np.zeros(3)
        self._device_force = np.zeros(3)
        self.hand_force_n = np.zeros(3)
        self.gripped = True
        self._t = None
        self.is_open = False

    def open(self):
        self.is_open = True
        self._t = self._clock()

    def _advance(self):
        now = self._clock()
        dt = min(now - self._t, 0.01) if self._t is not None else 0.0
        self._t = now
        steps = max(1, int(np.ceil(dt / 0.0005)))
        h = dt / steps
        for _ in range(steps):
            f = self._device_force + self.hand_force_n - self.damping_nspm * self._v
            self._v += h * f / self.mass_kg
            self._p += h * self._v
            over = np.abs(self._p) > self.workspace_m
            self._p = np.clip(self._p, -self.workspace_m, self.workspace_m)
            self._v[over] = 0.0

    def set_hand(self, force_n, gripped: bool = True):
        """Set what the simulated hand does: its force on the handle (N), whether it holds it."""
        with self._lock:
            self.hand_force_n = np.asarray(force_n, dtype=float).reshape(3) if gripped \
                else np.zeros(3)
            self.gripped = gripped

    def position_m(self):
        with self._lock:
            self._advance()
            return self._p.copy()

    def velocity_mps(self):
        with self._lock:
            return self._v.copy()

    def set_force(self, force_n):
        f = np.asarray(force_n, dtype=float)
        norm = float(np.linalg.norm(f))
        if norm > self.max_force_n:
            f = f * (self.max_force_n / norm)
        with self._lock:
            self._advance()
            self._device_force = f

    def button(self):
        return self.gripped

    def close(self):
        with self._lock:
            self._device_force = np.zeros(3)
        self.is_open = False


def old_handle_advance(device, clock, spring, duration_s, hand_force_n, haptic_dt_s=0.002):
    """Run the pre-#13 world.HandleSim.advance: the spring loop in Python at haptic_dt_s."""
    device.set_hand([hand_force_n[0], hand_force_n[1], 0.0])
    end = clock.t + duration_s - 1e-12
    while clock.t < end:
        clock.t += haptic_dt_s
        p = device.position_m()
        device.set_force(spring.rendered_force(p, device.velocity_mps())[0])
