"""Goal paths: where the person should walk, and the policy's immediate goal path.

A goal path is a dense polyline (N, 2), metres, in its own frame: it starts at
(0, 0) heading +x, which place() puts at the person's start position and
heading. Paths are built from a curvature profile kappa(s), 1/m, integrated
along the arc length, so every one is exactly GOAL_PATH_LENGTH_M long and its
points are evenly spaced. A bend is a raised-cosine bump of curvature
(kappa = A sin^2), so curvature, and with it the person's turning rate, never
jumps.

The immediate goal path is the policy's view of the goal (the paper's 16
points in the predicted human frame, re-sliced every step); see
immediate_goal().
"""

import numpy as np

from guide_common import paper
from guide_common.compiled import compiled
from guide_common.geometry import compose_poses
from guide_policy.metrics import arc_length, resample

GOAL_SPACING_M = 0.02
"""Point spacing of the goal paths built here, m: 201 points for 4 m, chords 0.06 mm off arcs."""
LEAD_IN_M = 0.4
"""Straight start of the user-test paths, m: the person starts walking before the first bend."""
TRAIN_MAX_CURVATURE_PER_M = 1.2
"""Largest curvature of a random training path, 1/m (radius 0.83 m, inside the robot's 0.43 m)."""
IMMEDIATE_SPACING_M = 0.1
"""Spacing of the immediate goal path's points, m; see immediate_goal()."""
MAX_ADVANCE_M = 0.5
"""The furthest progress may move along the goal in one step, m (a walker covers <= 0.13 m)."""
END_TOLERANCE_M = 0.1
"""Progress within this of the goal's end counts as having reached it, m."""

# The user test (the paper's Fig. 7): 0 to 3 bends; the heading goes 0 -> +t (one bend),
# 0 -> +t -> 0 (two: an S, a lateral shift), 0 -> +t -> -t -> 0 (three: a full wave).
# Bend lengths are proportional to their turn, so each path has one peak curvature:
# 0.87 1/m (radius 1.15 m) for one and two bends, 1.16 1/m (0.86 m) for three.
_USER_TEST_TURNS_RAD = {
    'straight': (),
    'curve1': (np.pi / 2,),
    'curve2': (np.pi / 4, -np.pi / 4),
    'curve3': (np.pi / 6, -np.pi / 3, np.pi / 6),
}


def path_from_curvature(kappa_per_m, spacing_m=GOAL_SPACING_M):
    """Integrate curvature samples (..., N - 1), 1/m, one per segment, into paths (..., N, 2).

    Each segment is a chord of length spacing_m at the mean heading of its arc,
    so the path starts at (0, 0) heading +x and its length is (N - 1) spacing_m.
    """
    kappa = np.asarray(kappa_per_m, dtype=np.float64)
    heading_end = np.cumsum(kappa * spacing_m, axis=-1)
    heading_mid = heading_end - 0.5 * kappa * spacing_m
    step = spacing_m * np.stack([np.cos(heading_mid), np.sin(heading_mid)], axis=-1)
    out = np.zeros(kappa.shape[:-1] + (kappa.shape[-1] + 1, 2))
    np.cumsum(step, axis=-2, out=out[..., 1:, :])
    return out


def _segment_midpoints(length_m, spacing_m):
    n = int(round(length_m / spacing_m))
    return (np.arange(n) + 0.5) * (length_m / n), length_m / n


def bends_curvature(s_m, turns_rad, start_m, end_m):
    """Return the curvature (B, S), 1/m, at arc lengths s_m (S,) of bends in [start_m, end_m].

    turns_rad (B, K): each bend's heading change, rad (0 for no bend); start_m
    (B,) or a float, end_m a float. Bend k spans a share of [start, end]
    proportional to |turn k|, with curvature A sin^2 over it and A = 2 turn /
    span, so it turns by exactly turn and every bend of a path peaks at the
    same curvature.
    """
    turns = np.atleast_2d(np.asarray(turns_rad, dtype=np.float64))
    s = np.asarray(s_m, dtype=np.float64)
    start = np.broadcast_to(np.asarray(start_m, dtype=np.float64), turns.shape[:1])
    weight = np.abs(turns)
    total = weight.sum(axis=-1, keepdims=True)
    span = weight / np.where(total > 0, total, 1.0) * (end_m - start)[:, None]
    left = start[:, None] + np.cumsum(span, axis=-1) - span
    u = (s[None, None, :] - left[..., None]) / np.where(span > 0, span, 1.0)[..., None]
    inside = (u >= 0) & (u < 1) & (span[..., None] > 0)
    amp = 2.0 * turns / np.where(span > 0, span, 1.0)
    return np.sum(np.where(inside, amp[..., None] * np.sin(np.pi * u) ** 2, 0.0), axis=1)


