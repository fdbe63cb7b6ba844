"""Encoder odometry of the Stella B2 (frames follow REP 103: x forward, y left, theta CCW)."""

import math

from guide_common.diff_drive import DiffDriveGeometry, wheel_motion
from guide_common.geometry import Pose2D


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
