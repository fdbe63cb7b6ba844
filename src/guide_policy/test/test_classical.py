"""The classical guide's parts: wheels in range, pure pursuit, the side cancelled, its stop.

A kinematic loop stands in for a person: they walk the robot's own track lead_m behind
it at a fixed lateral offset, as a follower holding the handle to one side does. The
guide must then bring that person onto the goal (the shift cancels the offset), slow
before the end and stop itself there.
"""

import numpy as np
import pytest

from guide_common import paper
from guide_common.diff_drive import body_twist, dead_reckon
from guide_common.geometry import compose_poses, relative_poses
from guide_hppn.checkpoint import CheckpointError
from guide_policy import classical, goal_paths
from guide_policy.classical import ClassicalGuide, ClassicalParams, fit_wheels
from guide_policy.controller import ABORT, GOAL_START_FRAME, START, WARN, ControllerCore, State
from guide_policy.policy import Observation, load_policy

LO, HI = paper.COLLECT_WHEEL_MIN_RADPS, paper.COLLECT_WHEEL_MAX_RADPS


def _curvature(wheels):
    v, w = body_twist(wheels[..., 0], wheels[..., 1], classical.GEOMETRY)
    return w / v


def test_wheels_stay_in_the_hppn_range_and_keep_a_feasible_turn():
    rng = np.random.default_rng(0)
    v = rng.uniform(0.05, 0.6, 500)
    k = rng.uniform(-6.0, 6.0, 500)
    wheels = fit_wheels(v, k)
    assert np.all((wheels >= LO) & (wheels <= HI))
    kmax = (HI / LO - 1) / ((HI / LO + 1) * paper.WHEELBASE_M / 2)
    feasible = np.abs(k) <= kmax
    assert np.allclose(_curvature(wheels)[feasible], k[feasible], atol=1e-9)
    assert np.allclose(np.abs(_curvature(wheels)[~feasible]), kmax, atol=1e-9)
    straight = fit_wheels(np.array([0.3]), np.array([0.0]))[0]
    assert straight == pytest.approx([0.3 / paper.WHEEL_RADIUS_M] * 2)


def test_pure_pursuit_turns_toward_the_target_on_the_arc_through_it():
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 2.0, np.pi / 2]])
    targets = np.array([[2.0, 0.0], [1.0, 1.0], [2.0, 3.0]])
    assert classical.pursuit_curvature(poses, targets) == pytest.approx([0.0, 1.0, -1.0])


def test_lateral_error_is_signed_left_positive():
    track = goal_paths.GoalTrack(goal_paths.uniform_goal(np.array([[[0.0, 0.0], [4.0, 0.0]]])))
    err = classical.lateral_error(track, np.array([[1.0, 0.2]]), np.array([1.0]))
    assert err == pytest.approx([0.2])


def _walk(guide, goal_local, side_m, lead_m=0.75, steps=paper.EPISODE_CAP_STEPS, seen=True):
    """Run the guide with a person on the robot's track side_m to its left, lead_m behind."""
    person_start = np.array([[-lead_m, side_m, 0.0]])
    goal = goal_paths.uniform_goal(goal_paths.place(goal_local, person_start[0])[None])
    guide.reset(goal)
    robot = np.zeros((1, 3))
    track, person, stops, wheels_seen = [robot[0].copy()], [], [], []
    for _ in range(steps):
        behind = compose_poses(robot, np.array([[-lead_m, side_m, 0.0]]))
        # The person's torso stands where the robot's track passed lead_m ago.
        past = np.array(track)
        dist = np.cumsum(np.r_[0.0, np.hypot(*np.diff(past[:, :2], axis=0).T)])
        back = past[np.searchsorted(dist, max(dist[-1] - lead_m, 0.0))]
        here = compose_poses(back[None], np.array([[0.0, side_m, 0.0]])) if dist[-1] > lead_m \
            else behind
        person.append(here[0, :2])
        xy = relative_poses(robot, here)[:, :2] if seen else np.full((1, 2), np.nan)
        obs = Observation(np.zeros((1, paper.HIDDEN_SIZE)), here, np.zeros((1, 18)),
                          np.zeros((1, 2)), robot.copy(), xy)
        wheels, stop, _ = guide.act(obs)
        stops.append(float(stop[0]))
        wheels_seen.append(wheels[0])
        if stop[0] > 0.5:
            break
        robot = dead_reckon(robot, wheels[:, None], paper.STEP_S)[:, -1]
        track.append(robot[0].copy())
    return goal[0], np.array(person), np.array(stops), np.array(wheels_seen)


