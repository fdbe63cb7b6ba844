"""Goal paths, their placement, and the immediate goal path."""

import numpy as np
import pytest

from guide_common import paper
from guide_common.geometry import points_in_frame
from guide_policy.goal_paths import (
    GOAL_SPACING_M,
    IMMEDIATE_SPACING_M,
    MAX_ADVANCE_M,
    TRAIN_MAX_CURVATURE_PER_M,
    GoalTrack,
    goal_length,
    immediate_goal,
    place,
    project_progress,
    random_goal_paths,
    reached_end,
    uniform_goal,
    user_test_paths,
)
from guide_policy.metrics import arc_length

NAMES = ['straight', 'curve1', 'curve1_mirror', 'curve2', 'curve2_mirror', 'curve3',
         'curve3_mirror']


def headings(path):
    d = np.diff(path, axis=-2)
    return np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=-1)


def curvature(path):
    return np.diff(headings(path), axis=-1) / GOAL_SPACING_M


def bends(path):
    """Count the runs of same-signed curvature (a bend each)."""
    k = curvature(path)
    sign = np.sign(np.where(np.abs(k) > 1e-3, k, 0.0))
    nonzero = sign[sign != 0]
    return 0 if nonzero.size == 0 else 1 + int(np.sum(nonzero[1:] != nonzero[:-1]))


def test_user_test_paths_are_the_papers_seven():
    paths = user_test_paths()
    assert sorted(paths) == sorted(NAMES)
    for path in paths.values():
        assert path.shape == (201, 2)
        assert path[0] == pytest.approx([0.0, 0.0])
        assert headings(path)[0] == pytest.approx(0.0, abs=1e-3)  # starts heading +x
        assert arc_length(path)[-1] == pytest.approx(paper.GOAL_PATH_LENGTH_M, abs=1e-9)
        assert np.diff(arc_length(path)) == pytest.approx(GOAL_SPACING_M, abs=1e-12)
        # A person walks them: no radius under 0.85 m.
        assert np.max(np.abs(curvature(path))) < 1 / 0.85
    for k in (1, 2, 3):
        path, mirror = paths[f'curve{k}'], paths[f'curve{k}_mirror']
        assert bends(path) == k
        assert mirror == pytest.approx(path * [1.0, -1.0])
        assert path[:, 1].max() > 0.2  # visibly curved
    assert paths['straight'][:, 1] == pytest.approx(0.0)
    # Bends turn left first; the S comes back to the start heading, the wave to the centre line.
    assert headings(paths['curve1'])[-1] == pytest.approx(np.pi / 2, abs=1e-3)
    assert headings(paths['curve2'])[-1] == pytest.approx(0.0, abs=1e-3)
    assert paths['curve3'][-1, 1] == pytest.approx(0.0, abs=1e-3)


def test_random_goal_paths_are_seeded_and_varied():
    a = random_goal_paths(np.random.default_rng(7), 64)
    b = random_goal_paths(np.random.default_rng(7), 64)
    c = random_goal_paths(np.random.default_rng(8), 64)
    assert a.shape == (64, 201, 2)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    assert arc_length(a)[:, -1] == pytest.approx(np.full(64, 4.0), abs=1e-9)
    assert a[:, 0] == pytest.approx(np.zeros((64, 2)))
    assert np.abs(headings(a)[:, 0]).max() < 1e-2
    peak = np.abs(curvature(a)).max(axis=1)
    assert peak.max() <= TRAIN_MAX_CURVATURE_PER_M + 1e-6
    assert peak.min() < 0.2 and peak.max() > 0.9  # curvature varied
    counts = {bends(p) for p in a}
    assert counts == {0, 1, 2, 3}
    assert (a[:, -1, 1] > 0.3).any() and (a[:, -1, 1] < -0.3).any()  # both ways


def test_place_puts_the_path_at_the_start_pose():
    path = user_test_paths()['curve1']
    pose = np.array([1.0, -2.0, np.pi / 2])
    world = place(path, pose)
    assert world[0] == pytest.approx([1.0, -2.0])
    assert world[1] - world[0] == pytest.approx([0.0, GOAL_SPACING_M], abs=1e-6)
    assert arc_length(world)[-1] == pytest.approx(4.0)
    # Left turn stays a left turn: a path heading +y bending left goes towards -x.
    assert world[-1, 0] < 1.0
    batch = place(np.stack([path, path]), np.array([pose, [0.0, 0.0, 0.0]]))
    assert batch[0] == pytest.approx(world)
    assert batch[1] == pytest.approx(path)


