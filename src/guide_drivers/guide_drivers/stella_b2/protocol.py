"""Framing and parsing of the Stella B2 controller's ASCII serial protocol.

Frames are STX (0x02), an ASCII payload, ETX (0x03). Velocities are in CV
units (motor-shaft rad/s, magnitude at most 270), right wheel first. The
formats follow the one public implementation (exaroboticsri TMRStellaB2.py);
see docs/hardware in the design notes. No rclpy here: the node, the simulated
controller and the tests share this module.
"""

from dataclasses import dataclass
import enum

STX = 0x02
ETX = 0x03
CV_MAX = 270
ENCODER_DIGITS = 9
ENCODER_MODULUS = 10 ** ENCODER_DIGITS


class ProtocolError(ValueError):
    """A frame or payload that does not follow the B2 protocol."""


class StopMode(enum.IntEnum):
    FREE = 1
    """Motors free-wheel."""
    HOLD = 2
    """Stop at once and hold torque."""
    DECELERATE = 3
    """Decelerate, then hold."""


class BaseState(enum.IntEnum):
    """GSTATE codes of the B2 controller."""

    NORMAL = 0
    OVERLOAD_RIGHT = 1
    OVERLOAD_LEFT = 2
    OVERLOAD_BOTH = 3
    OVER_VOLTAGE = 4
    UNDER_VOLTAGE = 5
    POSITION_REACHED = 6
    RUNNING = 7

    @property
    def is_fault(self):
        return self in FAULT_STATES


FAULT_STATES = frozenset({BaseState.OVERLOAD_RIGHT, BaseState.OVERLOAD_LEFT,
                          BaseState.OVERLOAD_BOTH, BaseState.OVER_VOLTAGE,
                          BaseState.UNDER_VOLTAGE})

STATE_TEXT = {
    BaseState.NORMAL: 'normal',
    BaseState.OVERLOAD_RIGHT: 'overload on the right motor',
    BaseState.OVERLOAD_LEFT: 'overload on the left motor',
    BaseState.OVERLOAD_BOTH: 'overload on both motors',
    BaseState.OVER_VOLTAGE: 'supply over 15 V',
    BaseState.UNDER_VOLTAGE: 'supply under 10 V',
    BaseState.POSITION_REACHED: 'position reached',
    BaseState.RUNNING: 'running',
}


def frame(payload: str) -> bytes:
    """Wrap an ASCII payload in STX/ETX."""
    if not payload.isascii() or '\x02' in payload or '\x03' in payload:
        raise ProtocolError(f'payload {payload!r} is not plain ASCII')
    return bytes([STX]) + payload.encode('ascii') + bytes([ETX])


def _signed_field(value: int, digits: int) -> str:
    return ('F' if value >= 0 else 'B') + f'{abs(value):0{digits}d}'


def _parse_signed(text: str, digits: int, what: str) -> int:
    if len(text) != digits + 1 or text[0] not in 'FB' or not text[1:].isdigit():
        raise ProtocolError(f'{what}: expected F/B and {digits} digits, got {text!r}')
    return int(text[1:]) * (1 if text[0] == 'F' else -1)


def velocity_command(right_cv: int, left_cv: int, with_encoders: bool = True) -> bytes:
    """CV frame: right then left wheel speed in CV units; E asks for encoders and state."""
    for name, value in (('right', right_cv), ('left', left_cv)):
        if not isinstance(value, int) or abs(value) > CV_MAX:
            raise ProtocolError(f'{name} CV {value!r} is not an integer within +-{CV_MAX}')
    return frame('CV' + _signed_field(right_cv, 3) + _signed_field(left_cv, 3)
                 + ('E' if with_encoders else ''))


def stop_command(mode: StopMode = StopMode.DECELERATE) -> bytes:
    return frame(f'CSTOP{int(StopMode(mode))}')


def query_command(name: str) -> bytes:
    """GENC, GSTATE, GVERSION, GVELOCITYA/L/R or GPOSITIONA/L/R."""
    allowed = {'GENC', 'GSTATE', 'GVERSION'} | {f'{q}{w}' for q in ('GVELOCITY', 'GPOSITION')
                                                for w in 'ALR'}
    if name not in allowed:
        raise ProtocolError(f'unknown query {name!r}')
    return frame(name)


@dataclass(frozen=True)
class EncoderReply:
    """Encoder counts (signed, modulo 1e9 as the controller reports them) and, if sent, state."""

    right_counts: int
    left_counts: int
    state: BaseState | None = None


@dataclass(frozen=True)
class Command:
    """A command frame as the controller reads it."""

    name: str
    right_cv: int = 0
    left_cv: int = 0
    with_encoders: bool = False
    stop_mode: StopMode | None = None


