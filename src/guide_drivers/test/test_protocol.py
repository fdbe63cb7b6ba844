"""Every B2 frame type encodes and decodes; malformed frames are rejected with a reason.

At the edges too: zero written forward, both wheels' ranges, signs and every digit read
from their own places, and error messages that say what is wrong.
"""

import re

import pytest

from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.protocol import BaseState, FrameDecoder, ProtocolError, StopMode


def payload(frame: bytes) -> str:
    assert frame[0] == protocol.STX and frame[-1] == protocol.ETX
    return frame[1:-1].decode('ascii')


def test_velocity_command_matches_the_documented_example():
    assert protocol.velocity_command(100, -50, with_encoders=False) == b'\x02CVF100B050\x03'
    assert payload(protocol.velocity_command(69, 69)) == 'CVF069F069E'


def test_zero_is_written_forward_as_f000():
    # Issue 16: zero encoded as B000 passed every round trip (B000 parses back to 0).
    assert payload(protocol.velocity_command(0, 0, with_encoders=False)) == 'CVF000F000'
    assert payload(protocol.velocity_command(1, -1)) == 'CVF001B001E'
    assert payload(protocol.encoder_reply(0, 0, None)) == 'F000000000F000000000'
    assert payload(protocol.velocity_reply(0.0, 0.0)) == 'F000.0F000.0'


@pytest.mark.parametrize('right, left, enc', [(0, 0, True), (270, -270, False), (-1, 5, True)])
def test_velocity_command_round_trips_through_the_controller_parser(right, left, enc):
    cmd = protocol.parse_command(payload(protocol.velocity_command(right, left, enc)))
    assert (cmd.name, cmd.right_cv, cmd.left_cv, cmd.with_encoders) == ('CV', right, left, enc)


def test_parsed_speeds_are_integers_with_their_sign():
    cmd = protocol.parse_command('CVB123F045')
    assert (cmd.right_cv, cmd.left_cv) == (-123, 45)
    assert type(cmd.right_cv) is int and type(cmd.left_cv) is int
    reply = protocol.parse_encoder_reply('B000000007F000000008', with_state=False)
    assert type(reply.right_counts) is int and reply.right_counts == -7


@pytest.mark.parametrize('bad', [271, -300, 1.5, None])
def test_velocity_command_refuses_values_the_controller_cannot_take(bad):
    with pytest.raises(ProtocolError):
        protocol.velocity_command(bad, 0)


@pytest.mark.parametrize('value, name', [((271, 0), 'right'), ((0, 271), 'left'),
                                         ((0, -271), 'left'), ((1.0, 0), 'right')])
def test_a_refused_speed_names_its_wheel(value, name):
    with pytest.raises(ProtocolError, match=f'^{name} CV .* within \\+-270'):
        protocol.velocity_command(*value)


@pytest.mark.parametrize('bad, what', [
    ('CVFa00F000', 'CV right'), ('CVF0a0F000', 'CV right'), ('CVF000Fa00', 'CV left'),
    ('CVF000X000', 'CV left'), ('CVX000F000', 'CV right'),
])
def test_a_malformed_speed_field_is_a_protocol_error_naming_the_field(bad, what):
    with pytest.raises(ProtocolError, match=f'^{what}: expected F/B and 3 digits, got '):
        protocol.parse_command(bad)


@pytest.mark.parametrize('mode', list(StopMode))
def test_stop_command_round_trips(mode):
    assert payload(protocol.stop_command(mode)) == f'CSTOP{int(mode)}'
    assert protocol.parse_command(f'CSTOP{int(mode)}').stop_mode == mode


def test_a_stop_command_parses_to_its_name_and_mode():
    assert protocol.parse_command('CSTOP2') == protocol.Command('CSTOP', stop_mode=StopMode.HOLD)
    assert protocol.parse_command('CVF001F002') == protocol.Command('CV', 1, 2, False)


@pytest.mark.parametrize('name', ['GENC', 'GSTATE', 'GVERSION', 'GVELOCITYA', 'GPOSITIONL'])
def test_queries_round_trip(name):
    assert protocol.parse_command(payload(protocol.query_command(name))).name == name


@pytest.mark.parametrize('name', ['CRESETA', 'CRESETL', 'CRESETR', 'CINIT', 'GENC', 'GSTATE',
                                  'GVERSION', 'GVELOCITYA', 'GVELOCITYL', 'GVELOCITYR',
                                  'GPOSITIONA', 'GPOSITIONL', 'GPOSITIONR'])
def test_every_plain_command_parses(name):
    assert protocol.parse_command(name) == protocol.Command(name)


@pytest.mark.parametrize('bad', ['GVELOCITYX', 'GPOSITIONX', 'GENCX', 'X'])
def test_queries_outside_the_list_are_refused_by_name(bad):
    with pytest.raises(ProtocolError, match=f'unknown query {bad!r}'):
        protocol.query_command(bad)


@pytest.mark.parametrize('bad', ['CV', 'CVF100B05', 'CVX100F050', 'CVF280F000', 'CSTOP9',
                                 'HELLO', 'GVELOCITYX', ''])
def test_controller_parser_rejects_malformed_commands(bad):
    with pytest.raises(ProtocolError):
        protocol.parse_command(bad)


@pytest.mark.parametrize('bad', ['CVF000F271', 'CVF000B271', 'CVF271F000', 'CVB999F000E'])
def test_the_controller_parser_refuses_either_wheel_above_270(bad):
    # Issue 16: only the right wheel was tested, so a left-wheel check could go unnoticed.
    with pytest.raises(ProtocolError, match=re.escape(repr(bad)) + ' exceeds 270'):
        protocol.parse_command(bad)


