"""omega7_spring: renders the paper's 2-D spring on the Omega.7 and publishes the user's push.

A haptic thread runs the spring at haptic_rate_hz (about 1 kHz); the node
publishes handle/force (geometry_msgs/WrenchStamped, the force the user
applies, N, frame `handle`) and handle/position (geometry_msgs/PointStamped, m)
at the 4 Hz sample rate, handle/force_fast at fast_rate_hz, handle/grip
(std_msgs/Bool, a heartbeat at grip_rate_hz) when grip_check is on, and
/diagnostics. If the haptic loop ends for any reason the node stays up: forces
off, an ERROR diagnostic, no more force samples, and grip false. With backend
'sim' a SimulatedOmega7 is pushed by sim/hand_force (WrenchStamped) and held
while sim/hand_grip (Bool) is true; sim/haptic_fault (std_msgs/String) raises
its text inside the haptic loop, to test that path.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.node import Node
from std_msgs.msg import Bool, String

from guide_common import paper, params, ros_util
from guide_drivers.omega7.device import MAX_FORCE_N, ForceDimensionOmega7, SimulatedOmega7
from guide_drivers.omega7.haptic_loop import HapticLoop
from guide_drivers.omega7.spring import Spring2D


class HapticFault(RuntimeError):
    """Raised inside the haptic loop on request (sim/haptic_fault)."""


P = params.Param
PARAMETERS = (
    P('backend', 'dhd', "'dhd': Force Dimension SDK; 'sim': simulated handle",
      params.OneOf('dhd', 'sim')),
    P('k_npm', paper.SPRING_K_NPM, 'planar spring stiffness, N/m (the paper: 500)',
      params.positive(5000.0, 'N/m')),
    P('k_z_npm', 2000.0, 'stiffness holding the handle to the plane, N/m',
      params.positive(10000.0, 'N/m')),
    P('damping_nspm', 5.0, 'damping of the rendered force, N*s/m',
      params.Number(0.0, 50.0, unit='N*s/m')),
    P('max_force_n', MAX_FORCE_N, "force saturation, N (at most the Omega.7's own 12 N)",
      params.positive(MAX_FORCE_N, 'N')),
    P('haptic_rate_hz', 1000.0, 'haptic loop rate, Hz (slower renders the spring unstably; '
      'faster than 4 kHz this Python loop cannot keep)', params.Number(100.0, 4000.0,
                                                                       unit='Hz')),
    P('publish_rate_hz', 1.0 / paper.STEP_S, 'handle/force rate, Hz',
      params.positive(1000.0, 'Hz')),
    P('fast_rate_hz', 50.0, 'handle/force_fast rate, Hz (0: off)',
      params.Number(0.0, 1000.0, unit='Hz')),
    P('frame_id', 'handle', 'frame of the force and position', params.FrameId()),
    P('grip_check', True, 'publish handle/grip heartbeats from the button', params.Flag()),
    P('grip_rate_hz', 20.0, 'handle/grip heartbeat rate, Hz (at least 4: two beats within the '
      "driver's 0.5 s grip timeout)", params.Number(4.0, 1000.0, unit='Hz')),
    P('device_index', -1, 'DHD device index (-1: first found)', params.Integer(-1, 64)),
)
"""Every parameter with its default and the values allowed (guide_common.params)."""


def _rates(p):
    """Refuse topics that would sample the haptic loop faster than it runs."""
    return [f'{name} ({p[name]:g} Hz) must not exceed haptic_rate_hz '
            f'({p["haptic_rate_hz"]:g} Hz)'
            for name in ('publish_rate_hz', 'fast_rate_hz', 'grip_rate_hz')
            if p[name] > p['haptic_rate_hz']]


CROSS_CHECKS = (_rates,)


class Omega7Node(Node):
    def __init__(self):
        super().__init__('omega7_spring')
        p = ros_util.declare_parameters(self, PARAMETERS, CROSS_CHECKS)
        backend, rate_hz, device_index = p.backend, p.haptic_rate_hz, p.device_index
        self.spring = Spring2D(k_npm=p.k_npm, k_z_npm=p.k_z_npm, damping_nspm=p.damping_nspm,
                               max_force_n=p.max_force_n)
        publish_hz, fast_hz, grip_hz = p.publish_rate_hz, p.fast_rate_hz, p.grip_rate_hz
        self.frame_id, self.grip_check = p.frame_id, p.grip_check
        if backend == 'sim':
            self.device = SimulatedOmega7(max_force_n=self.spring.max_force_n)
            self.create_subscription(WrenchStamped, 'sim/hand_force', self._on_hand,
                                     ros_util.COMMAND_QOS)
            self.create_subscription(Bool, 'sim/hand_grip', self._on_grip, ros_util.COMMAND_QOS)
            self.create_subscription(String, 'sim/haptic_fault', self._on_fault,
                                     ros_util.COMMAND_QOS)
            self._hand_gripped = True
        else:
            self.device = ForceDimensionOmega7(device_index, self.spring.max_force_n)
        self.device.open()
        self.loop = HapticLoop(self.device, self.spring, rate_hz).start()
        self.get_logger().info(f'{backend} Omega.7 open; spring {self.spring.k_npm:.0f} N/m, '
                               f'saturation {self.spring.max_force_n:.1f} N, '
                               f'loop {rate_hz:.0f} Hz')

        self.force_pub = self.create_publisher(WrenchStamped, 'handle/force', ros_util.COMMAND_QOS)
        self.position_pub = self.create_publisher(PointStamped, 'handle/position',
                                                  ros_util.COMMAND_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._last_grip = None
        self._loop_reported = False
        if self.grip_check:
            # Volatile, at a fixed rate: the driver reads silence as "let go".
            self.grip_pub = self.create_publisher(Bool, 'handle/grip', ros_util.COMMAND_QOS)
            self.create_timer(1.0 / grip_hz, self._publish_grip)
        self.create_timer(1.0 / publish_hz, self._publish)
        if fast_hz > 0:
            self.fast_pub = self.create_publisher(WrenchStamped, 'handle/force_fast',
                                                  ros_util.SENSOR_QOS)
            self.create_timer(1.0 / fast_hz, self._publish_fast)
        self.create_timer(1.0, self._publish_diagnostics)

    def _on_hand(self, msg: WrenchStamped):
        f = msg.wrench.force
        refusal = self.device.set_hand([f.x, f.y, f.z], self._hand_gripped)
        if refusal:
            self.get_logger().warning(refusal, throttle_duration_sec=1.0)

    def _on_grip(self, msg: Bool):
        self._hand_gripped = bool(msg.data)
        if not msg.data:
            self.device.set_hand([0.0, 0.0, 0.0], False)

    def _on_fault(self, msg: String):
        self.loop.inject = HapticFault(msg.data or 'injected haptic fault')

    def _loop_dead(self) -> bool:
        """Return True once the haptic loop ended; report that at once, then at 1 Hz."""
        if self.loop.alive:
            return False
        if not self._loop_reported:
            self._loop_reported = True
            self.get_logger().error(f'haptic loop stopped: {self.loop.describe_error()}; '
                                    f'forces off, grip released')
            self._publish_diagnostics()
        return True

    def _wrench(self, force):
        msg = WrenchStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.frame_id
        msg.wrench.force.x, msg.wrench.force.y = float(force[0]), float(force[1])
        return msg

    def _publish(self):
        if self._loop_dead():
            return  # a frozen sample is not a measurement: subscribers see the force go stale
        p, force, _, _ = self.loop.sample()
        self.force_pub.publish(self._wrench(force))
        point = PointStamped()
        point.header = self._wrench(force).header
        point.point.x, point.point.y, point.point.z = (float(v) for v in p)
        self.position_pub.publish(point)

    def _publish_grip(self):
        gripped = bool(self.loop.sample()[3]) and not self._loop_dead()
        self.grip_pub.publish(Bool(data=gripped))
        if gripped != self._last_grip:
            self._last_grip = gripped
            if not gripped:
                self.get_logger().warning('grip lost: the user let go of the handle'
                                          if self.loop.alive else 'grip released: haptic '
                                          'loop stopped')

    def _publish_fast(self):
        if not self._loop_dead():
            self.fast_pub.publish(self._wrench(self.loop.sample()[1]))

    def _publish_diagnostics(self):
        p, force, saturated, gripped = self.loop.sample()
        if not self.loop.alive:
            level, message = ros_util.ERROR, (f'haptic loop stopped, forces off: '
                                              f'{self.loop.describe_error() or "thread ended"}')
        elif saturated:
            level, message = ros_util.WARN, 'force saturated'
        else:
            level, message = ros_util.OK, 'spring on'
        self.diag_pub.publish(ros_util.diagnostic(self, 'handle', level, message, {
            'user_force_x_n': float(force[0]), 'user_force_y_n': float(force[1]),
            'saturated': saturated, 'gripped': gripped, 'haptic_loops': self.loop.loops,
            'loop_alive': self.loop.alive}))

    def shutdown(self):
        self.loop.stop()
        try:
            self.device.set_force([0.0, 0.0, 0.0])
        finally:
            self.device.close()


def main(args=None):
    sys.exit(ros_util.spin_node(Omega7Node, args))
