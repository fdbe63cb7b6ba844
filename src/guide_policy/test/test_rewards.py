"""G Only, G + H and G + F rewards against values computed by hand.

In float64 whatever the input precision, with integer flags, and refusals that name the
problem.
"""

import numpy as np
import pytest

from guide_common import paper
from guide_policy.rewards import (
    FORCE_WEIGHT,
    REWARDS,
    completion_time_s,
    g_only,
    g_plus_f,
    g_plus_h,
    hit_cap,
    reward,
)


def test_the_papers_weights():
    assert (paper.REWARD_TIME_WEIGHT, paper.REWARD_FRECHET_WEIGHT, paper.REWARD_SPARC_WEIGHT,
            paper.TIMEOUT_PENALTY, paper.EPISODE_CAP_STEPS) == (-1.0, -100.0, 30.0, -500.0, 100)


def test_g_only_by_hand():
    assert g_only(10.0, 0.2, False) == pytest.approx(-10.0 - 20.0)
    # Timed out at the cap: 100 steps = 25 s, plus the penalty.
    assert g_only(25.0, 0.5, True) == pytest.approx(-25.0 - 50.0 - 500.0)
    out = g_only(np.array([10.0, 12.5, 25.0]), np.array([0.2, 0.0, 1.0]),
                 np.array([False, False, True]))
    assert out == pytest.approx([-30.0, -12.5, -625.0])
    assert g_only(10.0, 0.2, False, sparc=-3.0) == pytest.approx(-30.0)  # SPARC ignored


def test_g_plus_h_by_hand():
    assert g_plus_h(10.0, 0.2, False, -1.5) == pytest.approx(-30.0 - 45.0)
    out = g_plus_h(np.array([10.0, 25.0]), np.array([0.2, 1.0]), np.array([False, True]),
                   np.array([-1.4, 0.0]))
    assert out == pytest.approx([-72.0, -625.0])


def test_g_plus_f_by_hand():
    assert FORCE_WEIGHT == 10.0
    assert g_plus_f(10.0, 0.2, False, force_rms_n=3.0) == pytest.approx(-30.0 - 30.0)
    out = g_plus_f(np.array([10.0, 25.0]), np.array([0.2, 1.0]), np.array([False, True]),
                   force_rms_n=np.array([0.5, 0.0]))
    assert out == pytest.approx([-35.0, -625.0])
    assert g_plus_f(10.0, 0.2, False, sparc=-9.0, force_rms_n=0.0) == pytest.approx(-30.0)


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


def test_completion_time_and_cap():
    assert completion_time_s(np.array([40, 100])) == pytest.approx([10.0, 25.0])
    steps = np.array([99, 100, 100, 30])
    stopped = np.array([True, True, False, False])
    assert hit_cap(steps, stopped).tolist() == [False, False, True, False]


def test_completion_time_is_float64_seconds_of_steps():
    assert completion_time_s(np.array([40.0], np.float32)).dtype == np.float64
    assert completion_time_s([40, 100]).tolist() == [10.0, 25.0]


def test_reward_by_name():
    assert sorted(REWARDS) == ['g_only', 'g_plus_f', 'g_plus_h']
    args = (np.array([10.0]), np.array([0.2]), np.array([False]))
    assert reward('g_only', *args) == pytest.approx([-30.0])
    assert reward('g_plus_h', *args, sparc=np.array([-1.0])) == pytest.approx([-60.0])
    with pytest.raises(ValueError):
        reward('g_plus_h', *args)
    assert reward('g_plus_f', *args, force_rms_n=np.array([2.0])) == pytest.approx([-50.0])
    with pytest.raises(ValueError):
        reward('g_plus_f', *args, sparc=np.array([-1.0]))
    with pytest.raises(ValueError):
        reward('h_only', *args)


def test_reward_by_name_passes_the_timeout_on():
    args = (np.array([25.0]), np.array([0.0]), np.array([True]))
    assert reward('g_only', *args).tolist() == [-525.0]
    assert reward('g_plus_h', *args, sparc=np.array([0.0])).tolist() == [-525.0]
    assert reward('g_plus_f', *args, force_rms_n=np.array([0.0])).tolist() == [-525.0]


def test_reward_refusals_name_the_problem():
    args = (np.array([10.0]), np.array([0.2]), np.array([False]))
    with pytest.raises(ValueError, match='^g_plus_h needs the SPARC of each episode$'):
        reward('g_plus_h', *args)
    with pytest.raises(ValueError, match='^g_plus_f needs the RMS handle force of each '
                                         'episode$'):
        reward('g_plus_f', *args)
    with pytest.raises(ValueError, match=r"^unknown reward 'h_only'; one of \['g_only', "
                                         r"'g_plus_f', 'g_plus_h'\]$"):
        reward('h_only', *args)


def test_a_comfort_weight_replaces_the_default_and_only_where_there_is_a_term():
    args = (np.array([10.0]), np.array([0.2]), np.array([False]))
    assert reward('g_plus_h', *args, sparc=np.array([-1.0]), weight=100.0) == \
        pytest.approx([-130.0])
    assert reward('g_plus_h', *args, sparc=np.array([-1.0]), weight=None) == \
        pytest.approx([-60.0])
    assert reward('g_plus_f', *args, force_rms_n=np.array([2.0]), weight=0.0) == \
        pytest.approx([-30.0])
    with pytest.raises(ValueError, match='^g_only has no comfort term to weigh$'):
        reward('g_only', *args, weight=30.0)
