"""The Stella B2 driver as its own process, talking to a simulated controller through a pty.

The controller runs in the test process on the master side of a real
pseudo-terminal; the driver opens the slave with pyserial. Commands go over
DDS. Every fault test ends by asserting the base is stopped.
"""

import math
import signal

from nav_msgs.msg import Odometry
import pytest

from guide_common import paper
from guide_drivers import limits
from guide_drivers.sim_b2_controller import SimB2Controller
from guide_drivers.stella_b2.protocol import BaseState
from guide_msgs.msg import RobotMotion, WheelCommand
from helpers.procs import wait_for

R, B, GEAR = paper.WHEEL_RADIUS_M, paper.WHEELBASE_M, paper.GEAR_RATIO


class Commander:
    """Publishes one wheel command at 10 Hz from the probe until told to stop."""

    def __init__(self, probe):
        self.pub = probe.publisher(WheelCommand, 'wheel_cmd')
        self.probe = probe
        self.value = None
        self.timer = probe.node.create_timer(0.1, self._publish)

    def set(self, left, right, stop_degree=0.0):
        self.value = (left, right, stop_degree)

    def silence(self):
        self.value = None

    def _publish(self):
        if self.value is not None:
            left, right, stop_degree = self.value
            self.pub.publish(WheelCommand(left_wheel_radps=float(left),
                                          right_wheel_radps=float(right),
                                          stop_degree=float(stop_degree)))


@pytest.fixture
def b2(tmp_path):
    with SimB2Controller(link_path=str(tmp_path / 'stella_b2')) as controller:
        yield controller


@pytest.fixture
def driver(launcher, b2):
    proc = launcher.run_node('guide_drivers', 'stella_b2_driver', params={
        'port': b2.port, 'reconnect_min_s': 0.2, 'reconnect_max_s': 0.5})
    proc.wait_line('connected to the B2')
    return proc


@pytest.fixture
def cmd(probe, driver):
    commander = Commander(probe)
    probe.wait_subscribers(commander.pub)
    return commander


def moving(b2, cv=20.0):
    return all(abs(s) > cv for s in b2.wheel_speeds_cv())


def drive_until_moving(cmd, b2, left=4.0, right=4.0):
    cmd.set(left, right)
    wait_for(lambda: moving(b2), what='the base to move')


def assert_ends_stopped(b2):
    wait_for(b2.is_stopped, what='the base to stop')


def test_odometry_matches_the_commanded_motion(probe, cmd, b2):
    odom = probe.record(Odometry, 'odom')
    motion = probe.record(RobotMotion, 'robot_motion')
    cmd.set(4.0, 4.0)
    v_expected = R * 4.0
    wait_for(lambda: odom and abs(odom[-1].twist.twist.linear.x - v_expected) < 0.02,
             what='odometry speed to settle at the commanded 0.30 m/s')
    start, count = odom[-1], len(motion)
    wait_for(lambda: len(motion) >= count + 4, what='four robot_motion steps')
    steps = motion[count:count + 4]
    for step in steps:
        assert step.dx_m == pytest.approx(v_expected * step.dt_s, rel=0.15)
        assert abs(step.dy_m) < 1e-3 and abs(step.dtheta_rad) < 1e-3
    assert odom[-1].pose.pose.position.x > start.pose.pose.position.x + 0.2
    cv = 4.0 * GEAR
    assert b2.wheel_speeds_cv() == pytest.approx((cv, cv), rel=0.05)

    cmd.set(3.0, 5.0)
    w_expected = R * (5.0 - 3.0) / B
    wait_for(lambda: abs(odom[-1].twist.twist.angular.z - w_expected) < 0.03,
             what=f'odometry yaw rate to settle at {w_expected:.2f} rad/s')
    assert odom[-1].twist.twist.linear.x == pytest.approx(R * 4.0, abs=0.02)
    cmd.silence()
    assert_ends_stopped(b2)


