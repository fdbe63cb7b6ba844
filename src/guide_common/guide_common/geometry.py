"""Planar (SE(2)) poses and their transforms, batched over any leading axes.

A pose or motion is (x, y, theta) in metres and radians; frames follow REP 103
(x forward, y left, theta counter-clockwise). The array functions take (..., 3)
and broadcast, so one call transforms 512 episodes' goal points at once; the
Pose2D class is the scalar form the drivers and the participant model use.
Angles are wrapped to [-pi, pi).
"""

from dataclasses import dataclass
import math

import numpy as np

TWO_PI = 2.0 * math.pi


def wrap_angle(angle_rad):
    """Wrap an angle (a float or an array) to [-pi, pi)."""
    if isinstance(angle_rad, float | int):
        return (angle_rad + math.pi) % TWO_PI - math.pi
    return (np.asarray(angle_rad) + math.pi) % TWO_PI - math.pi


def compose_poses(poses, motions):
    """Apply motions (..., 3) given in each pose's frame to poses (..., 3); return new poses."""
    poses, motions = np.asarray(poses), np.asarray(motions)
    dtype = np.result_type(poses.dtype, motions.dtype, np.float32)
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    out = np.empty(np.broadcast_shapes(poses.shape, motions.shape), dtype=dtype)
    out[..., 0] = poses[..., 0] + c * motions[..., 0] - s * motions[..., 1]
    out[..., 1] = poses[..., 1] + s * motions[..., 0] + c * motions[..., 1]
    out[..., 2] = wrap_angle(poses[..., 2] + motions[..., 2])
    return out


def relative_poses(poses, others):
    """Return the motion (..., 3) taking each pose to the other, in the pose's frame.

    The inverse of compose_poses: compose_poses(p, relative_poses(p, q)) == q.
    """
    poses, others = np.asarray(poses), np.asarray(others)
    c, s = np.cos(poses[..., 2]), np.sin(poses[..., 2])
    ex, ey = others[..., 0] - poses[..., 0], others[..., 1] - poses[..., 1]
    dtype = np.result_type(poses.dtype, others.dtype, np.float32)
    out = np.empty(np.broadcast_shapes(poses.shape, others.shape), dtype=dtype)
    out[..., 0] = c * ex + s * ey
    out[..., 1] = -s * ex + c * ey
    out[..., 2] = wrap_angle(others[..., 2] - poses[..., 2])
    return out


def invert_poses(poses):
    """Return the inverse of each pose (..., 3), so that composing the two gives zero."""
    poses = np.asarray(poses)
    return relative_poses(poses, np.zeros_like(poses))


def points_in_frame(frames, points_xy):
    """Express world points (..., N, 2) in the frames (..., 3) of their poses.

    The policy's "goal points in the predicted human frame": frames (B, 3),
    points (B, N, 2) -> (B, N, 2).
    """
    frames, points_xy = np.asarray(frames), np.asarray(points_xy)
    c = np.cos(frames[..., 2])[..., None]
    s = np.sin(frames[..., 2])[..., None]
    ex = points_xy[..., 0] - frames[..., None, 0]
    ey = points_xy[..., 1] - frames[..., None, 1]
    return np.stack([c * ex + s * ey, -s * ex + c * ey], axis=-1)


def yaw_of_quaternion(q) -> float:
    """Heading (rad) of a quaternion with x, y, z, w fields (a planar rotation about z)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def quaternion_of_yaw(theta_rad: float):
    """(x, y, z, w) of a rotation about z by theta_rad."""
    half = 0.5 * theta_rad
    return 0.0, 0.0, math.sin(half), math.cos(half)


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

    def as_array(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.theta_rad])
