"""CV limits at exact products, default sign, and link-health boundaries at any clock offset.

The link-health tests run on monotonic times far from zero (a driver up for hours), where a
sum mistaken for a difference shows, and at exactly the window and quiet-period edges.
"""

import pytest

from guide_drivers.stella_b2.health import HealthConfig, LinkHealth
from guide_drivers.stella_b2.units import cv_limit, wheel_to_cv

CFG = HealthConfig(recover_exchanges=3, escalate_faults=3, escalate_window_s=10.0,
                   quiet_period_s=5.0)


def test_cv_limit_keeps_an_exact_product_and_rounding_just_below_it():
    assert cv_limit(5.0, 2.0) == 10, 'an exact product is allowed, not one unit less'
    assert 0.57 * 100.0 < 57, 'float rounding puts the product just below 57'
    assert cv_limit(0.57, 100.0) == 57


def test_wheel_to_cv_defaults_to_the_plain_sign():
    assert wheel_to_cv(1.0, 10.0) == 10
    assert wheel_to_cv(-2.5, 10.0, -1) == 25


def test_a_new_link_health_knows_nothing_and_needs_every_good_exchange():
    h = LinkHealth(CFG)
    assert h.good_in_a_row == 0 and h.escalated is False and not h.trusted()
    h.good(100.0)
    h.good(100.05)
    assert not h.trusted()
    h.good(100.1)
    assert h.trusted()


def test_faults_exactly_a_window_apart_still_escalate():
    h = LinkHealth(CFG)
    for t in (1000.0, 1005.0):
        assert h.fault(t) is False
        h.good(t + 0.05)
    assert h.fault(1010.0) is True, 'the first episode is 10.0 s old: inside the window'
    assert h.escalated is True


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
