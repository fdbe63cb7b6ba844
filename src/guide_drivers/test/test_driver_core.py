"""The B2 driver's pure core against an in-memory controller, on a hand-driven clock."""

import dataclasses
import math

import pytest

from guide_common.command import CommandLimits
from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.causes import Cause, Level
from guide_drivers.stella_b2.driver import ConfigError, DriverConfig, StellaB2Driver
from guide_drivers.stella_b2.health import HealthConfig
from guide_drivers.stella_b2.protocol import BaseState, FrameDecoder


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
        self.drop_stops = 0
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

    def read(self, n):
        out = bytes(self._replies[:n])
        del self._replies[:n]
        return out

    def _state(self):
        if self.state is not None:
            return self.state
        return BaseState.RUNNING if any(self.cv) else BaseState.NORMAL

    def write(self, data):
        for payload in self._decoder.feed(data):
            self.written.append(payload)
            cmd = protocol.parse_command(payload)
            if cmd.name == 'CSTOP':
                if self.drop_stops:
                    self.drop_stops -= 1
                else:
                    self.cv = (0, 0)
                continue
            if cmd.name == 'CV':
                self.cv = (cmd.right_cv, cmd.left_cv)
            self.counts = [c + 100 * v for c, v in zip(self.counts, self.cv)]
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
    def __init__(self):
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
    def __init__(self, config=CONFIG):
        self.port = FakePort()
        self.supervisors = []
        self.logs = []
        self.t = 0.0
        self.driver = StellaB2Driver(config, lambda level, text, cause: self.logs.append(
            (level, text, cause)), open_port=lambda *_: self.port, supervise=self._supervise)
        assert self.driver.connect(self.t)

    def _supervise(self, port, config):
        self.supervisors.append(Supervisor())
        return self.supervisors[-1]

    def tick(self, n=1, dt=0.05):
        for _ in range(n):
            self.t += dt
            self.driver.tick(self.t)

    def command(self, left=4.0, right=4.0, stop_degree=0.0, age=0.01):
        return self.driver.command(left, right, stop_degree, self.t, age)

    def causes(self):
        return [cause for _, _, cause in self.logs]

    def frames_since(self, n):
        return self.port.written[n:]


def ready(rig=None):
    rig = rig or Rig()
    rig.tick(3)
    return rig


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


def test_signs_and_the_wire_clamp_shape_the_cv_fields():
    rig = ready(Rig(dataclasses.replace(CONFIG, right_sign=-1)))
    rig.command(left=5.0, right=5.0)
    assert rig.port.written[-1] == 'CVB068F068E', 'right sign -1; 5 rad/s clamps to 68 CV'
    rig.command(left=7.0, right=-7.0)
    assert rig.port.written[-1] == 'CVF068F068E', 'right -7 x sign -1, clamped: +68'
    assert rig.logs[-1][2] is Cause.CLAMPED and rig.logs[-1][0] is Level.WARN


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


def test_a_stale_command_is_refused_with_a_warning_and_stops_the_base():
    rig = ready()
    rig.command()
    n = len(rig.port.written)
    d = rig.command(age=10.0)
    assert d.refused and d.cause is Cause.STALE_COMMAND
    assert 'CSTOP3' in rig.frames_since(n)
    assert rig.logs[-1][:1] == (Level.WARN,) or Cause.STALE_COMMAND in rig.causes()
    assert not rig.command(age=0.3).refused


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


def test_three_failures_in_a_row_reopen_the_port():
    rig = ready()
    rig.port.garbage_every = 1
    rig.tick(3)
    assert not rig.driver.status.connected and rig.port.closed
    assert rig.supervisors[0].closed
    assert rig.causes()[-1] is Cause.LINK_LOST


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


def test_a_stalled_control_loop_is_an_error_and_stops_until_a_fresh_command():
    rig = ready()
    rig.command()
    rig.tick(dt=1.0)
    assert rig.causes()[-1] is Cause.CONTROL_STALL and rig.port.written[-3] == 'CSTOP3'
    assert rig.driver.condition()[0] is Cause.CONTROL_STALL
    rig.command()
    assert rig.port.cv == (55, 55)


def test_shutdown_stops_closes_and_is_idempotent():
    rig = ready()
    rig.command()
    rig.driver.shutdown()
    assert rig.port.written[-1] == 'CSTOP3' and rig.port.closed and rig.supervisors[0].closed
    rig.driver.shutdown()
    assert rig.port.written[-1] == 'CSTOP3'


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
