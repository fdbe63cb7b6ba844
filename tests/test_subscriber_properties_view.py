"""Property tests of guidance_view's subscribers (hppn/state, handle/force; issue 28).

Whatever a state or a force holds (NaN, inf, huge, subnormal), nothing non-finite is drawn:
a state whose poses are not finite draws nothing, a force that would not make a finite
arrow draws no arrow, and the next good state is drawn where it says.
"""

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from guide_policy.view import view_of
from helpers.msg_strategies import floats, fuzz

POSE = st.tuples(floats(), floats(), floats())


@fuzz(200)
@given(POSE, POSE, st.one_of(st.none(), st.tuples(floats(), floats())),
       st.sampled_from((0.05, 1.0, 1e-9)))
def test_nothing_non_finite_is_drawn_and_the_next_good_state_is(robot, person, force, scale):
    drawn = view_of(robot, person, force, scale)
    if drawn is not None:
        robot_xy, person_xy, arrow = drawn
        assert np.isfinite(robot_xy).all() and np.isfinite(person_xy).all()
        assert arrow is None or all(np.isfinite(p).all() for p in arrow)
    else:
        assert not np.isfinite([*robot, *person]).all() or max(map(abs, [*robot, *person])) > 1e300
    good = view_of((1.0, 0.0, 0.0), (-0.8, 0.0, 0.0), (2.0, 0.0))
    assert good[1] == pytest.approx([0.2, 0.0, 0.0]) and good[2] is not None
