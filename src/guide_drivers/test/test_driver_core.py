"""The B2 driver's pure core against an in-memory controller, on a hand-driven clock.

End to end, and what a bug could still change unseen: the serial settings, the
supervisor's arguments, each parameter named by its own name, boundaries (exactly one CV
unit, a tolerance of exactly zero, the grip and stall timeouts), the reconnect back-off,
base faults raised and cleared, the stop resend count before STOP_FAILED, which messages
are logged once and which every time, and the wheel speeds measured from the encoders.
"""

import dataclasses
import math
import time

import pytest

from guide_common.command import CommandLimits
from guide_drivers.stella_b2 import driver as driver_module
from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.causes import Cause, Level
from guide_drivers.stella_b2.driver import ConfigError, DriverConfig, StellaB2Driver
from guide_drivers.stella_b2.health import HealthConfig
from guide_drivers.stella_b2.protocol import BaseState, FrameDecoder, StopMode


class FakePort:
    """A B2 controller in memory: answers each request at once; faults on request."""

    def __init__(self):
        self.timeout = 0.0
        self.written = []
        self._replies = bytearray()
        self._decoder = FrameDecoder()
        self.cv = (0, 0)
        self.counts = [0, 0]
        self.state = None
        self.garbage_every = 0
        """Every n-th reply is garbage (0: none, 1: all)."""
        self.drop_stops = 0
        self.fail_stops = 0
        """Writes of a stop frame that raise OSError (the port vanished)."""
        self.fail_writes = False
        self.silent = False
        self.closed = False
        self._n = 0

    @property
    def in_waiting(self):
        return len(self._replies)

    def reset_input_buffer(self):
        self._replies.clear()

    def flush(self):
        pass

    def close(self):
        self.closed = True

    def fileno(self):
        return 42

    def read(self, n):
        out = bytes(self._replies[:n])
        del self._replies[:n]
        return out

    def _state(self):
        if self.state is not None:
            return self.state
        return BaseState.RUNNING if any(self.cv) else BaseState.NORMAL

    def write(self, data):
        if self.fail_writes:
            raise OSError('port vanished')
        for payload in self._decoder.feed(data):
            cmd = protocol.parse_command(payload)
            if cmd.name == 'CSTOP' and self.fail_stops:
                self.fail_stops -= 1
                raise OSError('stop write failed')
            self.written.append(payload)
            if cmd.name == 'CSTOP':
                if self.drop_stops:
                    self.drop_stops -= 1
                else:
                    self.cv = (0, 0)
                continue
            if cmd.name == 'CV':
                self.cv = (cmd.right_cv, cmd.left_cv)
            self.counts = [c + 100 * v for c, v in zip(self.counts, self.cv)]
            if self.silent:
                continue
            if cmd.name == 'GSTATE':
                reply = protocol.state_reply(self._state())
            else:
                reply = protocol.encoder_reply(*self.counts,
                                               self._state() if cmd.name == 'CV' else None)
            self._n += 1
            if self.garbage_every and self._n % self.garbage_every == 0:
                reply = b'\xffjunk' + reply[1:-1]
            self._replies += reply


class Supervisor:
    def __init__(self, port, config):
        self.port, self.config = port, config
        self.beats = 0
        self.closed = False

    def beat(self):
        self.beats += 1

    def close(self):
        self.closed = True


CONFIG = DriverConfig(
    limits=CommandLimits(max_wheel_radps=5.0, command_timeout_s=0.5, stamp_tolerance_s=0.1),
    reply_timeout_s=0.005, health=HealthConfig(recover_exchanges=3, escalate_faults=3,
                                               escalate_window_s=10.0, quiet_period_s=2.0),
    grip_check=False)


class Rig:
    def __init__(self, config=CONFIG, connect=True, open_fails=0):
        self.port = FakePort()
        self.supervisors = []
        self.logs = []
        self.opened = []
        self.open_fails = open_fails
        self.t = 0.0
        self.driver = StellaB2Driver(config, lambda level, text, cause: self.logs.append(
            (level, text, cause)), open_port=self._open, supervise=self._supervise)
        if connect:
            assert self.driver.connect(self.t)

    def _open(self, port, baud):
        self.opened.append((port, baud))
        if self.open_fails:
            self.open_fails -= 1
            raise OSError('no such device')
        return self.port

    def _supervise(self, port, config):
        self.supervisors.append(Supervisor(port, config))
        return self.supervisors[-1]

    def tick(self, n=1, dt=0.05):
        for _ in range(n):
            self.t += dt
            self.driver.tick(self.t)

    def command(self, left=4.0, right=4.0, stop_degree=0.0, age=0.01):
        return self.driver.command(left, right, stop_degree, self.t, age)

    def causes(self):
        return [cause for _, _, cause in self.logs]

    def texts(self, cause=None):
        return [text for _, text, c in self.logs if cause is None or c is cause]

    def frames_since(self, n):
        return self.port.written[n:]


def ready(rig=None):
    rig = rig or Rig()
    rig.tick(3)
    return rig