def parse_command(payload: str) -> Command:
    """Parse a command payload (without STX/ETX), as the controller does."""
    if payload.startswith('CV'):
        body = payload[2:]
        with_encoders = body.endswith('E')
        if with_encoders:
            body = body[:-1]
        if len(body) != 8:
            raise ProtocolError(f'CV payload {payload!r} has the wrong length')
        right = _parse_signed(body[:4], 3, 'CV right')
        left = _parse_signed(body[4:], 3, 'CV left')
        if abs(right) > CV_MAX or abs(left) > CV_MAX:
            raise ProtocolError(f'CV payload {payload!r} exceeds {CV_MAX}')
        return Command('CV', right, left, with_encoders)
    if payload.startswith('CSTOP'):
        try:
            mode = StopMode(int(payload[5:]))
        except ValueError:
            raise ProtocolError(f'bad stop mode in {payload!r}') from None
        return Command('CSTOP', stop_mode=mode)
    if payload in ('CRESETA', 'CRESETL', 'CRESETR', 'CINIT', 'GENC', 'GSTATE', 'GVERSION') or \
            payload[:-1] in ('GVELOCITY', 'GPOSITION') and payload[-1:] in ('A', 'L', 'R'):
        return Command(payload)
    raise ProtocolError(f'unknown command {payload!r}')


def encoder_reply(right_counts: int, left_counts: int, state: BaseState | None) -> bytes:
    """Reply to CV..E (with state) or GENC (state None)."""
    text = (_signed_field(_wrap(right_counts), ENCODER_DIGITS)
            + _signed_field(_wrap(left_counts), ENCODER_DIGITS))
    if state is not None:
        text += f'S{int(state)}'
    return frame(text)


def _wrap(counts: int) -> int:
    magnitude = abs(counts) % ENCODER_MODULUS
    return magnitude if counts >= 0 else -magnitude


def parse_encoder_reply(payload: str, with_state: bool) -> EncoderReply:
    """Parse the reply to CV..E (with_state) or GENC."""
    size = 2 * (ENCODER_DIGITS + 1)
    expected = size + (2 if with_state else 0)
    if len(payload) != expected:
        raise ProtocolError(f'encoder reply {payload!r}: {len(payload)} characters, '
                            f'expected {expected}')
    right = _parse_signed(payload[:ENCODER_DIGITS + 1], ENCODER_DIGITS, 'right encoder')
    left = _parse_signed(payload[ENCODER_DIGITS + 1:size], ENCODER_DIGITS, 'left encoder')
    state = None
    if with_state:
        if payload[size] != 'S':
            raise ProtocolError(f'encoder reply {payload!r}: no S before the state code')
        state = parse_state_reply(payload[size + 1:])
    return EncoderReply(right, left, state)


def state_reply(state: BaseState) -> bytes:
    return frame(str(int(state)))


def parse_state_reply(payload: str) -> BaseState:
    if len(payload) != 1 or not payload.isdigit():
        raise ProtocolError(f'state reply {payload!r} is not one digit')
    try:
        return BaseState(int(payload))
    except ValueError:
        raise ProtocolError(f'unknown state code {payload!r}') from None


def velocity_reply(right: float, left: float) -> bytes:
    """Reply to GVELOCITYA: F/B and 5 characters per wheel, motor rad/s."""
    def field(v):
        return ('F' if v >= 0 else 'B') + f'{min(abs(v), 999.9):05.1f}'
    return frame(field(right) + field(left))


def parse_velocity_reply(payload: str) -> tuple[float, float]:
    if len(payload) != 12 or payload[0] not in 'FB' or payload[6] not in 'FB':
        raise ProtocolError(f'velocity reply {payload!r} is malformed')
    try:
        right = float(payload[1:6]) * (1 if payload[0] == 'F' else -1)
        left = float(payload[7:12]) * (1 if payload[6] == 'F' else -1)
    except ValueError:
        raise ProtocolError(f'velocity reply {payload!r} is malformed') from None
    return right, left


def version_reply(version: str) -> bytes:
    return frame(version[:4].rjust(4))


class FrameDecoder:
    """Splits a byte stream into payloads; bytes outside STX..ETX are reported as garbage."""

    MAX_PAYLOAD = 64

    def __init__(self):
        self._buffer = bytearray()
        self._in_frame = False
        self.garbage_bytes = 0

    def feed(self, data: bytes) -> list[str]:
        """Add bytes; return the complete payloads they close, in order."""
        payloads = []
        for byte in data:
            if byte == STX:
                if self._in_frame:
                    self.garbage_bytes += len(self._buffer) + 1
                self._buffer.clear()
                self._in_frame = True
            elif not self._in_frame:
                self.garbage_bytes += 1
            elif byte == ETX:
                try:
                    payloads.append(self._buffer.decode('ascii'))
                except UnicodeDecodeError:
                    self.garbage_bytes += len(self._buffer) + 2
                self._buffer.clear()
                self._in_frame = False
            else:
                self._buffer.append(byte)
                if len(self._buffer) > self.MAX_PAYLOAD:
                    self.garbage_bytes += len(self._buffer) + 1
                    self._buffer.clear()
                    self._in_frame = False
        return payloads

    def reset(self):
        self._buffer.clear()
        self._in_frame = False
