"""The classical guide: pure pursuit on the robot's odometry, the person's side cancelled.

No learning, the guide an engineer would write: the robot pursues the goal path
shifted sideways by where the person walks, so that the person, who follows the
robot's track at their own lateral offset, ends up on the goal (the strategy of the
paper's Fig. 11, done by hand). Per step, for B episodes at once:

1. The robot's progress along the goal: the projection of its odometry pose
   (GoalTrack.project).
2. The person: their torso in base_link as the depth camera sees it
   (guide_hppn.depth_person; NaN when not seen), taken to the episode frame. Their
   signed lateral error from the goal (left +) drives the shift by an integral law,
   shift <- shift - error x step_s / shift_tau_s, bounded by MAX_SHIFT_M; it starts
   at the robot's own side of the goal (the person stands on the goal's start, the
   robot beside them: their offset is the robot's, reversed).
3. Pure pursuit: the point lookahead_m ahead of the robot's progress on the shifted
   path, its curvature 2 y / d^2 in the robot frame, at the speed of the schedule:
   cruise_mps until slow_m of path is left to the person, then down to the slowest
   wheels. Wheels go through diff_drive.wheel_speeds and are fitted into the range
   the HPPN was trained on (2.5-5 rad/s, linear_policy): the turn first, then the speed.
4. Stop (stop degree 1) when the person's progress (seen, else the robot's less
   lead_m) is within the goal's end tolerance.

While the person is not seen the shift holds and the person's progress is the
robot's less lead_m; `unseen_steps` counts the steps of each episode that were.

The parameters (ClassicalParams) are set by fit_classical on the training
participants' bags (lead_m, the detector's offsets) and a documented rule for the rest;
nothing is tuned on test people.
"""

from dataclasses import asdict, dataclass, fields
import math

import numpy as np
import torch

from guide_common import paper
from guide_common.diff_drive import DiffDriveGeometry, wheel_speeds
from guide_common.geometry import compose_poses
from guide_hppn import checkpoint, depth_person
from guide_hppn.checkpoint import CheckpointError
from guide_policy import goal_paths

TYPE = 'classical'
MAX_SHIFT_M = 0.5
"""The largest sideways shift of the robot's path, m (about two shoulder widths)."""
MIN_LOOKAHEAD_M = 0.05


@dataclass(frozen=True)
class ClassicalParams:
    cruise_mps: float = 0.3
    """Forward speed on the path, m/s (inside 0.19-0.38, the wheel range's)."""
    lookahead_m: float = 0.6
    """Pure pursuit's lookahead, m."""
    shift_tau_s: float = 2.0
    """Time constant of the shift's integral law, s."""
    slow_m: float = 0.8
    """Path left to the person over which the robot slows to the slowest wheels, m."""
    lead_m: float = 0.75
    """How far the robot is ahead of the person along the path, m (from the bags)."""
    offset_x_m: float = depth_person.Offsets.x_m
    offset_y_m: float = depth_person.Offsets.y_m
    half_width_m: float = depth_person.Offsets.half_width_m

    def __post_init__(self):
        for f in fields(self):
            if not math.isfinite(getattr(self, f.name)):
                raise ValueError(f'classical guide: {f.name} must be finite')
        if not (self.cruise_mps > 0 and self.lookahead_m >= MIN_LOOKAHEAD_M
                and self.shift_tau_s > 0 and self.slow_m >= 0 and self.lead_m >= 0
                and self.half_width_m > 0):
            raise ValueError(f'classical guide: parameters out of range: {self}')

    @property
    def offsets(self) -> depth_person.Offsets:
        return depth_person.Offsets(self.offset_x_m, self.offset_y_m, self.half_width_m)

    def as_dict(self):
        return asdict(self)


GEOMETRY = DiffDriveGeometry()
WHEEL_MIN = paper.COLLECT_WHEEL_MIN_RADPS
WHEEL_MAX = paper.COLLECT_WHEEL_MAX_RADPS


