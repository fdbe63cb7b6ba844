"""The 2-D handle spring: k = 500 N/m toward the origin, saturated at the device limit."""

import numpy as np
import pytest

from guide_drivers.omega7.spring import Spring2D


def test_spring_pulls_toward_the_origin_at_500_npm():
    spring = Spring2D(damping_nspm=0.0)
    force, saturated = spring.rendered_force([0.01, -0.004, 0.0])
    assert force[:2] == pytest.approx([-5.0, 2.0]) and not saturated
    assert spring.user_force([0.01, -0.004, 0.0]) == pytest.approx([5.0, -2.0])


def test_force_saturates_at_12_n_from_2_4_cm():
    spring = Spring2D(damping_nspm=0.0)
    assert not spring.rendered_force([0.0239, 0.0, 0.0])[1]
    force, saturated = spring.rendered_force([0.05, 0.0, 0.0])
    assert saturated and np.linalg.norm(force) == pytest.approx(12.0)


def test_stiff_z_spring_holds_the_plane_and_nan_renders_no_force():
    spring = Spring2D(damping_nspm=0.0)
    assert spring.rendered_force([0.0, 0.0, 0.002])[0][2] == pytest.approx(-4.0)
    force, saturated = spring.rendered_force([np.nan, 0.0, 0.0])
    assert np.all(force == 0.0) and saturated
