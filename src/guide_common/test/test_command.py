"""The wheel-command contract: what the base executes, clamps and refuses, at its boundaries."""

import dataclasses
import math

import numpy as np
import pytest

from guide_common import paper
from guide_common.command import (
    LIMITS,
    CommandLimits,
    CommandRefused,
    Refusal,
    Verdict,
    executed_action,
    judge_command,
)

NAN, INF = math.nan, math.inf


def refusal_of(*args, **kwargs) -> CommandRefused:
    with pytest.raises(CommandRefused) as err:
        judge_command(*args, **kwargs)
    return err.value


def test_the_robots_figures_are_the_contracts_defaults():
    assert (LIMITS.max_wheel_radps, LIMITS.reject_wheel_radps) == (5.0, 10.0)
    assert LIMITS.max_wheel_radps == paper.COLLECT_WHEEL_MAX_RADPS, \
        'the base executes the whole range the HPPN was trained on'
    assert LIMITS.command_timeout_s == 2 * paper.STEP_S
    assert LIMITS.stop_threshold == paper.STOP_THRESHOLD
    assert LIMITS.stamp_tolerance_s == 0.1
    assert LIMITS == CommandLimits() and LIMITS.problems() == []


def test_a_command_within_the_limit_is_executed_as_sent():
    assert judge_command(4.0, -3.5, 0.0) == Verdict(4.0, -3.5)
    assert judge_command(5.0, -5.0, 0.5) == Verdict(5.0, -5.0), 'the limits themselves pass'
    assert judge_command(1, 2, 0).action.dtype == np.float64


@pytest.mark.parametrize('left, right, executed', [
    (5.01, 3.0, (5.0, 3.0)), (3.0, -7.0, (3.0, -5.0)), (10.0, -10.0, (5.0, -5.0))])
def test_a_command_beyond_the_limit_and_within_the_refusal_is_clamped(left, right, executed):
    verdict = judge_command(left, right, 0.2)
    assert (verdict.left_radps, verdict.right_radps) == executed
    assert verdict.clamped and not verdict.stop


@pytest.mark.parametrize('left, right', [(10.01, 0.0), (0.0, -10.01), (40.0, 3.5)])
def test_a_command_beyond_the_refusal_limit_is_refused_as_out_of_range(left, right):
    err = refusal_of(left, right, 0.0)
    assert err.refusal is Refusal.OUT_OF_RANGE
    assert str(err) == (f'out-of-range command (left={left:.3f}, right={right:.3f} rad/s; '
                        'limit 10.0 rad/s)')


@pytest.mark.parametrize('args', [(NAN, 3.5, 0.0), (4.0, INF, 0.0), (4.0, 3.5, NAN),
                                  (-INF, 3.5, 0.0), ('4', 3.5, 0.0), (None, 3.5, 0.0)])
def test_a_non_finite_or_non_numeric_command_is_refused(args):
    err = refusal_of(*args)
    assert err.refusal is Refusal.NON_FINITE and str(err).startswith('non-finite command (')


@pytest.mark.parametrize('degree', [-0.01, 1.01, -INF])
def test_a_stop_degree_outside_zero_to_one_is_refused(degree):
    err = refusal_of(4.0, 3.5, degree)
    if math.isinf(degree):
        assert err.refusal is Refusal.NON_FINITE
    else:
        assert err.refusal is Refusal.BAD_STOP_DEGREE
        assert str(err) == f'stop_degree {degree} outside [0, 1]'


def test_a_stop_request_is_no_motion_whatever_the_wheels_say():
    assert judge_command(4.0, 3.5, 0.51) == Verdict(0.0, 0.0, stop=True)
    assert judge_command(9.0, 3.5, 1.0).action.tolist() == [0.0, 0.0]
    assert not judge_command(4.0, 3.5, 0.5).stop, 'the threshold itself does not stop'


