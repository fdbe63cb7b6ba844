"""The safety gate clamps, refuses, stops on request and runs the watchdog."""

import math

import pytest

from guide_common.command import CommandLimits
from guide_drivers.stella_b2.causes import Cause, Level
from guide_drivers.stella_b2.safety import CommandGate

LIMITS = CommandLimits(max_wheel_radps=5.0, reject_wheel_radps=10.0, command_timeout_s=0.5,
                      stop_threshold=0.5, stamp_tolerance_s=0.1)


def test_valid_command_passes_unchanged():
    d = CommandGate(LIMITS).on_command(3.0, 4.0, 0.1, now_s=0.0)
    assert d.move and (d.left_radps, d.right_radps) == (3.0, 4.0) and not d.reason


def test_over_limit_command_is_clamped_and_says_so():
    d = CommandGate(LIMITS).on_command(7.5, -6.0, 0.0, now_s=0.0)
    assert d.move and d.clamped and (d.left_radps, d.right_radps) == (5.0, -5.0)
    assert 'clamped' in d.reason and d.cause is Cause.CLAMPED and d.cause.level is Level.WARN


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


def test_stop_degree_above_threshold_stops_without_a_refusal():
    d = CommandGate(LIMITS).on_command(4.0, 4.0, 0.51, now_s=0.0)
    assert not d.move and not d.refused and 'stop requested' in d.reason
    assert CommandGate(LIMITS).on_command(4.0, 4.0, 0.5, now_s=0.0).move


def test_watchdog_stops_after_the_timeout_and_a_fresh_command_resumes():
    gate = CommandGate(LIMITS)
    gate.on_command(4.0, 4.0, 0.0, now_s=10.0)
    assert gate.tick(10.45).move
    d = gate.tick(10.55)
    assert not d.move and d.reason.startswith('watchdog') and d.cause is Cause.WATCHDOG
    assert not gate.tick(20.0).move
    assert gate.on_command(4.0, 4.0, 0.0, now_s=20.0).move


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


def test_blocks_of_different_groups_stand_until_each_lifts_and_the_worst_is_reported():
    gate = CommandGate(LIMITS)
    gate.block(Cause.GRIP_RELEASED, 'grip released')
    gate.block(Cause.BASE_FAULT, 'base fault: overload')
    assert gate.block_cause is Cause.BASE_FAULT
    assert not gate.unblock('grip'), 'the base fault still blocks'
    assert gate.on_command(4.0, 4.0, 0.0, now_s=0.0).refused
    assert gate.unblock('base') and gate.block_cause is None
    assert gate.on_command(4.0, 4.0, 0.0, now_s=0.1).move


def test_every_cause_has_a_level_and_refusals_and_faults_are_not_ok():
    assert {c.key for c in Cause} and len({c.key for c in Cause}) == len(Cause)
    ok = {c for c in Cause if c.level is Level.OK}
    assert ok == {Cause.NONE, Cause.STOP_REQUESTED, Cause.WAITING, Cause.SHUTDOWN}
    for cause in (Cause.LINK_FAULT, Cause.LINK_LOST, Cause.LINK_ESCALATED, Cause.BASE_FAULT,
                  Cause.GRIP_STALE, Cause.CONTROL_STALL, Cause.STOP_FAILED, Cause.NON_FINITE):
        assert cause.level is Level.ERROR
