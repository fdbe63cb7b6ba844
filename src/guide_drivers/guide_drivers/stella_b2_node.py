"""stella_b2_driver: the Stella B2 wheel driver node.

Subscribes wheel_cmd (guide_msgs/WheelCommand, refused when its stamp is stale)
and handle/grip (std_msgs/Bool heartbeat, with grip_check); sends every command
to the base at once and keeps a control exchange going at control_rate_hz;
publishes odom (nav_msgs/Odometry), robot_motion (guide_msgs/RobotMotion, once
per 250 ms step) and /diagnostics (every 1 s, and on every fault with the
fault's level). backend 'serial' opens `port` with pyserial; backend 'sim'
starts a simulated controller on a pseudo-terminal first and opens that, so the
same node runs on the robot, in tests and in the demo. A supervisor process
holds the port and stops the base if this process freezes or dies.
"""

import dataclasses
import math
import sys
import time
import types

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Bool

from guide_common import command, paper, params, ros_util
from guide_common.diff_drive import DiffDriveGeometry
from guide_common.geometry import Pose2D
from guide_drivers.stella_b2.causes import Level
from guide_drivers.stella_b2.driver import DriverConfig, StellaB2Driver
from guide_drivers.stella_b2.health import HealthConfig
from guide_drivers.stella_b2.protocol import STATE_TEXT, StopMode
from guide_drivers.stella_b2.sim_controller import SimB2Controller
from guide_msgs.msg import RobotMotion, WheelCommand

DIAGNOSTIC_LEVEL = {Level.OK: ros_util.OK, Level.WARN: ros_util.WARN,
                    Level.ERROR: ros_util.ERROR}


P = params.Param
PARAMETERS = (
    P('backend', 'serial', "'serial': a real port; 'sim': a simulated controller on a "
      'pseudo-terminal', params.OneOf('serial', 'sim')),
    P('port', '/dev/ttyUSB0', 'serial device of the B2 controller (the driver retries until '
      'it appears)', params.Text(empty=False)),
    P('baud', 115200, 'serial baud rate (B2: 115200 8N1)', params.Integer(1200, 4000000)),
    P('wheel_radius_m', paper.WHEEL_RADIUS_M, 'wheel radius, m', params.positive(1.0, 'm')),
    P('wheelbase_m', paper.WHEELBASE_M, 'distance between wheels, m', params.positive(5.0, 'm')),
    P('gear_ratio', paper.GEAR_RATIO, 'motor revolutions per wheel revolution',
      params.positive(1000.0)),
    P('encoder_counts_per_motor_rev', paper.ENCODER_COUNTS_PER_MOTOR_REV,
      'encoder counts per motor revolution', params.Integer(1, 1_000_000)),
    P('left_sign', 1, '+1 if positive CV on the left motor is forward', params.OneOf(1, -1)),
    P('right_sign', 1, '+1 if positive CV on the right motor is forward', params.OneOf(1, -1)),
    P('command_timeout_s', command.COMMAND_TIMEOUT_S, 'watchdog: stop when no command arrived '
      'for this long, s', params.positive(2.0, 's')),
    P('stamp_tolerance_s', command.STAMP_TOLERANCE_S, 'clock offset allowed on command '
      'stamps, s', params.Number(0.0, 1.0, unit='s')),
    P('reply_timeout_s', 0.1, 'how long to wait for a reply, s', params.positive(1.0, 's')),
    P('max_failures', 3, 'failed exchanges in a row before the port is reopened',
      params.Integer(1, 100)),
    P('reconnect_min_s', 0.5, 'first reconnect back-off, s', params.positive(60.0, 's')),
    P('reconnect_max_s', 5.0, 'longest reconnect back-off, s', params.positive(600.0, 's')),
    P('recover_exchanges', 10, 'good exchanges in a row before a link-fault block lifts',
      params.Integer(1, 10000)),
    P('escalate_faults', 3, 'link fault episodes that escalate within escalate_window_s',
      params.Integer(1, 1000)),
    P('escalate_window_s', 10.0, 'window of the escalation count, s',
      params.positive(3600.0, 's')),
    P('quiet_period_s', 5.0, 'an escalated link is trusted again after this long without a '
      'fault, s', params.positive(3600.0, 's')),
    P('stop_mode', 3, 'CSTOP mode: 1 free, 2 hold, 3 decelerate then hold',
      params.OneOf(*(int(m) for m in StopMode))),
    P('stop_confirm_s', 0.5, 'after a stop, how long the base may still run before the stop '
      'is resent, s', params.positive(10.0, 's')),
    P('stop_speed_tolerance_radps', 0.2, 'wheel speed below which the base counts as '
      'stopped, rad/s', params.positive(5.0, 'rad/s')),
    P('supervisor_timeout_s', 0.3, 'the supervisor stops the base after this long without a '
      'heartbeat, s', params.positive(5.0, 's')),
    P('control_rate_hz', 20.0, 'control exchanges per second', params.positive(200.0, 'Hz')),
    P('step_s', paper.STEP_S, 'robot_motion period, s', params.positive(10.0, 's')),
    P('odom_frame', 'odom', 'frame of the odometry pose', params.FrameId()),
    P('base_frame', 'base_link', 'frame of the robot', params.FrameId()),
    P('grip_check', True, 'refuse to move unless handle/grip heartbeats say the user holds '
      'the handle', params.Flag()),
    P('grip_timeout_s', 0.5, 'grip heartbeat silence after which the grip counts as lost, s',
      params.positive(5.0, 's')),
)
"""Every parameter with its default and the values allowed (guide_common.params); the
driver core's DriverConfig.problems() then checks them against each other."""


