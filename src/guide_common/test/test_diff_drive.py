"""Differential-drive kinematics: body twists, wheel speeds, arcs and dead reckoning.

dead_reckon (the policy's robot path) and arc_motion are checked against worked arcs;
dead_reckon also against wheel_motion composed with Pose2D one step at a time, on straight
and turning steps, with the default and a non-default geometry, batched, float32 and at
any dt.
"""

import math

import numpy as np
import pytest

from guide_common.diff_drive import (
    DiffDriveGeometry,
    arc_motion,
    body_twist,
    dead_reckon,
    wheel_motion,
    wheel_speeds,
)
from guide_common.geometry import Pose2D

GEOM = DiffDriveGeometry()
OTHER = DiffDriveGeometry(wheel_radius_m=0.1, wheelbase_m=0.5, gear_ratio=10.0,
                          encoder_counts_per_motor_rev=100)


def reference(start, wheels, dt_s, geom):
    pose = Pose2D(*start)
    out = [pose.as_array()]
    for left, right in wheels:
        pose = pose.compose(*wheel_motion(left * dt_s, right * dt_s, geom))
        out.append(pose.as_array())
    return np.array(out)


WHEELS = np.array([[3.0, 3.0], [2.5, 5.0], [5.0, 2.5], [-1.0, 1.0], [4.0, 4.0], [0.0, 0.0],
                   [-3.0, -2.0]])


def test_arc_motion_of_a_quarter_circle():
    dx, dy = arc_motion(1.0, math.pi / 2)
    assert (dx, dy) == pytest.approx((2 / math.pi, 2 / math.pi))
    dx, dy = arc_motion(-0.5, -math.pi)
    assert (dx, dy) == pytest.approx((0.0, 1 / math.pi), abs=1e-12)
    assert arc_motion(0.3, 0.0) == (0.3, 0.0)
    assert arc_motion(0.3, 1e-10) == (0.3, 0.0)


def test_arc_motion_uses_the_arc_at_exactly_the_threshold():
    assert arc_motion(1.0, 1e-9) == (1.0 / 1e-9 * math.sin(1e-9), 0.0)


@pytest.mark.parametrize('geom', [GEOM, OTHER])
@pytest.mark.parametrize('dt_s', [0.25, 0.4])
def test_dead_reckon_follows_the_step_by_step_arcs(geom, dt_s):
    start = np.array([0.5, -1.0, 0.3])
    got = dead_reckon(start, WHEELS, dt_s, geom)
    assert got.shape == (len(WHEELS) + 1, 3)
    np.testing.assert_allclose(got, reference(start, WHEELS, dt_s, geom), atol=1e-12)


def test_dead_reckon_defaults_to_the_b2_geometry():
    np.testing.assert_allclose(dead_reckon(np.zeros(3), WHEELS, 0.25),
                               reference(np.zeros(3), WHEELS, 0.25, GEOM), atol=1e-12)


def test_dead_reckon_drives_a_known_circle_and_a_known_line():
    # Left 2, right 4 rad/s on the B2: radius b/2 * (r+l)/(r-l), turn rate r (r-l)/b.
    w = np.tile([2.0, 4.0], (8, 1))
    poses = dead_reckon(np.zeros(3), w, 0.25)
    rate = GEOM.wheel_radius_m * 2.0 / GEOM.wheelbase_m
    radius = GEOM.wheelbase_m / 2 * 6.0 / 2.0
    theta = rate * 0.25 * 8
    assert poses[-1] == pytest.approx([radius * math.sin(theta),
                                       radius * (1 - math.cos(theta)), theta])
    line = dead_reckon([1.0, 2.0, math.pi / 2], np.full((4, 2), 5.0), 0.5)
    step = GEOM.wheel_radius_m * 5.0 * 0.5
    assert line[:, 1] == pytest.approx(2.0 + step * np.arange(5))
    assert line[:, 0] == pytest.approx(np.ones(5))


def test_dead_reckon_batches_over_leading_axes():
    rng = np.random.default_rng(3)
    wheels = rng.uniform(-5, 5, (2, 3, 5, 2))
    starts = rng.uniform(-1, 1, (2, 3, 3))
    got = dead_reckon(starts, wheels, 0.25)
    assert got.shape == (2, 3, 6, 3)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(got[i, j], reference(starts[i, j], wheels[i, j], 0.25,
                                                            GEOM), atol=1e-12)
    flat = dead_reckon(starts[0], wheels[0], 0.25)
    assert flat.shape == (3, 6, 3)
    np.testing.assert_allclose(flat, got[0], atol=0)


def test_dead_reckon_computes_in_float64_from_float32_wheels():
    wheels = np.random.default_rng(4).uniform(2.5, 5.0, (6, 2)).astype(np.float32)
    got = dead_reckon(np.zeros(3), wheels, 0.25)
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, dead_reckon(np.zeros(3), wheels.astype(np.float64), 0.25),
                               atol=1e-13, rtol=0)
    assert dead_reckon(np.zeros(3), [[3, 3], [3, 5]], 0.25) == pytest.approx(
        dead_reckon(np.zeros(3), [[3.0, 3.0], [3.0, 5.0]], 0.25))


def test_dead_reckon_of_straight_steps_raises_no_warning():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter('error')
        poses = dead_reckon(np.zeros(3), np.full((3, 2), 4.0), 0.25)
    assert poses[-1] == pytest.approx([3 * GEOM.wheel_radius_m, 0.0, 0.0])


def test_paper_wheel_range_maps_to_the_paper_speed_range():
    assert body_twist(2.5, 2.5, GEOM)[0] == pytest.approx(0.19, abs=0.005)
    assert body_twist(5.0, 5.0, GEOM)[0] == pytest.approx(0.38, abs=0.005)


def test_wheel_speeds_inverts_body_twist():
    left, right = wheel_speeds(0.3, 0.4, GEOM)
    assert body_twist(left, right, GEOM) == pytest.approx((0.3, 0.4))


def test_turning_in_place_and_arcs():
    dx, dy, dth = wheel_motion(-1.0, 1.0, GEOM)
    assert dx == pytest.approx(0.0, abs=1e-12) and dy == pytest.approx(0.0, abs=1e-12)
    assert dth == pytest.approx(2 * GEOM.wheel_radius_m / GEOM.wheelbase_m)
    dx, dy, dth = wheel_motion(10.0, 12.0, GEOM)
    assert dy > 0 and dth > 0