# --- connecting: the port, the supervisor, the first exchanges --------------------------
def test_a_new_link_stops_the_base_and_is_trusted_only_after_n_good_exchanges():
    rig = Rig()
    assert rig.port.written[0] == 'CSTOP3' and rig.supervisors
    assert rig.command().refused
    assert rig.driver.gate.target.cause is Cause.LINK_UNVERIFIED
    rig.tick(3)
    assert rig.causes()[-1] is Cause.WAITING
    assert not rig.command().refused
    assert rig.port.written[-1] == 'CVF055F055E', '4 rad/s x 13.71 = 54.8 -> 55 CV'
    assert rig.supervisors[0].beats >= 4


def test_open_serial_uses_the_b2_settings(monkeypatch):
    import serial

    calls = []
    monkeypatch.setattr(serial, 'Serial', lambda *a, **k: calls.append((a, k)) or 'port')
    assert driver_module.open_serial('/dev/ttyB2', 57600) == 'port'
    assert calls == [(('/dev/ttyB2',), {
        'baudrate': 57600, 'bytesize': serial.EIGHTBITS, 'parity': serial.PARITY_NONE,
        'stopbits': serial.STOPBITS_ONE, 'timeout': 0.005, 'write_timeout': 0.5,
        'exclusive': True})]


def test_start_supervisor_hands_over_the_ports_fd_the_stop_frame_and_the_timeout(monkeypatch):
    from guide_drivers.stella_b2 import supervisor

    calls = []
    monkeypatch.setattr(supervisor, 'SupervisorHandle', lambda *a, **k: calls.append((a, k)))
    config = dataclasses.replace(CONFIG, stop_mode=StopMode.HOLD, supervisor_timeout_s=0.4)
    driver_module.start_supervisor(FakePort(), config)
    assert calls == [((42, protocol.stop_command(StopMode.HOLD), 0.4), {})]


def test_connect_opens_the_configured_port_and_supervises_it():
    rig = Rig(dataclasses.replace(CONFIG, port='/dev/ttyB2', baud=9600))
    assert rig.opened == [('/dev/ttyB2', 9600)]
    assert rig.supervisors[0].port is rig.port
    assert rig.supervisors[0].config.port == '/dev/ttyB2'
    assert rig.port.written == ['CSTOP3'] and rig.driver.status.reconnect_attempts == 1
    assert rig.driver.odometry.left_sign == 1 and rig.driver.odometry.right_sign == 1
    assert rig.driver.condition() == (Cause.LINK_UNVERIFIED, 'blocked: link not verified yet '
                                      '(needs 3 good exchanges in a row)')
    rig.tick()
    assert rig.port.written == ['CSTOP3', 'GENC', 'GSTATE'], 'connect sent the stop already'


def test_the_odometry_gets_both_wheel_signs():
    driver = Rig(dataclasses.replace(CONFIG, left_sign=-1, right_sign=1), connect=False).driver
    assert (driver.odometry.left_sign, driver.odometry.right_sign) == (-1, 1)
    driver = Rig(dataclasses.replace(CONFIG, left_sign=1, right_sign=-1), connect=False).driver
    assert (driver.odometry.left_sign, driver.odometry.right_sign) == (1, -1)


def test_the_reply_timeout_is_the_configured_one():
    rig = ready()
    rig.port.silent = True
    start = time.monotonic()
    rig.tick()
    assert time.monotonic() - start < 0.08, 'reply_timeout_s 0.005, not the default 0.1'
    assert rig.driver.status.consecutive_failures == 1


def test_a_new_driver_is_at_rest_and_says_nothing_before_connecting():
    rig = Rig(connect=False)
    d = rig.driver
    assert d.wheel_radps == (0.0, 0.0) and d.odometry_time_s is None
    assert d.supervisor is None and d.status.connected is False
    d.shutdown()
    assert rig.logs == [], 'nothing to stop, nothing said'
    rig.driver.tick(0.0)
    assert rig.driver.status.connected and rig.driver.status.reconnect_attempts == 1


def test_a_driver_waiting_for_the_grip_names_the_wait():
    rig = Rig(dataclasses.replace(CONFIG, grip_check=True))
    assert rig.driver.gate.blocked_reason in ('no grip heartbeat on handle/grip yet',
                                              'link not verified yet (needs 3 good exchanges '
                                              'in a row)')
    assert rig.driver.gate.blocked('grip') is Cause.GRIP_WAITING
    rig.tick(3)
    assert rig.driver.condition() == (Cause.GRIP_WAITING, 'blocked: no grip heartbeat on '
                                      'handle/grip yet')


def test_reconnect_backs_off_doubling_to_the_maximum():
    rig = Rig(connect=False, open_fails=6)
    d = rig.driver
    assert d.connect(0.0) is False
    times = [0.0]
    while len(times) < 7:
        rig.t += 0.125
        before = d.status.reconnect_attempts
        d.tick(rig.t)
        if d.status.reconnect_attempts > before:
            times.append(round(rig.t, 2))
    assert times == [0.0, 0.5, 1.5, 3.5, 7.5, 12.5, 17.5]
    lost = rig.texts(Cause.LINK_LOST)
    assert lost[0] == 'cannot open /dev/ttyUSB0: no such device; retrying in 0.5 s'
    # Six failures; the sixth says what the fifth said, so it is not logged again.
    assert [t.rsplit(' in ', 1)[1] for t in lost] == ['0.5 s', '1.0 s', '2.0 s', '4.0 s',
                                                      '5.0 s']
    assert d.status.connected and d.status.reconnect_attempts == 7
    assert rig.logs[-1] == (Level.OK, 'connected to the B2 on /dev/ttyUSB0; base stopped',
                            Cause.NONE)


