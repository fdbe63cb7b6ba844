"""The safety gate clamps, refuses, stops on request and runs the watchdog.

At its edges too: the watchdog at exactly its timeout, the refusal at exactly its limit,
stop degree 1, stamps at the edge of the window, both wheels for every check, and the
defaults against the paper's figures and guide_drivers.limits.
"""

import math

import pytest

from guide_common import paper
from guide_common.command import CommandLimits
from guide_drivers.stella_b2.causes import Cause, Level
from guide_drivers.stella_b2.safety import STOPPED, CommandGate, Decision

LIMITS = CommandLimits(max_wheel_radps=5.0, reject_wheel_radps=10.0, command_timeout_s=0.5,
                      stop_threshold=0.5, stamp_tolerance_s=0.1)


def assert_stopped(d: Decision, cause: Cause, refused: bool):
    assert d.move is False and d.refused is refused and d.cause is cause
    assert (d.left_radps, d.right_radps) == (0.0, 0.0) and d.reason


def test_valid_command_passes_unchanged():
    d = CommandGate(LIMITS).on_command(3.0, 4.0, 0.1, now_s=0.0)
    assert d.move and (d.left_radps, d.right_radps) == (3.0, 4.0) and not d.reason


def test_a_command_within_the_limits_is_not_clamped():
    d = CommandGate(LIMITS).on_command(-5.0, 5.0, 0.0, now_s=0.0)
    assert d == Decision(True, -5.0, 5.0)


def test_a_fresh_gate_is_stopped_and_knows_no_command():
    gate = CommandGate(LIMITS)
    assert gate.target is STOPPED and gate.target.move is False
    assert gate.command_age_s(123.0) == math.inf
    assert gate.tick(0.0) is STOPPED
    assert gate.block_cause is None and gate.blocked_reason == ''


def test_over_limit_command_is_clamped_and_says_so():
    d = CommandGate(LIMITS).on_command(7.5, -6.0, 0.0, now_s=0.0)
    assert d.move and d.clamped and (d.left_radps, d.right_radps) == (5.0, -5.0)
    assert 'clamped' in d.reason and d.cause is Cause.CLAMPED and d.cause.level is Level.WARN


@pytest.mark.parametrize('left, right', [(10.0, 0.0), (0.0, -10.0)])
def test_a_command_at_exactly_the_refusal_limit_is_clamped_not_refused(left, right):
    d = CommandGate(LIMITS).on_command(left, right, 0.0, now_s=0.0)
    assert d.move and d.clamped and not d.refused
    assert (d.left_radps, d.right_radps) == (math.copysign(5.0, left) if left else 0.0,
                                             math.copysign(5.0, right) if right else 0.0)


@pytest.mark.parametrize('left, right, want', [
    (-7.5, 1.0, (-5.0, 1.0)), (1.0, -7.5, (1.0, -5.0)), (-6.0, -9.0, (-5.0, -5.0)),
    (7.5, 1.0, (5.0, 1.0)), (1.0, 7.5, (1.0, 5.0)), (9.0, -9.0, (5.0, -5.0))])
def test_either_wheel_over_the_limit_is_clamped_in_either_direction(left, right, want):
    # Issue 16: the lower clamp looked at one wheel only (tested on the other).
    d = CommandGate(LIMITS).on_command(left, right, 0.0, now_s=0.0)
    assert d.move is True and d.clamped and d.cause is Cause.CLAMPED
    assert (d.left_radps, d.right_radps) == want


@pytest.mark.parametrize('left, right, stop, cause', [
    (math.nan, 1.0, 0.0, Cause.NON_FINITE), (1.0, math.inf, 0.0, Cause.NON_FINITE),
    (1.0, 1.0, math.nan, Cause.NON_FINITE), (11.0, 1.0, 0.0, Cause.OUT_OF_RANGE),
    (1.0, 1.0, 1.5, Cause.BAD_STOP_DEGREE), (1.0, 1.0, -0.1, Cause.BAD_STOP_DEGREE)])
def test_malformed_or_out_of_range_command_is_refused_and_stops(left, right, stop, cause):
    gate = CommandGate(LIMITS)
    gate.on_command(3.0, 3.0, 0.0, now_s=0.0)
    d = gate.on_command(left, right, stop, now_s=0.1)
    assert not d.move and d.refused and d.reason.startswith('refused')
    assert d.cause is cause and d.cause.level is Level.ERROR
    assert not gate.tick(0.2).move


@pytest.mark.parametrize('left, right', [(10.5, 0.0), (0.0, 10.5), (-10.5, 0.0), (0.0, -10.5),
                                         (-11.0, 11.0)])