def driver_config(p) -> DriverConfig:
    """Return the driver core's configuration from the checked parameters."""
    return DriverConfig(
        port=p.port, baud=p.baud,
        geometry=DiffDriveGeometry(p.wheel_radius_m, p.wheelbase_m, p.gear_ratio,
                                   p.encoder_counts_per_motor_rev),
        limits=dataclasses.replace(command.LIMITS, command_timeout_s=p.command_timeout_s,
                                   stamp_tolerance_s=p.stamp_tolerance_s),
        left_sign=p.left_sign, right_sign=p.right_sign, reply_timeout_s=p.reply_timeout_s,
        max_failures=p.max_failures, reconnect_min_s=p.reconnect_min_s,
        reconnect_max_s=p.reconnect_max_s, stop_mode=StopMode(p.stop_mode),
        health=HealthConfig(recover_exchanges=p.recover_exchanges,
                            escalate_faults=p.escalate_faults,
                            escalate_window_s=p.escalate_window_s,
                            quiet_period_s=p.quiet_period_s),
        stop_confirm_s=p.stop_confirm_s,
        stop_speed_tolerance_radps=p.stop_speed_tolerance_radps,
        supervisor_timeout_s=p.supervisor_timeout_s, control_period_s=1.0 / p.control_rate_hz,
        grip_check=p.grip_check, grip_timeout_s=p.grip_timeout_s)


def _driver_problems(p):
    """Return what the driver core refuses of the parameters together (DriverConfig.problems)."""
    return driver_config(types.SimpleNamespace(**p)).problems()


CROSS_CHECKS = (_driver_problems,)