def test_immediate_goal_ahead_of_the_person_in_its_frame():
    goal = place(user_test_paths()['straight'], np.array([1.0, 2.0, np.pi / 2]))[None]
    pose = np.array([[1.0, 2.0, np.pi / 2]])
    points, progress = immediate_goal(goal, pose, np.zeros(1))
    assert points.shape == (1, paper.GOAL_POINTS, 2)
    assert progress == pytest.approx([0.0])
    ahead = IMMEDIATE_SPACING_M * np.arange(1, 17)
    assert points[0, :, 0] == pytest.approx(ahead, abs=1e-6)
    assert points[0, :, 1] == pytest.approx(np.zeros(16), abs=1e-6)
    # 0.3 m along and 0.2 m to the right of the goal, turned 90 degrees to the right.
    pose = np.array([[1.2, 2.3, 0.0]])
    points, progress = immediate_goal(goal, pose, progress)
    assert progress == pytest.approx([0.3], abs=1e-6)
    # The goal lies 0.2 m to the person's left (+y) and runs along it (+y).
    assert points[0, :, 0] == pytest.approx(np.full(16, -0.2), abs=1e-6)
    assert points[0, :, 1] == pytest.approx(ahead, abs=1e-6)


def test_progress_is_monotone_and_bounded_per_step():
    goal = user_test_paths()['straight'][None]
    _, progress = immediate_goal(goal, np.array([[1.0, 0.3, 0.0]]), np.zeros(1))
    assert progress == pytest.approx([MAX_ADVANCE_M])  # cannot skip more than this a step
    _, progress = immediate_goal(goal, np.array([[1.0, 0.3, 0.0]]), progress)
    assert progress == pytest.approx([1.0])
    # Walking back does not move the slice back.
    _, back = immediate_goal(goal, np.array([[0.2, 0.0, np.pi]]), progress)
    assert back == pytest.approx([1.0])


def test_progress_does_not_skip_where_a_path_comes_back():
    # A hairpin: out 2 m along +x, a half turn of radius 0.25 m, back along y = 0.5.
    out = np.stack([np.linspace(0, 2, 101), np.zeros(101)], axis=1)
    th = np.linspace(0, np.pi, 40)[1:-1]
    turn = np.stack([2 + 0.25 * np.sin(th), 0.25 - 0.25 * np.cos(th)], axis=1)
    back = np.stack([np.linspace(2, 0, 101), np.full(101, 0.5)], axis=1)
    goal = uniform_goal(np.concatenate([out, turn, back])[None])
    # Standing at x = 1, 0.3 m left of the outbound leg: nearer the return leg (0.2 m).
    progress = project_progress(goal, np.array([[1.0, 0.3]]), np.array([0.9]))
    assert progress == pytest.approx([1.0], abs=1e-3)


def test_points_past_the_end_repeat_the_end():
    goal = user_test_paths()['curve2'][None]
    end = goal[0, -1]
    pose = np.array([[end[0] - 0.5, end[1], 0.0]])
    progress = np.array([3.45])
    points, progress = immediate_goal(goal, pose, progress)
    assert progress[0] < 4.0
    world = points[0] + pose[0, :2]  # heading 0: the frame is only shifted
    assert world[-1] == pytest.approx(end, abs=1e-9)
    assert np.allclose(world[8:], end)
    assert not np.allclose(world[0], end)
    assert reached_end(np.array([3.95, 3.85]), goal_length(np.stack([goal[0]] * 2))).tolist() \
        == [True, False]


def test_immediate_goal_is_batched_and_float32_friendly():
    rng = np.random.default_rng(0)
    goals = place(random_goal_paths(rng, 8), rng.normal(size=(8, 3))).astype(np.float32)
    poses = (goals[:, 40] + rng.normal(scale=0.1, size=(8, 2))).astype(np.float32)
    poses = np.concatenate([poses, rng.uniform(-3, 3, size=(8, 1)).astype(np.float32)], axis=1)
    progress = np.full(8, 0.6, np.float32)
    points, new = immediate_goal(goals, poses, progress, goal_length(goals))
    assert points.dtype == np.float32 and new.dtype == np.float32
    assert np.all(new >= progress)
    for k in range(8):
        one, p = immediate_goal(goals[k:k + 1].astype(np.float64), poses[k:k + 1],
                                progress[k:k + 1])
        assert points[k] == pytest.approx(one[0], abs=1e-4)
        assert new[k] == pytest.approx(p[0], abs=1e-4)


def test_immediate_goal_of_rows_is_that_of_the_selected_goals():
    rng = np.random.default_rng(2)
    goals = place(random_goal_paths(rng, 6), rng.normal(size=(6, 3))).astype(np.float32)
    rows = np.array([4, 0, 5, 5])
    poses = np.concatenate([goals[rows, 30] + 0.05, np.zeros((4, 1), np.float32)], axis=1)
    progress = np.array([0.3, 0.5, 0.0, 0.2], np.float32)
    picked, p1 = immediate_goal(goals[rows], poses, progress, goal_length(goals)[rows])
    by_rows, p2 = immediate_goal(goals, poses, progress, goal_length(goals), rows=rows)
    np.testing.assert_array_equal(by_rows, picked)
    np.testing.assert_array_equal(p2, p1)


