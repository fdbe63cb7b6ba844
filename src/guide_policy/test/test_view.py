"""The guidance view's geometry: poses and the handle-force arrow in the episode frame."""

import math

import numpy as np
import pytest

from guide_common import robot_description
from guide_policy.view import episode_poses, handle_force_arrow

HANDLE_X_M = robot_description.HANDLE_MOUNT_XYZ_M[0]


def test_the_person_relative_to_the_robot_is_placed_in_the_episode_frame():
    robot, person = episode_poses((1.0, 2.0, math.pi / 2), (-0.8, 0.1, 0.2))
    assert robot == pytest.approx([1.0, 2.0, math.pi / 2])
    # Facing +y, "0.8 m behind and 0.1 m to the left" is 0.8 m down y and 0.1 m toward -x.
    assert person == pytest.approx([0.9, 1.2, math.pi / 2 + 0.2])


def test_the_force_arrow_starts_at_the_handle_and_points_along_the_push_in_the_world():
    start, end = handle_force_arrow((0.0, 0.0, 0.0), (4.0, -2.0), m_per_n=0.1)
    assert start == pytest.approx([HANDLE_X_M, 0.0])
    assert end - start == pytest.approx([0.4, -0.2])
    start, end = handle_force_arrow((3.0, 1.0, math.pi), (4.0, 0.0), m_per_n=0.1)
    assert start == pytest.approx([3.0 - HANDLE_X_M, 1.0])
    assert end - start == pytest.approx([-0.4, 0.0]), 'a forward push, robot facing -x'


@pytest.mark.parametrize('force', [(float('nan'), 1.0), (1.0, float('inf')), (1.0,)])
def test_a_force_that_is_not_two_finite_numbers_draws_nothing(force):
    assert handle_force_arrow((0.0, 0.0, 0.0), force) is None


def test_no_push_is_an_arrow_of_no_length():
    start, end = handle_force_arrow((0.5, -0.5, 1.0), (0.0, 0.0))
    assert np.allclose(start, end)
