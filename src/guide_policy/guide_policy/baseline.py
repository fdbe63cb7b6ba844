"""The paper's supervised baseline policy: four LSTMs x 8 hidden units, then a linear head.

Input per step (23): the current action (the left and right wheel speeds sent
last, rad/s), the human response (handle force, 2, N, and the 16-d depth
latent) and the goal as a target human movement (dx, dy m, dtheta rad: the
person's motion over one 250 ms step in the person's own frame at its start).
Output: the next action (left, right wheel speeds). Every input is normalised
with statistics stored beside the weights.

Alignment (what train_baseline pairs; see decision_windows()). At decision k
(step boundary k) the robot has just held action[k - 1], measures the
response at boundary k and chooses action[k], held over step k. The person
reacts late: on the simulated bags the person's forward speed follows the
commanded speed about 3 steps later (the reaction delay of 0.2-0.5 s, the
motor lag, the person's acceleration), and the person's heading follows the
robot's turn 9-10 steps later (the person walks where the robot was,
~0.74 m behind; cross-correlations on 12 x 6 simulated episodes). So an
action causes the movements several steps after it, not the one of its own
step. The target movement fed at decision k is the
person's movement over step k + lead_steps, with lead_steps the lag at which
the person's heading change best correlates with the commanded turn rate on
the training data (estimated per training run; override with --lead). The
model sees the turn the person should make in time to make the robot turn
for it; the speed, which responds sooner, it sees in the LSTM's memory of
the targets of the last steps. The first decision of an episode has no
action before it, so windows start at k = 1.

At test time the goal path becomes target movements at
paper.BASELINE_TARGET_SPEED_MPS (target_movements()): a fixed-length
sequence for a path length, one per step, fed in order from the first
decision on (target j at decision j, whatever the lead: the lead only says
how far ahead of the person's motion the model was taught to read a target),
then zero movements.

The stop is the model's own output, as the paper's network outputs the next
action and the robot policies' action holds a stop degree: a third head
output, a stop logit, trained on where the recorded episodes end (train_baseline:
the decision after an episode's last action, whose target movements, lead_steps
of them, run past the recording and are fed as zero). The robot stops when its
sigmoid is over paper.STOP_THRESHOLD, as every policy does, so the model was taught
to stop about lead_steps after the target sequence is used up, where the person's
movement it asked for ends. Should it not, reached_end() stops the episode
STOP_GRACE_STEPS later still, which the controller and the user test record as
the goal's end, not as the policy's stop: how often that happens is measured, not
hidden.

At run time (BaselineGuide) the trained weights are stepped in numpy
(NumpyBaseline), batched over B episodes: ~0.2 ms an act at batch 8, and no
torch thread pool to wait on (on two busy shared cores it cost ~100 ms a step).

Wheel range: the head predicts raw tanh-space values; a wheel speed is
linear_policy.map_action's WHEEL_MID_RADPS + WHEEL_HALF_RADPS x tanh(raw), and
the training loss is taken on that mapped value, so the baseline's wheels are
always inside the collection range (2.5-5 rad/s), in training and on the
robot, by the same one mapping the linear policies use.
"""

from dataclasses import asdict, dataclass
import math

import numpy as np
import torch
from torch import nn

from guide_common import paper
from guide_common.geometry import relative_poses
from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError
from guide_hppn.hppn import Normaliser
from guide_policy import linear_policy

ACTION = paper.ACTION_SIZE
MOVEMENT = 3
KIND = 'policy'
TYPE = 'baseline'
OUTPUT = ACTION + 1
"""Head outputs: the raw wheel speeds (tanh space) and the stop logit."""
LATENT_COLUMNS = slice(ACTION + paper.FORCE_SIZE, ACTION + paper.FORCE_SIZE + paper.VAE_LATENT)
"""Where the depth latent lies among the 23 inputs (action, force, latent, movement)."""
STOP_GRACE_STEPS = 8
"""Steps (2 s) past the lead after the target sequence at which reached_end() ends an
episode whose model has not stopped itself."""