def fit_wheels(v_mps, curvature_per_m, geom: DiffDriveGeometry = GEOMETRY):
    """Return (B, 2) wheel speeds, rad/s, inside WHEEL_MIN..WHEEL_MAX, for speeds and curvatures.

    The range only lets the wheels differ by a factor WHEEL_MAX / WHEEL_MIN, so the
    curvature is first bounded by what that allows; then the speed is raised or
    lowered until both wheels are inside. The turn is kept over the speed.
    """
    v = np.asarray(v_mps, dtype=np.float64)
    half = geom.wheelbase_m / 2.0
    ratio = WHEEL_MAX / WHEEL_MIN
    kmax = (ratio - 1.0) / ((ratio + 1.0) * half)
    k = np.clip(np.asarray(curvature_per_m, dtype=np.float64), -kmax, kmax)
    left, right = wheel_speeds(v, v * k, geom)
    left, right = np.asarray(left, dtype=np.float64), np.asarray(right, dtype=np.float64)
    hi = np.maximum(left, right)
    lo = np.minimum(left, right)
    scale = np.where(hi > WHEEL_MAX, WHEEL_MAX / np.maximum(hi, 1e-12), 1.0)
    scale = np.where(lo * scale < WHEEL_MIN, WHEEL_MIN / np.maximum(lo, 1e-12), scale)
    wheels = np.stack([left, right], axis=-1) * scale[..., None]
    return np.clip(wheels, WHEEL_MIN, WHEEL_MAX)


def pursuit_curvature(robot_pose, target_xy):
    """Return pure pursuit's curvature (B,), 1/m, toward targets (B, 2) from poses (B, 3).

    kappa = 2 y / d^2 with (x, y) the target in the robot frame and d its distance:
    the arc through the robot, tangent to its heading, that ends on the target.
    """
    pose = np.asarray(robot_pose, dtype=np.float64)
    d = np.asarray(target_xy, dtype=np.float64) - pose[:, :2]
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    y = -s * d[:, 0] + c * d[:, 1]
    dist_sq = np.maximum((d * d).sum(axis=1), 1e-9)
    return 2.0 * y / dist_sq


def _tangent_normal(track: goal_paths.GoalTrack, s):
    """Return the unit tangents and left normals (B, 2) of the goals at arc lengths s (B,)."""
    ahead = track.along(np.stack([s, s + goal_paths.GOAL_SPACING_M], axis=1))
    behind = track.along(np.stack([s - goal_paths.GOAL_SPACING_M, s], axis=1))
    d = np.where((np.abs(ahead[:, 1] - ahead[:, 0]).sum(axis=1) > 1e-12)[:, None],
                 ahead[:, 1] - ahead[:, 0], behind[:, 1] - behind[:, 0])
    t = d / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)[:, None]
    return t, np.stack([-t[:, 1], t[:, 0]], axis=1)


def lateral_error(track, xy, progress):
    """Signed distance (B,) of points xy (B, 2) from the goals at their progress, m (left +)."""
    point = track.along(np.asarray(progress, dtype=np.float64)[:, None])[:, 0]
    _, normal = _tangent_normal(track, progress)
    return ((np.asarray(xy) - point) * normal).sum(axis=1)


