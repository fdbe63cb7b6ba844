"""The Stella B2 wheel driver's core: commands in, serial exchanges out, odometry back.

Transport-agnostic and rclpy-free: the node calls command() and tick() with
monotonic seconds and publishes what comes back. Every safety rule lives in
CommandGate; this module adds the link's faults (no reply, garbage, base fault
codes, a lost port) and the reconnect with back-off.
"""

from dataclasses import dataclass, field
import enum

from guide_common.diff_drive import DiffDriveGeometry
from guide_drivers.kinematics import EncoderOdometry
from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.link import B2Link, LinkError, LinkLost
from guide_drivers.stella_b2.protocol import BaseState, StopMode
from guide_drivers.stella_b2.safety import CommandGate, Decision, SafetyLimits


class Level(enum.IntEnum):
    INFO = 0
    WARN = 1
    ERROR = 2


@dataclass
class DriverConfig:
    port: str = '/dev/ttyUSB0'
    baud: int = 115200
    geometry: DiffDriveGeometry = field(default_factory=DiffDriveGeometry)
    left_sign: int = 1
    """+1 when a positive CV on the left motor drives the robot forward."""
    right_sign: int = 1
    limits: SafetyLimits = field(default_factory=SafetyLimits)
    reply_timeout_s: float = 0.1
    max_failures: int = 3
    """Consecutive failed exchanges after which the port is reopened."""
    reconnect_min_s: float = 0.5
    reconnect_max_s: float = 5.0
    stop_mode: StopMode = StopMode.DECELERATE


def open_serial(port: str, baud: int):
    """Open a port with pyserial, 8N1, no flow control (the B2's settings)."""
    import serial

    return serial.Serial(port, baudrate=baud, bytesize=serial.EIGHTBITS,
                         parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE,
                         timeout=0.005, write_timeout=0.5, exclusive=True)


@dataclass
class DriverStatus:
    connected: bool = False
    base_state: BaseState | None = None
    last_reason: str = ''
    consecutive_failures: int = 0
    total_failures: int = 0
    refusals: int = 0
    reconnect_attempts: int = 0
    clamps: int = 0


