"""Property tests of send_goal's subscribers (mocap/human, mocap/robot; issue 28).

send_goal measures an episode from the motion-capture poses it received. Whatever they
hold (NaN where a marker was lost, inf, huge, out of order, duplicated stamps), it either
reports three finite figures from the usable poses or refuses with one reason.
"""

import math

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from guide_policy import goal_paths
from guide_policy.send_goal import measure, usable_poses
from helpers.msg_strategies import floats, fuzz

ROW = st.tuples(st.one_of(st.floats(0.0, 20.0), floats()), floats(-5.0, 5.0), floats(-5.0, 5.0),
                floats(-4.0, 4.0))
GOAL = goal_paths.user_test_paths()['straight']


@fuzz(150)
@given(st.lists(ROW, max_size=40), st.lists(ROW, max_size=5),
       st.sampled_from(('goal_start', 'hppn_episode')))
def test_any_mocap_gives_finite_figures_or_one_reason(human, robot, frame):
    try:
        figures = measure(GOAL, frame, 0.0, 10.0, human, robot)
    except ValueError as err:
        assert 'usable' in str(err) or 'no mocap/robot pose' in str(err)
        return
    assert np.isfinite(figures).all(), figures


def test_lost_markers_repeats_and_reordering_do_not_change_the_measure():
    t = np.arange(0.0, 8.0, 0.05)
    clean = [(s, 0.5 * s, 0.0, 0.0) for s in t]
    noisy = clean[::-1] + [(1.0, math.nan, 0.0, 0.0), (2.0, 1e9, 0.0, 0.0)] + clean[:20]
    assert len(usable_poses(noisy)) == len(clean)
    assert measure(GOAL, 'goal_start', 0.0, 8.0, noisy, []) == \
        pytest.approx(measure(GOAL, 'goal_start', 0.0, 8.0, clean, []))
