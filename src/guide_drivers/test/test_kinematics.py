"""Encoder odometry of the B2.

Counter unwrapping, wheel signs, reverse drives, each wheel's own counts, the speeds over
dt, and a fresh start after a reset.
"""

import math

import pytest

from guide_common.diff_drive import DiffDriveGeometry, wheel_motion
from guide_drivers.stella_b2.kinematics import EncoderOdometry, encoder_delta

GEOM = DiffDriveGeometry()


PER_RAD = GEOM.counts_per_wheel_rad


def test_encoder_delta_unwraps_the_modulo_counter():
    assert encoder_delta(999_999_990, 5) == 15
    assert encoder_delta(5, 999_999_990) == -15


@pytest.mark.parametrize('previous, current, want', [
    (0, 500_000_000, 500_000_000), (0, 500_000_001, -499_999_999),
    (500_000_000, 0, -500_000_000), (500_000_001, 0, 499_999_999),
    (0, 400_000_000, 400_000_000), (400_000_000, 0, -400_000_000),
    (10, 20, 10), (20, 10, -10)])
def test_encoder_delta_unwraps_only_beyond_half_the_modulus(previous, current, want):
    assert encoder_delta(previous, current) == want


def test_encoder_odometry_integrates_a_straight_drive():
    odo = EncoderOdometry(GEOM)
    per_rev = GEOM.encoder_counts_per_motor_rev * GEOM.gear_ratio
    odo.update(0, 0, 0.0)
    odo.update(int(per_rev), int(per_rev), 1.0)
    assert odo.pose.x_m == pytest.approx(2 * math.pi * GEOM.wheel_radius_m, rel=1e-3)
    assert odo.pose.y_m == pytest.approx(0.0) and odo.v_mps > 0.4


def test_a_new_odometry_is_at_rest_at_the_origin():
    odo = EncoderOdometry(GEOM)
    assert (odo.v_mps, odo.w_radps) == (0.0, 0.0)
    assert (odo.pose.x_m, odo.pose.y_m, odo.pose.theta_rad) == (0.0, 0.0, 0.0)
    assert odo.update(123, 456, 0.1) == (0.0, 0.0, 0.0)
    assert (odo.v_mps, odo.w_radps) == (0.0, 0.0)


@pytest.mark.parametrize('left_sign, right_sign', [(1, 1), (-1, 1), (1, -1), (-1, -1)])
def test_odometry_applies_each_wheels_sign(left_sign, right_sign):
    # Issue 16: left_sign/right_sign ignored.
    odo = EncoderOdometry(GEOM, left_sign, right_sign)
    odo.update(1000, 2000, 0.0)
    d_left, d_right = 300, 500     # the robot's wheels turned forward by these many counts
    motion = odo.update(1000 + left_sign * d_left, 2000 + right_sign * d_right, 0.5)
    want = wheel_motion(d_left / PER_RAD, d_right / PER_RAD, GEOM)
    assert motion == pytest.approx(want, abs=1e-15)
    assert odo.v_mps > 0 and odo.w_radps > 0


def test_a_reverse_drive_is_reported_as_reverse():
    # Issue 16: a reverse drive reported as forward.
    odo = EncoderOdometry(GEOM)
    odo.update(0, 0, 0.0)
    dx, dy, dtheta = odo.update(-1000, -1000, 0.5)
    assert dx < 0 and dy == 0 and dtheta == 0
    assert odo.v_mps == pytest.approx(dx / 0.5) and odo.v_mps < 0
    assert odo.pose.x_m == pytest.approx(dx)
    dx, dy, dtheta = odo.update(-2000, -1800, 0.25)    # backwards on an arc
    assert dx < 0
    assert odo.v_mps == pytest.approx(-math.hypot(dx, dy) / 0.25)
    assert odo.w_radps == pytest.approx(dtheta / 0.25)


def test_speeds_are_the_chord_and_turn_over_dt():
    odo = EncoderOdometry(GEOM)
    odo.update(0, 0, 0.0)
    dx, dy, dtheta = odo.update(1500, 2500, 0.2)
    assert dy != 0
    assert odo.v_mps == pytest.approx(math.hypot(dx, dy) / 0.2)
    assert odo.w_radps == pytest.approx(dtheta / 0.2)


def test_each_wheel_is_read_from_its_own_counts_on_every_update():
    odo = EncoderOdometry(GEOM)
    odo.update(100, 9000, 0.0)
    first = odo.update(400, 9500, 0.25)
    assert first == pytest.approx(wheel_motion(300 / PER_RAD, 500 / PER_RAD, GEOM))
    second = odo.update(500, 9700, 0.25)
    assert second == pytest.approx(wheel_motion(100 / PER_RAD, 200 / PER_RAD, GEOM))


def test_a_zero_dt_update_moves_the_pose_and_keeps_the_speeds():
    odo = EncoderOdometry(GEOM)
    odo.update(0, 0, 0.0)
    odo.update(1000, 1000, 0.5)
    v, w = odo.v_mps, odo.w_radps
    odo.update(2000, 2000, 0.0)
    assert (odo.v_mps, odo.w_radps) == (v, w)
    assert odo.pose.x_m == pytest.approx(2 * wheel_motion(1000 / PER_RAD, 1000 / PER_RAD,
                                                          GEOM)[0])


def test_reset_counts_makes_the_next_update_a_fresh_start():
    odo = EncoderOdometry(GEOM)
    odo.update(0, 0, 0.0)
    odo.update(1000, 1000, 0.5)
    x = odo.pose.x_m
    odo.reset_counts()
    assert odo.update(777_000, 5, 0.5) == (0.0, 0.0, 0.0)
    assert odo.pose.x_m == x
    assert odo.update(778_000, 1005, 0.5)[0] == pytest.approx(
        wheel_motion(1000 / PER_RAD, 1000 / PER_RAD, GEOM)[0])
