"""Tests claim ROS domains that no concurrent test (of this run or another) holds."""

from conftest import _claim_domain


def test_two_claims_never_share_a_domain_until_released():
    (a, lock_a), (b, lock_b) = _claim_domain(), _claim_domain()
    assert a != b
    lock_a.close()
    lock_b.close()
