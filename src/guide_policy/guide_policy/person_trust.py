"""Whether the HPPN's person can be trusted, judged each step against the depth camera's.

A learnt guide acts on where the HPPN says the person is. For a person unlike anyone
in training (a hand far to the side of the handle, a slow or late walker) that estimate
drifts and nothing in it says so: the guide steers for someone who is not there, and
its learnt stop may come early. The robot has one measurement of
the person that does not come from learning: the backward depth camera's torso
(guide_hppn.depth_person). Every control step compares the two in base_link:

- TRUSTED: the camera sees the person within agree_m of the HPPN's estimate;
- DISAGREES: it sees them further away: the estimate is not trusted, and the camera's
  position replaces the HPPN's where the guide reads the person (the HPPN's heading kept);
- NOT_SEEN: the camera sees nobody (a person partly out of its view, or no image for
  stale_steps steps): not trusted, and nothing better to put in its place;
- NO_CAMERA: no image has come yet (a graph without a camera, the virtual human):
  nothing is judged.

The controller (guide_policy.controller) reacts in two ways, each said on /diagnostics
at WARN:

- no early stop, whatever the verdict: the policy's stop, and the goal's end reached on
  the HPPN's progress, are refused while more than stop_left_m of the goal lies ahead by
  the measured progress (MeasuredProgress: the further of the camera's person projected
  on the goal and the robot's own progress less lead_m), unless the robot itself is at
  the goal's end. The robot's progress is the HPPN's dead reckoning of the commanded
  wheels (hppn/state's robot pose). On the development draw of new people every early
  stop of the learnt guides came with the estimate trusted: the policy's own stop, not a
  lost person (docs/results/person_check.md);
- slower while a stop is refused or the estimate is not trusted: the mean wheel speed is
  held at most slow_mean_radps (the difference between the wheels, which turns the robot,
  kept as far as the range allows; the result stays in the wheel range the HPPN was
  trained on, and a cap under the range's low end leaves both wheels there), so the robot
  neither overrides its guide's stop nor guides a person it cannot place at full speed.

It does not hold or abort on "not seen": a person half out of the camera's view stays
out of it behind a robot that has stopped (tried: that made path error worse, see
docs/participants.md). Someone who lets go is the driver's to stop (grip check); the
step cap still ends every episode.
"""

from dataclasses import dataclass
import math

import numpy as np

from guide_common.geometry import compose_poses
from guide_hppn import depth_person
from guide_policy import goal_paths

TRUSTED, DISAGREES, NOT_SEEN, NO_CAMERA = 'trusted', 'disagrees', 'not_seen', 'no_camera'
VERDICTS = (TRUSTED, DISAGREES, NOT_SEEN, NO_CAMERA)


@dataclass(frozen=True)
class TrustConfig:
    """The check's thresholds; see the module docstring."""

    agree_m: float = 0.35
    """Camera and HPPN agree within this, m: the detector's own error is ~0.1-0.15 m (its
    x from the torso's front, its y from the torso's sides) plus a step of walking."""
    slow_mean_radps: float = 3.25
    """Mean wheel speed at most this while not trusted, rad/s (0.33 m/s, the lowest fifth of
    the 2.5-5 rad/s range the HPPN was trained on)."""
    stop_left_m: float = 1.0
    """A stop is refused while more than this of the goal lies ahead, m: the user test's
    premature-stop line (guide_eval.report.PREMATURE_M)."""
    lead_m: float = 0.7
    """How far the person walks behind the robot, m (the handle's rest length and arm)."""

    def __post_init__(self):
        if not (self.agree_m > 0 and self.slow_mean_radps > 0 and self.stop_left_m >= 0
                and self.lead_m >= 0):
            raise ValueError('agree_m and slow_mean_radps must be > 0, stop_left_m and '
                             'lead_m >= 0')


@dataclass(frozen=True)
class Judgement:
    verdict: str
    gap_m: float
    """Distance between the camera's person and the HPPN's, m (NaN unless seen)."""

    @property
    def trusted(self):
        return self.verdict in (TRUSTED, NO_CAMERA)


def see_person(depth_grid):
    """Return the camera's person (2,), m, base_link, in one depth input grid (NaN: not seen).

    The detector with its default offsets: a learnt guide has none fitted (the classical
    guide's checkpoint carries its own, and its see() uses them).
    """
    return depth_person.person_position(depth_grid)[0]


def judge(hppn_xy, camera_xy, camera_present: bool, agree_m: float) -> Judgement:
    """Judge the HPPN's person (2,) against the camera's (2,), both base_link, m.

    camera_xy None or non-finite: not seen; camera_present False: no camera yet.
    """
    if not camera_present:
        return Judgement(NO_CAMERA, math.nan)
    xy = None if camera_xy is None else np.asarray(camera_xy, dtype=np.float64).reshape(-1)
    if xy is None or xy.shape != (2,) or not np.all(np.isfinite(xy)):
        return Judgement(NOT_SEEN, math.nan)
    gap = float(np.hypot(*(xy - np.asarray(hppn_xy, dtype=np.float64)[:2])))
    return Judgement(TRUSTED if gap <= agree_m else DISAGREES, gap)


def slowed(wheels_radps, max_mean_radps: float, wheel_range):
    """Return wheel speeds (2,) with their mean at most max_mean_radps, in wheel_range (lo, hi).

    Both wheels come down by the same amount, which keeps their difference (the turn); where
    that would take the slower one under lo, it stays at lo and the faster one comes down
    to the mean's cap: the same turn's direction, as sharp as the cap allows.
    """
    wheels = np.asarray(wheels_radps, dtype=np.float64).reshape(2)
    lo, hi = wheel_range
    excess = max(0.0, float(wheels.mean()) - max_mean_radps)
    out = wheels - excess
    slow = int(np.argmin(out))
    if excess > 0 and out[slow] < lo:
        out[slow] = lo
        out[1 - slow] = max(lo, 2.0 * max_mean_radps - lo)
    return np.clip(out, lo, hi)


class MeasuredProgress:
    """How far along the goal the person is, by what the robot measures, m.

    The robot's own progress (its pose projected on the goal) less lead_m, or, where the
    camera sees the person, the camera's person projected: whichever is further (both
    only move forward).
    """

    def __init__(self, goal_xy, lead_m: float):
        goal = goal_paths.uniform_goal(np.asarray(goal_xy, dtype=np.float64)[None])
        self.track = goal_paths.GoalTrack(goal)
        self.length_m = float(self.track.length[0])
        self.lead_m = float(lead_m)
        self.robot_m = 0.0
        self.person_m = 0.0

    def update(self, robot_pose, camera_xy=None):
        """Take the robot's pose (3,) in the goal's frame and the camera's person (base_link)."""
        robot = np.asarray(robot_pose, dtype=np.float64).reshape(1, 3)
        self.robot_m = float(self.track.project(robot[:, :2], np.array([self.robot_m]))[0])
        if camera_xy is not None and np.all(np.isfinite(camera_xy)):
            local = np.array([[camera_xy[0], camera_xy[1], 0.0]])
            person = compose_poses(robot, local)[:, :2]
            self.person_m = float(self.track.project(person, np.array([self.person_m]))[0])
        self.person_m = max(self.person_m, self.robot_m - self.lead_m)

    @property
    def left_m(self):
        """Goal still ahead of the person, m."""
        return max(0.0, self.length_m - self.person_m)

    def robot_at_end(self):
        return bool(goal_paths.reached_end(self.robot_m, self.length_m))
