"""The Stella B2 driver as its own process, talking to a simulated controller through a pty.

The controller runs in the test process on the master side of a real
pseudo-terminal; the driver opens the slave with pyserial. Commands go over
DDS. Every fault test ends by asserting the base is stopped: the simulated
controller's motors, not the driver's belief. More faults: test_b2_faults.py.
"""

import math
import signal
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
import pytest
from rclpy.duration import Duration
from std_msgs.msg import Bool

from guide_common import paper
from guide_common.command import MAX_WHEEL_RADPS
from guide_drivers.stella_b2.protocol import BaseState
from guide_drivers.stella_b2.units import cv_limit
from guide_msgs.msg import RobotMotion, WheelCommand
from helpers.procs import wait_for

R, B, GEAR = paper.WHEEL_RADIUS_M, paper.WHEELBASE_M, paper.GEAR_RATIO
DECEL_S = 0.5
"""Bound on the simulated motors' deceleration from 4 rad/s to rest (tau 0.08 s: ~0.4 s)."""
OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


class Commander:
    """Publishes one stamped wheel command at 10 Hz from the probe until told to stop."""

    def __init__(self, probe):
        self.pub = probe.publisher(WheelCommand, 'wheel_cmd')
        self.probe = probe
        self.value = None
        self.stamp_offset_s = 0.0
        self.last_sent_s = None
        """Monotonic time of the last command published."""
        self._lock = threading.Lock()
        self.timer = probe.node.create_timer(0.1, self._publish)

    def set(self, left, right, stop_degree=0.0, stamp_offset_s=0.0):
        with self._lock:
            self.value = (left, right, stop_degree)
            self.stamp_offset_s = stamp_offset_s

    def silence(self):
        """Stop publishing; return the time of the last command sent."""
        with self._lock:
            self.value = None
            return self.last_sent_s

    def _publish(self):
        with self._lock:
            if self.value is None:
                return
            left, right, stop_degree = self.value
            msg = WheelCommand(left_wheel_radps=float(left), right_wheel_radps=float(right),
                               stop_degree=float(stop_degree))
            stamp = self.probe.node.get_clock().now() + \
                Duration(nanoseconds=int(self.stamp_offset_s * 1e9))
            msg.header.stamp = stamp.to_msg()
            self.pub.publish(msg)
            self.last_sent_s = time.monotonic()


def diagnostic(diagnostics, level, needle, after=0):
    """Return the driver's first status (index >= after) of this level whose text has needle."""
    for array in list(diagnostics)[after:]:
        for status in array.status:
            if status.name.startswith('stella_b2_driver') and status.level == level \
                    and needle in status.message:
                return status
    return None


def wait_diagnostic(diagnostics, level, needle, after=0):
    names = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
    return wait_for(lambda: diagnostic(diagnostics, level, needle, after),
                    what=f'a {names[level]} diagnostic naming {needle!r}')


def seconds_until(condition, deadline_s=60.0):
    """Poll condition every 5 ms; return how long it took to hold."""
    start = time.monotonic()
    wait_for(condition, deadline_s, interval_s=0.005, what='the condition')
    return time.monotonic() - start


def start_driver(launcher, b2, **params):
    proc = launcher.run_node('guide_drivers', 'stella_b2_driver', params={
        'port': b2.port, 'reconnect_min_s': 0.2, 'reconnect_max_s': 0.5, 'grip_check': False,
        **params})
    proc.wait_line('connected to the B2')
    return proc


@pytest.fixture
def driver(launcher, b2):
    return start_driver(launcher, b2)


@pytest.fixture
def diagnostics(probe):
    return probe.record(DiagnosticArray, '/diagnostics')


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


