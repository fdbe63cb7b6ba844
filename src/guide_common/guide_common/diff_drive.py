"""Differential-drive geometry of the Stella B2, in SI units (m, rad, s).

Wheel speeds to body twist and back, and wheel rotations to a planar motion:
what the driver's odometry, the simulated robot, the HPPN's delayed follower
and the policy's wheel range all compute the same way.
"""

from dataclasses import dataclass
import math

import numpy as np

from guide_common import paper
from guide_common.geometry import compose_poses


@dataclass(frozen=True)
class DiffDriveGeometry:
    wheel_radius_m: float = paper.WHEEL_RADIUS_M
    wheelbase_m: float = paper.WHEELBASE_M
    gear_ratio: float = paper.GEAR_RATIO
    encoder_counts_per_motor_rev: int = paper.ENCODER_COUNTS_PER_MOTOR_REV

    @property
    def counts_per_wheel_rad(self) -> float:
        return self.encoder_counts_per_motor_rev * self.gear_ratio / (2.0 * math.pi)


def body_twist(left_radps: float, right_radps: float, geom: DiffDriveGeometry):
    """Wheel speeds (rad/s at the wheel) to forward speed (m/s) and yaw rate (rad/s)."""
    v_mps = geom.wheel_radius_m * (left_radps + right_radps) / 2.0
    w_radps = geom.wheel_radius_m * (right_radps - left_radps) / geom.wheelbase_m
    return v_mps, w_radps


def wheel_speeds(v_mps: float, w_radps: float, geom: DiffDriveGeometry):
    """Forward speed and yaw rate to (left, right) wheel speeds in rad/s."""
    left = (v_mps - w_radps * geom.wheelbase_m / 2.0) / geom.wheel_radius_m
    right = (v_mps + w_radps * geom.wheelbase_m / 2.0) / geom.wheel_radius_m
    return left, right


def arc_motion(ds_m: float, dtheta_rad: float):
    """Displacement (dx, dy) in the start frame for a constant-curvature arc."""
    if abs(dtheta_rad) < 1e-9:
        return ds_m, 0.0
    radius = ds_m / dtheta_rad
    return radius * math.sin(dtheta_rad), radius * (1.0 - math.cos(dtheta_rad))


def wheel_motion(d_left_rad: float, d_right_rad: float, geom: DiffDriveGeometry):
    """Wheel rotations over a short interval to (dx, dy, dtheta) in the start frame."""
    ds = geom.wheel_radius_m * (d_left_rad + d_right_rad) / 2.0
    dtheta = geom.wheel_radius_m * (d_right_rad - d_left_rad) / geom.wheelbase_m
    dx, dy = arc_motion(ds, dtheta)
    return dx, dy, dtheta


def dead_reckon(start_pose, wheel_radps, dt_s: float, geom: DiffDriveGeometry = None):
    """World poses (B, T + 1, 3) of a robot driving commanded wheel speeds (B, T, 2) rad/s.

    Each step is the exact constant-curvature arc of its wheel speeds held for dt_s:
    what the robot would do if it tracked its commands perfectly.
    """
    geom = geom or DiffDriveGeometry()
    w = np.asarray(wheel_radps, dtype=np.float64)
    ds = geom.wheel_radius_m * (w[..., 0] + w[..., 1]) / 2.0 * dt_s
    dth = geom.wheel_radius_m * (w[..., 1] - w[..., 0]) / geom.wheelbase_m * dt_s
    small = np.abs(dth) < 1e-9
    safe = np.where(small, 1.0, dth)
    motion = np.stack([np.where(small, ds, ds / safe * np.sin(safe)),
                       np.where(small, 0.0, ds / safe * (1.0 - np.cos(safe))), dth], axis=-1)
    poses = np.empty(w.shape[:-1][:-1] + (w.shape[-2] + 1, 3))
    poses[..., 0, :] = start_pose
    for k in range(w.shape[-2]):
        poses[..., k + 1, :] = compose_poses(poses[..., k, :], motion[..., k, :])
    return poses