def test_either_wheel_out_of_range_is_refused(left, right):
    # Issue 16: the refusal looked at one wheel only and was tested on that one.
    gate = CommandGate(LIMITS)
    d = gate.on_command(left, right, 0.0, now_s=0.0)
    assert_stopped(d, Cause.OUT_OF_RANGE, refused=True)
    assert d.reason == (f'refused out-of-range command (left={left:.3f}, right={right:.3f} '
                        f'rad/s; limit 10.0 rad/s)')
    assert gate.target is d


@pytest.mark.parametrize('left, right, stop, cause', [
    (math.nan, 1.0, 0.0, Cause.NON_FINITE), (1.0, 1.0, 1.01, Cause.BAD_STOP_DEGREE),
    (1.0, 1.0, -0.01, Cause.BAD_STOP_DEGREE), ('1', 1.0, 0.0, Cause.NON_FINITE)])
def test_a_refused_command_is_a_bool_false_move_with_still_wheels(left, right, stop, cause):
    assert_stopped(CommandGate(LIMITS).on_command(left, right, stop, now_s=0.0), cause,
                   refused=True)


@pytest.mark.parametrize('age_s', [0.61, 10.0, -0.11, math.nan])
def test_a_command_stamped_outside_the_watchdog_window_is_stale_and_stops(age_s):
    gate = CommandGate(LIMITS)
    assert gate.on_command(3.0, 3.0, 0.0, now_s=0.0, stamp_age_s=0.05).move
    d = gate.on_command(3.0, 3.0, 0.0, now_s=0.1, stamp_age_s=age_s)
    assert not d.move and d.refused and d.cause is Cause.STALE_COMMAND
    assert d.cause.level is Level.WARN and 'stale' in d.reason
    assert not gate.tick(0.2).move
    assert gate.on_command(3.0, 3.0, 0.0, now_s=0.3, stamp_age_s=0.59).move, \
        'a fresh command (within timeout + tolerance) resumes'
    assert gate.on_command(3.0, 3.0, 0.0, now_s=0.3, stamp_age_s=-0.09).move


def test_stamps_at_exactly_the_edges_of_the_window_are_fresh():
    gate = CommandGate(LIMITS)
    oldest = LIMITS.command_timeout_s + LIMITS.stamp_tolerance_s
    assert gate.on_command(3.0, 3.0, 0.0, now_s=0.0, stamp_age_s=oldest).move
    assert gate.on_command(3.0, 3.0, 0.0, now_s=0.0, stamp_age_s=-LIMITS.stamp_tolerance_s).move
    d = gate.on_command(3.0, 3.0, 0.0, now_s=0.0, stamp_age_s=math.nextafter(oldest, 1.0))
    assert_stopped(d, Cause.STALE_COMMAND, refused=True)
    d = gate.on_command(3.0, 3.0, 0.0, now_s=0.0, stamp_age_s=-0.1000001)
    assert_stopped(d, Cause.STALE_COMMAND, refused=True)


def test_stop_degree_above_threshold_stops_without_a_refusal():
    d = CommandGate(LIMITS).on_command(4.0, 4.0, 0.51, now_s=0.0)
    assert not d.move and not d.refused and 'stop requested' in d.reason
    assert CommandGate(LIMITS).on_command(4.0, 4.0, 0.5, now_s=0.0).move


def test_stop_degree_one_is_a_stop_request_not_a_refusal():
    d = CommandGate(LIMITS).on_command(4.0, 4.0, 1.0, now_s=0.0)
    assert_stopped(d, Cause.STOP_REQUESTED, refused=False)
    assert d.reason == 'stop requested (stop_degree 1.00)'
    d = CommandGate(LIMITS).on_command(4.0, 4.0, 0.0, now_s=0.0)
    assert d.move and d.cause is Cause.NONE


def test_watchdog_stops_after_the_timeout_and_a_fresh_command_resumes():
    gate = CommandGate(LIMITS)
    gate.on_command(4.0, 4.0, 0.0, now_s=10.0)
    assert gate.tick(10.45).move
    d = gate.tick(10.55)
    assert not d.move and d.reason.startswith('watchdog') and d.cause is Cause.WATCHDOG
    assert not gate.tick(20.0).move
    assert gate.on_command(4.0, 4.0, 0.0, now_s=20.0).move


def test_the_watchdog_does_not_fire_at_exactly_the_timeout():
    # Issue 16: '>' vs '>=' -- no test ticked at exactly the timeout.
    gate = CommandGate(LIMITS)
    gate.on_command(4.0, 4.0, 0.0, now_s=10.0)
    assert gate.command_age_s(10.5) == 0.5
    assert gate.tick(10.5).move
    d = gate.tick(math.nextafter(10.5, 11.0))
    assert_stopped(d, Cause.WATCHDOG, refused=False)
    assert d.reason == 'watchdog: no command for 0.50 s (limit 0.50 s)'