def assert_watchdog_stop(cmd, b2):
    """Silence the commander; the watchdog's stop must reach the motors within 0.7 s."""
    last = cmd.silence()
    wait_for(b2.stop_commanded, interval_s=0.005, what='the stop frame')
    if last is not None:
        assert time.monotonic() - last < 0.7, 'stop within 0.7 s of the last command'
    wait_for(b2.is_stopped, interval_s=0.005, what='the base at rest')
    if last is not None:
        assert time.monotonic() - last < 0.7 + DECEL_S


def moved_since(b2, n):
    """CV frames since frame number n that drive a wheel."""
    return [p for _, p in b2.received(n) if p.startswith('CV') and p[:9] != 'CVF000F00']


def stamp_s(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def steady_steps(motion, since_s, n):
    """Return the first n robot_motion steps that began at or after since_s (driver stamps)."""
    steps = [m for m in list(motion) if stamp_s(m) - m.dt_s >= since_s]
    return steps[:n] if len(steps) >= n else None


def pose_rates(odom, after, n):
    """Return speed and yaw rate from the odometry poses of n samples (None until there).

    The path length and the heading change over the samples' stamps: over 1 s a few ms of
    scheduling jitter in the stamps is a few per cent, where one sample's twist spans one
    50 ms tick.
    """
    samples = list(odom)[after:after + n]
    if len(samples) < n:
        return None
    poses = [(m.pose.pose.position.x, m.pose.pose.position.y,
              2.0 * math.atan2(m.pose.pose.orientation.z, m.pose.pose.orientation.w))
             for m in samples]
    length = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(poses, poses[1:]))
    turned = sum(math.remainder(b[2] - a[2], math.tau) for a, b in zip(poses, poses[1:]))
    dt = stamp_s(samples[-1]) - stamp_s(samples[0])
    return length / dt, turned / dt


class Starvation:
    """Wall-clock spans in which this test process got no CPU for more than limit_s.

    The simulated controller and the commander run in this process: while it is starved the
    simulated base answers nothing and no command goes out, so the driver (rightly) stops
    the base. A measurement that overlaps such a span judges the test rig, not the driver.
    """

    def __init__(self, limit_s=0.1, period_s=0.005):
        self.limit_s, self.period_s = limit_s, period_s
        self.spans = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._thread.start()

    def _watch(self):
        last = time.time()
        while not self._stop.wait(self.period_s):
            now = time.time()
            if now - last > self.limit_s:
                self.spans.append((last, now))
            last = now

    def overlaps(self, t0, t1):
        return [(a, b) for a, b in list(self.spans) if a < t1 and b > t0]

    def close(self):
        self._stop.set()
        self._thread.join(1.0)


@pytest.fixture
def starvation():
    watch = Starvation()
    yield watch
    watch.close()


def unstarved(starvation, measure, attempts=3):
    """Run measure() -> (t0, t1, result) until its span overlaps no starvation; return result."""
    spoiled = []
    for _ in range(attempts):
        t0, t1, result = measure()
        stalls = starvation.overlaps(t0, t1)
        if not stalls:
            return result
        spoiled.append([round(b - a, 2) for a, b in stalls])
    pytest.fail(f'every measurement overlapped a stall of the test process (s): {spoiled}')


# The simulated controller answers from this test process, which shares a loaded 2-core CI
# machine with the driver; a 0.1 s reply timeout there reads a briefly starved process as a
# link fault (and stops the base, as it must). This test is about odometry, so its driver
# allows a slow reply; the link faults themselves are the fault tests' subject, with the
# defaults.
SLOW_HOST = {'reply_timeout_s': 0.5, 'supervisor_timeout_s': 1.0}


