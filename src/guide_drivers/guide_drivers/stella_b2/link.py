"""Request/reply exchanges with a B2 controller over a serial port.

The port is anything with pyserial's write/read/reset_input_buffer/in_waiting;
the driver opens it with serial.Serial (a real /dev/ttyUSB0, or the pty of
the simulated controller).
"""

import time

from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.protocol import BaseState, EncoderReply, FrameDecoder, StopMode


class LinkError(RuntimeError):
    """A failed exchange: no reply or a malformed one. The port may still be usable."""


class ReplyTimeout(LinkError):
    pass


class MalformedReply(LinkError):
    pass


class LinkLost(RuntimeError):
    """The port itself failed (unplugged, closed); it must be reopened."""


class B2Link:
    READ_SLICE_S = 0.005

    def __init__(self, port, reply_timeout_s: float = 0.1):
        self.port = port
        self.port.timeout = self.READ_SLICE_S
        self.reply_timeout_s = reply_timeout_s

    def _write(self, data: bytes):
        try:
            self.port.write(data)
            self.port.flush()
        except Exception as err:
            # Not only OSError: pyserial's flush is termios.tcdrain, whose termios.error (an
            # Exception, not an OSError) is what a pty closed between write and flush raises.
            what = err if isinstance(err, OSError) else f'{type(err).__name__}: {err}'
            raise LinkLost(f'write failed: {what}') from err

    def _request(self, data: bytes) -> str:
        try:
            self.port.reset_input_buffer()
        except Exception as err:
            raise LinkLost(f'port failed: {err}') from err
        self._write(data)
        decoder = FrameDecoder()
        deadline = time.monotonic() + self.reply_timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                # A driver descheduled past its deadline may find the reply already waiting:
                # read it before calling the link dead (a false fault stops the guide).
                payload = self._drain(decoder)
                if payload is not None:
                    return payload
                if decoder.garbage_bytes:
                    raise MalformedReply(
                        f'{decoder.garbage_bytes} bytes of garbage and no frame in reply '
                        f'to {data!r}')
                raise ReplyTimeout(f'no reply to {data!r} within {self.reply_timeout_s:.3f} s')
            try:
                chunk = self.port.read(max(1, self.port.in_waiting))
            except Exception as err:
                raise LinkLost(f'read failed: {err}') from err
            payloads = decoder.feed(chunk)
            if payloads:
                if decoder.garbage_bytes:
                    raise MalformedReply(f'{decoder.garbage_bytes} garbage bytes around the '
                                         f'reply to {data!r}')
                return payloads[0]

    def _drain(self, decoder: FrameDecoder):
        """Feed what is already waiting on the port, without blocking; return a payload."""
        try:
            waiting = self.port.in_waiting
            chunk = self.port.read(waiting) if waiting else b''
        except Exception as err:
            raise LinkLost(f'read failed: {err}') from err
        payloads = decoder.feed(chunk) if chunk else []
        if payloads and not decoder.garbage_bytes:
            return payloads[0]
        return None

    def drive(self, right_cv: int, left_cv: int) -> EncoderReply:
        """CV with encoder read-back: the one exchange of a moving control tick."""
        payload = self._request(protocol.velocity_command(right_cv, left_cv, True))
        try:
            return protocol.parse_encoder_reply(payload, with_state=True)
        except protocol.ProtocolError as err:
            raise MalformedReply(str(err)) from err

    def stop(self, mode: StopMode = StopMode.DECELERATE):
        """Send a stop; the controller does not reply to it."""
        self._write(protocol.stop_command(mode))

    def encoders(self) -> EncoderReply:
        payload = self._request(protocol.query_command('GENC'))
        try:
            return protocol.parse_encoder_reply(payload, with_state=False)
        except protocol.ProtocolError as err:
            raise MalformedReply(str(err)) from err

    def state(self) -> BaseState:
        payload = self._request(protocol.query_command('GSTATE'))
        try:
            return protocol.parse_state_reply(payload)
        except protocol.ProtocolError as err:
            raise MalformedReply(str(err)) from err
