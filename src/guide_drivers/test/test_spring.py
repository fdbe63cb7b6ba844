"""The 2-D handle spring: k = 500 N/m toward the origin, saturated at the device limit.

Also the damping's sign, the saturation boundary, shapes, and float64 arithmetic.
"""

import numpy as np
import pytest

from guide_drivers.omega7.spring import Spring2D


def test_spring_pulls_toward_the_origin_at_500_npm():
    spring = Spring2D(damping_nspm=0.0)
    force, saturated = spring.rendered_force([0.01, -0.004, 0.0])
    assert force[:2] == pytest.approx([-5.0, 2.0]) and not saturated
    assert spring.user_force([0.01, -0.004, 0.0]) == pytest.approx([5.0, -2.0])


def test_damping_opposes_the_handle_velocity():
    spring = Spring2D()
    force, saturated = spring.rendered_force([0.0, 0.0, 0.0], [0.2, -0.4, 0.1])
    assert force == pytest.approx([-1.0, 2.0, -0.5]) and not saturated
    force, _ = spring.rendered_force([0.004, 0.0, 0.0], [0.2, 0.0, 0.0])
    assert force[0] == pytest.approx(-500.0 * 0.004 - 5.0 * 0.2)


def test_force_saturates_at_12_n_from_2_4_cm():
    spring = Spring2D(damping_nspm=0.0)
    assert not spring.rendered_force([0.0239, 0.0, 0.0])[1]
    force, saturated = spring.rendered_force([0.05, 0.0, 0.0])
    assert saturated and np.linalg.norm(force) == pytest.approx(12.0)


def test_a_force_of_exactly_the_limit_is_not_saturated():
    spring = Spring2D(damping_nspm=0.0, max_force_n=5.0)
    force, saturated = spring.rendered_force([0.01, 0.0, 0.0])
    assert force[0] == -5.0 and not saturated
    force, saturated = spring.rendered_force([0.0100001, 0.0, 0.0])
    assert saturated and np.linalg.norm(force) == pytest.approx(5.0)


def test_stiff_z_spring_holds_the_plane_and_nan_renders_no_force():
    spring = Spring2D(damping_nspm=0.0)
    assert spring.rendered_force([0.0, 0.0, 0.002])[0][2] == pytest.approx(-4.0)
    force, saturated = spring.rendered_force([np.nan, 0.0, 0.0])
    assert np.all(force == 0.0) and saturated


def test_a_non_finite_input_renders_three_zero_components():
    force, saturated = Spring2D().rendered_force([0.0, 0.0, 0.0], [np.inf, 0.0, 0.0])
    assert saturated and force.shape == (3,) and np.all(force == 0.0)


def test_forces_are_computed_in_float64_whatever_the_input_dtype():
    p = np.array([0.0123, -0.0071, 0.0009], dtype=np.float32)
    v = np.array([0.0311, 0.0217, -0.0133], dtype=np.float32)
    spring = Spring2D()
    force, _ = spring.rendered_force(p, v)
    want, _ = spring.rendered_force(p.astype(np.float64), v.astype(np.float64))
    assert force.dtype == np.float64
    np.testing.assert_array_equal(force, want)
    user = spring.user_force(p)
    assert user.dtype == np.float64
    np.testing.assert_array_equal(user, spring.user_force(p.astype(np.float64)))
    assert spring.user_force([0, 0, 0]).dtype == np.float64