class StellaB2Driver:
    """One B2 base behind a serial port.

    log(level, text) receives every refusal, stop and fault as a sentence;
    on_motion(dx, dy, dtheta, dt) receives dead-reckoned motion after each
    successful encoder read.
    """

    def __init__(self, config: DriverConfig, log, open_port=open_serial):
        self.config = config
        self.log = log
        self._open_port = open_port
        self.gate = CommandGate(config.limits)
        self.odometry = EncoderOdometry(config.geometry, config.left_sign, config.right_sign)
        self.status = DriverStatus()
        self._port = None
        self._link = None
        self._stop_sent = False
        self._next_retry_s = 0.0
        self._backoff_s = config.reconnect_min_s
        self._last_read_s = None
        self.odometry_time_s = None
        """Monotonic time of the encoder read behind odometry.pose (None before the first)."""
        self._last_reason = ''
        self._block_kind = None

    # --- connection ------------------------------------------------------------
    def connect(self, now_s: float) -> bool:
        """Open the port and stop the base; a new link never inherits motion."""
        self.status.reconnect_attempts += 1
        try:
            self._port = self._open_port(self.config.port, self.config.baud)
            self._link = B2Link(self._port, self.config.reply_timeout_s)
            self._link.stop(self.config.stop_mode)
            self._stop_sent = True
        except Exception as err:
            self._close_port()
            self._next_retry_s = now_s + self._backoff_s
            self._say(Level.ERROR, f'cannot open {self.config.port}: {err}; retrying in '
                      f'{self._backoff_s:.1f} s')
            self._backoff_s = min(2.0 * self._backoff_s, self.config.reconnect_max_s)
            return False
        self.status.connected = True
        self.status.consecutive_failures = 0
        self._backoff_s = self.config.reconnect_min_s
        self.odometry.reset_counts()
        self._last_read_s = None
        # Commands wait for one good exchange: a new link is not trusted yet.
        self._block_kind = 'link'
        self.gate.block('link not verified yet')
        self._say(Level.INFO, f'connected to the B2 on {self.config.port}; base stopped')
        return True

    def _close_port(self):
        port, self._port, self._link = self._port, None, None
        if port is not None:
            try:
                port.close()
            except Exception:
                pass

    def _lost(self, now_s: float, reason: str):
        self._close_port()
        self.status.connected = False
        self._block_kind = 'lost'
        self.gate.block(f'connection lost ({reason})')
        self._next_retry_s = now_s + self._backoff_s
        self._say(Level.ERROR, f'lost the B2 on {self.config.port}: {reason}; reconnecting in '
                  f'{self._backoff_s:.1f} s; the base stays stopped until a fresh command')

    # --- commands and ticks ------------------------------------------------------
    def command(self, left_radps, right_radps, stop_degree, now_s: float) -> Decision:
        """Take one wheel command and send it to the base at once."""
        decision = self.gate.on_command(left_radps, right_radps, stop_degree, now_s)
        if decision.refused:
            self.status.refusals += 1
        if decision.clamped:
            self.status.clamps += 1
        if decision.reason:
            level = Level.ERROR if decision.refused else Level.WARN if decision.clamped \
                else Level.INFO
            self._say(level, decision.reason, force=decision.refused or decision.clamped)
        self.tick(now_s)
        return decision

    def tick(self, now_s: float):
        """One control exchange: drive or stop, read encoders and state."""
        if not self.status.connected:
            if now_s >= self._next_retry_s:
                self.connect(now_s)
            return
        decision = self.gate.tick(now_s)
        if not decision.move and decision.reason and decision.reason != self._last_reason:
            self._say(Level.WARN if 'watchdog' in decision.reason else Level.INFO,
                      decision.reason)
        try:
            if decision.move:
                g, c = self.config.geometry, self.config
                reply = self._link.drive(self._cv(decision.right_radps * g.gear_ratio,
                                                  c.right_sign),
                                         self._cv(decision.left_radps * g.gear_ratio,
                                                  c.left_sign))
                self._stop_sent = False
                state = reply.state
            else:
                if not self._stop_sent:
                    self._link.stop(self.config.stop_mode)
                    self._stop_sent = True
                reply = self._link.encoders()
                state = self._link.state()
        except LinkLost as err:
            self._lost(now_s, str(err))
            return
        except LinkError as err:
            self._failed(now_s, str(err))
            return
        self.status.consecutive_failures = 0
        if self._block_kind == 'link':
            self.unblock('link', 'link healthy again; waiting for a fresh command')
        self._on_reply(reply, state, now_s)

    @staticmethod
    def _cv(motor_radps: float, sign: int) -> int:
        value = int(round(motor_radps * sign))
        return max(-protocol.CV_MAX, min(protocol.CV_MAX, value))

    def _failed(self, now_s: float, reason: str):
        self.status.consecutive_failures += 1
        self.status.total_failures += 1
        self.block('link', f'link fault: {reason}')
        self._say(Level.ERROR, f'failed exchange ({self.status.consecutive_failures}/'
                  f'{self.config.max_failures} before reconnecting)', force=True)
        try:
            self._link.stop(self.config.stop_mode)
            self._stop_sent = True
        except LinkLost as err:
            self._lost(now_s, str(err))
            return
        if self.status.consecutive_failures >= self.config.max_failures:
            self._lost(now_s, f'{self.status.consecutive_failures} failed exchanges in a row')

    def _on_reply(self, reply, state, now_s: float):
        dt = 0.0 if self._last_read_s is None else now_s - self._last_read_s
        self._last_read_s = now_s
        self.odometry_time_s = now_s
        self.odometry.update(reply.left_counts, reply.right_counts, dt)
        previous = self.status.base_state
        self.status.base_state = state
        if state is not None and state.is_fault:
            if self._block_kind != 'base':
                self.block('base', f'base fault: {protocol.STATE_TEXT[state]} '
                            f'(GSTATE {int(state)})')
                try:
                    self._link.stop(self.config.stop_mode)
                    self._stop_sent = True
                except LinkLost as err:
                    self._lost(now_s, str(err))
        elif self._block_kind == 'base':
            self.unblock('base', f'base fault cleared (was GSTATE {int(previous)}); '
                          f'waiting for a fresh command')

    def block(self, kind: str, reason: str):
        """Stop the base and refuse commands until unblock(kind); kind names the cause."""
        self._block_kind = kind
        self.gate.block(reason)
        self._say(Level.ERROR, f'{reason}; base stopped, commands refused', force=True)

    def unblock(self, kind: str, text: str):
        """Accept commands again if the block was of this kind; the base stays stopped."""
        if self._block_kind != kind:
            return
        self._block_kind = None
        self.gate.unblock()
        self.gate.stop(text)
        self._say(Level.INFO, text)

    def shutdown(self):
        """Stop the base, then close the port: the last frame written is a stop."""
        if self._link is not None:
            try:
                self._link.stop(self.config.stop_mode)
                self._say(Level.INFO, 'shutdown: stop sent to the base')
            except Exception as err:
                self._say(Level.ERROR, f'shutdown: could not send stop: {err}')
        self._close_port()
        self.status.connected = False

    def _say(self, level: Level, text: str, force: bool = False):
        if force or text != self._last_reason:
            self.log(level, text)
        self._last_reason = text
        self.status.last_reason = text