def test_odometry_matches_the_commanded_motion(launcher, probe, b2, starvation):
    driver = start_driver(launcher, b2, **SLOW_HOST)
    cmd = Commander(probe)
    probe.wait_subscribers(cmd.pub)
    odom = probe.record(Odometry, 'odom')
    motion = probe.record(RobotMotion, 'robot_motion')
    cmd.set(4.0, 4.0)
    v_expected = R * 4.0

    def straight():
        after = len(odom)
        start = wait_for(lambda: len(odom) > after and abs(odom[-1].twist.twist.linear.x -
                                                           v_expected) < 0.02 and odom[-1],
                         what='odometry speed to settle at the commanded 0.30 m/s')
        # Steps that began once the speed had settled: the step in progress at that moment
        # still holds the acceleration (it failed with dx 0.0635 m for 0.0752 m when it began
        # a few ms after the wheels started).
        steps = wait_for(lambda: steady_steps(motion, stamp_s(start), 4),
                         what='four robot_motion steps after the speed settled')
        return stamp_s(start) - 0.5, stamp_s(steps[-1]), (start, steps)
    start, steps = unstarved(starvation, straight)
    for step in steps:
        assert step.dx_m == pytest.approx(v_expected * step.dt_s, rel=0.15), \
            f'{[(m.dx_m, m.dt_s) for m in steps]}\n{driver.text()}'
        assert abs(step.dy_m) < 1e-3 and abs(step.dtheta_rad) < 1e-3
    assert odom[-1].pose.pose.position.x > start.pose.pose.position.x + 0.2
    cv = 4.0 * GEAR
    assert b2.wheel_speeds_cv() == pytest.approx((cv, cv), rel=0.05)

    cmd.set(3.0, 5.0)
    w_expected = R * (5.0 - 3.0) / B

    def turning():
        after = len(odom)
        wait_for(lambda: len(odom) > after and
                 abs(odom[-1].twist.twist.angular.z - w_expected) < 0.03,
                 what=f'odometry yaw rate to settle at {w_expected:.2f} rad/s')
        # One sample's twist spans one 50 ms tick, whose timing jitters on a loaded host (it
        # read 0.27 m/s there): the settled motion is asserted on the poses over 1 s.
        after = len(odom)
        rates = wait_for(lambda: pose_rates(odom, after, 21), what='a second more of odometry')
        return stamp_s(odom[after]) - 0.5, stamp_s(odom[after + 20]), rates
    v, w = unstarved(starvation, turning)
    assert v == pytest.approx(R * 4.0, abs=0.02), driver.text()
    assert w == pytest.approx(w_expected, abs=0.03), driver.text()
    assert_watchdog_stop(cmd, b2)


def test_watchdog_stops_the_base_within_bounds_of_the_last_command(cmd, b2, driver,
                                                                    diagnostics):
    drive_until_moving(cmd, b2)
    wait_for(lambda: cmd.last_sent_s, what='a command sent')
    last = cmd.silence()
    wait_for(b2.stop_commanded, interval_s=0.005, what='the stop frame')
    assert time.monotonic() - last < 0.7, 'stop within 0.7 s of the last command'
    wait_for(b2.is_stopped, interval_s=0.005, what='the base at rest')
    assert time.monotonic() - last < 0.7 + DECEL_S
    driver.wait_line('watchdog: no command for')
    wait_diagnostic(diagnostics, WARN, 'watchdog')


@pytest.mark.parametrize('command, needle', [((math.nan, 4.0, 0.0), 'non-finite'),
                                             ((40.0, 4.0, 0.0), 'out-of-range'),
                                             ((4.0, 4.0, 1.5), 'outside [0, 1]')])
def test_a_malformed_command_stops_the_base_with_an_error(cmd, b2, driver, diagnostics,
                                                          command, needle):
    drive_until_moving(cmd, b2)
    cmd.set(*command)
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    driver.wait_line(needle)
    wait_diagnostic(diagnostics, ERROR, needle)