def test_block_refuses_until_unblocked_and_then_waits_for_a_fresh_command():
    gate = CommandGate(LIMITS)
    gate.on_command(4.0, 4.0, 0.0, now_s=0.0)
    gate.block(Cause.BASE_FAULT, 'base fault: overload')
    assert not gate.tick(0.1).move
    d = gate.on_command(4.0, 4.0, 0.0, now_s=0.2)
    assert d.refused and 'overload' in d.reason and d.cause is Cause.BASE_FAULT
    assert gate.unblock('base')
    assert not gate.tick(0.3).move
    assert gate.on_command(4.0, 4.0, 0.0, now_s=0.4).move


def test_a_refusal_while_blocked_is_a_bool_false_move_with_the_blocks_cause():
    gate = CommandGate(LIMITS)
    gate.block(Cause.GRIP_RELEASED, 'grip released')
    d = gate.on_command(3.0, 3.0, 0.0, now_s=0.0)
    assert_stopped(d, Cause.GRIP_RELEASED, refused=True)
    assert d.reason == 'refused command: grip released'


def test_block_stops_with_its_cause_and_reason_and_blocked_names_it():
    gate = CommandGate(LIMITS)
    gate.on_command(3.0, 3.0, 0.0, now_s=0.0)
    d = gate.block(Cause.BASE_FAULT, 'overload')
    assert gate.target is d
    assert_stopped(d, Cause.BASE_FAULT, refused=False)
    assert d.reason == 'overload'
    assert gate.blocked('base') is Cause.BASE_FAULT
    assert gate.blocked('grip') is None and gate.blocked('link') is None
    assert gate.blocked_reason == 'overload'


def test_blocks_of_different_groups_stand_until_each_lifts_and_the_worst_is_reported():
    gate = CommandGate(LIMITS)
    gate.block(Cause.GRIP_RELEASED, 'grip released')
    gate.block(Cause.BASE_FAULT, 'base fault: overload')
    assert gate.block_cause is Cause.BASE_FAULT
    assert not gate.unblock('grip'), 'the base fault still blocks'
    assert gate.on_command(4.0, 4.0, 0.0, now_s=0.0).refused
    assert gate.unblock('base') and gate.block_cause is None
    assert gate.on_command(4.0, 4.0, 0.0, now_s=0.1).move


def test_stop_sets_a_stopped_target_with_its_cause_and_reason():
    gate = CommandGate(LIMITS)
    gate.on_command(3.0, 3.0, 0.0, now_s=0.0)
    d = gate.stop(Cause.CONTROL_STALL, 'stalled')
    assert gate.target is d and d == Decision(False, reason='stalled', cause=Cause.CONTROL_STALL)
    assert gate.on_command(3.0, 3.0, 0.0, now_s=0.1).move


def test_unblocking_a_group_that_is_not_blocked_is_harmless():
    gate = CommandGate(LIMITS)
    assert gate.unblock('base') is True
    gate.block(Cause.GRIP_WAITING, 'waiting')
    assert gate.unblock('link') is False
    assert gate.unblock('grip') is True


def test_every_cause_has_a_level_and_refusals_and_faults_are_not_ok():
    assert {c.key for c in Cause} and len({c.key for c in Cause}) == len(Cause)
    ok = {c for c in Cause if c.level is Level.OK}
    assert ok == {Cause.NONE, Cause.STOP_REQUESTED, Cause.WAITING, Cause.SHUTDOWN}
    for cause in (Cause.LINK_FAULT, Cause.LINK_LOST, Cause.LINK_ESCALATED, Cause.BASE_FAULT,
                  Cause.GRIP_STALE, Cause.CONTROL_STALL, Cause.STOP_FAILED, Cause.NON_FINITE):
        assert cause.level is Level.ERROR


def test_safety_limits_defaults_are_the_papers_and_the_drivers_figures():
    # Issue 16: the defaults were never checked against the paper.
    d = CommandLimits()
    assert d.max_wheel_radps == paper.COLLECT_WHEEL_MAX_RADPS == 5.0
    assert d.reject_wheel_radps == 2.0 * d.max_wheel_radps == 10.0
    assert paper.STEP_S == 0.25 and d.command_timeout_s == 2 * paper.STEP_S == 0.5
    assert d.stop_threshold == paper.STOP_THRESHOLD == 0.5
    assert d.stamp_tolerance_s == 0.1
    assert CommandGate().limits == d
