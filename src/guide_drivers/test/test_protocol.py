"""Every B2 frame type encodes and decodes; malformed frames are rejected with a reason."""

import pytest

from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.protocol import BaseState, FrameDecoder, ProtocolError, StopMode


def payload(frame: bytes) -> str:
    assert frame[0] == protocol.STX and frame[-1] == protocol.ETX
    return frame[1:-1].decode('ascii')


def test_velocity_command_matches_the_documented_example():
    assert protocol.velocity_command(100, -50, with_encoders=False) == b'\x02CVF100B050\x03'
    assert payload(protocol.velocity_command(69, 69)) == 'CVF069F069E'


@pytest.mark.parametrize('right, left, enc', [(0, 0, True), (270, -270, False), (-1, 5, True)])
def test_velocity_command_round_trips_through_the_controller_parser(right, left, enc):
    cmd = protocol.parse_command(payload(protocol.velocity_command(right, left, enc)))
    assert (cmd.name, cmd.right_cv, cmd.left_cv, cmd.with_encoders) == ('CV', right, left, enc)


@pytest.mark.parametrize('bad', [271, -300, 1.5, None])
def test_velocity_command_refuses_values_the_controller_cannot_take(bad):
    with pytest.raises(ProtocolError):
        protocol.velocity_command(bad, 0)


@pytest.mark.parametrize('mode', list(StopMode))
def test_stop_command_round_trips(mode):
    assert payload(protocol.stop_command(mode)) == f'CSTOP{int(mode)}'
    assert protocol.parse_command(f'CSTOP{int(mode)}').stop_mode == mode


@pytest.mark.parametrize('name', ['GENC', 'GSTATE', 'GVERSION', 'GVELOCITYA', 'GPOSITIONL'])
def test_queries_round_trip(name):
    assert protocol.parse_command(payload(protocol.query_command(name))).name == name


@pytest.mark.parametrize('bad', ['CV', 'CVF100B05', 'CVX100F050', 'CVF280F000', 'CSTOP9',
                                 'HELLO', 'GVELOCITYX', ''])
def test_controller_parser_rejects_malformed_commands(bad):
    with pytest.raises(ProtocolError):
        protocol.parse_command(bad)


def test_encoder_reply_with_state_round_trips_including_negative_and_wrapped_counts():
    frame = protocol.encoder_reply(123456, -42, BaseState.RUNNING)
    assert payload(frame) == 'F000123456B000000042S7'
    reply = protocol.parse_encoder_reply(payload(frame), with_state=True)
    assert (reply.right_counts, reply.left_counts, reply.state) == (123456, -42, BaseState.RUNNING)
    wrapped = protocol.parse_encoder_reply(payload(protocol.encoder_reply(10 ** 9 + 5, 0, None)),
                                           with_state=False)
    assert wrapped.right_counts == 5 and wrapped.state is None


@pytest.mark.parametrize('bad, with_state', [
    ('F000123456B00000004S7', True),    # truncated
    ('F000123456X000000042S7', True),   # bad sign
    ('F000123456B000000042X7', True),   # no S
    ('F000123456B000000042S9', True),   # unknown state
    ('F000123456B000000042', True),     # state missing
    ('F00012345aB000000042', False),    # not a digit
])
def test_encoder_reply_parser_rejects_malformed_replies(bad, with_state):
    with pytest.raises(ProtocolError):
        protocol.parse_encoder_reply(bad, with_state)


def test_state_velocity_and_version_replies_round_trip():
    assert protocol.parse_state_reply(payload(protocol.state_reply(BaseState.OVERLOAD_BOTH))) \
        == BaseState.OVERLOAD_BOTH
    assert BaseState.OVERLOAD_BOTH.is_fault and not BaseState.RUNNING.is_fault
    right, left = protocol.parse_velocity_reply(payload(protocol.velocity_reply(68.5, -12.25)))
    assert right == pytest.approx(68.5) and left == pytest.approx(-12.2, abs=0.06)
    assert payload(protocol.version_reply('1.00')) == '1.00'
    with pytest.raises(ProtocolError):
        protocol.parse_state_reply('12')
    with pytest.raises(ProtocolError):
        protocol.parse_velocity_reply('F068.5')


def test_frame_decoder_splits_a_stream_and_counts_garbage():
    dec = FrameDecoder()
    stream = b'\xffjunk' + protocol.stop_command() + b'\x02CVF0' + b'10F010E\x03' + b'\x02abc'
    assert dec.feed(stream) == ['CSTOP3', 'CVF010F010E']
    assert dec.garbage_bytes == 5
    assert dec.feed(b'\x02GENC\x03') == ['GENC']    # an unfinished frame is dropped at STX
    assert dec.garbage_bytes == 5 + 4


def test_frame_decoder_drops_overlong_and_non_ascii_frames():
    dec = FrameDecoder()
    assert dec.feed(b'\x02' + b'A' * 100 + b'\x03') == []
    assert dec.feed(b'\x02\xc3\xa9\x03') == []
    assert dec.garbage_bytes > 100


def test_frame_refuses_control_characters():
    with pytest.raises(ProtocolError):
        protocol.frame('CV\x03')