# --- commands, refusals and the watchdog ------------------------------------------------
def test_signs_and_the_wire_clamp_shape_the_cv_fields():
    rig = ready(Rig(dataclasses.replace(CONFIG, right_sign=-1)))
    rig.command(left=5.0, right=5.0)
    assert rig.port.written[-1] == 'CVB068F068E', 'right sign -1; 5 rad/s clamps to 68 CV'
    rig.command(left=7.0, right=-7.0)
    assert rig.port.written[-1] == 'CVF068F068E', 'right -7 x sign -1, clamped: +68'
    assert rig.logs[-1][2] is Cause.CLAMPED and rig.logs[-1][0] is Level.WARN


def test_refusals_and_clamps_are_counted_one_each():
    rig = ready()
    rig.command(left=7.0)
    rig.command(left=7.0)
    rig.command(left=50.0)
    s = rig.driver.status
    assert (s.clamps, s.refusals) == (2, 1)
    rig.command(left=math.nan)
    assert (s.clamps, s.refusals) == (2, 2)


def test_own_refusals_and_clamps_are_logged_every_time_block_refusals_once():
    rig = ready()
    for _ in range(2):
        rig.command(left=50.0)
    refused = rig.texts(Cause.OUT_OF_RANGE)
    assert len(refused) == 2 and refused[0].startswith('refused out-of-range command')
    for _ in range(2):
        rig.command(left=7.0)
    assert len(rig.texts(Cause.CLAMPED)) == 2
    rig.driver.block(Cause.GRIP_RELEASED, 'grip released')
    for _ in range(3):
        rig.command()
    assert rig.texts(Cause.GRIP_RELEASED) == ['grip released; base stopped, commands refused',
                                              'refused command: grip released']
    s = rig.driver.status
    assert s.last_reason == 'refused command: grip released' and \
        s.last_cause is Cause.GRIP_RELEASED


def test_watchdog_sends_a_stop_and_a_fresh_command_resumes():
    rig = ready()
    rig.command()
    rig.tick(9)
    assert rig.port.written[-1].startswith('CV')
    rig.tick(2)
    assert 'CSTOP3' in rig.port.written[-3:]
    assert Cause.WATCHDOG in rig.causes() and Cause.WATCHDOG.level is Level.WARN
    rig.command()
    assert rig.port.written[-1] == 'CVF055F055E'


def test_the_watchdog_is_logged_with_its_reason():
    rig = ready()
    rig.command()
    rig.tick(11)
    assert rig.texts(Cause.WATCHDOG)[0].startswith('watchdog: no command for 0.5')


def test_a_stale_command_is_refused_with_a_warning_and_stops_the_base():
    rig = ready()
    rig.command()
    n = len(rig.port.written)
    d = rig.command(age=10.0)
    assert d.refused and d.cause is Cause.STALE_COMMAND
    assert 'CSTOP3' in rig.frames_since(n)
    assert rig.logs[-1][:1] == (Level.WARN,) or Cause.STALE_COMMAND in rig.causes()
    assert not rig.command(age=0.3).refused


def test_condition_reports_motion_and_a_stop_request():
    rig = ready()
    rig.command()
    assert rig.driver.condition() == (Cause.NONE, 'moving')
    rig.command(stop_degree=0.9)
    assert rig.driver.condition() == (Cause.STOP_REQUESTED, 'stop requested (stop_degree 0.90)')


# --- losing and failing the link -------------------------------------------------------
def test_an_intermittent_link_keeps_the_base_stopped_and_escalates_until_quiet():
    rig = ready()
    rig.command()
    rig.port.garbage_every = 3
    for _ in range(40):
        rig.tick()
        rig.command()
    assert rig.port.cv == (0, 0)
    moves = [p for p in rig.port.written[-60:] if p.startswith('CV') and p[2:9] != 'F000F00']
    assert not moves, 'no stop-go pulses'
    assert rig.driver.gate.blocked('link') is Cause.LINK_ESCALATED
    assert Cause.LINK_ESCALATED.level is Level.ERROR
    rig.port.garbage_every = 0
    rig.tick(20)      # 1 s good: not yet the 2 s quiet period
    assert rig.command().refused
    rig.tick(25)
    assert rig.driver.gate.blocked('link') is None
    assert not rig.command().refused and rig.port.cv == (55, 55)


def test_repeated_link_faults_escalate_with_their_reason():
    rig = ready()
    for _ in range(3):
        rig.port.garbage_every = 1
        rig.tick()
        rig.port.garbage_every = 0
        rig.tick()
    d = rig.driver
    assert d.gate.blocked('link') is Cause.LINK_ESCALATED
    cause, text = d.condition()
    assert cause is Cause.LINK_ESCALATED
    assert text.startswith('blocked: repeated link faults (3 within 10 s), last: ')
    assert text.endswith('; stopped until 2.0 s pass without a fault')


