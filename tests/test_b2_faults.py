"""Faults of the motion path (issue 12, items 1-9), each over a real pty and DDS.

Each test ends with the simulated controller's motors at rest within a stated
bound, and (where the driver is alive to say it) a /diagnostics message of
the cause's level naming the cause. docs/safety.md tables them.
"""

import os
import signal
import time

import pytest
from std_msgs.msg import String
from test_stella_b2_driver import (
    DECEL_S,
    ERROR,
    OK,
    WARN,
    Commander,
    GripBeat,
    assert_watchdog_stop,
    diagnostic,
    drive_until_moving,
    moved_since,
    moving,
    seconds_until,
    start_driver,
    wait_diagnostic,
)

from helpers.procs import wait_for


@pytest.fixture
def diagnostics(probe):
    from diagnostic_msgs.msg import DiagnosticArray

    return probe.record(DiagnosticArray, '/diagnostics')


def commander(probe):
    cmd = Commander(probe)
    probe.wait_subscribers(cmd.pub)
    return cmd


# --- 1: the stop survives the driver ------------------------------------------------------
def test_1_a_killed_driver_leaves_the_supervisor_to_stop_the_base_within_1_s(
        launcher, probe, b2):
    driver = start_driver(launcher, b2)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    os.kill(driver.popen.pid, signal.SIGKILL)
    assert seconds_until(b2.is_stopped) < 1.0, 'motors at rest within 1 s of the kill'
    driver.wait_line('the driver is gone (heartbeat pipe closed); stop sent')
    n = b2.frame_count
    assert b2.is_stopped() and not moved_since(b2, n)


def test_1_a_frozen_driver_is_stopped_within_1_s_and_queued_commands_do_not_restart_it(
        launcher, probe, b2, diagnostics):
    driver = start_driver(launcher, b2)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    os.kill(driver.popen.pid, signal.SIGSTOP)
    try:
        assert seconds_until(b2.is_stopped) < 1.0, 'motors at rest within 1 s of the freeze'
        driver.wait_line('no heartbeat from the driver')
        # Commands kept coming during the freeze and queue up; once the newest is older than
        # the watchdog period plus the stamp tolerance, all of them are stale.
        last = cmd.silence()
        wait_for(lambda: time.monotonic() - last > 1.0, what='the queued commands to age')
        n = b2.frame_count
    finally:
        os.kill(driver.popen.pid, signal.SIGCONT)
    wait_diagnostic(diagnostics, ERROR, 'control loop stalled')
    wait_diagnostic(diagnostics, WARN, 'refused stale command')
    wait_for(lambda: b2.frame_count > n + 20, what='the driver to poll after the freeze')
    assert not moved_since(b2, n), 'queued commands restarted the base'
    assert b2.is_stopped()
    cmd.set(4.0, 4.0)
    wait_for(lambda: moving(b2), what='a fresh command to move the base again')
    assert_watchdog_stop(cmd, b2)


# --- 2: a lost stop frame is sent again -----------------------------------------------------
def test_2_a_lost_stop_frame_is_noticed_and_sent_again(launcher, probe, b2, diagnostics):
    start_driver(launcher, b2)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    b2.fault_drop_stops = 1
    last = cmd.silence()
    wait_for(b2.is_stopped, interval_s=0.005, what='the base at rest')
    # watchdog 0.5 s, stop_confirm_s 0.5 s, a tick and a reply, deceleration
    assert time.monotonic() - last < 0.5 + 0.5 + 0.2 + DECEL_S
    wait_diagnostic(diagnostics, WARN, 'stop not confirmed')
    assert b2.fault_drop_stops == 0
    assert sum(p.startswith('CSTOP') for _, p in b2.received()) >= 2