@dataclass(frozen=True)
class BaselineConfig:
    hidden: int = paper.BASELINE_LSTM_HIDDEN
    """Hidden units of each LSTM layer."""
    layers: int = paper.BASELINE_LSTMS
    """Stacked LSTM layers (the paper's four LSTMs)."""
    latent: int = paper.VAE_LATENT
    """Size of the depth latent in the response."""
    lead_steps: int = 1
    """The target fed at decision k is the person's movement over step k + lead_steps."""
    target_speed_mps: float = paper.BASELINE_TARGET_SPEED_MPS
    """Speed of the target movements made of a goal path at test time, m/s."""

    def __post_init__(self):
        if not (math.isfinite(self.target_speed_mps) and self.target_speed_mps > 0):
            raise ValueError(f'target_speed_mps must be > 0, not {self.target_speed_mps}')

    @property
    def response(self) -> int:
        return paper.FORCE_SIZE + self.latent

    @property
    def inputs(self) -> int:
        return ACTION + self.response + MOVEMENT

    def as_dict(self):
        return asdict(self)


def wheels_of_raw(raw):
    """Return wheel speeds, rad/s, of raw tanh-space outputs (tensor or array, ..., 2)."""
    tanh = torch.tanh if isinstance(raw, torch.Tensor) else np.tanh
    return linear_policy.WHEEL_MID_RADPS + linear_policy.WHEEL_HALF_RADPS * tanh(raw)


class Baseline(nn.Module):
    """Action, response, target movement -> 4 LSTM layers x 8 -> raw next action and stop logit."""

    def __init__(self, config: BaselineConfig = BaselineConfig()):
        super().__init__()
        self.config = config
        self.lstm = nn.LSTM(config.inputs, config.hidden, config.layers, batch_first=True)
        self.head = nn.Linear(config.hidden, OUTPUT)
        self.norm_input = Normaliser(config.inputs)

    def inputs(self, action, response, movement):
        """Return the normalised inputs (..., 23) of action (..., 2), response, movement."""
        return self.norm_input(torch.cat([action, response, movement], dim=-1))

    def forward(self, action, response, movement, state=None, latent_keep=None):
        """Run sequences (B, T, 2), (B, T, 18), (B, T, 3); return raw (B, T, 3) and (h, c).

        raw[..., :2] are the wheels in tanh space (wheels_of_raw), raw[..., 2] the stop
        logit. latent_keep (B, T, 1), in training only: multiplies the normalised depth
        latent (train_baseline's latent dropout).
        """
        x = self.inputs(action, response, movement)
        if latent_keep is not None:
            x = torch.cat([x[..., :LATENT_COLUMNS.start],
                           x[..., LATENT_COLUMNS] * latent_keep,
                           x[..., LATENT_COLUMNS.stop:]], dim=-1)
        out, state = self.lstm(x, state)
        return self.head(out), state

    def step(self, action, response, movement, state=None):
        """One step at batch B: (B, 2), (B, 18), (B, 3) -> raw (B, 3), (h, c).

        state is the (h, c) this returned last, or None for fresh episodes.
        """
        raw, state = self(action[:, None], response[:, None], movement[:, None], state)
        return raw[:, 0], state