def test_failed_exchanges_are_counted_logged_every_time_and_blocked_once():
    rig = ready()
    rig.port.garbage_every = 1
    rig.tick()
    d = rig.driver
    assert (d.status.consecutive_failures, d.status.total_failures) == (1, 1)
    rig.port.garbage_every = 0
    rig.tick()
    assert d.status.consecutive_failures == 0
    rig.port.garbage_every = 1
    rig.tick()
    assert (d.status.consecutive_failures, d.status.total_failures) == (1, 2)
    fails = rig.texts(Cause.LINK_FAULT)
    assert len([t for t in fails if t.startswith('link fault: ')]) == 1
    failed = [t for t in fails if t.startswith('failed exchange (1/3 before reconnecting): ')]
    assert len(failed) == 2 and failed[0] == failed[1]
    assert failed[0].endswith("bytes of garbage and no frame in reply to b'\\x02GENC\\x03'")
    assert d.gate.blocked_reason.startswith('link fault: ')


def test_a_failed_exchange_sends_one_stop_and_waits_before_checking_it():
    rig = ready()
    rig.command()
    rig.port.garbage_every = 1
    rig.tick()
    n = rig.port.written.count('CSTOP3')
    rig.port.garbage_every = 0
    rig.tick()
    assert rig.port.written.count('CSTOP3') == n, 'the stop after the failure was recorded'


def test_three_failures_in_a_row_reopen_the_port():
    rig = ready()
    rig.port.garbage_every = 1
    rig.tick(3)
    assert not rig.driver.status.connected and rig.port.closed
    assert rig.supervisors[0].closed
    assert rig.causes()[-1] is Cause.LINK_LOST


def test_the_reopen_after_three_failures_gives_the_count_as_its_reason():
    rig = ready()
    rig.port.garbage_every = 1
    rig.tick(3)
    d = rig.driver
    assert d.status.connected is False and d.status.total_failures == 3
    assert rig.logs[-1] == (Level.ERROR, 'lost the B2 on /dev/ttyUSB0: 3 failed exchanges in a '
                            'row; reconnecting in 0.5 s; the base stays stopped until a fresh '
                            'command', Cause.LINK_LOST)
    assert d.condition() == (Cause.LINK_LOST, 'not connected: connection lost (3 failed '
                                              'exchanges in a row)')
    lost_at = rig.t
    rig.port.garbage_every = 0
    rig.tick()
    assert d.status.reconnect_attempts == 1, 'no reopen before the back-off'
    while rig.t < lost_at + 0.5 - 1e-9:
        rig.tick()
    assert d.status.reconnect_attempts == 2 and d.status.connected
    assert d.status.consecutive_failures == 0 and d.wheel_radps == (0.0, 0.0)


def test_a_stop_that_cannot_be_written_after_a_failure_loses_the_link():
    rig = ready()
    rig.port.garbage_every = 1
    rig.port.fail_stops = 1
    rig.tick()
    assert rig.driver.status.connected is False
    assert rig.logs[-1][1].startswith('lost the B2 on /dev/ttyUSB0: write failed: stop write '
                                      'failed; reconnecting in 0.5 s')


def test_a_port_that_fails_mid_tick_is_lost_with_its_reason():
    rig = ready()
    rig.command()
    rig.port.fail_writes = True
    rig.tick()
    assert rig.driver.status.connected is False and rig.port.closed
    assert rig.logs[-1][1] == ('lost the B2 on /dev/ttyUSB0: write failed: port vanished; '
                               'reconnecting in 0.5 s; the base stays stopped until a fresh '
                               'command')
    rig.port.fail_writes = False
    rig.tick(10)
    assert rig.driver.status.connected


def test_the_link_is_trusted_again_with_a_message():
    rig = Rig()
    rig.tick(3)
    assert rig.logs[-1] == (Level.OK, 'link healthy again (3 good exchanges in a row); '
                            'waiting for a fresh command', Cause.WAITING)
    assert rig.driver.condition() == (Cause.WAITING, 'link healthy again (3 good exchanges in '
                                      'a row); waiting for a fresh command')


# --- base faults -----------------------------------------------------------------------
@pytest.mark.parametrize('moving', [False, True])
def test_a_base_fault_blocks_stops_once_and_clears(moving):
    rig = ready()
    if moving:
        rig.command()
    rig.port.state = BaseState.OVERLOAD_LEFT
    n = len(rig.port.written)
    rig.tick()
    d = rig.driver
    assert d.gate.blocked('base') is Cause.BASE_FAULT and d.status.base_state is \
        BaseState.OVERLOAD_LEFT
    assert rig.logs[-1] == (Level.ERROR, 'base fault: overload on the left motor (GSTATE 2); '
                            'base stopped, commands refused', Cause.BASE_FAULT)
    assert d.condition() == (Cause.BASE_FAULT, 'blocked: base fault: overload on the left '
                                               'motor (GSTATE 2)')
    rig.tick(12)
    assert rig.port.written[n:].count('CSTOP3') == 1
    assert d.command(4.0, 4.0, 0.0, rig.t, 0.01).refused
    assert d.condition() == (Cause.BASE_FAULT, 'blocked: base fault: overload on the left '
                                               'motor (GSTATE 2); stop confirmed')
    rig.port.state = None
    rig.tick()
    assert d.gate.blocked('base') is None and d.status.base_state is BaseState.NORMAL
    assert rig.logs[-1] == (Level.OK, 'base fault cleared (was GSTATE 2); waiting for a fresh '
                            'command', Cause.WAITING)
    assert d.condition()[0] is Cause.WAITING
    assert not rig.command().refused