@pytest.mark.parametrize('side_m', [0.2, -0.25])
@pytest.mark.parametrize('path', ['straight', 'curve1', 'curve1_mirror'])
def test_a_person_to_one_side_is_brought_onto_the_goal(side_m, path):
    name = path
    goal, person, stops, wheels = _walk(ClassicalGuide(), goal_paths.user_test_paths()[name],
                                        side_m)
    track = goal_paths.GoalTrack(goal[None])
    progress, errors = np.zeros(1), []
    for xy in person[len(person) // 4:]:
        progress = track.project(xy[None], progress)
        errors.append(classical.lateral_error(track, xy[None], progress)[0])
    assert np.mean(np.abs(errors)) < 0.06, (name, side_m, np.mean(np.abs(errors)))
    assert stops[-1] == 1.0 and np.all(stops[:-1] == 0.0), 'it stops itself, once, at the end'
    assert len(stops) < paper.EPISODE_CAP_STEPS
    assert np.all((wheels >= LO) & (wheels <= HI))
    assert wheels[-1].mean() < wheels[len(wheels) // 2].mean(), 'it slows before the end'


def test_the_side_is_not_cancelled_without_the_shift(monkeypatch):
    """The same walk with the shift held at 0 (no lateral error read): the offset stays."""
    monkeypatch.setattr(classical, 'lateral_error', lambda track, xy, progress: np.zeros(len(xy)))
    goal, person, _, _ = _walk(ClassicalGuide(), goal_paths.user_test_paths()['straight'], 0.2)
    assert np.mean(person[len(person) // 4:, 1] - goal[0, 1]) > 0.15


def test_an_unseen_person_holds_the_shift_and_dead_reckons_the_progress():
    goals = goal_paths.user_test_paths()
    guide = ClassicalGuide()
    goal, person, stops, _ = _walk(guide, goals['straight'], 0.2, seen=False)
    assert guide.unseen_steps[0] == len(stops)
    assert stops[-1] == 1.0, 'it still ends the path on odometry'
    assert guide.shift[0] == pytest.approx(-0.2, abs=1e-6)


def test_parameters_are_validated():
    with pytest.raises(ValueError, match='finite'):
        ClassicalParams(cruise_mps=float('nan'))
    with pytest.raises(ValueError, match='out of range'):
        ClassicalParams(lookahead_m=0.0)


def test_the_checkpoint_round_trips_and_a_bad_one_is_refused(tmp_path):
    params = ClassicalParams(cruise_mps=0.32, lookahead_m=0.9, lead_m=0.7)
    path = tmp_path / 'classical.pt'
    classical.save_classical(path, params, {'train': {}}, data={'hppn_sha256': 'abc'})
    guide = load_policy(path, {'sha256': 'abc'})
    assert isinstance(guide, ClassicalGuide) and guide.params == params
    with pytest.raises(CheckpointError, match='another HPPN'):
        load_policy(path, {'sha256': 'other'})
    import torch

    from guide_hppn import checkpoint

    class Bad(torch.nn.Module):
        def __init__(self):
            super().__init__()
            values = [getattr(params, n) for n in classical.PARAM_NAMES]
            values[0] = -1.0
            self.register_buffer('params', torch.tensor(values, dtype=torch.float64))

    checkpoint.save(tmp_path / 'bad.pt', 'policy', Bad(),
                    {'model': {'type': 'classical', 'params': list(classical.PARAM_NAMES)}})
    with pytest.raises(CheckpointError, match='out of range'):
        load_policy(tmp_path / 'bad.pt')


def test_the_controller_places_the_goal_on_the_person_the_camera_sees():
    """Not on the HPPN's estimate: nothing learnt reaches the classical guide."""
    core = ControllerCore(ClassicalGuide())
    hppn_guess = np.array([-0.5, -0.4, 0.3])
    seen = np.array([-0.72, 0.18])
    state = State(1.0, 0, np.zeros(paper.HIDDEN_SIZE), hppn_guess, np.zeros(3),
                  response=np.zeros(18), person_xy=seen, odom_pose=np.array([5.0, 1.0, 0.3]))
    core.on_state(state, 1.0)
    goal = goal_paths.user_test_paths()['straight']
    decision = core.set_goal(goal, GOAL_START_FRAME, 1.0)
    assert START in [e.kind for e in decision.events]
    assert core.placed_goal[0] == pytest.approx(seen)
    assert decision.command is not None and LO <= min(decision.command[:2])
    blind = ControllerCore(ClassicalGuide())
    blind.on_state(State(1.0, 0, np.zeros(paper.HIDDEN_SIZE), hppn_guess, np.zeros(3),
                         person_xy=np.array([np.nan, 0.0]), odom_pose=np.zeros(3)), 1.0)
    blind.set_goal(goal, GOAL_START_FRAME, 1.0)
    assert blind.placed_goal[0] == pytest.approx([-ClassicalParams().lead_m, 0.0])


def test_the_controller_gives_it_odometry_since_start_and_aborts_without_any():
    """The HPPN's dead-reckoned robot pose is its learnt motion model: not what it drives on."""
    seen = []

    class Recording(ClassicalGuide):
        def act(self, obs):
            seen.append(obs.robot_pose[0].copy())
            return super().act(obs)

    core = ControllerCore(Recording())
    hidden = np.zeros(paper.HIDDEN_SIZE)
    start_odom = np.array([5.0, 1.0, np.pi / 2])
    core.on_state(State(1.0, 0, hidden, np.array([-0.7, 0.0, 0.0]), np.zeros(3),
                        person_xy=np.array([-0.7, 0.0]), odom_pose=start_odom), 1.0)
    core.set_goal(goal_paths.user_test_paths()['straight'], GOAL_START_FRAME, 1.0)
    # One step on: the odometry moved 0.1 m along its own y (the robot's heading there);
    # the HPPN claims the robot went elsewhere.
    moved = State(1.25, 1, hidden, np.array([-0.7, 0.0, 0.0]), np.array([3.0, -2.0, 1.0]),
                  person_xy=np.array([-0.7, 0.0]), odom_pose=start_odom + [0.0, 0.1, 0.0])
    decision = core.on_state(moved, 1.25)
    assert decision.command is not None
    assert seen[0] == pytest.approx([0.0, 0.0, 0.0])
    assert seen[1] == pytest.approx([0.1, 0.0, 0.0])
    lost = State(1.5, 2, hidden, np.array([-0.7, 0.0, 0.0]), np.zeros(3),
                 person_xy=np.array([-0.7, 0.0]))
    decision = core.on_state(lost, 1.5)
    assert [e.kind for e in decision.events] == [ABORT] and decision.level == WARN
    assert 'no odometry' in decision.events[0].reason and decision.command[2] == 1.0