def test_2_a_stop_lost_while_the_base_reports_a_fault_is_resent_confirmed_and_said(
        launcher, probe, b2, diagnostics):
    from guide_drivers.stella_b2.protocol import BaseState

    start_driver(launcher, b2)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    b2.fault_drop_stops = 1             # the stop the fault brings is lost
    n = len(diagnostics)
    b2.fault_state = BaseState.OVERLOAD_BOTH
    # the fault in the next reply (a tick, 0.05 s), stop_confirm_s 0.5 s, a tick and a reply,
    # deceleration: without the check under a fault the base would run on
    assert seconds_until(b2.is_stopped, deadline_s=10.0) < 0.1 + 0.5 + 0.2 + DECEL_S
    assert b2.fault_drop_stops == 0
    assert sum(p.startswith('CSTOP') for _, p in b2.received()) >= 2
    lost = wait_diagnostic(diagnostics, ERROR, 'the base reports a fault', after=n)
    assert {v.key: v.value for v in lost.values}['cause'] == 'fault_stop_unconfirmed'
    wait_diagnostic(diagnostics, ERROR, 'stop confirmed during the base fault', after=n)

    def periodic_confirmed():
        status = diagnostic(diagnostics, ERROR, 'overload on both motors (GSTATE 3); stop '
                            'confirmed', after=n)
        return status and {v.key: v.value for v in status.values}
    values = wait_for(periodic_confirmed, what='the periodic ERROR saying the stop took')
    assert values['cause'] == 'base_fault' and values['stop_confirmed'] == 'True'
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 20, what='commands during the fault')
    assert not moved_since(b2, n) and b2.is_stopped()


# --- 3: stale commands by their stamp -------------------------------------------------------
def test_3_commands_stamped_10_s_ago_are_refused_and_only_fresh_ones_move(
        launcher, probe, b2, diagnostics):
    driver = start_driver(launcher, b2)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    cmd.set(4.0, 4.0, stamp_offset_s=-10.0)
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    driver.wait_line('refused stale command')
    wait_diagnostic(diagnostics, WARN, 'stale')
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 20, what='stale commands to keep coming')
    assert not moved_since(b2, n) and b2.is_stopped()
    cmd.set(4.0, 4.0, stamp_offset_s=+2.0)
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 20, what='commands stamped in the future')
    assert not moved_since(b2, n), 'a stamp 2 s ahead is beyond the clock tolerance'
    cmd.set(4.0, 4.0)
    wait_for(lambda: moving(b2), what='a fresh command to move the base')
    assert_watchdog_stop(cmd, b2)


# --- 4 and 5: levels by kind; an intermittent link --------------------------------------------
def test_5_an_intermittent_link_keeps_the_base_stopped_escalates_and_waits_out_the_quiet(
        launcher, probe, b2, diagnostics):
    quiet_s = 1.5
    start_driver(launcher, b2, quiet_period_s=quiet_s)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    b2.fault_every = 3
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    wait_diagnostic(diagnostics, ERROR, 'link fault')
    wait_diagnostic(diagnostics, ERROR, 'repeated link faults')
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 60, what='fresh commands under the intermittent fault')
    assert not moved_since(b2, n), 'stop-go pulses: a good reply lifted the block'
    assert b2.is_stopped()
    b2.fault_every = 0
    healed = time.monotonic()
    wait_for(lambda: moving(b2, cv=1.0), interval_s=0.01, what='motion after the quiet period')
    assert time.monotonic() - healed > quiet_s - 0.3, 'resumed before the quiet period'
    assert_watchdog_stop(cmd, b2)


def test_4_a_healthy_moving_base_reports_ok(launcher, probe, b2, diagnostics):
    start_driver(launcher, b2)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    n = len(diagnostics)
    status = wait_for(lambda: diagnostic(diagnostics, OK, 'moving', after=n),
                      what='an OK "moving"')
    assert {kv.key: kv.value for kv in status.values}['cause'] == 'none'
    assert_watchdog_stop(cmd, b2)


# --- 6: the grip is a heartbeat ---------------------------------------------------------------
def test_6_a_silent_grip_heartbeat_stops_the_base_with_an_error(launcher, probe, b2,
                                                                diagnostics):
    start_driver(launcher, b2, grip_check=True, grip_timeout_s=0.5)
    cmd = commander(probe)
    grip = GripBeat(probe)
    probe.wait_subscribers(grip.pub)
    drive_until_moving(cmd, b2)
    grip.gripped = None
    assert seconds_until(b2.is_stopped) < 0.5 + 0.2 + DECEL_S
    wait_diagnostic(diagnostics, ERROR, 'grip heartbeat stale')
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 10, what='commands while the grip is silent')
    assert not moved_since(b2, n)
    grip.gripped = True
    wait_for(lambda: moving(b2), what='fresh commands to move once the heartbeat is back')
    assert_watchdog_stop(cmd, b2)