def test_watchdog_stops_the_base_when_commands_stop(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    cmd.silence()
    assert_ends_stopped(b2)
    driver.wait_line('watchdog: no command for')


def test_nan_command_stops_the_base_and_is_logged(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    cmd.set(math.nan, 4.0)
    assert_ends_stopped(b2)
    driver.wait_line('refused non-finite command')


def test_out_of_range_command_is_refused(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    cmd.set(40.0, 4.0)
    assert_ends_stopped(b2)
    driver.wait_line('refused out-of-range command')


def test_over_limit_command_is_clamped_and_logged(cmd, b2, driver):
    cmd.set(7.0, 7.0)
    cap_cv = limits.MAX_WHEEL_RADPS * GEAR
    wait_for(lambda: b2.wheel_speeds_cv()[0] == pytest.approx(cap_cv, rel=0.03),
             what='the base to run at the clamped speed')
    assert max(b2.wheel_speeds_cv()) < cap_cv + 1.0
    driver.wait_line('clamped')
    cmd.silence()
    assert_ends_stopped(b2)


def test_stop_degree_above_half_stops(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    cmd.set(4.0, 4.0, stop_degree=0.8)
    assert_ends_stopped(b2)
    driver.wait_line('stop requested')


@pytest.mark.parametrize('fault', ['fault_garbage', 'fault_truncate'])
def test_garbage_or_truncated_replies_stop_the_base(cmd, b2, driver, fault):
    drive_until_moving(cmd, b2)
    setattr(b2, fault, True)
    assert_ends_stopped(b2)
    driver.wait_line('link fault')
    n = len(b2.received())
    wait_for(lambda: len(b2.received()) > n + 10, what='more exchanges under the fault')
    assert b2.is_stopped(), 'commands kept coming but the faulty link must keep the base stopped'
    setattr(b2, fault, False)
    wait_for(lambda: moving(b2), what='motion to resume on fresh commands once the link heals')
    cmd.silence()
    assert_ends_stopped(b2)


def test_no_reply_stops_the_base_and_reconnects(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    b2.fault_no_reply = True
    assert_ends_stopped(b2)
    driver.wait_line('no reply')
    driver.wait_line('lost the B2')
    cmd.silence()
    b2.fault_no_reply = False
    assert_ends_stopped(b2)


def test_overload_code_stops_the_base_and_refuses_commands(probe, cmd, b2, driver):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    diagnostics = probe.record(DiagnosticArray, '/diagnostics')
    drive_until_moving(cmd, b2)
    b2.fault_state = BaseState.OVERLOAD_BOTH
    assert_ends_stopped(b2)
    driver.wait_line('overload on both motors')
    wait_for(lambda: any(s.level == DiagnosticStatus.ERROR and 'overload' in s.message
                         for a in diagnostics for s in a.status),
             what='an ERROR diagnostic naming the overload')
    b2.fault_state = None
    driver.wait_line('base fault cleared')
    cmd.silence()
    assert_ends_stopped(b2)


def test_pty_closed_mid_run_is_reported_retried_and_stays_stopped(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    b2.vanish()
    driver.wait_line('lost the B2')
    wait_for(lambda: sum('cannot open' in ln for ln in driver.output()) >= 2,
             what='the driver to retry opening the port')
    cmd.silence()
    b2.reappear()
    driver.wait_line('connected to the B2 on', deadline_s=60)
    wait_for(lambda: any(p.startswith('CSTOP') for _, p in b2.received()),
             what='a stop frame after the reconnect')
    assert_ends_stopped(b2)
    n = len(b2.received())
    wait_for(lambda: len(b2.received()) > n + 20, what='the driver to keep polling')
    moves = [p for _, p in b2.received()[n:] if p.startswith('CV') and p != 'CVF000F000E']
    assert not moves, f'motion resumed without a fresh command: {moves[:3]}'
    assert b2.is_stopped()


def test_sigterm_sends_a_stop_as_the_last_frame(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    driver.signal(signal.SIGTERM)
    assert driver.popen.wait(30) == 0
    assert b2.received()[-1][1].startswith('CSTOP')
    assert_ends_stopped(b2)


def test_grip_check_stops_the_base_when_the_user_lets_go(launcher, probe, b2):
    from std_msgs.msg import Bool

    from guide_common.ros_util import LATCHED_QOS

    driver = launcher.run_node('guide_drivers', 'stella_b2_driver', params={
        'port': b2.port, 'grip_check': True})
    driver.wait_line('connected to the B2')
    cmd = Commander(probe)
    grip = probe.publisher(Bool, 'handle/grip', LATCHED_QOS)
    probe.wait_subscribers(cmd.pub)
    probe.wait_subscribers(grip)
    grip.publish(Bool(data=True))
    drive_until_moving(cmd, b2)
    grip.publish(Bool(data=False))
    assert_ends_stopped(b2)
    driver.wait_line('grip lost')
    n = len(b2.received())
    wait_for(lambda: len(b2.received()) > n + 10, what='commands to keep coming while let go')
    assert b2.is_stopped()
    grip.publish(Bool(data=True))
    wait_for(lambda: moving(b2), what='fresh commands to move the base once the grip is back')
    cmd.silence()
    assert_ends_stopped(b2)
