"""B2Link: a reply waiting past the deadline counts; any failure of the port is a lost link."""

import termios

import pytest

from guide_drivers.stella_b2 import link as link_module
from guide_drivers.stella_b2.link import B2Link, LinkLost, ReplyTimeout
from guide_drivers.stella_b2.protocol import encoder_reply


class LatePort:
    """A port whose reply lands in the buffer while the reader is descheduled."""

    def __init__(self, reply: bytes):
        self.reply, self.buffer, self.timeout = reply, b'', None

    def reset_input_buffer(self):
        self.buffer = b''

    def write(self, data):
        self.buffer += self.reply

    def flush(self):
        pass

    @property
    def in_waiting(self):
        return len(self.buffer)

    def read(self, n):
        out, self.buffer = self.buffer[:n], self.buffer[n:]
        return out


def test_a_reply_waiting_past_the_deadline_is_read_not_called_a_timeout(monkeypatch):
    port = LatePort(encoder_reply(100, -200, None))
    clock = iter([0.0, 10.0, 10.0, 10.0])
    monkeypatch.setattr(link_module.time, 'monotonic', lambda: next(clock))
    reply = B2Link(port, reply_timeout_s=0.1).encoders()
    assert (reply.right_counts, reply.left_counts) == (100, -200)


def test_no_reply_at_all_is_still_a_timeout(monkeypatch):
    port = LatePort(b'')
    clock = iter([0.0, 10.0, 10.0, 10.0])
    monkeypatch.setattr(link_module.time, 'monotonic', lambda: next(clock))
    with pytest.raises(ReplyTimeout):
        B2Link(port, reply_timeout_s=0.1).encoders()


class DrainFailsPort(LatePort):
    """A pty whose other end closed between write and flush: tcdrain raises termios.error."""

    def flush(self):
        raise termios.error(5, 'Input/output error')


@pytest.mark.parametrize('exchange', ['stop', 'encoders', 'state'])
def test_a_port_failing_in_flush_is_a_lost_link_not_an_escaped_error(exchange):
    link = B2Link(DrainFailsPort(b''), reply_timeout_s=0.1)
    with pytest.raises(LinkLost, match='write failed: error'):
        getattr(link, exchange)()
