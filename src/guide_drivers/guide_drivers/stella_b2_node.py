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

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.time import Time
from std_msgs.msg import Bool

from guide_common import command, paper, ros_util
from guide_common.diff_drive import DiffDriveGeometry
from guide_common.geometry import Pose2D
from guide_drivers.stella_b2.causes import Level
from guide_drivers.stella_b2.driver import ConfigError, DriverConfig, StellaB2Driver
from guide_drivers.stella_b2.health import HealthConfig
from guide_drivers.stella_b2.protocol import STATE_TEXT, StopMode
from guide_drivers.stella_b2.sim_controller import SimB2Controller
from guide_msgs.msg import RobotMotion, WheelCommand

DIAGNOSTIC_LEVEL = {Level.OK: ros_util.OK, Level.WARN: ros_util.WARN,
                    Level.ERROR: ros_util.ERROR}


class StellaB2Node(Node):
    def __init__(self):
        super().__init__('stella_b2_driver')
        d = ros_util.declare
        backend = d(self, 'backend', 'serial', "'serial': a real port; 'sim': a simulated "
                    'controller on a pseudo-terminal')
        port = d(self, 'port', '/dev/ttyUSB0', 'serial device of the B2 controller')
        baud = d(self, 'baud', 115200, 'serial baud rate (B2: 115200 8N1)')
        geometry = self._declare_geometry()
        limits = dataclasses.replace(
            command.LIMITS,
            command_timeout_s=d(self, 'command_timeout_s', command.COMMAND_TIMEOUT_S,
                                'watchdog: stop when no command arrived for this long, s'),
            stamp_tolerance_s=d(self, 'stamp_tolerance_s', command.STAMP_TOLERANCE_S,
                                'clock offset allowed on command stamps, s'))
        rate_hz = d(self, 'control_rate_hz', 20.0, 'control exchanges per second')
        self.config = self._declare_config(port, baud, geometry, limits, rate_hz)
        self.step_s = d(self, 'step_s', paper.STEP_S, 'robot_motion period, s')
        self.odom_frame = d(self, 'odom_frame', 'odom', 'frame of the odometry pose')
        self.base_frame = d(self, 'base_frame', 'base_link', 'frame of the robot')
        self._check_parameters(backend)
        # Validates every parameter before any port or pty is opened.
        self.driver = StellaB2Driver(self.config, self._log)
        self._start(backend, rate_hz)

    def _declare_geometry(self):
        d = ros_util.declare
        return DiffDriveGeometry(
            wheel_radius_m=d(self, 'wheel_radius_m', paper.WHEEL_RADIUS_M, 'wheel radius, m'),
            wheelbase_m=d(self, 'wheelbase_m', paper.WHEELBASE_M, 'distance between wheels, m'),
            gear_ratio=d(self, 'gear_ratio', paper.GEAR_RATIO,
                         'motor revolutions per wheel revolution'),
            encoder_counts_per_motor_rev=d(self, 'encoder_counts_per_motor_rev',
                                           paper.ENCODER_COUNTS_PER_MOTOR_REV,
                                           'encoder counts per motor revolution'))

    def _declare_config(self, port, baud, geometry, limits, rate_hz):
        """Declare the link, recovery, stop and grip parameters; return the driver's config."""
        d = ros_util.declare
        return DriverConfig(
            port=port, baud=baud, geometry=geometry, limits=limits,
            left_sign=d(self, 'left_sign', 1, '+1 if positive CV on the left motor is forward'),
            right_sign=d(self, 'right_sign', 1, '+1 if positive CV on the right motor is '
                         'forward'),
            reply_timeout_s=d(self, 'reply_timeout_s', 0.1, 'how long to wait for a reply, s'),
            max_failures=d(self, 'max_failures', 3, 'failed exchanges in a row before the '
                           'port is reopened'),
            reconnect_min_s=d(self, 'reconnect_min_s', 0.5, 'first reconnect back-off, s'),
            reconnect_max_s=d(self, 'reconnect_max_s', 5.0, 'longest reconnect back-off, s'),
            stop_mode=d(self, 'stop_mode', 3, 'CSTOP mode: 1 free, 2 hold, '
                        '3 decelerate then hold'),
            health=HealthConfig(
                recover_exchanges=d(self, 'recover_exchanges', 10, 'good exchanges in a row '
                                    'before a link-fault block lifts'),
                escalate_faults=d(self, 'escalate_faults', 3, 'link fault episodes that '
                                  'escalate within escalate_window_s'),
                escalate_window_s=d(self, 'escalate_window_s', 10.0, 'window of the '
                                    'escalation count, s'),
                quiet_period_s=d(self, 'quiet_period_s', 5.0, 'an escalated link is trusted '
                                 'again after this long without a fault, s')),
            stop_confirm_s=d(self, 'stop_confirm_s', 0.5, 'after a stop, how long the base may '
                             'still run before the stop is resent, s'),
            stop_speed_tolerance_radps=d(self, 'stop_speed_tolerance_radps', 0.2, 'wheel '
                                         'speed below which the base counts as stopped, rad/s'),
            supervisor_timeout_s=d(self, 'supervisor_timeout_s', 0.3, 'the supervisor stops '
                                   'the base after this long without a heartbeat, s'),
            control_period_s=1.0 / rate_hz if rate_hz > 0 else math.nan,
            grip_check=d(self, 'grip_check', True, 'refuse to move unless handle/grip '
                         'heartbeats say the user holds the handle'),
            grip_timeout_s=d(self, 'grip_timeout_s', 0.5, 'grip heartbeat silence after which '
                             'the grip counts as lost, s'))

    def _check_parameters(self, backend):
        """Refuse the node's own parameters the driver does not check."""
        if self.config.stop_mode not in tuple(StopMode):
            raise ConfigError(f'invalid stella_b2_driver parameters: stop_mode must be 1, 2 '
                              f'or 3 (got {self.config.stop_mode!r})')
        self.config.stop_mode = StopMode(self.config.stop_mode)
        if not (isinstance(self.step_s, float) and 0 < self.step_s < math.inf):
            raise ConfigError(f'invalid stella_b2_driver parameters: step_s must be a '
                              f'finite number > 0 (got {self.step_s!r})')
        if backend not in ('serial', 'sim'):
            raise ValueError(f"backend must be 'serial' or 'sim', not {backend!r}")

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
        now = self.get_clock().now()
        stamp = Time.from_msg(msg.header.stamp, clock_type=now.clock_type)
        age_s = (now - stamp).nanoseconds * 1e-9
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
