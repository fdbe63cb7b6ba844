"""CV rounding with the clamp on the wire value; link trust after faults and its escalation."""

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


@pytest.mark.parametrize('n', [1, 2])
def test_fewer_good_exchanges_than_required_keep_the_link_untrusted(n):
    h = LinkHealth(CFG)
    h.new_link()
    for k in range(n):
        h.good(0.05 * k)
    assert not h.trusted()
