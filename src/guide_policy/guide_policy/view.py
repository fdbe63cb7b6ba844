"""What the guidance view draws, in the HPPN's episode frame (the robot at START the origin).

hppn/state holds the robot's dead-reckoned pose in that frame and the person's predicted
pose relative to the robot; hppn/predicted_path and the placed goal (guidance/goal) are in
that frame too, so one fixed frame shows the whole episode without a transform tree.
"""

import numpy as np

from guide_common import robot_description
from guide_common.geometry import compose_poses

FORCE_SCALE_M_PER_N = 0.05
"""Length of the drawn handle-force arrow per newton (12 N, the device's limit: 0.6 m)."""


def episode_poses(robot_pose, person_rel_pose):
    """Return (robot, person) poses (3,) in the episode frame from an HppnState's two."""
    robot = np.asarray(robot_pose, dtype=np.float64)
    return robot, compose_poses(robot, np.asarray(person_rel_pose, dtype=np.float64))


def handle_force_arrow(robot_pose, force_xy_n, m_per_n: float = FORCE_SCALE_M_PER_N):
    """Return the arrow (start, end), each (2,) m, of the handle force in the episode frame.

    The force is measured in frame `handle` (base_link's axes) at the handle's rest point;
    a non-finite force, or an arrow that would not be finite, draws nothing (None).
    """
    force = np.asarray(force_xy_n, dtype=np.float64)
    if force.shape != (2,) or not np.isfinite(force).all():
        return None
    mount = np.array([*robot_description.HANDLE_MOUNT_XYZ_M[:2], 0.0])
    tip = mount + np.array([force[0] * m_per_n, force[1] * m_per_n, 0.0])
    robot = np.asarray(robot_pose, dtype=np.float64)
    with np.errstate(all='ignore'):
        start, end = compose_poses(robot, mount), compose_poses(robot, tip)
    if not (np.isfinite(start).all() and np.isfinite(end).all()):
        return None
    return start[:2], end[:2]


def view_of(robot_pose, person_rel_pose, force_xy_n=None,
            m_per_n: float = FORCE_SCALE_M_PER_N):
    """Return (robot, person, arrow or None) to draw, or None when a pose is not finite."""
    with np.errstate(all='ignore'):
        robot, person = episode_poses(robot_pose, person_rel_pose)
    if not (np.isfinite(robot).all() and np.isfinite(person).all()):
        return None
    arrow = None if force_xy_n is None else handle_force_arrow(robot, force_xy_n, m_per_n)
    return robot, person, arrow
