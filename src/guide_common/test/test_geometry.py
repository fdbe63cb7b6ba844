"""SE(2) poses: Pose2D, and the batched functions against it and hand-worked values.

Each batched function (compose_poses is used by evaluate, the HPPN node and the user test)
is checked on worked examples, against Pose2D on random poses, for broadcasting and for
dtypes; angles wrap, and quaternions convert to and from a heading.
"""

import math

import numpy as np
import pytest

from guide_common.geometry import (
    Pose2D,
    compose_poses,
    invert_poses,
    points_in_frame,
    quaternion_of_yaw,
    relative_poses,
    wrap_angle,
    yaw_of_quaternion,
)

RNG = np.random.default_rng(16)
POSES = np.column_stack([RNG.uniform(-3, 3, 20), RNG.uniform(-3, 3, 20),
                         RNG.uniform(-math.pi, math.pi, 20)])
MOTIONS = np.column_stack([RNG.uniform(-1, 1, 20), RNG.uniform(-1, 1, 20),
                           RNG.uniform(-3, 3, 20)])


def test_compose_poses_rotates_the_motion_into_the_world():
    # Issue 16: compose_poses without its rotation.
    pose = np.array([1.0, 2.0, math.pi / 2])
    assert compose_poses(pose, [1.0, 0.0, 0.0]) == pytest.approx([1.0, 3.0, math.pi / 2])
    assert compose_poses(pose, [0.0, 1.0, 0.0]) == pytest.approx([0.0, 2.0, math.pi / 2])
    assert compose_poses([0.5, -1.0, math.pi], [2.0, 1.0, 0.5]) == \
        pytest.approx([-1.5, -2.0, -math.pi + 0.5])


def test_compose_poses_matches_pose2d_on_random_poses():
    out = compose_poses(POSES, MOTIONS)
    for pose, motion, got in zip(POSES, MOTIONS, out):
        want = Pose2D(*pose).compose(*motion)
        assert got == pytest.approx([want.x_m, want.y_m, want.theta_rad], abs=1e-12)
    assert np.all(out[:, 2] >= -math.pi) and np.all(out[:, 2] < math.pi)


def test_relative_poses_matches_pose2d_and_inverts_compose():
    out = relative_poses(POSES, MOTIONS)
    for pose, other, got in zip(POSES, MOTIONS, out):
        assert got == pytest.approx(Pose2D(*pose).relative(Pose2D(*other)), abs=1e-12)
    assert compose_poses(POSES, out)[:, :2] == pytest.approx(MOTIONS[:, :2], abs=1e-12)
    assert relative_poses([1.0, 2.0, math.pi / 2], [1.0, 3.0, 0.0]) == \
        pytest.approx([1.0, 0.0, -math.pi / 2])


def test_pose_compose_and_relative_are_inverse():
    a = Pose2D(1.0, -2.0, 0.7)
    b = a.compose(0.3, -0.1, 0.2)
    assert a.relative(b) == pytest.approx((0.3, -0.1, 0.2))
    assert wrap_angle(3 * math.pi) == pytest.approx(-math.pi)


def test_invert_poses_gives_the_pose_that_undoes_each_pose():
    assert invert_poses([1.0, 0.0, math.pi / 2]) == pytest.approx([0.0, 1.0, -math.pi / 2])
    inverse = invert_poses(POSES)
    assert inverse.shape == POSES.shape
    assert compose_poses(POSES, inverse) == pytest.approx(np.zeros_like(POSES), abs=1e-12)