def test_a_stop_that_cannot_be_written_on_a_base_fault_loses_the_link():
    rig = ready()
    rig.command()
    rig.tick(12)                        # the last stop was long ago; the wheels turn
    rig.port.state = BaseState.OVER_VOLTAGE
    rig.port.fail_stops = 1
    rig.tick()
    assert rig.driver.status.connected is False
    assert 'write failed: stop write failed' in rig.logs[-1][1]


# --- stops sent while the base reports a fault -------------------------------------------
def fault_rig(drop_stops, state=BaseState.OVERLOAD_LEFT):
    """Return a base driving at 55 CV that reports a fault; its first drop_stops stops are lost."""
    rig = ready()
    rig.command()
    rig.tick()
    rig.port.drop_stops = drop_stops
    rig.port.state = state
    rig.tick()
    assert rig.driver.gate.blocked('base') is Cause.BASE_FAULT
    return rig


def test_a_stop_lost_during_a_base_fault_is_resent_as_an_error_and_then_confirmed():
    rig = fault_rig(drop_stops=1)
    d, n, stops = rig.driver, len(rig.logs), rig.port.written.count('CSTOP3')
    rig.tick(9)
    assert d.status.stop_resends == 0 and d.status.stop_confirmed is False
    assert d.condition()[0] is Cause.BASE_FAULT
    rig.tick()                          # stop_confirm_s (0.5 s) after the stop: turning
    assert d.status.stop_resends == 1 and rig.port.written.count('CSTOP3') == stops + 1
    assert rig.logs[n:] == [(Level.ERROR, 'stop not confirmed: GSTATE 2 (overload on the left '
                             'motor), wheels at 98.46 rad/s 0.50 s after the stop; stop sent '
                             'again (1); the base reports a fault',
                             Cause.FAULT_STOP_UNCONFIRMED)]
    assert d.condition() == (Cause.FAULT_STOP_UNCONFIRMED, 'stop not confirmed (1 sent again)')
    assert d.status.stop_confirmed is False
    rig.tick(9)
    assert len(rig.logs) == n + 1, 'nothing more until the resent stop is checked'
    rig.tick()
    assert rig.port.cv == (0, 0) and d.status.stop_resends == 1
    assert rig.logs[-1] == (Level.ERROR, 'stop confirmed during the base fault: wheels at '
                            '0.00 rad/s, GSTATE 2 (overload on the left motor)',
                            Cause.BASE_FAULT)
    assert d.status.stop_confirmed is True
    assert d.condition() == (Cause.BASE_FAULT, 'blocked: base fault: overload on the left '
                                               'motor (GSTATE 2); stop confirmed')
    rig.tick(40)
    assert len(rig.logs) == n + 2, 'a confirmed stop is said once'
    assert d.command(4.0, 4.0, 0.0, rig.t, 0.01).refused


def test_a_stop_never_taken_during_a_base_fault_escalates_to_stop_failed():
    rig = fault_rig(drop_stops=100, state=BaseState.UNDER_VOLTAGE)
    rig.tick(60)
    causes = [c for c in rig.causes() if c in (Cause.FAULT_STOP_UNCONFIRMED,
                                               Cause.STOP_FAILED)]
    assert causes[:4] == [Cause.FAULT_STOP_UNCONFIRMED] * 3 + [Cause.STOP_FAILED]
    assert rig.driver.condition()[0] is Cause.STOP_FAILED
    assert rig.driver.status.stop_confirmed is False


def test_a_stop_confirmed_without_a_fault_is_not_said_and_driving_unconfirms_it():
    rig = ready(Rig())
    d = rig.driver
    assert d.status.stop_confirmed is False
    rig.command()
    rig.command(stop_degree=1.0)
    n = len(rig.logs)
    rig.tick(9)
    assert d.status.stop_confirmed is False
    rig.tick(11)
    assert d.status.stop_confirmed is True and len(rig.logs) == n, 'a routine stop: no line'
    assert d.condition() == (Cause.STOP_REQUESTED, 'stop requested (stop_degree 1.00)')
    rig.command()
    assert d.status.stop_confirmed is False
    rig.command(stop_degree=1.0)
    rig.tick(11)
    assert d.status.stop_confirmed is True
    rig.port.cv = (55, 55)              # the stopped base turns again (pushed, a firmware bug)
    rig.tick()
    assert d.status.stop_confirmed is False and d.status.stop_resends == 1
    assert d.condition() == (Cause.STOP_UNCONFIRMED, 'stop not confirmed (1 sent again)')


def test_a_reconnect_forgets_the_last_confirmed_stop():
    rig = ready(Rig())
    rig.tick(11)
    assert rig.driver.status.stop_confirmed is True
    rig.driver.shutdown()               # the port closed: reconnect at the next tick
    rig.tick()
    assert rig.driver.status.connected and rig.driver.status.reconnect_attempts == 2
    assert rig.driver.status.stop_confirmed is False
    rig.tick(11)
    assert rig.driver.status.stop_confirmed is True


# --- stops that do not take ------------------------------------------------------------
def test_a_lost_stop_is_resent_while_the_base_still_runs_then_escalates():
    rig = ready()
    rig.command()
    rig.port.drop_stops = 10
    rig.command(stop_degree=1.0)
    rig.tick(9)
    assert rig.driver.status.stop_resends == 0, 'within stop_confirm_s the base may decelerate'
    rig.tick(2)
    assert rig.driver.status.stop_resends == 1
    assert rig.logs[-1][2] is Cause.STOP_UNCONFIRMED and rig.logs[-1][0] is Level.WARN
    assert 'stop not confirmed' in rig.logs[-1][1]
    rig.tick(40)
    assert rig.driver.status.stop_resends >= 4
    assert Cause.STOP_FAILED in rig.causes()
    assert rig.driver.condition()[0] is Cause.STOP_FAILED
    rig.port.drop_stops = 0
    rig.tick(12)
    assert rig.port.cv == (0, 0) and rig.driver.condition()[0] is not Cause.STOP_FAILED