def user_test_paths(length_m=paper.GOAL_PATH_LENGTH_M, spacing_m=GOAL_SPACING_M):
    """Return the user test's seven goal paths: name -> (N, 2), m, in their own frame.

    'straight', 'curve1', 'curve1_mirror', 'curve2', 'curve2_mirror', 'curve3',
    'curve3_mirror'; a mirror turns the other way (y -> -y). Each is
    LEAD_IN_M straight and then its bends (see _USER_TEST_TURNS_RAD).
    """
    s, ds = _segment_midpoints(length_m, spacing_m)
    out = {}
    for name, turns in _USER_TEST_TURNS_RAD.items():
        path = path_from_curvature(bends_curvature(s, [turns or (0.0,)], LEAD_IN_M, length_m)[0],
                                   ds)
        out[name] = path
        if turns:
            out[name + '_mirror'] = path * np.array([1.0, -1.0])
    return out


def random_goal_paths(rng, count, length_m=paper.GOAL_PATH_LENGTH_M, spacing_m=GOAL_SPACING_M,
                      max_curvature_per_m=TRAIN_MAX_CURVATURE_PER_M):
    """Return count random training goal paths (count, N, 2), m, in their own frame.

    rng: a numpy Generator (the seed stream). Each path has 0 to 3 bends, as
    the user test (drawn evenly), each turning either way by an angle drawn so
    that the path's peak curvature is uniform in [0, max_curvature_per_m]; the
    bends start after a random straight lead-in of 0 to 1 m. So the training
    set brackets the user test's paths without containing them.
    """
    s, ds = _segment_midpoints(length_m, spacing_m)
    n_bends = rng.integers(0, 4, size=count)
    sign = rng.choice([-1.0, 1.0], size=(count, 3))
    weight = rng.uniform(0.3, 1.0, size=(count, 3))
    weight = np.where(np.arange(3)[None, :] < n_bends[:, None], weight, 0.0)
    lead_in = rng.uniform(0.0, 1.0, size=count)
    peak = rng.uniform(0.0, max_curvature_per_m, size=count)
    # Peak curvature A = 2 |turn| / span and span = share * (length - lead-in), the same
    # for every bend of a path: |turn| = peak * share * (length - lead-in) / 2.
    total = weight.sum(axis=1, keepdims=True)
    share = weight / np.where(total > 0, total, 1.0)
    turns = sign * share * (peak * (length_m - lead_in) / 2.0)[:, None]
    return path_from_curvature(bends_curvature(s, turns, lead_in, length_m), ds)


def place(path_xy, start_pose):
    """Put goal paths (..., N, 2) given in their own frame at start poses (..., 3); world, m.

    The path's origin goes to the pose's position and its +x to the pose's heading.
    """
    path_xy = np.asarray(path_xy)
    start_pose = np.asarray(start_pose)
    motion = np.concatenate([path_xy, np.zeros(path_xy.shape[:-1] + (1,), path_xy.dtype)],
                            axis=-1)
    return compose_poses(start_pose[..., None, :], motion)[..., :2]


def uniform_goal(goal_xy, spacing_m=GOAL_SPACING_M, lengths=None):
    """Resample goal paths (B, N, 2), m, to points spacing_m apart along the path (B, K, 2).

    What immediate_goal() needs of a goal given any other way (a nav_msgs/Path):
    points at s = 0, spacing_m, 2 spacing_m, ... and the end, the shorter goals
    padded by repeating their end. lengths (B,) counts each goal's valid points.
    The paths of random_goal_paths and user_test_paths are already so spaced.
    """
    return resample(np.asarray(goal_xy), spacing_m, lengths)