def test_points_in_frame_matches_pose2d():
    rng = np.random.default_rng(16)
    frames = POSES[:4]
    points = rng.uniform(-2, 2, (4, 5, 2))
    out = points_in_frame(frames, points)
    assert out.shape == (4, 5, 2)
    for frame, pts, got in zip(frames, points, out):
        for p, g in zip(pts, got):
            assert g == pytest.approx(Pose2D(*frame).relative(Pose2D(*p, 0.0))[:2], abs=1e-12)
    np.testing.assert_allclose(points_in_frame([1.0, 2.0, math.pi / 2], [[1.0, 3.0], [0.0, 2.0]]),
                               [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)


@pytest.mark.parametrize('function', [compose_poses, relative_poses])
def test_batched_functions_broadcast_one_pose_against_many(function):
    one, many = POSES[0], MOTIONS[:4]
    assert function(one, many).shape == (4, 3)
    assert function(many, one).shape == (4, 3)
    assert function(one, many) == pytest.approx(function(np.tile(one, (4, 1)), many))
    assert function(many, one) == pytest.approx(function(many, np.tile(one, (4, 1))))


@pytest.mark.parametrize('function', [compose_poses, relative_poses])
def test_batched_functions_keep_float32_and_widen_mixed_or_integer_input(function):
    a32, b32 = POSES[:3].astype(np.float32), MOTIONS[:3].astype(np.float32)
    assert function(a32, b32).dtype == np.float32
    assert function(a32, MOTIONS[:3]).dtype == np.float64
    assert function(POSES[:3], b32).dtype == np.float64
    ints = function(np.array([0, 0, 1]), np.array([1, 2, 0]))
    assert ints.dtype.kind == 'f'
    assert ints == pytest.approx(function(np.array([0.0, 0.0, 1.0]), np.array([1.0, 2.0, 0.0])))


@pytest.mark.parametrize('angle, want', [
    (-3 * math.pi / 2, math.pi / 2), (-math.pi - 0.1, math.pi - 0.1), (-math.pi, -math.pi),
    (math.pi, -math.pi), (7.0, 7.0 - 2 * math.pi), (-7.0, -7.0 + 2 * math.pi), (0.3, 0.3),
    (-20.0, -20.0 + 6 * math.pi)])
def test_wrap_angle_below_and_above_pi_for_floats_and_arrays(angle, want):
    # Issue 16: wrap_angle wrong below -pi.
    assert wrap_angle(angle) == pytest.approx(want, abs=1e-12)
    assert wrap_angle(np.array([angle, angle])) == pytest.approx([want, want], abs=1e-12)
    assert wrap_angle([angle]) == pytest.approx([want], abs=1e-12)


def test_wrap_angle_takes_integers():
    assert wrap_angle(4) == pytest.approx(4 - 2 * math.pi)
    assert wrap_angle(np.arange(-4, 5)) == pytest.approx(
        [(a + math.pi) % (2 * math.pi) - math.pi for a in range(-4, 5)])


class Quaternion:

    def __init__(self, x, y, z, w):
        self.x, self.y, self.z, self.w = x, y, z, w

    def __mul__(self, o):
        return Quaternion(self.w * o.x + self.x * o.w + self.y * o.z - self.z * o.y,
                          self.w * o.y - self.x * o.z + self.y * o.w + self.z * o.x,
                          self.w * o.z + self.x * o.y - self.y * o.x + self.z * o.w,
                          self.w * o.w - self.x * o.x - self.y * o.y - self.z * o.z)


@pytest.mark.parametrize('yaw, pitch, roll', [(0.7, 0.0, 0.0), (-2.5, 0.0, 0.0),
                                              (1.2, 0.3, -0.4), (-0.6, -0.5, 0.8),
                                              (3.0, 0.2, 0.1)])
def test_yaw_of_quaternion_is_the_heading_of_any_rotation(yaw, pitch, roll):
    qz = Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))
    qy = Quaternion(0.0, math.sin(pitch / 2), 0.0, math.cos(pitch / 2))
    qx = Quaternion(math.sin(roll / 2), 0.0, 0.0, math.cos(roll / 2))
    assert yaw_of_quaternion(qz * qy * qx) == pytest.approx(yaw, abs=1e-12)


@pytest.mark.parametrize('yaw', [0.0, 0.4, -1.3, 2.9, math.pi / 2])
def test_quaternion_of_yaw_is_a_rotation_about_z(yaw):
    q = quaternion_of_yaw(yaw)
    assert q == pytest.approx((0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)), abs=1e-15)
    assert yaw_of_quaternion(Quaternion(*q)) == pytest.approx(yaw, abs=1e-12)


def test_pose2d_as_array():
    got = Pose2D(1.5, -2.0, 0.25).as_array()
    assert isinstance(got, np.ndarray) and got.tolist() == [1.5, -2.0, 0.25]