def lost_stop_rig(config=CONFIG):
    rig = ready(Rig(config))
    rig.command()
    rig.port.drop_stops = 100
    rig.command(stop_degree=1.0)
    return rig


def test_stop_failed_comes_after_max_failures_resends():
    rig = lost_stop_rig()
    resends = []
    for _ in range(60):
        rig.tick()
        if rig.driver.status.stop_resends > len(resends):
            resends.append(rig.logs[-1])
    unconfirmed = [r for r in resends if r[2] is Cause.STOP_UNCONFIRMED]
    assert [r[2] for r in resends[:4]] == [Cause.STOP_UNCONFIRMED] * 3 + [Cause.STOP_FAILED]
    assert unconfirmed[0][1].startswith('stop not confirmed: GSTATE 7 (running), wheels at ')
    assert unconfirmed[0][1].endswith('0.50 s after the stop; stop sent again (1)')
    assert resends[3][1].endswith('stop sent again (4): the base does not stop; use the '
                                  'hardware e-stop')
    assert rig.driver.condition() == (Cause.STOP_FAILED, f'the base does not stop '
                                      f'({rig.driver.status.stop_resends} stops sent)')


def test_three_resends_are_not_yet_stop_failed():
    rig = lost_stop_rig()
    while rig.driver.status.stop_resends < 3:
        rig.tick()
    assert rig.driver.condition()[0] is not Cause.STOP_FAILED
    assert Cause.STOP_FAILED not in [c for _, _, c in rig.logs]


def test_a_confirmed_stop_resets_the_resend_count():
    rig = lost_stop_rig()
    while rig.driver.status.stop_resends < 2:
        rig.tick()
    first = rig.texts(Cause.STOP_UNCONFIRMED)
    rig.port.drop_stops = 0
    rig.tick(25)                        # the third resend takes; the stop is confirmed
    rig.command()
    rig.port.drop_stops = 100
    rig.command(stop_degree=1.0)
    while rig.driver.status.stop_resends < 5:
        rig.tick()
    again = rig.texts(Cause.STOP_UNCONFIRMED)[len(first):]
    assert [t.rsplit('(', 1)[1] for t in again] == ['3)', '1)', '2)']
    assert again[1] == first[0], 'the same words, logged again'


def test_the_same_unconfirmed_stop_after_a_confirmed_one_is_logged_again():
    rig = ready()
    for _ in range(2):
        rig.command()
        rig.tick(2)
        rig.port.drop_stops = 1
        rig.command(stop_degree=1.0)
        rig.tick(30)
    texts = rig.texts(Cause.STOP_UNCONFIRMED)
    assert len(texts) == 2 and texts[0] == texts[1] and texts[0].endswith('again (1)')


def test_running_with_still_wheels_is_not_a_confirmed_stop():
    rig = ready()
    rig.command(stop_degree=1.0)
    rig.port.state = BaseState.RUNNING
    rig.tick(11)
    assert rig.driver.status.stop_resends == 1
    assert rig.driver.wheel_radps == (0.0, 0.0)


def test_wheels_at_exactly_the_tolerance_count_as_stopped():
    probe = lost_stop_rig()
    probe.tick(11)
    speed = max(abs(w) for w in probe.driver.wheel_radps)
    assert speed > 0 and probe.driver.status.stop_resends == 1
    rig = lost_stop_rig(dataclasses.replace(CONFIG, stop_speed_tolerance_radps=speed))
    rig.port.state = BaseState.NORMAL
    rig.tick(11)
    assert rig.driver.status.stop_resends == 0


def test_a_resend_that_cannot_be_written_loses_the_link():
    rig = lost_stop_rig()
    rig.tick(9)
    rig.port.fail_stops = 1
    rig.tick(2)
    assert rig.driver.status.connected is False
    assert 'write failed: stop write failed' in rig.logs[-1][1]


# --- the encoders ----------------------------------------------------------------------
def test_wheel_speeds_come_from_the_encoders_over_the_read_interval():
    rig = ready()
    rig.command()                       # 55 CV both wheels: 100 x 55 counts a request
    rig.tick()
    per_rad = rig.driver.config.geometry.counts_per_wheel_rad
    want = 100 * 55 / per_rad / 0.05
    assert rig.driver.wheel_radps == pytest.approx((want, want), rel=1e-9)
    assert rig.driver.odometry_time_s == rig.t
    assert rig.driver.status.base_state is BaseState.RUNNING


def test_the_first_read_after_connecting_keeps_the_wheels_at_rest():
    rig = Rig()
    rig.driver.odometry.v_mps = 0.3     # left over from before a reconnect
    rig.tick()
    assert rig.driver.wheel_radps == (0.0, 0.0)
    rig.tick()
    assert rig.driver.wheel_radps == (0.0, 0.0), 'the stopped base reads zero speed'


