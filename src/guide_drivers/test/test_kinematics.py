"""Differential-drive kinematics and encoder odometry of the B2."""

import math

import pytest

from guide_common.diff_drive import DiffDriveGeometry, body_twist, wheel_motion, wheel_speeds
from guide_common.geometry import Pose2D, wrap_angle
from guide_drivers.stella_b2.kinematics import EncoderOdometry, encoder_delta

GEOM = DiffDriveGeometry()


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


def test_pose_compose_and_relative_are_inverse():
    a = Pose2D(1.0, -2.0, 0.7)
    b = a.compose(0.3, -0.1, 0.2)
    assert a.relative(b) == pytest.approx((0.3, -0.1, 0.2))
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


def test_encoder_delta_unwraps_the_modulo_counter():
    assert encoder_delta(999_999_990, 5) == 15
    assert encoder_delta(5, 999_999_990) == -15


def test_encoder_odometry_integrates_a_straight_drive():
    odo = EncoderOdometry(GEOM)
    per_rev = GEOM.encoder_counts_per_motor_rev * GEOM.gear_ratio
    odo.update(0, 0, 0.0)
    odo.update(int(per_rev), int(per_rev), 1.0)
    assert odo.pose.x_m == pytest.approx(2 * math.pi * GEOM.wheel_radius_m, rel=1e-3)
    assert odo.pose.y_m == pytest.approx(0.0) and odo.v_mps > 0.4
