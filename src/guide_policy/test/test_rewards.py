"""G Only and G + H rewards against values computed by hand."""

import numpy as np
import pytest

from guide_common import paper
from guide_policy.rewards import REWARDS, completion_time_s, g_only, g_plus_h, hit_cap, reward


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


def test_completion_time_and_cap():
    assert completion_time_s(np.array([40, 100])) == pytest.approx([10.0, 25.0])
    steps = np.array([99, 100, 100, 30])
    stopped = np.array([True, True, False, False])
    assert hit_cap(steps, stopped).tolist() == [False, False, True, False]


def test_reward_by_name():
    assert sorted(REWARDS) == ['g_only', 'g_plus_h']
    args = (np.array([10.0]), np.array([0.2]), np.array([False]))
    assert reward('g_only', *args) == pytest.approx([-30.0])
    assert reward('g_plus_h', *args, sparc=np.array([-1.0])) == pytest.approx([-60.0])
    with pytest.raises(ValueError):
        reward('g_plus_h', *args)
    with pytest.raises(ValueError):
        reward('h_only', *args)
