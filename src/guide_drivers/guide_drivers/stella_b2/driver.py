"""The Stella B2 wheel driver's core: commands in, serial exchanges out, odometry back.

Transport-agnostic and rclpy-free: the node calls command(), grip() and tick()
with monotonic seconds and publishes what comes back. The command rules live
in CommandGate, the link's trust in LinkHealth; this module adds the link's
faults (no reply, garbage, base fault codes, a lost port), the reconnect with
back-off, the check that a stop took effect, the grip deadman's heartbeat,
and the supervisor process that stops the base if this one freezes or dies.
"""

from dataclasses import dataclass, field
import math

from guide_common.command import CommandLimits
from guide_common.diff_drive import DiffDriveGeometry, wheel_speeds
from guide_common.params import ParameterError
from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.causes import Cause, Level
from guide_drivers.stella_b2.health import HealthConfig, LinkHealth
from guide_drivers.stella_b2.kinematics import EncoderOdometry
from guide_drivers.stella_b2.link import B2Link, LinkError, LinkLost
from guide_drivers.stella_b2.protocol import BaseState, StopMode
from guide_drivers.stella_b2.safety import CommandGate, Decision
from guide_drivers.stella_b2.units import cv_limit, wheel_to_cv

__all__ = ['Cause', 'ConfigError', 'DriverConfig', 'Level', 'StellaB2Driver']


class ConfigError(ParameterError):
    """Parameters the driver refuses to start with (a node's ParameterError, one line)."""


@dataclass
class DriverConfig:
    port: str = '/dev/ttyUSB0'
    baud: int = 115200
    geometry: DiffDriveGeometry = field(default_factory=DiffDriveGeometry)
    left_sign: int = 1
    """+1 when a positive CV on the left motor drives the robot forward."""
    right_sign: int = 1
    limits: CommandLimits = field(default_factory=CommandLimits)
    reply_timeout_s: float = 0.1
    max_failures: int = 3
    """Consecutive failed exchanges after which the port is reopened; also the stop resends
    after which an unconfirmed stop is an ERROR."""
    reconnect_min_s: float = 0.5
    reconnect_max_s: float = 5.0
    stop_mode: StopMode = StopMode.DECELERATE
    health: HealthConfig = field(default_factory=HealthConfig)
    stop_confirm_s: float = 0.5
    """After a stop, how long the base may still run (decelerating) before the stop is resent."""
    stop_speed_tolerance_radps: float = 0.2
    """Wheel speed (from the encoders) below which the base counts as stopped, rad/s."""
    supervisor_timeout_s: float = 0.3
    """Heartbeat silence after which the supervisor process stops the base, s."""
    control_period_s: float = 0.05
    grip_check: bool = True
    grip_timeout_s: float = 0.5
    """Grip heartbeat silence after which the grip counts as lost, s."""

    def problems(self) -> list[str]:
        """Every parameter the driver cannot run with, one phrase each."""
        out = []

        def positive(name, value):
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                out.append(f'{name} must be a finite number > 0 (got {value!r})')

        g, lim, h = self.geometry, self.limits, self.health
        for name, value in (('wheel_radius_m', g.wheel_radius_m),
                            ('wheelbase_m', g.wheelbase_m), ('gear_ratio', g.gear_ratio),
                            ('encoder_counts_per_motor_rev', g.encoder_counts_per_motor_rev),
                            ('reply_timeout_s', self.reply_timeout_s),
                            ('reconnect_min_s', self.reconnect_min_s),
                            ('reconnect_max_s', self.reconnect_max_s),
                            ('stop_confirm_s', self.stop_confirm_s),
                            ('stop_speed_tolerance_radps', self.stop_speed_tolerance_radps),
                            ('supervisor_timeout_s', self.supervisor_timeout_s),
                            ('control_period_s', self.control_period_s),
                            ('grip_timeout_s', self.grip_timeout_s),
                            ('escalate_window_s', h.escalate_window_s),
                            ('quiet_period_s', h.quiet_period_s)):
            positive(name, value)
        for name, value in (('left_sign', self.left_sign), ('right_sign', self.right_sign)):
            if value not in (1, -1):
                out.append(f'{name} must be +1 or -1 (got {value!r})')
        for name, value in (('max_failures', self.max_failures),
                            ('recover_exchanges', h.recover_exchanges),
                            ('escalate_faults', h.escalate_faults)):
            if not isinstance(value, int) or value < 1:
                out.append(f'{name} must be an integer >= 1 (got {value!r})')
        out.extend(lim.problems())
        if out:
            return out
        if self.reconnect_max_s < self.reconnect_min_s:
            out.append(f'reconnect_max_s ({self.reconnect_max_s}) must not be below '
                       f'reconnect_min_s ({self.reconnect_min_s})')
        if cv_limit(lim.max_wheel_radps, g.gear_ratio) < 1:
            out.append(f'max_wheel_radps x gear_ratio ({lim.max_wheel_radps * g.gear_ratio:.3f})'
                       f' is below one CV unit: the base could never move')
        slowest_tick = self.control_period_s + self.reply_timeout_s
        if self.supervisor_timeout_s <= slowest_tick:
            out.append(f'supervisor_timeout_s ({self.supervisor_timeout_s}) must exceed a '
                       f'control period plus a reply timeout ({slowest_tick:.3f} s), or a slow '
                       f'exchange would read as a frozen driver')
        return out