class ClassicalGuide:
    """The classical guide behind the policies' interface (see the module docstring).

    act() reads obs.robot_pose (the odometry in the goal's frame) and obs.person_xy (the
    depth camera's person in base_link, NaN when not seen); the HPPN's values it ignores.
    """

    drives_on_odometry = True
    """ControllerCore gives it the wheel odometry since START as robot_pose, not the
    HPPN's dead reckoning, and aborts an episode without odometry."""

    def __init__(self, params: ClassicalParams = ClassicalParams(), name=TYPE,
                 step_s=paper.STEP_S):
        self.params = params
        self.name = name
        self.step_s = float(step_s)
        self.goal = None

    def reset(self, goal_xy):
        """Start B episodes on goals (B, N, 2) in the episode frame, GOAL_SPACING_M apart."""
        self.goal = np.asarray(goal_xy, dtype=np.float64)
        self.track = goal_paths.GoalTrack(self.goal)
        self.length = np.asarray(self.track.length, dtype=np.float64)
        b = len(self.goal)
        self.robot_progress = np.zeros(b)
        self.person_progress = np.zeros(b)
        self.shift = None
        self.unseen_steps = np.zeros(b, np.int64)

    def see(self, depth_grid):
        """Return the person (2,), m, base_link, in one depth input grid (NaN: not seen)."""
        return depth_person.person_position(depth_grid, self.params.offsets)[0]

    def start_person(self, person_xy):
        """Where the goal starts (x, y, heading), base_link: the person seen, else lead_m behind.

        ControllerCore places a goal_start goal here at START, so that nothing the HPPN
        estimates reaches this guide.
        """
        xy = np.asarray(person_xy if person_xy is not None else [np.nan, np.nan],
                        dtype=np.float64).reshape(-1)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)):
            xy = np.array([-self.params.lead_m, 0.0])
        return np.array([xy[0], xy[1], 0.0])

    def person_in_frame(self, robot_pose, person_xy):
        """Return the seen person's position (B, 2) in the goal's frame, and whether seen (B,)."""
        xy = np.asarray(person_xy, dtype=np.float64)
        seen = np.all(np.isfinite(xy), axis=1)
        local = np.where(seen[:, None], xy, 0.0)
        world = compose_poses(robot_pose, np.concatenate([local, np.zeros((len(xy), 1))],
                                                         axis=1))[:, :2]
        return world, seen

    def act(self, obs):
        """Return wheel speeds (B, 2) rad/s, stop degree (B,) and the pursued points (B, 1, 2)."""
        p = self.params
        robot = np.asarray(obs.robot_pose, dtype=np.float64)
        self.robot_progress = np.asarray(self.track.project(robot[:, :2], self.robot_progress),
                                         dtype=np.float64)
        person, seen = self.person_in_frame(robot, obs.person_xy)
        self.unseen_steps += ~seen
        if self.shift is None:
            self.shift = np.clip(lateral_error(self.track, robot[:, :2], self.robot_progress),
                                 -MAX_SHIFT_M, MAX_SHIFT_M)
        # Past the goal's end the robot's progress goes on along the end's tangent.
        end_t, _ = _tangent_normal(self.track, self.length)
        end = self.track.along(self.length[:, None])[:, 0]
        robot_arc = self.robot_progress + np.where(
            self.robot_progress >= self.length - goal_paths.GOAL_SPACING_M,
            np.maximum(((robot[:, :2] - end) * end_t).sum(axis=1), 0.0), 0.0)
        dead_reckoned = np.maximum(robot_arc - p.lead_m, self.person_progress)
        projected = np.asarray(self.track.project(person, self.person_progress),
                               dtype=np.float64)
        self.person_progress = np.where(seen, projected, dead_reckoned)
        error = np.where(seen, lateral_error(self.track, person, self.person_progress), 0.0)
        self.shift = np.clip(self.shift - error * self.step_s / p.shift_tau_s,
                             -MAX_SHIFT_M, MAX_SHIFT_M)
        s_target = self.robot_progress + p.lookahead_m
        # Past the goal's end the path goes on straight, so the robot can lead the person
        # to it.
        beyond = np.maximum(s_target - self.length, 0.0)
        s_on = np.minimum(s_target, self.length)
        tangent, normal = _tangent_normal(self.track, s_on)
        target = self.track.along(s_on[:, None])[:, 0] + beyond[:, None] * tangent + \
            self.shift[:, None] * normal
        left_m = self.length - self.person_progress
        slowest = GEOMETRY.wheel_radius_m * WHEEL_MIN
        share = np.clip(left_m / p.slow_m, 0.0, 1.0) if p.slow_m > 0 else np.ones_like(left_m)
        v = slowest + (max(p.cruise_mps, slowest) - slowest) * share
        wheels = fit_wheels(v, pursuit_curvature(robot, target))
        stop = self.reached_end().astype(np.float64)
        return wheels, stop, target[:, None]

    def reached_end(self):
        return goal_paths.reached_end(self.person_progress, self.length)


PARAM_NAMES = tuple(f.name for f in fields(ClassicalParams))
KIND = 'policy'


class _Params(torch.nn.Module):
    """The parameters as one float64 tensor, so the checkpoint's SHA-256 covers them."""

    def __init__(self, values):
        super().__init__()
        self.register_buffer('params', torch.as_tensor(np.asarray(values, dtype=np.float64)))


def save_classical(path, params: ClassicalParams, config: dict, metrics=None, data=None):
    """Save a classical guide as a checked policy checkpoint (the policies' loader reads it)."""
    values = [getattr(params, name) for name in PARAM_NAMES]
    checkpoint.save(path, KIND, _Params(values),
                    {'model': {'type': TYPE, 'params': list(PARAM_NAMES)}, **config},
                    metrics, data)


def from_checkpoint(ckpt: dict, path='checkpoint') -> ClassicalGuide:
    """Build the guide of a verified policy checkpoint of type classical; refuse a wrong one."""
    names = tuple(ckpt['config']['model'].get('params') or ())
    sd = ckpt['state_dict']
    if names != PARAM_NAMES or set(sd) != {'params'} or \
            tuple(sd['params'].shape) != (len(PARAM_NAMES),):
        raise CheckpointError(f'{path}: not a classical guide of parameters {PARAM_NAMES}')
    try:
        params = ClassicalParams(**dict(zip(PARAM_NAMES, sd['params'].double().tolist())))
    except ValueError as err:
        raise CheckpointError(f'{path}: {err}') from None
    return ClassicalGuide(params)
