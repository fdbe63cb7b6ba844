"""Bad wheel commands over real DDS to the installed stella_b2_driver (issue 28).

The property tests drive the driver's core; this sends a handful of the values they
generate, each in a real WheelCommand, to the node against the simulated controller on
a pty: each stops the motors with its cause on /diagnostics, the driver stays up (a
negative stamp sec once ended it), and the next good command drives the base again.
"""

import math
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from test_stella_b2_driver import (
    DECEL_S,
    ERROR,
    WARN,
    Commander,
    assert_watchdog_stop,
    drive_until_moving,
    seconds_until,
    start_driver,
    wait_diagnostic,
)

from guide_msgs.msg import WheelCommand


class RawCommander(Commander):
    """The 10 Hz commander, or, while raw is set, that message as it is (its own stamp)."""

    raw = None

    def _publish(self):
        raw = self.raw
        if raw is None:
            return super()._publish()
        self.pub.publish(raw)
        self.last_sent_s = time.monotonic()


def bad(left=4.0, right=4.0, stop_degree=0.0, stamp=None):
    msg = WheelCommand(left_wheel_radps=left, right_wheel_radps=right, stop_degree=stop_degree)
    if stamp is not None:
        msg.header.stamp = stamp
    return msg


def now_stamp(probe):
    return probe.node.get_clock().now().to_msg()


BAD = (
    ({'left': math.nan}, ERROR, 'non-finite command'),
    ({'left': math.inf, 'right': -math.inf}, ERROR, 'non-finite command'),
    ({'right': 1.7976931348623157e308}, ERROR, 'out-of-range'),
    ({'stop_degree': -5e-324}, ERROR, 'outside [0, 1]'),
    ({'stamp': Time(sec=-1)}, WARN, 'stale command'),
    ({'stamp': Time(sec=-2 ** 31)}, WARN, 'stale command'),
    ({'stamp': Time(sec=2 ** 31 - 1, nanosec=2 ** 32 - 1)}, WARN, 'stale command'),
)
"""Generated values the core refuses: fields, the diagnostic's level, and its text."""


def test_bad_wheel_commands_stop_the_base_with_their_cause_and_the_next_good_one_drives(
        launcher, probe, b2):
    driver = start_driver(launcher, b2)
    diagnostics = probe.record(DiagnosticArray, '/diagnostics')
    cmd = RawCommander(probe)
    probe.wait_subscribers(cmd.pub)
    for fields, level, needle in BAD:
        cmd.raw = None
        drive_until_moving(cmd, b2)
        after = len(diagnostics)
        msg = bad(**fields)
        if 'stamp' not in fields:
            msg.header.stamp = now_stamp(probe)
        cmd.raw = msg
        assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S, fields
        wait_diagnostic(diagnostics, level, needle, after)
        assert driver.popen.poll() is None, driver.text()
    cmd.raw = None
    drive_until_moving(cmd, b2)
    assert_watchdog_stop(cmd, b2)
