"""CV rounding with the clamp on the wire value; link trust after faults and its escalation.

CV limits at exact products and the default sign; the link-health boundaries run on
monotonic times far from zero too (a driver up for hours), where a sum mistaken for a
difference shows, and at exactly the window and quiet-period edges.
"""

import pytest

from guide_drivers.stella_b2.health import HealthConfig, LinkHealth
from guide_drivers.stella_b2.units import cv_limit, wheel_to_cv


def test_the_clamp_applies_to_the_wire_value_after_gear_ratio_and_sign():
    limit = cv_limit(5.0, 13.71)
    assert limit == 68, 'floor: 68 CV is 4.96 rad/s, 69 would exceed 5 rad/s'
    assert wheel_to_cv(4.0, 13.71, 1, limit) == 55
    assert wheel_to_cv(4.0, 13.71, -1, limit) == -55
    assert wheel_to_cv(5.0, 13.71, 1, limit) == 68
    assert wheel_to_cv(-9.0, 13.71, 1, limit) == -68
    assert wheel_to_cv(9.0, 13.71, -1, limit) == -68
    assert cv_limit(50.0, 13.71) == 270, 'never beyond the protocol cap'
    assert wheel_to_cv(100.0, 13.71) == 270


def test_cv_limit_keeps_an_exact_product_and_rounding_just_below_it():
    assert cv_limit(5.0, 2.0) == 10, 'an exact product is allowed, not one unit less'
    assert 0.57 * 100.0 < 57, 'float rounding puts the product just below 57'
    assert cv_limit(0.57, 100.0) == 57


def test_wheel_to_cv_defaults_to_the_plain_sign():
    assert wheel_to_cv(1.0, 10.0) == 10
    assert wheel_to_cv(-2.5, 10.0, -1) == 25


CFG = HealthConfig(recover_exchanges=3, escalate_faults=3, escalate_window_s=10.0,
                   quiet_period_s=5.0)


def test_one_good_exchange_after_a_fault_is_not_trust():
    h = LinkHealth(CFG)
    h.fault(0.0)
    h.good(0.05)
    assert not h.trusted()
    h.good(0.1)
    h.good(0.15)
    assert h.trusted()


def test_a_new_link_health_knows_nothing_and_needs_every_good_exchange():
    h = LinkHealth(CFG)
    assert h.good_in_a_row == 0 and h.escalated is False and not h.trusted()
    h.good(100.0)
    h.good(100.05)
    assert not h.trusted()
    h.good(100.1)
    assert h.trusted()


def test_intermittent_faults_escalate_and_only_a_quiet_period_restores_trust():
    h = LinkHealth(CFG)
    t = 0.0
    for _ in range(3):       # fault, good, good: never three good in a row
        assert not h.trusted()
        h.fault(t)
        h.good(t + 0.05)
        h.good(t + 0.1)
        t += 0.15
    assert h.escalated
    for k in range(20):      # 1 s of good exchanges is not the 5 s quiet period
        h.good(t + 0.05 * k)
    assert not h.trusted()
    h.good(t + 5.0)
    assert h.trusted() and not h.escalated


def test_faults_exactly_a_window_apart_still_escalate():
    h = LinkHealth(CFG)
    for t in (1000.0, 1005.0):
        assert h.fault(t) is False
        h.good(t + 0.05)
    assert h.fault(1010.0) is True, 'the first episode is 10.0 s old: inside the window'
    assert h.escalated is True


@pytest.mark.parametrize('offset', [0.0, 5000.0])
def test_trust_returns_after_exactly_the_quiet_period(offset):
    h = LinkHealth(CFG)
    for t in (0.0, 1.0, 2.0):
        h.fault(offset + t)
        h.good(offset + t + 0.1)
    assert h.escalated
    for k in range(5):
        h.good(offset + 3.0 + 0.5 * k)
    assert h.escalated is True and not h.trusted(), '3 s after the last fault: not quiet yet'
    h.good(offset + 2.0 + 5.0)
    assert h.escalated is False and h.trusted()


def test_a_continuous_fault_is_one_episode_and_old_episodes_age_out():
    h = LinkHealth(CFG)
    for k in range(10):
        h.fault(0.05 * k)
    assert not h.escalated
    h.good(1.0)
    h.fault(20.0)
    h.good(20.1)
    h.fault(40.0)
    assert not h.escalated, 'episodes 20 s apart are not repeated faults'
    h.new_link()
    assert h.good_in_a_row == 0


def test_episodes_age_out_of_the_window_on_a_late_clock():
    h = LinkHealth(CFG)
    for t in (1000.0, 1001.0):
        h.fault(t)
        h.good(t + 0.05)
    assert h.fault(1002.0) is True, 'three episodes within 2 s escalate'
    h2 = LinkHealth(CFG)
    for t in (1000.0, 1011.0):
        h2.fault(t)
        h2.good(t + 0.05)
    assert h2.fault(1012.0) is False, 'the first episode is 12 s old'


@pytest.mark.parametrize('n', [1, 2])
def test_fewer_good_exchanges_than_required_keep_the_link_untrusted(n):
    h = LinkHealth(CFG)
    h.new_link()
    for k in range(n):
        h.good(0.05 * k)
    assert not h.trusted()