# --- the grip, stalls and shutdown ------------------------------------------------------
def test_the_grip_heartbeat_gates_motion_and_its_silence_is_an_error():
    rig = ready(Rig(dataclasses.replace(CONFIG, grip_check=True, grip_timeout_s=0.5)))
    assert rig.command().cause is Cause.GRIP_WAITING
    rig.driver.grip(True, rig.t)
    assert not rig.command().refused
    n = len(rig.port.written)
    rig.driver.grip(False, rig.t)
    assert rig.port.written[n] == 'CSTOP3'
    assert rig.logs[-1][2] is Cause.GRIP_RELEASED or Cause.GRIP_RELEASED in rig.causes()
    rig.driver.grip(True, rig.t)
    rig.command()
    rig.tick(5)
    rig.command()
    assert rig.port.cv == (55, 55)
    rig.tick(6)
    assert rig.driver.gate.blocked('grip') is Cause.GRIP_STALE
    assert rig.port.cv == (0, 0) and Cause.GRIP_STALE.level is Level.ERROR


def test_grip_heartbeats_keep_a_moving_base_moving_and_a_release_blocked():
    rig = ready(Rig(dataclasses.replace(CONFIG, grip_check=True)))
    rig.driver.grip(True, rig.t)
    assert rig.texts(Cause.WAITING)[-1] == 'grip back; waiting for a fresh command'
    rig.command()
    for _ in range(5):
        rig.driver.grip(True, rig.t)
        rig.tick()
    assert rig.port.cv == (55, 55) and rig.driver.gate.blocked('grip') is None
    rig.driver.grip(False, rig.t)
    assert rig.logs[-1] == (Level.WARN, 'grip released: the user let go of the handle; base '
                            'stopped, commands refused', Cause.GRIP_RELEASED)
    rig.driver.grip(False, rig.t)
    assert rig.driver.gate.blocked('grip') is Cause.GRIP_RELEASED
    assert rig.command().refused


def test_the_grip_goes_stale_after_exactly_its_timeout_and_once():
    rig = ready(Rig(dataclasses.replace(CONFIG, grip_check=True, grip_timeout_s=0.5)))
    rig.t = 1.0
    rig.driver.grip(True, 1.0)
    rig.driver.tick(1.5)
    assert rig.driver.gate.blocked('grip') is None
    rig.driver.tick(1.55)
    assert rig.driver.gate.blocked('grip') is Cause.GRIP_STALE
    text = ('grip heartbeat stale: nothing on handle/grip for 0.55 s (limit 0.50 s); the '
            'handle node died or stalled')
    assert rig.logs[-1] == (Level.ERROR, text + '; base stopped, commands refused',
                            Cause.GRIP_STALE)
    rig.driver.tick(1.6)
    rig.driver.tick(1.65)
    assert rig.driver.condition() == (Cause.GRIP_STALE, 'blocked: ' + text)
    assert len(rig.texts(Cause.GRIP_STALE)) == 1


def test_a_stalled_control_loop_is_an_error_and_stops_until_a_fresh_command():
    rig = ready()
    rig.command()
    rig.tick(dt=1.0)
    assert rig.causes()[-1] is Cause.CONTROL_STALL and rig.port.written[-3] == 'CSTOP3'
    assert rig.driver.condition()[0] is Cause.CONTROL_STALL
    rig.command()
    assert rig.port.cv == (55, 55)


def test_stalls_are_counted_logged_every_time_and_named():
    rig = ready()
    rig.command()
    rig.t += 1.0
    rig.driver.tick(rig.t)
    rig.command()
    rig.t += 1.0
    rig.driver.tick(rig.t)
    stalls = rig.texts(Cause.CONTROL_STALL)
    text = ('control loop stalled for 1.00 s (the supervisor stops the base after 0.30 s); '
            'stopped until a fresh command')
    assert stalls == [text, text]
    assert rig.driver.status.stalls == 2


def test_a_tick_gap_of_exactly_the_supervisor_timeout_is_not_a_stall():
    rig = ready(Rig(dataclasses.replace(CONFIG, supervisor_timeout_s=0.25)))
    rig.command()
    rig.driver.tick(1.0)
    rig.driver.tick(1.25)
    assert rig.driver.status.stalls == 1, 'only the jump from the rig clock to 1.0'
    rig.driver.tick(1.5000001)
    assert rig.driver.status.stalls == 2


def test_shutdown_stops_closes_and_is_idempotent():
    rig = ready()
    rig.command()
    rig.driver.shutdown()
    assert rig.port.written[-1] == 'CSTOP3' and rig.port.closed and rig.supervisors[0].closed
    rig.driver.shutdown()
    assert rig.port.written[-1] == 'CSTOP3'


def test_shutdown_says_what_it_did_and_leaves_the_driver_disconnected():
    rig = ready()
    rig.driver.shutdown()
    assert rig.logs[-1] == (Level.OK, 'shutdown: stop sent to the base', Cause.SHUTDOWN)
    assert rig.driver.status.connected is False
    rig = ready()
    rig.port.fail_stops = 1
    rig.driver.shutdown()
    assert rig.logs[-1] == (Level.ERROR, 'shutdown: could not send stop: write failed: stop '
                            'write failed', Cause.LINK_LOST)
    assert rig.driver.status.connected is False and rig.port.closed


