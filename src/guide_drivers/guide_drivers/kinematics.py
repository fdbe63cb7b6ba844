"""Differential-drive kinematics of the Stella B2, in SI units (m, rad, s).

Frames follow REP 103: x forward, y left, theta counter-clockwise.
"""

from dataclasses import dataclass
import math

import guide_paper as paper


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


@dataclass
class Pose2D:
    x_m: float = 0.0
    y_m: float = 0.0
    theta_rad: float = 0.0

    def compose(self, dx: float, dy: float, dtheta: float) -> 'Pose2D':
        """Apply a motion given in this pose's frame; return the new pose."""
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        return Pose2D(self.x_m + c * dx - s * dy, self.y_m + s * dx + c * dy,
                      wrap_angle(self.theta_rad + dtheta))

    def relative(self, other: 'Pose2D'):
        """Motion (dx, dy, dtheta) that takes this pose to other, in this pose's frame."""
        c, s = math.cos(self.theta_rad), math.sin(self.theta_rad)
        ex, ey = other.x_m - self.x_m, other.y_m - self.y_m
        return c * ex + s * ey, -s * ex + c * ey, wrap_angle(other.theta_rad - self.theta_rad)


def compose_poses(poses, motions):
    """Apply motions (..., 3) given in each pose's frame to poses (..., 3); numpy, batched."""
    import numpy as np

    poses, motions = np.asarray(poses, dtype=float), np.asarray(motions, dtype=float)
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    out = np.empty(np.broadcast_shapes(poses.shape, motions.shape))
    out[..., 0] = poses[..., 0] + c * motions[..., 0] - s * motions[..., 1]
    out[..., 1] = poses[..., 1] + s * motions[..., 0] + c * motions[..., 1]
    out[..., 2] = (poses[..., 2] + motions[..., 2] + math.pi) % (2.0 * math.pi) - math.pi
    return out


def yaw_of_quaternion(q) -> float:
    """Heading (rad) of a quaternion with x, y, z, w fields (a planar rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def wrap_angle(angle_rad: float) -> float:
    """Wrap to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def encoder_delta(previous: int, current: int, modulus: int = 10 ** 9) -> int:
    """Count difference, unwrapping the controller's modulo-1e9 counters."""
    delta = current - previous
    if delta > modulus // 2:
        delta -= modulus
    elif delta < -modulus // 2:
        delta += modulus
    return delta


class EncoderOdometry:
    """Dead reckoning from the B2's cumulative encoder counts."""

    def __init__(self, geom: DiffDriveGeometry, left_sign: int = 1, right_sign: int = 1):
        self.geom = geom
        self.left_sign = left_sign
        self.right_sign = right_sign
        self.pose = Pose2D()
        self._last = None
        self.v_mps = 0.0
        self.w_radps = 0.0

    def reset_counts(self):
        """Forget the last counts (after a reconnect the counters may have restarted)."""
        self._last = None

    def update(self, left_counts: int, right_counts: int, dt_s: float):
        """Integrate new counts; return the motion (dx, dy, dtheta) since the last update."""
        if self._last is None:
            self._last = (left_counts, right_counts)
            return 0.0, 0.0, 0.0
        d_left = self.left_sign * encoder_delta(self._last[0], left_counts)
        d_right = self.right_sign * encoder_delta(self._last[1], right_counts)
        self._last = (left_counts, right_counts)
        per_rad = self.geom.counts_per_wheel_rad
        dx, dy, dtheta = wheel_motion(d_left / per_rad, d_right / per_rad, self.geom)
        self.pose = self.pose.compose(dx, dy, dtheta)
        if dt_s > 0:
            self.v_mps = math.hypot(dx, dy) / dt_s * (1.0 if dx >= 0 else -1.0)
            self.w_radps = dtheta / dt_s
        return dx, dy, dtheta