def goal_length(goal_xy):
    """Return the length (B,), m, of goal paths (B, N, 2)."""
    return arc_length(goal_xy)[..., -1]


def _segment(s, spacing, base, last):
    """Return the flat index of the segment holding arc length s (>= 0) of a goal at base."""
    k = int(s / spacing)
    return base + (k if k < last else last)


def _clip_arc(s, length):
    """Return s clipped to [0, length] (length >= 0, finite); a NaN s gives 0."""
    zero = length - length  # 0 in length's dtype: a float32 kernel stays float32
    s = s if s >= zero else zero
    return s if s <= length else length


def _project_one(offset, ux, uy, spacing, base, last, length, x, y, progress, max_advance,
                 iterations):
    """Return the new progress of one person at (x, y): Newton steps on the stretch ahead."""
    low = _clip_arc(progress, length)
    high = low + max_advance
    high = high if high < length else length
    s = low
    for _ in range(iterations):
        k = _segment(s, spacing, base, last)
        s = offset[k] + x * ux[k] + y * uy[k]
        # Written so that NaN (a non-finite pose) lands on low: never an index off the goal.
        s = s if s >= low else low
        s = s if s <= high else high
    return s


def _project(offset, ux, uy, spacing, base, last, length, xy, progress, max_advance,
             iterations, out):
    for e in range(xy.shape[0]):
        out[e] = _project_one(offset, ux, uy, spacing, base[e], last[e], length[e], xy[e, 0],
                              xy[e, 1], progress[e], max_advance, iterations)


def _along(px, py, ux, uy, s0, spacing, base, last, length, s, out):
    for e in range(s.shape[0]):
        for j in range(s.shape[1]):
            q = _clip_arc(s[e, j], length[e])
            k = _segment(q, spacing, base[e], last[e])
            t = q - s0[k]
            out[e, j, 0] = px[k] + t * ux[k]
            out[e, j, 1] = py[k] + t * uy[k]


def _immediate(px, py, ux, uy, s0, offset, spacing, base, last, length, pose, progress,
               max_advance, iterations, ahead, out_points, out_progress):
    """Run project, then along at progress + ahead, then points_in_frame, fused."""
    for e in range(pose.shape[0]):
        hx, hy = pose[e, 0], pose[e, 1]
        s = _project_one(offset, ux, uy, spacing, base[e], last[e], length[e], hx, hy,
                         progress[e], max_advance, iterations)
        out_progress[e] = s
        c, sn = np.cos(pose[e, 2]), np.sin(pose[e, 2])
        for j in range(ahead.shape[0]):
            q = _clip_arc(s + ahead[j], length[e])
            k = _segment(q, spacing, base[e], last[e])
            t = q - s0[k]
            ex = px[k] + t * ux[k] - hx
            ey = py[k] + t * uy[k] - hy
            out_points[e, j, 0] = c * ex + sn * ey
            out_points[e, j, 1] = c * ey - sn * ex


_segment, _clip_arc, _project_one, _project, _along, _immediate = (
    compiled(f) for f in (_segment, _clip_arc, _project_one, _project, _along, _immediate))