# --- configuration -----------------------------------------------------------------------
@pytest.mark.parametrize('change, needle', [
    ({'geometry': dataclasses.replace(CONFIG.geometry, gear_ratio=0.0)}, 'gear_ratio'),
    ({'geometry': dataclasses.replace(CONFIG.geometry, gear_ratio=math.nan)}, 'gear_ratio'),
    ({'geometry': dataclasses.replace(CONFIG.geometry, wheel_radius_m=-0.07)}, 'wheel_radius'),
    ({'left_sign': 0}, 'left_sign'), ({'right_sign': 2}, 'right_sign'),
    ({'limits': CommandLimits(max_wheel_radps=math.nan)}, 'max_wheel_radps'),
    ({'limits': CommandLimits(max_wheel_radps=12.0, reject_wheel_radps=10.0)},
     'reject_wheel_radps'),
    ({'limits': CommandLimits(command_timeout_s=0.0)}, 'command_timeout_s'),
    ({'limits': CommandLimits(stamp_tolerance_s=-1.0)}, 'stamp_tolerance_s'),
    ({'reply_timeout_s': -0.1}, 'reply_timeout_s'), ({'max_failures': 0}, 'max_failures'),
    ({'grip_timeout_s': math.inf}, 'grip_timeout_s'),
    ({'supervisor_timeout_s': 0.05}, 'supervisor_timeout_s'),
])
def test_invalid_parameters_are_refused_with_one_line_naming_them(change, needle):
    with pytest.raises(ConfigError) as err:
        StellaB2Driver(dataclasses.replace(CONFIG, **change), print, supervise=None)
    assert needle in str(err.value) and '\n' not in str(err.value)


POSITIVE = ['wheel_radius_m', 'wheelbase_m', 'gear_ratio', 'encoder_counts_per_motor_rev',
            'max_wheel_radps', 'reject_wheel_radps', 'command_timeout_s', 'reply_timeout_s',
            'reconnect_min_s', 'reconnect_max_s', 'stop_confirm_s',
            'stop_speed_tolerance_radps', 'supervisor_timeout_s', 'control_period_s',
            'grip_timeout_s', 'escalate_window_s', 'quiet_period_s']


def with_field(name, value, config=CONFIG):
    for part in ('geometry', 'limits', 'health'):
        sub = getattr(config, part)
        if name in {f.name for f in dataclasses.fields(sub)}:
            return dataclasses.replace(config, **{part: dataclasses.replace(sub, **{name: value})})
    return dataclasses.replace(config, **{name: value})


@pytest.mark.parametrize('name', POSITIVE)
def test_each_positive_parameter_is_named_by_its_own_name(name):
    assert with_field(name, 0).problems()[0] == f'{name} must be a finite number > 0 (got 0)'


@pytest.mark.parametrize('name', ['max_failures', 'recover_exchanges', 'escalate_faults'])
def test_each_count_is_named_and_one_is_enough(name):
    assert with_field(name, 0).problems() == [f'{name} must be an integer >= 1 (got 0)']
    assert with_field(name, 1).problems() == []


@pytest.mark.parametrize('name', ['left_sign', 'right_sign'])
def test_each_sign_is_named(name):
    assert with_field(name, 0).problems() == [f'{name} must be +1 or -1 (got 0)']


def test_stamp_tolerance_and_stop_threshold_bounds():
    assert with_field('stamp_tolerance_s', 0.0).problems() == []
    assert with_field('stamp_tolerance_s', math.inf).problems() == [
        'stamp_tolerance_s must be a finite number >= 0 (got inf)']
    for ok in (0, 0.0, 1, 1.0):
        assert with_field('stop_threshold', ok).problems() == []
    for bad in (1.5, 2, -0.1, '0.5'):
        assert with_field('stop_threshold', bad).problems() == [
            f'stop_threshold must be within [0, 1] (got {bad!r})']


def test_cross_checks_allow_equality_and_say_what_is_wrong():
    equal = with_field('reject_wheel_radps', 5.0)
    assert equal.problems() == []
    assert with_field('reconnect_max_s', CONFIG.reconnect_min_s).problems() == []
    assert with_field('reconnect_max_s', 0.25).problems() == [
        'reconnect_max_s (0.25) must not be below reconnect_min_s (0.5)']
    one_cv = with_field('max_wheel_radps', 1.0, with_field('gear_ratio', 1.0))
    assert one_cv.problems() == []
    assert with_field('max_wheel_radps', 1.5, with_field('gear_ratio', 1.0)).problems() == []
    assert with_field('max_wheel_radps', 0.05).problems() == [
        'max_wheel_radps x gear_ratio (0.686) is below one CV unit: the base could never move']


def test_the_supervisor_timeout_must_exceed_a_slow_tick():
    slowest = CONFIG.control_period_s + CONFIG.reply_timeout_s
    assert with_field('supervisor_timeout_s', slowest).problems() == [
        f'supervisor_timeout_s ({slowest}) must exceed a control period plus a reply timeout '
        f'({slowest:.3f} s), or a slow exchange would read as a frozen driver']


def test_config_error_lists_every_problem_on_one_line():
    config = with_field('left_sign', 0, with_field('max_failures', 0))
    with pytest.raises(ConfigError) as err:
        StellaB2Driver(config, print, supervise=None)
    assert str(err.value) == ('invalid stella_b2_driver parameters: left_sign must be +1 or -1 '
                              '(got 0); max_failures must be an integer >= 1 (got 0)')
