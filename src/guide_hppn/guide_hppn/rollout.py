"""The HPPN as a simulator: one batched closed-loop rollout that every caller uses.

CMA-ES (512 episodes a generation), the user test's sim-to-real comparison,
the evaluation, the live node's predicted path and the virtual human all step
the HPPN the same way: from a start (LSTM state, response, robot and person
poses), each 250 ms step takes the robot's action and the person's response,
moves the robot by the predicted motion and places the person at the
predicted relative pose. In closed loop the predicted response is fed back
(the paper's simulator mode); given recorded responses it runs open loop
(teacher-forced), which is also how a warm start is made from a recorded
episode.

Episodes end at their own length, or when a policy says stop; an ended
episode is dropped from the batch (the arrays are compacted), so it costs
nothing more. The outputs of an ended episode hold its last value.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from guide_common.geometry import compose_poses, relative_poses
from guide_hppn.hppn_numpy import NumpyHppn


@dataclass
class Start:
    """Where B episodes start.

    state: HPPN state (robot (h, c), human (h, c)), each (layers, B, hidden).
    response (B, 18): force (N) and depth latent at the start boundary.
    robot_pose, human_pose (B, 3): world poses (m, m, rad) at the start.
    """

    state: tuple
    response: np.ndarray
    robot_pose: np.ndarray
    human_pose: np.ndarray

    def __len__(self):
        return len(self.response)

    def select(self, index) -> 'Start':
        index = np.asarray(index)
        return Start(NumpyHppn.select(self.state, index), self.response[index],
                     self.robot_pose[index], self.human_pose[index])

    @staticmethod
    def concat(starts) -> 'Start':
        return Start(NumpyHppn.concat([s.state for s in starts]),
                     np.concatenate([s.response for s in starts]),
                     np.concatenate([s.robot_pose for s in starts]),
                     np.concatenate([s.human_pose for s in starts]))

    @staticmethod
    def fresh(model: NumpyHppn, response, robot_pose=None, human_pose=None) -> 'Start':
        """Zero LSTM state (a new episode) at the given response and poses (default origin)."""
        response = np.atleast_2d(np.asarray(response, dtype=np.float64))
        b = len(response)
        zeros = np.zeros((b, 3))
        return Start(model.zero_state(b), response,
                     zeros if robot_pose is None else np.atleast_2d(robot_pose),
                     zeros if human_pose is None else np.atleast_2d(human_pose))


@dataclass
class Rollout:
    """What B episodes of up to T steps did (boundaries 0..T; step k is between k and k + 1).

    robot_pose, human_pose (B, T + 1, 3): world poses; relative_pose (B, T + 1, 3): the
    person in the robot frame; response (B, T + 1, 18); action (B, T, 2) rad/s;
    hidden (B, T + 1, 144) when kept; length (B,): steps each episode ran; stopped (B,):
    it ended by the policy's stop (not its length or the cap); final: the Start at each
    episode's last boundary (state, response, poses), to continue from.
    """

    robot_pose: np.ndarray
    human_pose: np.ndarray
    relative_pose: np.ndarray
    response: np.ndarray
    action: np.ndarray
    hidden: np.ndarray | None
    length: np.ndarray
    stopped: np.ndarray
    final: Start

    def mask(self) -> np.ndarray:
        """(B, T + 1) True at the boundaries each episode reached."""
        t = np.arange(self.robot_pose.shape[1])
        return t[None, :] <= self.length[:, None]


Policy = Callable[[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray],
                  tuple[np.ndarray, np.ndarray]]
"""policy(step, index (b,), hidden (b, 144), robot_pose (b, 3), human_pose (b, 3),
response (b, 18)) -> (actions (b, 2) rad/s, stop (b,) bool): called before each step with
the active episodes only (index: their rows in the batch); a stopped episode ends before
that step."""


def rollout(model: NumpyHppn, start: Start, steps: int, actions=None, policy: Policy = None,
            responses=None, lengths=None, keep_hidden: bool = False) -> Rollout:
    """Run B episodes for up to `steps` steps at once.

    The action source is either `actions` (B, steps, 2), a fixed array, or `policy`.
    `responses` (B, T + 1, 18), when given, are the responses at the boundaries: after
    step k the next input is responses[:, k + 1] instead of the prediction (open loop /
    teacher forcing; past its end the prediction is fed back); None is closed loop.
    `lengths` (B,) ends each episode after its own number of steps (default: all run
    `steps`). The LSTM
    arithmetic is the model's dtype; poses are composed in float64.
    """
    if (actions is None) == (policy is None):
        raise ValueError('give exactly one action source: actions or policy')
    b = len(start)
    lengths = np.full(b, steps) if lengths is None else np.minimum(np.asarray(lengths), steps)
    out = _Record(steps, b, start.response.shape[1], keep_hidden)
    stopped = np.zeros(b, bool)
    length = lengths.copy()

    idx = np.arange(b)
    state = start.state
    r = np.asarray(start.response, dtype=np.float64)
    pose_r = np.asarray(start.robot_pose, dtype=np.float64)
    pose_h = np.asarray(start.human_pose, dtype=np.float64)
    out.robot[0], out.human[0], out.response[0] = pose_r, pose_h, r
    out.final_state = [np.empty_like(a) for part in state for a in part]

    for k in range(steps + 1):
        if out.hidden is not None:
            out.hidden[k, idx] = model.hidden_values(state)
        ended = length[idx] <= k
        if policy is not None and k < steps:
            a, stop = policy(k, idx, model.hidden_values(state), pose_r, pose_h, r)
            stop = np.asarray(stop, bool) & ~ended
            stopped[idx[stop]] = True
            length[idx[stop]] = k
            ended |= stop
        elif actions is not None and k < steps:
            a = actions[idx, k]
        if ended.any():
            rows = np.flatnonzero(ended)
            out.finish(idx[rows], k, pose_r[rows], pose_h[rows], r[rows],
                       [src[:, rows] for part in state for src in part])
            keep = np.flatnonzero(~ended)
            idx, r, pose_r, pose_h = idx[keep], r[keep], pose_r[keep], pose_h[keep]
            state = NumpyHppn.select(state, keep)
            if k < steps:
                a = a[keep]
        if k == steps or len(idx) == 0:
            break
        out.action[k, idx] = a
        motion, rel, nxt, state = model.step(a, r, state)
        pose_r = compose_poses(pose_r, motion.astype(np.float64))
        pose_h = compose_poses(pose_r, rel.astype(np.float64))
        if responses is not None and k + 1 < responses.shape[1]:
            r = np.asarray(responses[idx, k + 1], dtype=np.float64)
        else:
            r = nxt.astype(np.float64)
        out.robot[k + 1, idx], out.human[k + 1, idx], out.response[k + 1, idx] = pose_r, pose_h, r
    return out.rollout(length, stopped)


class _Record:
    """A rollout's outputs while it runs.

    Time-major (each step writes one contiguous block): the arrays are (T + 1, B, ...)
    and the Rollout's are their transposes.
    """

    def __init__(self, steps, b, response_size, keep_hidden):
        self.robot = np.empty((steps + 1, b, 3))
        self.human = np.empty((steps + 1, b, 3))
        self.response = np.empty((steps + 1, b, response_size))
        self.action = np.zeros((steps, b, 2))
        self.hidden = np.empty((steps + 1, b, 144), np.float32) if keep_hidden else None
        self.final_state = None

    def finish(self, ids, k, pose_r, pose_h, r, state_parts):
        """Episodes ids (rows of the batch) end at boundary k, in these poses and state."""
        self.robot[k:, ids] = pose_r
        self.human[k:, ids] = pose_h
        self.response[k:, ids] = r
        if self.hidden is not None:
            self.hidden[k + 1:, ids] = self.hidden[k, ids]
        for dst, src in zip(self.final_state, state_parts):
            dst[:, ids] = src

    def rollout(self, length, stopped) -> Rollout:
        rows = np.arange(len(length))
        fs = self.final_state
        final = Start(((fs[0], fs[1]), (fs[2], fs[3])), self.response[length, rows],
                      self.robot[length, rows], self.human[length, rows])
        robot, human, response, action = (np.swapaxes(a, 0, 1) for a in
                                          (self.robot, self.human, self.response, self.action))
        hidden = None if self.hidden is None else np.swapaxes(self.hidden, 0, 1)
        return Rollout(robot, human, relative_poses(robot, human), response, action, hidden,
                       length, stopped, final)


def warm_start(model: NumpyHppn, action, response, robot_pose, human_pose, lengths) -> Start:
    """Start states after feeding recorded steps [0, length) of B episodes (teacher-forced).

    action (B, T, 2), response (B, T + 1, 18), robot_pose/human_pose (B, T + 1, 3) are the
    recorded episodes (padded to a common T); each episode's warm-up ends at its own length,
    and the start holds its recorded response and poses there.
    """
    lengths = np.asarray(lengths)
    b = len(lengths)
    steps = int(lengths.max())
    start = Start.fresh(model, response[:, 0], robot_pose[:, 0], human_pose[:, 0])
    run = rollout(model, start, steps, actions=action[:, :steps], responses=response,
                  lengths=lengths)
    rows = np.arange(b)
    return Start(run.final.state, np.asarray(response[rows, lengths], dtype=np.float64),
                 robot_pose[rows, lengths].astype(np.float64),
                 human_pose[rows, lengths].astype(np.float64))