class GoalTrack:
    """Goals (B, N, 2), their points spacing_m apart along the path, ready for every step.

    Built once per batch of goals (an episode batch, a CMA-ES generation): each
    segment's start point, unit tangent and start arc length, flat over the batch,
    and each goal's length and last real segment (after it, a padded goal repeats its
    end). A step is then one compiled loop (numba) over the active episodes' rows,
    with no copy of the goals: a step of the immediate goal at batch 512 takes 0.10 ms,
    about half the ~25 numpy operations it took as array code (bench/bench_metrics.py). The
    points of a uniform goal are chords of exactly spacing_m (the last one shorter),
    so the point at arc length s on segment k is p_k + (s - s_k) u_k. Results are
    in the goals' dtype (float32 in the simulator, float64 on the robot).
    """

    def __init__(self, goal_xy, goal_length_m=None, spacing_m=GOAL_SPACING_M):
        goal_xy = np.asarray(goal_xy)
        dtype = np.result_type(goal_xy.dtype, np.float32)
        length = goal_length(goal_xy) if goal_length_m is None else np.asarray(goal_length_m)
        self.dtype = dtype
        self.length = np.ascontiguousarray(length, dtype=dtype)
        self.batch, self.n = goal_xy.shape[:2]
        if self.length.shape != (self.batch,) or not np.all(np.isfinite(goal_xy)) or \
                not np.all(np.isfinite(self.length)) or np.any(self.length < 0):
            # The compiled loops index with these: a bad goal is refused here, not there.
            raise ValueError('goals must be finite (B, N, 2) with B finite lengths >= 0')
        self.spacing = dtype.type(spacing_m)
        last = np.ceil(self.length / spacing_m - 1e-6).astype(np.int64) - 1
        self.last = np.clip(last, 0, max(self.n - 2, 0))
        self.base = np.arange(self.batch) * self.n
        flat = goal_xy.reshape(-1, 2).astype(dtype, copy=False)
        d = np.diff(goal_xy, axis=1, append=goal_xy[:, -1:]).reshape(-1, 2).astype(dtype)
        norm = np.hypot(d[:, 0], d[:, 1])
        unit = d / np.where(norm > 0, norm, 1.0)[:, None]
        # Per segment, one flat array each: start point, unit tangent, start arc length,
        # and offset = s0 - p . u, so the nearest point of segment k's line to q is at arc
        # length offset_k + q . u_k.
        self.px, self.py = flat[:, 0].copy(), flat[:, 1].copy()
        self.ux, self.uy = unit[:, 0].copy(), unit[:, 1].copy()
        self.s0 = np.tile(np.arange(self.n, dtype=dtype) * self.spacing, self.batch)
        self.offset = (self.s0 - (flat * unit).sum(axis=1)).astype(dtype)

    def _rows(self, rows):
        """Return base, last and length of the goals each person walks (bounds-checked)."""
        if rows is None:
            return self.base, self.last, self.length
        rows = np.asarray(rows, dtype=np.int64)
        # Viewed as unsigned, a negative row is huge: one comparison checks both ends.
        if rows.ndim != 1 or np.any(rows.view(np.uint64) >= self.batch):
            raise IndexError(f'goal rows must be in 0..{self.batch - 1}')
        return self.base[rows], self.last[rows], self.length[rows]

    def _per_row(self, a, rows, tail=()):
        """Return a (b, *tail) contiguous in the goals' dtype, broadcast over the b rows."""
        a = np.asarray(a, dtype=self.dtype)
        if a.shape != (rows,) + tail:
            a = np.broadcast_to(a, (rows,) + tail)
        return np.ascontiguousarray(a)

    def project(self, position_xy, progress_m, rows=None, max_advance_m=MAX_ADVANCE_M,
                iterations=3):
        """Return the new progress (b,), m: see project_progress."""
        base, last, length = self._rows(rows)
        b = len(base)
        out = np.zeros(b, self.dtype)
        if self.n >= 2:
            _project(self.offset, self.ux, self.uy, self.spacing, base, last, length,
                     self._per_row(position_xy, b, (2,)), self._per_row(progress_m, b),
                     self.dtype.type(max_advance_m), int(iterations), out)
        return out

    def along(self, s, rows=None):
        """Return the points (b, ..., 2) at arc lengths s (b, ...), m, clipped to the goal."""
        base, last, length = self._rows(rows)
        s = np.asarray(s, dtype=self.dtype)
        if s.ndim == 0 or len(s) != len(base):
            raise ValueError(f'arc lengths must be (b, ...) with b = {len(base)} rows')
        flat = np.ascontiguousarray(s.reshape(len(base), int(np.prod(s.shape[1:]))))
        out = np.empty(flat.shape + (2,), self.dtype)
        _along(self.px, self.py, self.ux, self.uy, self.s0, self.spacing, base, last, length,
               flat, out)
        return out.reshape(s.shape + (2,))

    def immediate(self, human_pose, progress_m, rows=None, spacing_m=IMMEDIATE_SPACING_M,
                  points=paper.GOAL_POINTS, max_advance_m=MAX_ADVANCE_M):
        """Return the immediate goal (b, points, 2) and the new progress: see immediate_goal.

        The points are points_in_frame(human_pose, along(progress + spacing_m k)),
        k = 1..points, computed in one loop with the projection.
        """
        base, last, length = self._rows(rows)
        b = len(base)
        out = np.empty((b, points, 2), self.dtype)
        progress = np.zeros(b, self.dtype)
        ahead = self.dtype.type(spacing_m) * np.arange(1, points + 1, dtype=self.dtype)
        _immediate(self.px, self.py, self.ux, self.uy, self.s0, self.offset, self.spacing,
                   base, last, length, self._per_row(human_pose, b, (3,)),
                   self._per_row(progress_m, b), self.dtype.type(max_advance_m), 3, ahead, out,
                   progress)
        return out, progress