def target_movements(goal_xy_local, speed_mps=paper.BASELINE_TARGET_SPEED_MPS,
                     step_s=paper.STEP_S):
    """Return the target human movements (K, 3) along a goal path (N, 2), m.

    The person walks the path at speed_mps: one movement per step of step_s,
    speed_mps x step_s along the path (0.09 m at 0.36 m/s and 250 ms), from the
    pose at arc length s_j = j d to the one at s_(j+1), as (dx, dy, dtheta) in
    the frame of the pose at s_j, whose heading is the path's tangent there
    (interpolated between segment midpoints, so the heading change per step is
    the path's own). K = ceil(length / d): every movement is a full d long,
    the last one reaching past the end along the end's heading by less than d,
    so the sequence is the same length, and the baseline takes the same time,
    for every path of a length. The movements are relative, so the frame of
    the path does not matter; repeated points (a padded goal) are skipped.
    """
    goal = np.asarray(goal_xy_local, dtype=np.float64)
    if goal.ndim != 2 or goal.shape[1] != 2:
        raise ValueError(f'a goal path is (N, 2), not {goal.shape}')
    if not (speed_mps > 0 and step_s > 0):
        raise ValueError(f'speed ({speed_mps}) and step ({step_s}) must be > 0')
    seg = np.diff(goal, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    keep = seg_len > 1e-9
    seg, seg_len = seg[keep], seg_len[keep]
    if not len(seg):
        return np.zeros((0, MOVEMENT))
    points = np.concatenate([goal[:1], goal[1:][keep]])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    length = cum[-1]
    d = speed_mps * step_s
    k = int(math.ceil(length / d - 1e-9))
    s = d * np.arange(k + 1)
    heading = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    theta = np.interp(s, cum[:-1] + 0.5 * seg_len, heading)
    beyond = np.maximum(s - length, 0.0)
    x = np.interp(s, cum, points[:, 0]) + beyond * math.cos(heading[-1])
    y = np.interp(s, cum, points[:, 1]) + beyond * math.sin(heading[-1])
    poses = np.stack([x, y, theta], axis=-1)
    return relative_poses(poses[:-1], poses[1:])


class NumpyBaseline:
    """The same model stepped in float64 numpy, for the run time at batch <= 8.

    An 8-unit LSTM step is a few tiny matmuls: numpy does it in tens of
    microseconds on one thread, where torch's thread pool on two busy shared
    cores took ~100 ms a step. Same gate order as torch (i, f, g, o).
    """

    def __init__(self, model: Baseline):
        sd = {k: v.detach().cpu().double().numpy() for k, v in model.state_dict().items()}
        self.config = model.config
        self.layers = [(np.ascontiguousarray(sd[f'lstm.weight_ih_l{n}'].T),
                        np.ascontiguousarray(sd[f'lstm.weight_hh_l{n}'].T),
                        sd[f'lstm.bias_ih_l{n}'] + sd[f'lstm.bias_hh_l{n}'])
                       for n in range(model.config.layers)]
        self.head_w = np.ascontiguousarray(sd['head.weight'].T)
        self.head_b = sd['head.bias']
        self.mean, self.std = sd['norm_input.mean'], sd['norm_input.std']

    def initial_state(self, batch):
        """Return zero (h, c), each (layers, B, hidden)."""
        shape = (self.config.layers, batch, self.config.hidden)
        return np.zeros(shape), np.zeros(shape)

    def step(self, action, response, movement, state):
        """One step at batch B: (B, 2), (B, 18), (B, 3), (h, c) -> raw (B, 3), new (h, c)."""
        x = (np.concatenate([action, response, movement], axis=-1) - self.mean) / self.std
        h, c = state
        h, c = h.copy(), c.copy()
        n = self.config.hidden
        for k, (w_ih, w_hh, b) in enumerate(self.layers):
            gates = x @ w_ih + h[k] @ w_hh + b
            i, f = _sigmoid(gates[:, :n]), _sigmoid(gates[:, n:2 * n])
            g, o = np.tanh(gates[:, 2 * n:3 * n]), _sigmoid(gates[:, 3 * n:])
            c[k] = f * c[k] + i * g
            h[k] = o * np.tanh(c[k])
            x = h[k]
        return x @ self.head_w + self.head_b, (h, c)


def _sigmoid(x):
    with np.errstate(over='ignore'):
        return 1.0 / (1.0 + np.exp(-x))


class BaselineGuide:
    """The baseline at run time: target movements of B goals, then zeros, stepped at batch B."""

    name = 'baseline'

    def __init__(self, model: Baseline, step_s=paper.STEP_S):
        self.model = model.eval()
        self.net = NumpyBaseline(self.model)
        self.step_s = step_s
        self.targets = np.zeros((0, 0, MOVEMENT))
        self.steps = np.zeros(0, np.int64)
        self.k = np.zeros(0, np.int64)
        self.state = None

    @classmethod
    def from_checkpoint(cls, ckpt: dict, path='checkpoint') -> 'BaselineGuide':
        """Build from a checkpoint dict (checkpoint.load_raw(path, 'policy')), strictly.

        Kind 'policy', config['model']['type'] == 'baseline', a config of exactly
        BaselineConfig's fields, weights of exactly the model it builds (names,
        shapes, dtypes, finite, SHA-256); anything else is a CheckpointError.
        """
        checkpoint.verify(ckpt, KIND, path)
        model_cfg = ckpt['config'].get('model')
        kind = model_cfg.get('type') if isinstance(model_cfg, dict) else None
        if kind != TYPE:
            raise CheckpointError(f'{path}: policy type {kind!r}, expected {TYPE!r}')
        stripped = dict(ckpt)
        stripped['config'] = {**ckpt['config'],
                              'model': {k: v for k, v in model_cfg.items() if k != 'type'}}
        model = checkpoint.build(stripped, KIND, Baseline, BaselineConfig, path)
        return cls(model)

    @property
    def speed_mps(self) -> float:
        return self.model.config.target_speed_mps

    def reset(self, goal_xy):
        """Start B episodes on goals (B, N, 2), m (any frame: the movements are relative)."""
        goal_xy = np.asarray(goal_xy, dtype=np.float64)
        if goal_xy.ndim != 3 or goal_xy.shape[-1] != 2:
            raise ValueError(f'goals are (B, N, 2), not {goal_xy.shape}')
        moves = [target_movements(g, self.speed_mps, self.step_s) for g in goal_xy]
        self.steps = np.array([len(m) for m in moves], dtype=np.int64)
        self.targets = np.zeros((len(moves), max(1, self.steps.max(initial=0)), MOVEMENT))
        for b, m in enumerate(moves):
            self.targets[b, :len(m)] = m
        self.k = np.zeros(len(moves), np.int64)
        self.state = None

    def act(self, obs):
        """Return wheel speeds (B, 2) rad/s, stop degree (B,) (0 or 1) and None.

        obs: policy.Observation (the action sent last, the response fed). The
        episode's next target movement goes in, zero once its sequence is used up;
        the stop degree is 1 where the model's stop output is over the threshold
        (and the wheels then the slowest of the range). A non-finite output maps to a
        stop, as map_action does for every policy.
        """
        batch = len(self.k)
        done = self.k >= self.steps
        move = self.targets[np.arange(batch), np.minimum(self.k, self.targets.shape[1] - 1)]
        move = np.where(done[:, None], 0.0, move)
        action = np.asarray(obs.action, dtype=np.float64).reshape(batch, ACTION)
        response = np.asarray(obs.response, dtype=np.float64).reshape(batch,
                                                                      self.net.config.response)
        if self.state is None:
            self.state = self.net.initial_state(batch)
        raw, self.state = self.net.step(action, response, move, self.state)
        wheels, degree = linear_policy.map_action(raw)
        stop = linear_policy.should_stop(degree)
        wheels = np.where(stop[:, None], wheels.dtype.type(paper.COLLECT_WHEEL_MIN_RADPS), wheels)
        self.k = self.k + 1
        return wheels, stop.astype(wheels.dtype), None

    @property
    def max_steps(self):
        """(B,) acts after which reached_end() holds: the sequence, the lead and the grace."""
        return self.steps + self.model.config.lead_steps + STOP_GRACE_STEPS

    def reached_end(self):
        """Return (B,) whether each episode is past the model's last chance to stop itself.

        True once an episode has had max_steps acts without the model stopping it: the
        caller (the controller, StopAtEnd) then stops it as the goal's end.
        """
        return self.k >= self.max_steps
