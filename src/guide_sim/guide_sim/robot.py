"""The Stella B2 as the offline simulator drives it: the wheel driver's gate and the motors.

The same CommandGate clamps and stops, the same CV rounding quantises, and the
same MotorPair lags and counts as in the live path (driver + simulated
controller on a pty), so an offline session matches a live one step by step.
"""

from guide_common.command import CommandLimits
from guide_common.diff_drive import DiffDriveGeometry, wheel_motion
from guide_common.geometry import Pose2D
from guide_drivers.stella_b2.kinematics import EncoderOdometry
from guide_drivers.stella_b2.motors import MotorPair
from guide_drivers.stella_b2.protocol import StopMode
from guide_drivers.stella_b2.safety import CommandGate
from guide_drivers.stella_b2.units import cv_limit, wheel_to_cv


class SimRobot:
    def __init__(self, geometry: DiffDriveGeometry = DiffDriveGeometry(),
                 limits: CommandLimits = CommandLimits()):
        self.geometry = geometry
        self.gate = CommandGate(limits)
        self._limit_cv = cv_limit(limits.max_wheel_radps, geometry.gear_ratio)
        self.motors = MotorPair(counts_per_motor_rev=geometry.encoder_counts_per_motor_rev)
        self.odometry = EncoderOdometry(geometry)
        self.odometry.update(0, 0, 0.0)
        self.pose = Pose2D()
        """True pose in the world (mocap) frame."""
        self.time_s = 0.0

    def command(self, left_radps: float, right_radps: float, stop_degree: float = 0.0):
        decision = self.gate.on_command(left_radps, right_radps, stop_degree, self.time_s)
        if decision.move:
            g = self.geometry.gear_ratio
            self.motors.drive(wheel_to_cv(decision.right_radps, g, 1, self._limit_cv),
                              wheel_to_cv(decision.left_radps, g, 1, self._limit_cv))
        else:
            self.motors.stop(StopMode.DECELERATE)
        return decision

    def integrate(self, dt_s: float):
        """Advance dt_s: motors, true pose, encoder odometry."""
        if not self.gate.tick(self.time_s).move:
            self.motors.stop(StopMode.DECELERATE)
        right, left = self.motors.integrate(dt_s)
        g = self.geometry.gear_ratio
        self.pose = self.pose.compose(*wheel_motion(left / g, right / g, self.geometry))
        self.time_s += dt_s
        counts = self.motors.counts
        self.odometry.update(int(counts[1]), int(counts[0]), dt_s)
