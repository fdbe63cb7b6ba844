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
    # Time-major while running (each step writes one contiguous block), batch-major views
    # out: the arrays below are (T + 1, B, ...) and the Rollout's are their transposes.
    robot = np.empty((steps + 1, b, 3))
    human = np.empty((steps + 1, b, 3))
    response = np.empty((steps + 1, b, start.response.shape[1]))
    action_out = np.zeros((steps, b, 2))
    hidden = np.empty((steps + 1, b, 144), np.float32) if keep_hidden else None
    stopped = np.zeros(b, bool)
    length = lengths.copy()

    idx = np.arange(b)
    state = start.state
    r = np.asarray(start.response, dtype=np.float64)
    pose_r = np.asarray(start.robot_pose, dtype=np.float64)
    pose_h = np.asarray(start.human_pose, dtype=np.float64)
    robot[0], human[0], response[0] = pose_r, pose_h, r
    final_state = [np.empty_like(a) for part in state for a in part]

    def finish(rows, k):
        """Episodes at rows (positions in the compact batch) end at boundary k."""
        ids = idx[rows]
        robot[k:, ids] = pose_r[rows]
        human[k:, ids] = pose_h[rows]
        response[k:, ids] = r[rows]
        if hidden is not None:
            hidden[k + 1:, ids] = hidden[k, ids]
        for dst, src in zip(final_state, (a for part in state for a in part)):
            dst[:, ids] = src[:, rows]

    for k in range(steps + 1):
        if hidden is not None:
            hidden[k, idx] = model.hidden_values(state)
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
            finish(np.flatnonzero(ended), k)
            keep = np.flatnonzero(~ended)
            idx, r, pose_r, pose_h = idx[keep], r[keep], pose_r[keep], pose_h[keep]
            state = NumpyHppn.select(state, keep)
            if k < steps:
                a = a[keep]
        if k == steps or len(idx) == 0:
            break
        action_out[k, idx] = a
        motion, rel, nxt, state = model.step(a, r, state)
        pose_r = compose_poses(pose_r, motion.astype(np.float64))
        pose_h = compose_poses(pose_r, rel.astype(np.float64))
        if responses is not None and k + 1 < responses.shape[1]:
            r = np.asarray(responses[idx, k + 1], dtype=np.float64)
        else:
            r = nxt.astype(np.float64)
        robot[k + 1, idx], human[k + 1, idx], response[k + 1, idx] = pose_r, pose_h, r
    rows = np.arange(b)
    final = Start(((final_state[0], final_state[1]), (final_state[2], final_state[3])),
                  response[length, rows], robot[length, rows], human[length, rows])
    robot, human, response, action_out = (np.swapaxes(a, 0, 1) for a in
                                          (robot, human, response, action_out))
    if hidden is not None:
        hidden = np.swapaxes(hidden, 0, 1)
    return Rollout(robot, human, relative_poses(robot, human), response, action_out, hidden,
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
