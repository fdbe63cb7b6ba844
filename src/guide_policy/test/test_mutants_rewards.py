"""Rewards in float64 whatever the input precision, integer flags, and named errors."""

import numpy as np
import pytest

from guide_common import paper
from guide_policy.rewards import completion_time_s, g_only, g_plus_h, hit_cap, reward


def test_completion_time_is_float64():
    assert completion_time_s(np.array([40.0], np.float32)).dtype == np.float64
    assert completion_time_s([40, 100]).tolist() == [10.0, 25.0]


def test_rewards_are_computed_in_float64_from_float32_inputs():
    t = np.array([10.25, 17.5], np.float32)
    f = np.array([0.123, 0.456], np.float32)
    sparc = np.array([-1.37, -2.11], np.float32)
    late = np.array([False, True])
    want = (-1.0 * t.astype(np.float64) - 100.0 * f.astype(np.float64)
            + np.where(late, -500.0, 0.0))
    got = g_only(t, f, late)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, want)
    got = g_plus_h(t, f, late, sparc)
    np.testing.assert_array_equal(got, want + 30.0 * sparc.astype(np.float64))


def test_timed_out_and_stopped_flags_may_be_integers():
    assert g_only([10.0, 10.0], [0.0, 0.0], [0, 1]).tolist() == [-10.0, -510.0]
    capped = hit_cap([100, 100, 50], [0, 1, 0])
    assert capped.dtype == bool and capped.tolist() == [True, False, False]
    assert hit_cap([paper.EPISODE_CAP_STEPS], [0.0]).tolist() == [True]


def test_reward_by_name_passes_the_timeout_on():
    args = (np.array([25.0]), np.array([0.0]), np.array([True]))
    assert reward('g_only', *args).tolist() == [-525.0]
    assert reward('g_plus_h', *args, sparc=np.array([0.0])).tolist() == [-525.0]


def test_reward_errors_name_the_problem():
    args = (np.array([10.0]), np.array([0.2]), np.array([False]))
    with pytest.raises(ValueError, match='^g_plus_h needs the SPARC of each episode$'):
        reward('g_plus_h', *args)
    with pytest.raises(ValueError, match=r"^unknown reward 'h_only'; one of \['g_only', "
                                         r"'g_plus_h'\]$"):
        reward('h_only', *args)