def test_6_the_deadman_is_on_by_default_and_no_heartbeat_means_no_motion(
        launcher, probe, b2, diagnostics):
    driver = launcher.run_node('guide_drivers', 'stella_b2_driver', params={'port': b2.port})
    driver.wait_line('connected to the B2')
    cmd = commander(probe)
    cmd.set(4.0, 4.0)
    wait_diagnostic(diagnostics, WARN, 'no grip heartbeat')
    n = b2.frame_count
    wait_for(lambda: b2.frame_count > n + 20, what='commands without a grip heartbeat')
    assert not moved_since(b2, n) and b2.is_stopped()


# --- 7: the haptic loop's exit stops the base -------------------------------------------------
def test_7_a_haptic_loop_exception_is_an_error_zero_force_and_stops_the_base(
        launcher, probe, b2, diagnostics):
    from geometry_msgs.msg import WrenchStamped

    forces = probe.record(WrenchStamped, 'handle/force')
    omega7 = launcher.run_node('guide_drivers', 'omega7_spring', params={
        'backend': 'sim', 'haptic_rate_hz': 500.0})
    omega7.wait_line('sim Omega.7 open')
    start_driver(launcher, b2, grip_check=True)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    fault = probe.publisher(String, 'sim/haptic_fault')
    probe.wait_subscribers(fault)
    fault.publish(String(data='boom in the spring law'))
    assert seconds_until(b2.is_stopped) < 0.5 + DECEL_S
    wait_for(lambda: any(s.name.startswith('omega7_spring') and s.level == ERROR
                         and 'haptic loop stopped' in s.message and 'boom' in s.message
                         for a in diagnostics for s in a.status),
             what='an ERROR from omega7_spring naming the loop failure')
    wait_diagnostic(diagnostics, WARN, 'grip released')
    n, m = b2.frame_count, len(forces)
    wait_for(lambda: b2.frame_count > n + 20, what='commands after the loop died')
    assert not moved_since(b2, n) and b2.is_stopped()
    assert len(forces) == m, 'a dead loop must not publish a frozen force'
    omega7.wait_line('forces off')


# --- 8: parameters validated at start ---------------------------------------------------------
@pytest.mark.parametrize('name, value', [('gear_ratio', '0.0'), ('gear_ratio', '-13.71'),
                                         ('stamp_tolerance_s', '.nan'), ('left_sign', '0'),
                                         ('command_timeout_s', '0.0')])
def test_8_an_invalid_parameter_refuses_to_start_with_one_clear_line(launcher, b2, name,
                                                                      value):
    proc = launcher.run_node('guide_drivers', 'stella_b2_driver',
                             params={'port': b2.port, name: value})
    assert proc.popen.wait(60) == 1
    lines = [ln for ln in proc.output() if 'invalid stella_b2_driver parameters' in ln]
    assert len(lines) == 1 and name in lines[0], proc.text()
    assert b2.frame_count == 0, 'the port was never opened'


def test_8_the_clamp_applies_after_the_gear_ratio_and_signs(launcher, probe, b2):
    start_driver(launcher, b2, right_sign=-1, left_sign=1)
    cmd = commander(probe)
    cmd.set(7.0, 7.0)
    wait_for(lambda: b2.wheel_speeds_cv()[0] < -60 and b2.wheel_speeds_cv()[1] > 60,
             what='the signed, clamped speeds')
    frames = {p for _, p in b2.received(b2.frame_count - 5) if p.startswith('CV')}
    assert frames == {'CVB068F068E'}, frames
    assert_watchdog_stop(cmd, b2)


# --- 9: shutdown is idempotent -----------------------------------------------------------------
def test_9_a_second_signal_during_shutdown_still_sends_the_stop(launcher, probe, b2):
    driver = start_driver(launcher, b2)
    cmd = commander(probe)
    drive_until_moving(cmd, b2)
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGTERM):
        os.kill(driver.popen.pid, sig)
    assert driver.popen.wait(30) == 0, driver.text()
    assert seconds_until(b2.is_stopped) < 0.3 + DECEL_S
    assert b2.received()[-1][1].startswith('CSTOP')
    driver.wait_line('shutdown: stop sent to the base')
    driver.wait_line('during shutdown ignored')