def test_over_limit_command_is_clamped_on_the_wire_value_and_logged(cmd, b2, driver,
                                                                    diagnostics):
    cmd.set(7.0, 7.0)
    cap_cv = cv_limit(MAX_WHEEL_RADPS, GEAR)
    wait_for(lambda: b2.wheel_speeds_cv()[0] == pytest.approx(cap_cv, rel=0.03),
             what='the base to run at the clamped speed')
    assert max(b2.wheel_speeds_cv()) < cap_cv + 0.5
    assert {p for _, p in b2.received(b2.frame_count - 5) if p.startswith('CV')} == \
        {'CVF068F068E'}
    driver.wait_line('clamped')
    wait_diagnostic(diagnostics, WARN, 'clamped')
    assert_watchdog_stop(cmd, b2)


def test_stop_degree_above_half_stops_as_a_normal_stop(cmd, b2, driver, diagnostics):
    drive_until_moving(cmd, b2)
    cmd.set(4.0, 4.0, stop_degree=0.8)
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    driver.wait_line('stop requested')
    wait_for(lambda: diagnostic(diagnostics, OK, 'stop requested'),
             what='an OK diagnostic: the guidance asked for the stop')


@pytest.mark.parametrize('fault', ['fault_garbage', 'fault_truncate'])
def test_garbage_or_truncated_replies_stop_the_base(cmd, b2, driver, fault):
    drive_until_moving(cmd, b2)
    setattr(b2, fault, True)
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    driver.wait_line('link fault')
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 10, what='more exchanges under the fault')
    assert b2.is_stopped(), 'commands kept coming but the faulty link must keep the base stopped'
    setattr(b2, fault, False)
    wait_for(lambda: moving(b2), what='motion to resume on fresh commands once the link heals')
    assert_watchdog_stop(cmd, b2)


def test_no_reply_stops_the_base_and_reconnects(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    b2.fault_no_reply = True
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    driver.wait_line('no reply')
    driver.wait_line('lost the B2')
    cmd.silence()
    b2.fault_no_reply = False
    assert_ends_stopped(b2)


def test_overload_code_stops_the_base_and_refuses_commands(cmd, b2, driver, diagnostics):
    drive_until_moving(cmd, b2)
    b2.fault_state = BaseState.OVERLOAD_BOTH
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    driver.wait_line('overload on both motors')
    wait_diagnostic(diagnostics, ERROR, 'overload')
    b2.fault_state = None
    driver.wait_line('base fault cleared')
    assert_watchdog_stop(cmd, b2)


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
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 20, what='the driver to keep polling')
    moves = moved_since(b2, n)
    assert not moves, f'motion resumed without a fresh command: {moves[:3]}'
    assert b2.is_stopped()


def test_sigterm_sends_a_stop_as_the_last_frame(cmd, b2, driver):
    drive_until_moving(cmd, b2)
    driver.signal(signal.SIGTERM)
    assert driver.popen.wait(30) == 0
    assert b2.received()[-1][1].startswith('CSTOP')
    assert_ends_stopped(b2)


class GripBeat:
    """Publishes handle/grip at 20 Hz from the probe, as omega7_spring does."""

    def __init__(self, probe, gripped=True):
        self.pub = probe.publisher(Bool, 'handle/grip')
        self.gripped = gripped
        probe.node.create_timer(0.05, self._publish)

    def _publish(self):
        if self.gripped is not None:
            self.pub.publish(Bool(data=bool(self.gripped)))


def test_grip_check_stops_the_base_when_the_user_lets_go(launcher, probe, b2, diagnostics):
    driver = start_driver(launcher, b2, grip_check=True)
    cmd = Commander(probe)
    grip = GripBeat(probe)
    probe.wait_subscribers(cmd.pub)
    probe.wait_subscribers(grip.pub)
    drive_until_moving(cmd, b2)
    grip.gripped = False
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    driver.wait_line('grip released')
    wait_diagnostic(diagnostics, WARN, 'grip released')
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 10, what='commands to keep coming while let go')
    assert b2.is_stopped() and not moved_since(b2, n)
    grip.gripped = True
    wait_for(lambda: moving(b2), what='fresh commands to move the base once the grip is back')
    assert_watchdog_stop(cmd, b2)
