"""Guided episodes on the HPPN simulator: starts from recorded episodes, goals, rewards.

A guided episode starts where a recorded one started (the robot at rest, a
real response, a fresh HPPN state), with a goal path placed at the person's
start pose. Every step the policy sees the HPPN's hidden values and the goal's
next 16 points in the predicted human frame, and the HPPN (closed loop, its own
responses fed back) says where the robot and the person go. An episode ends at
the policy's stop or at the 100-step cap. Everything is batched: one CMA-ES
generation (32 candidates x 16 goals = 512 episodes) is one rollout call, its
32 policies one batched matrix-vector product per step (one compiled loop over the
episodes, each with its own candidate's weights), and stopped episodes leave the batch.
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, fields
import multiprocessing
import os

import numpy as np

from guide_common import paper
from guide_common.geometry import compose_poses, relative_poses
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.rollout import Rollout, Start, rollout
from guide_policy import goal_paths, linear_policy, metrics, rewards
from guide_policy.policy import Observation


@dataclass
class StartBank:
    """Recorded episode starts: response (N, 18) and the person's pose (N, 3) in the robot frame.

    The robot stands at the origin of each episode's frame.
    """

    response: np.ndarray
    relative_pose: np.ndarray
    source: list

    def __len__(self):
        return len(self.response)

    @classmethod
    def from_episodes(cls, episodes, latents):
        """Take the first boundary of each recorded episode (robot at rest, before any command)."""
        resp = np.stack([np.concatenate([e.force[0], z[0]]) for e, z in zip(episodes, latents)])
        rel = np.stack([e.relative_pose[0] for e in episodes])
        return cls(resp.astype(np.float64), rel.astype(np.float64),
                   [(e.participant_id, e.episode_id) for e in episodes])

    def starts(self, model: NumpyHppn, index) -> Start:
        index = np.asarray(index)
        robot = np.zeros((len(index), 3))
        return Start(model.zero_state(len(index)), self.response[index], robot,
                     compose_poses(robot, self.relative_pose[index]))


@dataclass
class Scores:
    """Per-episode outcome (B,): time s, Fréchet m, SPARC, stopped, steps, RMS force N.

    force_rms_n: the RMS of the handle force the HPPN predicts (G + F's term).
    """

    time_s: np.ndarray
    frechet_m: np.ndarray
    sparc: np.ndarray
    stopped: np.ndarray
    steps: np.ndarray
    force_rms_n: np.ndarray

    def reward(self, name, weight=None):
        """Return each episode's reward called name; weight: its comfort term's."""
        return rewards.reward(name, self.time_s, self.frechet_m,
                              rewards.hit_cap(self.steps, self.stopped), self.sparc,
                              self.force_rms_n, weight)

    @staticmethod
    def concat(parts) -> 'Scores':
        """Return the scores of several batches, their episodes in order."""
        return Scores(*(np.concatenate([getattr(p, f.name) for p in parts])
                        for f in fields(Scores)))


def score(run: Rollout, goals_local, goal_index, start_pose) -> Scores:
    """Score episodes: the person's path in each goal's own frame against the goal.

    goals_local (G, N, 2): goals in their own frame; goal_index (B,); start_pose (B, 3):
    where each goal was placed (the person's start pose).
    """
    path = relative_poses(start_pose[:, None, :], run.human_pose)[..., :2]
    points = run.length + 1
    # Both in float32, half the bytes: ~1e-6 m and ~1e-6 off float64, ~1e-4 in a reward.
    frechet = metrics.frechet_distance_batch(np.asarray(goals_local, np.float32),
                                             path.astype(np.float32), points, goal_index)
    speed = metrics.path_speed(path, paper.STEP_S).astype(np.float32)
    sparc = metrics.spectral_arc_length_batch(speed, 1.0 / paper.STEP_S, run.length)
    force = metrics.rms_magnitude_batch(run.response[..., :paper.FORCE_SIZE], points)
    return Scores(rewards.completion_time_s(run.length), frechet.astype(np.float64), sparc,
                  run.stopped.copy(), run.length.copy(), force)


def population_policy(params, goals_world, goal_of_episode, candidate,
                      wheels=linear_policy.WHEEL_RANGE):
    """Return the rollout callback for P linear candidates, each on its own episodes.

    params (P, 531); goals_world (G, N, 2) placed goals; goal_of_episode (B,) and
    candidate (B,): each episode's goal and whose episode it is. The candidates share
    the G placed goals (one GoalTrack of G goals, not of B). One compiled loop per step
    over all active episodes, each row with its own candidate's weights
    (linear_policy.act_rows); wheels: the (lo, hi) range, rad/s, they map into.
    """
    w_t, b = linear_policy.stack(params, np.float32)
    track = goal_paths.GoalTrack(np.asarray(goals_world, dtype=np.float32))
    progress = np.zeros(len(goal_of_episode), np.float32)

    def policy(k, idx, hidden, robot, human, response):
        points, progress[idx] = track.immediate(human.astype(np.float32), progress[idx],
                                                rows=goal_of_episode[idx])
        out, stop = linear_policy.act_rows(w_t, b, candidate[idx], hidden, points, wheels)
        return out, linear_policy.should_stop(stop)
    return policy


def guide_policy(guide, goals_world, batch):
    """Return the rollout callback of any guide (LinearGuide, BaselineGuide) on a batch.

    The guide keeps per-episode state for the whole batch, so it is called on every row;
    rows of ended episodes hold their last observation and their answer is ignored.
    """
    guide.reset(goals_world)
    hidden = np.zeros((batch, paper.HIDDEN_SIZE))
    human = np.zeros((batch, 3))
    response = np.zeros((batch, paper.RESPONSE_SIZE))
    action = np.full((batch, 2), linear_policy.WHEEL_MID_RADPS)

    robot_pose = np.zeros((batch, 3))

    def policy(k, idx, h, robot, pose, r):
        hidden[idx], human[idx], response[idx], robot_pose[idx] = h, pose, r, robot
        # The HPPN's person stands in for the depth camera's: the simulator renders none.
        seen = relative_poses(robot_pose, human)[:, :2]
        wheels, stop, _ = guide.act(Observation(hidden, human, response, action.copy(),
                                                robot_pose.copy(), seen))
        action[:] = wheels
        return wheels[idx], linear_policy.should_stop(stop[idx])
    return policy


def run_generation(model: NumpyHppn, bank: StartBank, params, goals_local, start_index,
                   reward_name, steps=paper.EPISODE_CAP_STEPS, weight=None,
                   wheels=linear_policy.WHEEL_RANGE):
    """Fitness (P,) of P candidates, each on the same G (goal, start) pairs; and the scores.

    goals_local (G, N, 2), start_index (G,): the generation's goals and recorded starts;
    weight: the reward's comfort weight (None: its default); wheels: the wheel range.
    """
    params = np.atleast_2d(params)
    p, g = len(params), len(goals_local)
    goal_index = np.tile(np.arange(g), p)
    start = bank.starts(model, np.tile(start_index, p))
    # Every candidate runs the same G (goal, start) pairs: the goals are placed once.
    goals_world = goal_paths.place(goals_local, start.human_pose[:g])
    candidate = np.repeat(np.arange(p), g)
    run = rollout(model, start, steps,
                  policy=population_policy(params, goals_world, goal_index, candidate,
                                           wheels))
    scores = score(run, goals_local, goal_index, start.human_pose)
    fitness = scores.reward(reward_name, weight).reshape(p, g).mean(axis=1)
    return fitness, scores, run


def run_guide(model: NumpyHppn, bank: StartBank, guide, goals_local, start_index,
              steps=paper.EPISODE_CAP_STEPS):
    """Run one guide on G (goal, start) pairs; return the scores, the rollout and the goals."""
    start = bank.starts(model, start_index)
    goals_world = goal_paths.place(goals_local, start.human_pose)
    run = rollout(model, start, steps, policy=guide_policy(guide, goals_world, len(start)))
    return score(run, goals_local, np.arange(len(goals_local)), start.human_pose), run, \
        goals_world


SINGLE_THREAD_ENV = ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS')
"""Set to 1 in the workers: each is one core's share; nested BLAS threads would fight."""
_worker = None
"""In a Generations worker process: (simulator, start bank)."""


def _worker_init(hppn_ckpt, bank, kernel, wheels):
    global _worker
    import torch

    torch.set_num_threads(1)
    _worker = (NumpyHppn(hppn_ckpt, np.float32, kernel=kernel), bank, wheels)


def _worker_ready(_):
    return os.getpid()


def _worker_generation(args):
    params, goals_local, start_index, reward_name, steps, weight = args
    model, bank, wheels = _worker
    fitness, scores, _ = run_generation(model, bank, params, goals_local, start_index,
                                        reward_name, steps, weight, wheels)
    return fitness, scores


class Generations:
    """run_generation for a training run, its candidates shared out over `jobs` processes.

    A generation is the HPPN's LSTM cells and a few hundred small numpy operations a
    step, nearly all on one core; with jobs=2 each core runs half the candidates (on
    the same goals and starts). The simulator is float32 with the torch cell kernel.
    Other jobs give the same episodes up to float32 rounding (~1e-6 m in the Fréchet
    distance; a test checks it); the same jobs give the same run to the bit. jobs=1
    runs in this process. Use as a context manager (the workers end on exit).
    """

    def __init__(self, hppn_ckpt: dict, bank: StartBank, jobs: int = 1, kernel='torch',
                 wheels=linear_policy.WHEEL_RANGE):
        if jobs < 1:
            raise ValueError(f'jobs must be at least 1, not {jobs}')
        self.jobs, self.bank = jobs, bank
        self.wheels = linear_policy.wheel_range(*wheels)
        self.model, self.pool = None, None
        if jobs == 1:
            self.model = NumpyHppn(hppn_ckpt, np.float32, kernel=kernel)
        else:
            saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
            os.environ.update(dict.fromkeys(SINGLE_THREAD_ENV, '1'))
            try:  # spawned workers read the environment as they start, here
                self.pool = ProcessPoolExecutor(
                    jobs, mp_context=multiprocessing.get_context('spawn'),
                    initializer=_worker_init, initargs=(hppn_ckpt, bank, kernel,
                                                        self.wheels))
                # Start them all now (not lazily at the first generation), so they see it.
                list(self.pool.map(_worker_ready, range(jobs)))
            finally:
                for k, v in saved.items():
                    if v is None:
                        os.environ.pop(k, None)
                    else:
                        os.environ[k] = v

    def __call__(self, params, goals_local, start_index, reward_name,
                 steps=paper.EPISODE_CAP_STEPS, weight=None):
        """Fitness (P,) and Scores (P x G episodes, candidate-major), as run_generation."""
        params = np.atleast_2d(params)
        if self.pool is None:
            fitness, scores, _ = run_generation(self.model, self.bank, params, goals_local,
                                                start_index, reward_name, steps, weight,
                                                self.wheels)
            return fitness, scores
        shares = [part for part in np.array_split(params, self.jobs) if len(part)]
        # A worker that dies raises BrokenProcessPool here rather than hanging the run.
        out = list(self.pool.map(_worker_generation, [(part, goals_local, start_index,
                                                       reward_name, steps, weight)
                                                      for part in shares]))
        return np.concatenate([f for f, _ in out]), Scores.concat([sc for _, sc in out])

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
