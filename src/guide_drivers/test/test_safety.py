"""The safety gate clamps, refuses, stops on request and runs the watchdog."""

import math

import pytest

from guide_drivers.stella_b2.safety import CommandGate, SafetyLimits

LIMITS = SafetyLimits(max_wheel_radps=5.0, reject_wheel_radps=10.0, command_timeout_s=0.5,
                      stop_threshold=0.5)


def test_valid_command_passes_unchanged():
    d = CommandGate(LIMITS).on_command(3.0, 4.0, 0.1, now_s=0.0)
    assert d.move and (d.left_radps, d.right_radps) == (3.0, 4.0) and not d.reason


def test_over_limit_command_is_clamped_and_says_so():
    d = CommandGate(LIMITS).on_command(7.5, -6.0, 0.0, now_s=0.0)
    assert d.move and d.clamped and (d.left_radps, d.right_radps) == (5.0, -5.0)
    assert 'clamped' in d.reason


@pytest.mark.parametrize('left, right, stop', [(math.nan, 1.0, 0.0), (1.0, math.inf, 0.0),
                                               (1.0, 1.0, math.nan), (11.0, 1.0, 0.0),
                                               (1.0, 1.0, 1.5), (1.0, 1.0, -0.1)])
def test_malformed_or_out_of_range_command_is_refused_and_stops(left, right, stop):
    gate = CommandGate(LIMITS)
    gate.on_command(3.0, 3.0, 0.0, now_s=0.0)
    d = gate.on_command(left, right, stop, now_s=0.1)
    assert not d.move and d.refused and d.reason.startswith('refused')
    assert not gate.tick(0.2).move


def test_stop_degree_above_threshold_stops_without_a_refusal():
    d = CommandGate(LIMITS).on_command(4.0, 4.0, 0.51, now_s=0.0)
    assert not d.move and not d.refused and 'stop requested' in d.reason
    assert CommandGate(LIMITS).on_command(4.0, 4.0, 0.5, now_s=0.0).move


def test_watchdog_stops_after_the_timeout_and_a_fresh_command_resumes():
    gate = CommandGate(LIMITS)
    gate.on_command(4.0, 4.0, 0.0, now_s=10.0)
    assert gate.tick(10.45).move
    d = gate.tick(10.55)
    assert not d.move and d.reason.startswith('watchdog')
    assert not gate.tick(20.0).move
    assert gate.on_command(4.0, 4.0, 0.0, now_s=20.0).move


def test_block_refuses_until_unblocked_and_then_waits_for_a_fresh_command():
    gate = CommandGate(LIMITS)
    gate.on_command(4.0, 4.0, 0.0, now_s=0.0)
    gate.block('base fault: overload')
    assert not gate.tick(0.1).move
    d = gate.on_command(4.0, 4.0, 0.0, now_s=0.2)
    assert d.refused and 'overload' in d.reason
    gate.unblock()
    assert not gate.tick(0.3).move
    assert gate.on_command(4.0, 4.0, 0.0, now_s=0.4).move