def test_the_first_fault_of_several_decides_the_refusal():
    assert refusal_of(NAN, 40.0, 2.0).refusal is Refusal.NON_FINITE
    assert refusal_of(40.0, 3.5, 2.0).refusal is Refusal.BAD_STOP_DEGREE
    assert refusal_of(40.0, 3.5, 0.0, stamp_age_s=9.0).refusal is Refusal.OUT_OF_RANGE


@pytest.mark.parametrize('age_s, stale', [(0.0, False), (0.6, False), (0.61, True),
                                          (-0.1, False), (-0.11, True), (NAN, True),
                                          (INF, True)])
def test_a_stamp_older_than_the_watchdog_or_ahead_of_the_clock_is_stale(age_s, stale):
    if stale:
        err = refusal_of(4.0, 3.5, 0.0, stamp_age_s=age_s)
        assert err.refusal is Refusal.STALE and 'accepted -0.10 to 0.60 s' in str(err)
    else:
        assert judge_command(4.0, 3.5, 0.0, stamp_age_s=age_s) == Verdict(4.0, 3.5)


def test_a_stale_stop_request_is_still_refused():
    assert refusal_of(0.0, 0.0, 1.0, stamp_age_s=5.0).refusal is Refusal.STALE


def test_other_limits_move_every_boundary():
    slow = CommandLimits(max_wheel_radps=2.0, reject_wheel_radps=3.0, stop_threshold=0.9,
                         command_timeout_s=1.0, stamp_tolerance_s=0.0)
    assert judge_command(2.5, 1.0, 0.8, slow) == Verdict(2.0, 1.0, clamped=True)
    assert refusal_of(3.1, 1.0, 0.0, slow).refusal is Refusal.OUT_OF_RANGE
    assert judge_command(1.0, 1.0, 0.95, slow).stop
    assert refusal_of(1.0, 1.0, 0.0, slow, stamp_age_s=-0.01).refusal is Refusal.STALE
    assert judge_command(1.0, 1.0, 0.0, slow, stamp_age_s=1.0) == Verdict(1.0, 1.0)


def test_the_executed_action_is_zero_for_a_refusal_or_a_stop():
    assert executed_action(7.0, -3.0, 0.0).tolist() == [5.0, -3.0]
    assert executed_action(11.0, 3.0, 0.0).tolist() == [0.0, 0.0]
    assert executed_action(NAN, 3.0, 0.0).tolist() == [0.0, 0.0]
    assert executed_action(4.0, 3.0, 0.9).tolist() == [0.0, 0.0]


@pytest.mark.parametrize('change, phrase', [
    ({'max_wheel_radps': NAN}, 'max_wheel_radps must be a finite number > 0 (got nan)'),
    ({'max_wheel_radps': 0.0}, 'max_wheel_radps must be a finite number > 0 (got 0.0)'),
    ({'reject_wheel_radps': -1.0}, 'reject_wheel_radps must be a finite number > 0'),
    ({'command_timeout_s': INF}, 'command_timeout_s must be a finite number > 0'),
    ({'command_timeout_s': '0.5'}, 'command_timeout_s must be a finite number > 0'),
    ({'stamp_tolerance_s': -0.1}, 'stamp_tolerance_s must be a finite number >= 0'),
    ({'stamp_tolerance_s': INF}, 'stamp_tolerance_s must be a finite number >= 0'),
    ({'stop_threshold': 1.5}, 'stop_threshold must be within [0, 1] (got 1.5)'),
    ({'max_wheel_radps': 12.0}, 'reject_wheel_radps (10.0) must not be below max_wheel_radps '
                                '(12.0)')])
def test_limits_the_contract_cannot_hold_with_are_named(change, phrase):
    problems = dataclasses.replace(LIMITS, **change).problems()
    assert len(problems) == 1 and problems[0].startswith(phrase), problems


def test_limits_at_their_edges_are_accepted():
    assert CommandLimits(stamp_tolerance_s=0.0, stop_threshold=0.0).problems() == []
    assert CommandLimits(max_wheel_radps=10.0, stop_threshold=1.0).problems() == []