@pytest.mark.parametrize('right, left', [(270, -270), (-270, 270), (0, 270)])
def test_the_controller_parser_takes_270_on_either_wheel(right, left):
    cmd = protocol.parse_command(payload(protocol.velocity_command(right, left)))
    assert (cmd.right_cv, cmd.left_cv) == (right, left)


@pytest.mark.parametrize('bad, message', [
    ('CVF100', "CV payload 'CVF100' has the wrong length"),
    ('CSTOP7', "bad stop mode in 'CSTOP7'"), ('CSTOPX', "bad stop mode in 'CSTOPX'"),
    ('HELLO', "unknown command 'HELLO'"),
])
def test_command_errors_say_what_is_wrong(bad, message):
    with pytest.raises(ProtocolError, match=re.escape(message)):
        protocol.parse_command(bad)


@pytest.mark.parametrize('bad', ['creseta', 'GVELOCITYr', 'GPOSITIONX', 'GPOSITION', 'CRESET'])
def test_near_misses_of_plain_commands_are_refused(bad):
    with pytest.raises(ProtocolError, match='unknown command'):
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


@pytest.mark.parametrize('bad, with_state, message', [
    ('F000000001F00000002', False, 'encoder reply .*: 19 characters, expected 20'),
    ('F000000001F000000002S', True, 'expected 22'),
    ('F00000000xF000000002', False, 'right encoder: expected F/B and 9 digits'),
    ('F000000001F00000000x', False, 'left encoder: expected F/B and 9 digits'),
    ('F000000001F000000002X7', True, 'no S before the state code'),
    ('F000000001F000000002S8', True, 'unknown state code'),
])
def test_encoder_reply_errors_say_what_is_wrong(bad, with_state, message):
    with pytest.raises(ProtocolError, match=message):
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


@pytest.mark.parametrize('bad', ['12', 'x', '', '-'])
def test_a_state_reply_is_one_digit(bad):
    with pytest.raises(ProtocolError, match='is not one digit'):
        protocol.parse_state_reply(bad)


def test_an_unknown_state_code_is_named():
    with pytest.raises(ProtocolError, match="unknown state code '9'"):
        protocol.parse_state_reply('9')
    assert protocol.parse_state_reply('0') is BaseState.NORMAL


@pytest.mark.parametrize('right, left', [(123.4, 456.7), (-123.4, -456.7), (-1.5, 2.5),
                                         (250.0, -100.5)])
def test_velocity_replies_keep_sign_and_every_digit_of_both_wheels(right, left):
    text = payload(protocol.velocity_reply(right, left))
    assert protocol.parse_velocity_reply(text) == (pytest.approx(right), pytest.approx(left))


def test_velocity_reply_saturates_at_999_9():
    assert payload(protocol.velocity_reply(5000.0, -5000.0)) == 'F999.9B999.9'


@pytest.mark.parametrize('bad', ['X068.5F012.2', 'F068.5X012.2', 'F068.5F01a.2', 'F068.5F012.',
                                 'Fabc.dF012.2'])
def test_malformed_velocity_replies_are_refused(bad):
    with pytest.raises(ProtocolError, match=f'velocity reply {bad!r} is malformed'):
        protocol.parse_velocity_reply(bad)


def test_version_reply_is_four_characters_right_aligned():
    assert payload(protocol.version_reply('v1')) == '  v1'
    assert payload(protocol.version_reply('1.00.7')) == '1.00'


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


def test_frame_decoder_counts_a_non_ascii_frame_with_its_stx_and_etx():
    dec = FrameDecoder()
    assert dec.feed(b'\x02\xc3\xa9\x03') == []
    assert dec.garbage_bytes == 4
    assert dec.feed(b'\x02GENC\x03') == ['GENC']   # the decoder is out of the bad frame


def test_frame_decoder_takes_64_bytes_and_drops_65_counting_each_byte():
    dec = FrameDecoder()
    longest = 'A' * FrameDecoder.MAX_PAYLOAD
    assert dec.feed(b'\x02' + longest.encode() + b'\x03') == [longest]
    assert dec.garbage_bytes == 0
    assert dec.feed(b'\x02' + b'A' * (FrameDecoder.MAX_PAYLOAD + 1)) == []
    assert dec.garbage_bytes == FrameDecoder.MAX_PAYLOAD + 2    # STX and 65 bytes
    assert dec.feed(b'\x02' + b'B' * (FrameDecoder.MAX_PAYLOAD + 1)) == []
    assert dec.garbage_bytes == 2 * (FrameDecoder.MAX_PAYLOAD + 2)
    assert dec.feed(b'\x03\x02GENC\x03') == ['GENC']            # the ETX after it is garbage
    assert dec.garbage_bytes == 2 * (FrameDecoder.MAX_PAYLOAD + 2) + 1


def test_frame_decoder_reset_forgets_a_half_frame():
    dec = FrameDecoder()
    assert dec.feed(b'\x02CSTO') == []
    dec.reset()
    assert dec.feed(b'P3\x03') == []     # outside a frame now: garbage, not a payload
    assert dec.garbage_bytes == 3
    assert dec.feed(b'\x02GENC\x03') == ['GENC']


def test_frame_refuses_control_characters():
    with pytest.raises(ProtocolError):
        protocol.frame('CV\x03')


@pytest.mark.parametrize('bad', ['CV\x02', 'CV\x03', 'CVé', 'é'])
def test_frame_refuses_control_and_non_ascii_characters_with_a_reason(bad):
    with pytest.raises(ProtocolError, match='is not plain ASCII'):
        protocol.frame(bad)