class StellaB2Node(Node):
    def __init__(self):
        super().__init__('stella_b2_driver')
        # Every parameter is checked, alone and against the others, before a port or pty opens.
        p = ros_util.declare_parameters(self, PARAMETERS, CROSS_CHECKS)
        self.config = driver_config(p)
        self.step_s, self.odom_frame, self.base_frame = p.step_s, p.odom_frame, p.base_frame
        self.driver = StellaB2Driver(self.config, self._log)
        self._start(p.backend, p.control_rate_hz)

    def _start(self, backend, rate_hz):
        """Start the simulated controller if asked, the topics, the link and the timers."""
        # SIGINT/SIGTERM: spin_node leaves spin on the first and ignores (logs) the later
        # ones, so shutdown() below always sends the stop.
        self.sim = None
        if backend == 'sim':
            self.sim = SimB2Controller().start()
            self.config.port = self.sim.port
            self.get_logger().info(f'simulated B2 controller on {self.sim.port}')

        self.odom_pub = self.create_publisher(Odometry, 'odom', ros_util.COMMAND_QOS)
        self.motion_pub = self.create_publisher(RobotMotion, 'robot_motion',
                                                ros_util.COMMAND_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(WheelCommand, 'wheel_cmd', self._on_command,
                                 ros_util.COMMAND_QOS)
        if self.config.grip_check:
            # Volatile on purpose: a dead handle node's last "gripped" must not stand.
            self.create_subscription(Bool, 'handle/grip', self._on_grip, ros_util.COMMAND_QOS)
        self._step_start = Pose2D()
        self._step_time = time.monotonic()
        self.driver.connect(time.monotonic())
        self.create_timer(1.0 / rate_hz, self._tick)
        self.create_timer(self.step_s, self._publish_step)
        self.create_timer(1.0, self._publish_diagnostics)

    def _log(self, level, text, cause):
        # rclpy fixes one severity per call site, hence three calls.
        if level == Level.ERROR:
            self.get_logger().error(text)
        elif level == Level.WARN:
            self.get_logger().warning(text)
        else:
            self.get_logger().info(text)
        if level >= Level.WARN and hasattr(self, 'diag_pub'):
            self._publish_diagnostics(level, text, cause)

    def _on_command(self, msg: WheelCommand):
        stamp = msg.header.stamp
        age_s = command.stamp_age_s(self.get_clock().now().nanoseconds, stamp.sec,
                                    stamp.nanosec)
        self.driver.command(msg.left_wheel_radps, msg.right_wheel_radps, msg.stop_degree,
                            time.monotonic(), age_s)

    def _on_grip(self, msg: Bool):
        self.driver.grip(bool(msg.data), time.monotonic())

    def _tick(self):
        self.driver.tick(time.monotonic())
        self._publish_odom()

    def _publish_odom(self):
        odo = self.driver.odometry
        msg = Odometry()
        # Stamped when the encoders behind it were read, not when published: on a loaded host
        # the two can be many ms apart, and a consumer's rates would inherit that jitter.
        stamp = self.get_clock().now()
        read_s = self.driver.odometry_time_s
        if read_s is not None:
            stamp -= Duration(nanoseconds=int(max(0.0, time.monotonic() - read_s) * 1e9))
        msg.header.stamp = stamp.to_msg()
        msg.header.frame_id = self.odom_frame
        msg.child_frame_id = self.base_frame
        msg.pose.pose.position.x = odo.pose.x_m
        msg.pose.pose.position.y = odo.pose.y_m
        msg.pose.pose.orientation.z = math.sin(odo.pose.theta_rad / 2.0)
        msg.pose.pose.orientation.w = math.cos(odo.pose.theta_rad / 2.0)
        msg.twist.twist.linear.x = odo.v_mps
        msg.twist.twist.angular.z = odo.w_radps
        self.odom_pub.publish(msg)

    def _publish_step(self):
        # The pose is as of the last encoder read, so the step spans encoder-read times.
        now = self.driver.odometry_time_s or time.monotonic()
        pose = self.driver.odometry.pose
        dx, dy, dtheta = self._step_start.relative(pose)
        msg = RobotMotion(dx_m=dx, dy_m=dy, dtheta_rad=dtheta,
                          dt_s=max(now - self._step_time, 0.0))
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.base_frame
        self.motion_pub.publish(msg)
        self._step_start, self._step_time = pose, now

    def _publish_diagnostics(self, level=None, message=None, cause=None):
        """Publish the base's state; or, from _log, one event with its own level and text."""
        s = self.driver.status
        gate = self.driver.gate
        if level is None:
            cause, message = self.driver.condition()
            level = cause.level
        values = {
            'hardware_id': self.config.port, 'cause': cause.key, 'connected': s.connected,
            'base_state': '' if s.base_state is None else int(s.base_state),
            'base_state_text': '' if s.base_state is None else STATE_TEXT[s.base_state],
            'moving': gate.target.move, 'last_command_age_s': gate.command_age_s(time.monotonic()),
            'refusals': s.refusals, 'clamps': s.clamps, 'failed_exchanges': s.total_failures,
            'reconnect_attempts': s.reconnect_attempts, 'stop_resends': s.stop_resends,
            'stop_confirmed': s.stop_confirmed,
            'stalls': s.stalls, 'last_event': s.last_reason}
        self.diag_pub.publish(ros_util.diagnostic(self, 'base', DIAGNOSTIC_LEVEL[level],
                                                  message, values))

    def shutdown(self):
        """Stop the base and close everything; safe to call twice (spin_node ignores signals)."""
        try:
            self.driver.shutdown()
        finally:
            if self.sim is not None:
                self.sim.close()
                self.sim = None


def main(args=None):
    sys.exit(ros_util.spin_node(StellaB2Node, args))