def open_serial(port: str, baud: int):
    """Open a port with pyserial, 8N1, no flow control (the B2's settings)."""
    import serial

    return serial.Serial(port, baudrate=baud, bytesize=serial.EIGHTBITS,
                         parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE,
                         timeout=0.005, write_timeout=0.5, exclusive=True)


def start_supervisor(port, config: DriverConfig):
    """Start the stop of last resort, holding this port's file descriptor."""
    from guide_drivers.stella_b2.supervisor import SupervisorHandle

    return SupervisorHandle(port.fileno(), protocol.stop_command(config.stop_mode),
                            config.supervisor_timeout_s)


@dataclass
class DriverStatus:
    connected: bool = False
    base_state: BaseState | None = None
    last_reason: str = ''
    last_cause: Cause = Cause.NONE
    consecutive_failures: int = 0
    total_failures: int = 0
    refusals: int = 0
    reconnect_attempts: int = 0
    clamps: int = 0
    stop_resends: int = 0
    stalls: int = 0
    stop_confirmed: bool = False
    """The last stop took: the base at rest stop_confirm_s after it (fault or not); False
    while driving, before the check and while the stop is being resent."""


class StellaB2Driver:
    """One B2 base behind a serial port.

    log(level, text, cause) receives every refusal, stop and fault as a sentence.
    supervise(port, config) starts the supervisor for a newly opened port and
    returns its handle (beat(), close()), or is None to run without one.
    """

    def __init__(self, config: DriverConfig, log, open_port=open_serial,
                 supervise=start_supervisor):
        problems = config.problems()
        if problems:
            raise ConfigError('invalid stella_b2_driver parameters: ' + '; '.join(problems))
        self.config = config
        self.log = log
        self._open_port = open_port
        self._supervise = supervise
        self.gate = CommandGate(config.limits)
        self.health = LinkHealth(config.health)
        self.odometry = EncoderOdometry(config.geometry, config.left_sign, config.right_sign)
        self.status = DriverStatus()
        self._limit_cv = cv_limit(config.limits.max_wheel_radps, config.geometry.gear_ratio)
        self._port = None
        self._link = None
        self.supervisor = None
        self._stop_sent_s = None
        """When the last stop frame went out; None while driving."""
        self._stop_retries = 0
        self._next_retry_s = 0.0
        self._backoff_s = config.reconnect_min_s
        self._last_read_s = None
        self._last_tick_s = None
        self._grip_s = None
        self.wheel_radps = (0.0, 0.0)
        """Left, right wheel speed from the last two encoder reads, rad/s."""
        self.odometry_time_s = None
        """Monotonic time of the encoder read behind odometry.pose (None before the first)."""
        self._last_reason = ''
        if config.grip_check:
            self.gate.block(Cause.GRIP_WAITING, 'no grip heartbeat on handle/grip yet')

    # --- connection ------------------------------------------------------------
    def connect(self, now_s: float) -> bool:
        """Open the port, start its supervisor and stop the base; a new link never moves."""
        self.status.reconnect_attempts += 1
        try:
            self._port = self._open_port(self.config.port, self.config.baud)
            self._link = B2Link(self._port, self.config.reply_timeout_s)
            self._link.stop(self.config.stop_mode)
            self._stop_sent_s = now_s
            if self._supervise is not None:
                self.supervisor = self._supervise(self._port, self.config)
        except Exception as err:
            self._close_port()
            self._next_retry_s = now_s + self._backoff_s
            self._say(Cause.LINK_LOST, f'cannot open {self.config.port}: {err}; retrying in '
                      f'{self._backoff_s:.1f} s')
            self._backoff_s = min(2.0 * self._backoff_s, self.config.reconnect_max_s)
            return False
        self.status.connected = True
        self.status.stop_confirmed = False
        self.status.consecutive_failures = 0
        self._backoff_s = self.config.reconnect_min_s
        self.odometry.reset_counts()
        self.wheel_radps = (0.0, 0.0)
        self._last_read_s = None
        self.health.new_link()
        self.gate.block(Cause.LINK_UNVERIFIED, f'link not verified yet (needs '
                        f'{self.config.health.recover_exchanges} good exchanges in a row)')
        self._say(Cause.NONE, f'connected to the B2 on {self.config.port}; base stopped')
        return True

    def _close_port(self):
        port, self._port, self._link = self._port, None, None
        supervisor, self.supervisor = self.supervisor, None
        if port is not None:
            try:
                port.close()
            except Exception:
                pass
        if supervisor is not None:
            supervisor.close()

    def _lost(self, now_s: float, reason: str):
        self._close_port()
        self.status.connected = False
        self.health.fault(now_s)
        self.gate.block(Cause.LINK_LOST, f'connection lost ({reason})')
        self._next_retry_s = now_s + self._backoff_s
        self._say(Cause.LINK_LOST, f'lost the B2 on {self.config.port}: {reason}; reconnecting '
                  f'in {self._backoff_s:.1f} s; the base stays stopped until a fresh command')

    # --- commands, grip and ticks -------------------------------------------------
    def command(self, left_radps, right_radps, stop_degree, now_s: float,
                stamp_age_s: float | None = None) -> Decision:
        """Take one wheel command and send it to the base at once."""
        self._check_stall(now_s)
        self._check_grip(now_s)
        decision = self.gate.on_command(left_radps, right_radps, stop_degree, now_s,
                                        stamp_age_s)
        if decision.refused:
            self.status.refusals += 1
        if decision.clamped:
            self.status.clamps += 1
        if decision.reason:
            # A refusal while blocked repeats the block's text: logged once, not per command.
            own = decision.cause.group == '' or not decision.refused
            self._say(decision.cause, decision.reason,
                      force=own and (decision.refused or decision.clamped))
        self.tick(now_s)
        return decision

    def grip(self, gripped: bool, now_s: float):
        """One grip heartbeat from the handle: True while the user holds it."""
        self._grip_s = now_s
        held = self.gate.blocked('grip')
        if gripped and held is not None:
            self._unblock('grip', 'grip back; waiting for a fresh command')
        elif not gripped and held is not Cause.GRIP_RELEASED:
            self.block(Cause.GRIP_RELEASED, 'grip released: the user let go of the handle')
            self.tick(now_s)

    def _check_grip(self, now_s: float):
        if not self.config.grip_check or self._grip_s is None:
            return
        silent = now_s - self._grip_s
        if silent > self.config.grip_timeout_s and self.gate.blocked('grip') is not \
                Cause.GRIP_STALE:
            self.block(Cause.GRIP_STALE, f'grip heartbeat stale: nothing on handle/grip for '
                       f'{silent:.2f} s (limit {self.config.grip_timeout_s:.2f} s); the handle '
                       f'node died or stalled')

    def _check_stall(self, now_s: float):
        last, self._last_tick_s = self._last_tick_s, now_s
        if last is None or now_s - last <= self.config.supervisor_timeout_s:
            return
        self.status.stalls += 1
        self._stop_sent_s = None
        self.gate.stop(Cause.CONTROL_STALL, f'control loop stalled for {now_s - last:.2f} s '
                       f'(the supervisor stops the base after '
                       f'{self.config.supervisor_timeout_s:.2f} s); stopped until a fresh '
                       f'command')
        self._say(Cause.CONTROL_STALL, self.gate.target.reason, force=True)

    def tick(self, now_s: float):
        """One control exchange: drive or stop, read encoders and state."""
        if self.supervisor is not None:
            self.supervisor.beat()
        self._check_stall(now_s)
        self._check_grip(now_s)
        if not self.status.connected:
            if now_s >= self._next_retry_s:
                self.connect(now_s)
            return
        decision = self.gate.tick(now_s)
        if not decision.move and decision.reason and decision.reason != self._last_reason \
                and decision.cause is Cause.WATCHDOG:
            self._say(decision.cause, decision.reason)
        try:
            if decision.move:
                g, c = self.config.geometry, self.config
                reply = self._link.drive(
                    wheel_to_cv(decision.right_radps, g.gear_ratio, c.right_sign,
                                self._limit_cv),
                    wheel_to_cv(decision.left_radps, g.gear_ratio, c.left_sign,
                                self._limit_cv))
                self._stop_sent_s = None
                self.status.stop_confirmed = False
                state = reply.state
            else:
                if self._stop_sent_s is None:
                    self._link.stop(self.config.stop_mode)
                    self._stop_sent_s = now_s
                reply = self._link.encoders()
                state = self._link.state()
        except LinkLost as err:
            self._lost(now_s, str(err))
            return
        except LinkError as err:
            self._failed(now_s, str(err))
            return
        self.status.consecutive_failures = 0
        self.health.good(now_s)
        if self.gate.blocked('link') is not None and self.health.trusted():
            self._unblock('link', f'link healthy again ({self.health.good_in_a_row} good '
                          f'exchanges in a row); waiting for a fresh command')
        self._on_reply(reply, state, now_s)
        if self.status.connected:
            # Every stop is checked, one sent for a base fault too (an overloaded base may
            # still turn); while driving no stop is pending, so this returns at once.
            self._verify_stop(state, now_s)

    def _failed(self, now_s: float, reason: str):
        self.status.consecutive_failures += 1
        self.status.total_failures += 1
        h = self.config.health
        if self.health.fault(now_s):
            self.block(Cause.LINK_ESCALATED, f'repeated link faults ({h.escalate_faults} '
                       f'within {h.escalate_window_s:.0f} s), last: {reason}; stopped until '
                       f'{h.quiet_period_s:.1f} s pass without a fault')
        else:
            self.block(Cause.LINK_FAULT, f'link fault: {reason}')
        self._say(self.gate.blocked('link'), f'failed exchange '
                  f'({self.status.consecutive_failures}/{self.config.max_failures} before '
                  f'reconnecting): {reason}', force=True)
        try:
            self._link.stop(self.config.stop_mode)
            self._stop_sent_s = now_s
        except LinkLost as err:
            self._lost(now_s, str(err))
            return
        if self.status.consecutive_failures >= self.config.max_failures:
            self._lost(now_s, f'{self.status.consecutive_failures} failed exchanges in a row')

    def _on_reply(self, reply, state, now_s: float):
        """Take the reply of one tick: the odometry, and a base fault raised or cleared."""
        dt = 0.0 if self._last_read_s is None else now_s - self._last_read_s
        self._last_read_s = now_s
        self.odometry_time_s = now_s
        self.odometry.update(reply.left_counts, reply.right_counts, dt)
        if dt > 0:
            self.wheel_radps = wheel_speeds(self.odometry.v_mps, self.odometry.w_radps,
                                            self.config.geometry)
        previous = self.status.base_state
        self.status.base_state = state
        if state is not None and state.is_fault:
            if self.gate.blocked('base') is None:
                self.block(Cause.BASE_FAULT, f'base fault: {protocol.STATE_TEXT[state]} '
                           f'(GSTATE {int(state)})')
                try:
                    self._link.stop(self.config.stop_mode)
                    self._stop_sent_s = now_s
                except LinkLost as err:
                    self._lost(now_s, str(err))
            return
        if self.gate.blocked('base') is not None:
            self._unblock('base', f'base fault cleared (was GSTATE {int(previous)}); '
                          f'waiting for a fresh command')

    def _verify_stop(self, state, now_s: float):
        """While stopped, a RUNNING state or turning wheels mean the stop was lost: resend.

        Under a base fault GSTATE shows the fault code, not RUNNING, so the wheels decide; a
        stop confirmed during a fault is said (at the fault's level), one not confirmed is
        an ERROR of its own (FAULT_STOP_UNCONFIRMED).
        """
        if self._stop_sent_s is None or now_s - self._stop_sent_s < self.config.stop_confirm_s:
            return
        speed = max(abs(w) for w in self.wheel_radps)
        if state is not BaseState.RUNNING and speed <= self.config.stop_speed_tolerance_radps:
            if state.is_fault and not self.status.stop_confirmed:
                self._say(Cause.BASE_FAULT, f'stop confirmed during the base fault: wheels at '
                          f'{speed:.2f} rad/s, GSTATE {int(state)} '
                          f'({protocol.STATE_TEXT[state]})')
            self.status.stop_confirmed = True
            self._stop_retries = 0
            return
        self.status.stop_confirmed = False
        self._stop_retries += 1
        self.status.stop_resends += 1
        try:
            self._link.stop(self.config.stop_mode)
            self._stop_sent_s = now_s
        except LinkLost as err:
            self._lost(now_s, str(err))
            return
        what = (f'stop not confirmed: GSTATE {int(state)} ({protocol.STATE_TEXT[state]}), '
                f'wheels at {speed:.2f} rad/s {self.config.stop_confirm_s:.2f} s after the stop;'
                f' stop sent again ({self._stop_retries})')
        if self._stop_retries > self.config.max_failures:
            self._say(Cause.STOP_FAILED, f'{what}: the base does not stop; use the '
                      f'hardware e-stop', force=True)
        elif state.is_fault:
            self._say(Cause.FAULT_STOP_UNCONFIRMED, f'{what}; the base reports a fault',
                      force=True)
        else:
            self._say(Cause.STOP_UNCONFIRMED, what, force=True)

    def block(self, cause: Cause, reason: str):
        """Stop the base and refuse commands until the block of cause.group lifts."""
        changed = self.gate.blocked(cause.group) is not cause
        self.gate.block(cause, reason)
        if changed:
            self._say(cause, f'{reason}; base stopped, commands refused', force=True)

    def _unblock(self, group: str, text: str):
        if self.gate.blocked(group) is None:
            return
        if self.gate.unblock(group):
            self.gate.stop(Cause.WAITING, text)
        self._say(Cause.WAITING, text)

    def condition(self) -> tuple[Cause, str]:
        """Return the base's state for the periodic diagnostic: its cause and a sentence."""
        if self._stop_retries > self.config.max_failures:
            return Cause.STOP_FAILED, f'the base does not stop ({self._stop_retries} stops sent)'
        cause = self.gate.block_cause
        if not self.status.connected:
            return Cause.LINK_LOST, f'not connected: {self.gate.blocked_reason}'
        if self._stop_retries:
            unconfirmed = Cause.STOP_UNCONFIRMED if cause is not Cause.BASE_FAULT else \
                Cause.FAULT_STOP_UNCONFIRMED
            return unconfirmed, f'stop not confirmed ({self._stop_retries} sent again)'
        if cause is Cause.BASE_FAULT and self.status.stop_confirmed:
            return cause, f'blocked: {self.gate.blocked_reason}; stop confirmed'
        if cause is not None:
            return cause, f'blocked: {self.gate.blocked_reason}'
        target = self.gate.target
        if target.move:
            return target.cause, target.reason or 'moving'
        return target.cause, target.reason or 'stopped'

    def shutdown(self):
        """Stop the base, then close the port and the supervisor (which stops it once more).

        Idempotent: a second call finds nothing open and returns.
        """
        try:
            if self._link is not None:
                try:
                    self._link.stop(self.config.stop_mode)
                    self._say(Cause.SHUTDOWN, 'shutdown: stop sent to the base')
                except Exception as err:
                    self._say(Cause.LINK_LOST, f'shutdown: could not send stop: {err}')
        finally:
            self._close_port()
            self.status.connected = False

    def _say(self, cause: Cause, text: str, force: bool = False):
        if force or text != self._last_reason:
            self.log(cause.level, text, cause)
        self._last_reason = text
        self.status.last_reason = text
        self.status.last_cause = cause