def test_uniform_goal_makes_any_polyline_usable():
    path = user_test_paths()['curve1']
    sparse = path[::10]  # every 0.2 m: chords of the curve
    dense = uniform_goal(sparse[None])
    assert np.diff(arc_length(dense[0]))[:-1] == pytest.approx(GOAL_SPACING_M, abs=1e-4)
    pose = np.array([[path[60, 0], path[60, 1], 0.3]])
    a, pa = immediate_goal(path[None], pose, np.array([1.0]))
    b, pb = immediate_goal(dense, pose, np.array([1.0]))
    assert pa == pytest.approx(pb, abs=5e-3)
    assert a == pytest.approx(b, abs=1e-2)


@pytest.mark.parametrize('dtype', [np.float32, np.float64])
def test_the_fused_immediate_goal_is_project_then_along_then_points_in_frame(dtype):
    rng = np.random.default_rng(3)
    goals = place(random_goal_paths(rng, 6), rng.normal(size=(6, 3))).astype(dtype)
    track = GoalTrack(goals)
    rows = np.array([1, 4, 4, 0, 5])
    poses = np.concatenate([goals[rows, 50] + rng.normal(scale=0.1, size=(5, 2)),
                            rng.uniform(-3, 3, size=(5, 1))], axis=1).astype(dtype)
    progress = np.array([0.8, 0.9, 3.9, 0.0, 1.2], dtype)
    points, new = track.immediate(poses, progress, rows=rows)
    assert points.dtype == dtype and new.dtype == dtype
    np.testing.assert_array_equal(new, track.project(poses[:, :2], progress, rows=rows))
    ahead = new[:, None] + IMMEDIATE_SPACING_M * np.arange(1, paper.GOAL_POINTS + 1)
    expected = points_in_frame(poses, track.along(ahead.astype(dtype), rows=rows))
    np.testing.assert_allclose(points, expected, atol=1e-5 if dtype == np.float32 else 1e-12)
    # Past the end every point is the end, seen from the person.
    end = points_in_frame(poses[2:3], goals[4:5, -1][:, None])[0, 0]
    np.testing.assert_allclose(points[2, -1], end, atol=1e-5)


def test_a_non_finite_pose_or_progress_never_indexes_off_the_goal():
    goals = place(random_goal_paths(np.random.default_rng(4), 3), np.zeros((3, 3)))
    track = GoalTrack(goals)
    poses = np.array([[np.nan, 0.0, 0.0], [1.0, np.inf, 0.0], [1.0, 0.0, 0.0]])
    progress = np.array([0.5, 0.5, np.nan])
    points, new = track.immediate(poses, progress)
    # The progress stays on the goal (where it was, or the start for a NaN progress) ...
    assert new.tolist()[:2] == [0.5, 0.5] and 0.0 <= new[2] <= MAX_ADVANCE_M
    # ... and a person nowhere sees a goal nowhere (a non-finite feature: the policy stops).
    assert not np.isfinite(points[0]).any() and np.isfinite(points[2]).all()
    assert track.project(np.array([[1.0, 0.0]]), np.array([-2.0]), rows=[0])[0] >= 0.0


def test_the_goal_track_checks_what_its_compiled_loops_would_not():
    goals = place(random_goal_paths(np.random.default_rng(5), 2), np.zeros((2, 3)))
    bad = goals.copy()
    bad[1, 7, 0] = np.nan
    with pytest.raises(ValueError, match='finite'):
        GoalTrack(bad)
    with pytest.raises(ValueError, match='finite'):
        GoalTrack(goals, goal_length_m=np.array([4.0, -1.0]))
    track = GoalTrack(goals)
    with pytest.raises(IndexError, match='0..1'):
        track.immediate(np.zeros((1, 3)), np.zeros(1), rows=[2])
    with pytest.raises(ValueError):  # three poses for two people
        track.immediate(np.zeros((3, 3)), np.zeros(2))
    with pytest.raises(ValueError, match='rows'):
        track.along(np.zeros((3, 4)))
    # One pose or one progress for every row broadcasts; an empty batch is empty.
    points, progress = track.immediate(np.zeros(3), 0.0)
    assert points.shape == (2, paper.GOAL_POINTS, 2) and progress.shape == (2,)
    points, progress = track.immediate(np.zeros((0, 3)), np.zeros(0), rows=[])
    assert points.shape == (0, paper.GOAL_POINTS, 2) and progress.shape == (0,)
    assert track.along(np.zeros((0, 4)), rows=[]).shape == (0, 4, 2)
