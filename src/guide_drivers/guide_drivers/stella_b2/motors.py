"""The Stella B2's two motors as a model: first-order lag toward the target, encoder counts.

Shared by the simulated controller on a pty (sim_b2_controller) and the offline
robot in guide_sim, so a live session and an offline one move the same way.
"""

import math

from guide_common import paper
from guide_drivers.stella_b2.protocol import StopMode


class MotorPair:
    """The B2's two motors: first-order lag toward the target speed, encoder counting.

    Speeds are in CV units (motor-shaft rad/s), right wheel first, as on the wire.
    The offline simulator in guide_sim drives the same model without a pty.
    """

    def __init__(self, motor_tau_s: float = 0.08, decel_tau_s: float = 0.25,
                 counts_per_motor_rev: int = paper.ENCODER_COUNTS_PER_MOTOR_REV):
        self.motor_tau_s = motor_tau_s
        self.decel_tau_s = decel_tau_s
        self.counts_per_rad = counts_per_motor_rev / (2.0 * math.pi)
        self.target_cv = [0.0, 0.0]
        self.speed_cv = [0.0, 0.0]
        self.counts = [0.0, 0.0]
        self.tau_s = motor_tau_s

    def drive(self, right_cv: float, left_cv: float):
        self.target_cv = [float(right_cv), float(left_cv)]
        self.tau_s = self.motor_tau_s

    def stop(self, mode: StopMode):
        self.target_cv = [0.0, 0.0]
        if mode == StopMode.HOLD:
            self.speed_cv = [0.0, 0.0]
        self.tau_s = self.decel_tau_s if mode == StopMode.FREE else self.motor_tau_s

    def reset(self):
        self.target_cv = [0.0, 0.0]
        self.speed_cv = [0.0, 0.0]
        self.counts = [0.0, 0.0]

    def integrate(self, dt_s: float):
        """Advance dt_s; return each motor's rotation over it (right, left), rad."""
        alpha = 1.0 - math.exp(-dt_s / self.tau_s) if dt_s > 0 else 0.0
        turned = [0.0, 0.0]
        for i in range(2):
            before = self.speed_cv[i]
            self.speed_cv[i] += (self.target_cv[i] - before) * alpha
            turned[i] = 0.5 * (before + self.speed_cv[i]) * dt_s
            self.counts[i] += turned[i] * self.counts_per_rad
        return turned