def project_progress(goal_xy, position_xy, progress_m, goal_length_m=None,
                     spacing_m=GOAL_SPACING_M, max_advance_m=MAX_ADVANCE_M, iterations=3):
    """Return the new progress (B,), m: the arc length of the goal point nearest the person.

    goal_xy (B, N, 2) uniformly spaced goals (see uniform_goal); position_xy
    (B, 2). Starting from the old progress, a few Newton steps along the local
    tangent find the nearest point of the goal's stretch [progress, progress +
    max_advance_m]: progress is monotone and follows the path, never skipping
    to a later part of it that comes back near the person.
    """
    return GoalTrack(goal_xy, goal_length_m, spacing_m).project(
        position_xy, progress_m, max_advance_m=max_advance_m, iterations=iterations)


def immediate_goal(goal_xy, human_pose, progress_m, goal_length_m=None,
                   goal_spacing_m=GOAL_SPACING_M, spacing_m=IMMEDIATE_SPACING_M,
                   points=paper.GOAL_POINTS, max_advance_m=MAX_ADVANCE_M, rows=None):
    """Return the immediate goal path (B, points, 2), m, in the human frame, and the new progress.

    goal_xy (B, N, 2): world goal paths, their points goal_spacing_m apart
    along the path (random_goal_paths and user_test_paths after place(), or
    uniform_goal() of any other; a shorter goal padded with its end);
    human_pose (B, 3): the predicted human pose (x, y m, heading rad) in the
    same frame; progress_m (B,): how far along its goal each person has come,
    m (0 at the start; pass back what this returns); goal_length_m (B,):
    goal_length(goal_xy); rows (b,): when given, person k walks goal rows[k]
    (human_pose and progress_m are then (b, ...)). A caller stepping the same
    goals every step builds a GoalTrack once and calls its immediate().

    The progress is the nearest goal point within max_advance_m ahead of the
    old progress (see project_progress), never less than it, so the slice never
    jumps back. The
    points are at progress + spacing_m, + 2 spacing_m, ...; past the goal's end
    they repeat the end, so the policy sees the end coming and then stay put.

    Spacing, 0.1 m: about what a person covers in one 250 ms step (0.075 m at
    0.3 m/s, 0.09 m at the 0.36 m/s of the paper's baseline), so the slice
    moves about one point per step; 16 points then look 1.6 m (about 5 s, 21
    steps at 0.3 m/s) ahead, beyond the robot leading the person, across most
    of a bend of 1 m radius, and further than the 12-14 steps over which the
    paper's G + H policy slows down before stopping, so the end is in view
    before it is needed.
    """
    return GoalTrack(goal_xy, goal_length_m, goal_spacing_m).immediate(
        human_pose, progress_m, rows, spacing_m, points, max_advance_m)


def reached_end(progress_m, goal_length_m, tolerance_m=END_TOLERANCE_M):
    """Return whether each progress (B,), m, is within tolerance_m of its goal's length (B,)."""
    return np.asarray(progress_m) >= np.asarray(goal_length_m) - tolerance_m
