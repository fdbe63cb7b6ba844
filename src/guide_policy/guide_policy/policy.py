"""The guidance policies behind one interface, and their checkpoints.

A policy acts once per 250 ms step on what the robot knows: the HPPN's state
(its 144 hidden values and the predicted person pose), the response it was fed
(force and depth latent), the action it sent last, and the goal path. The
linear policies (G Only, G + H) read the hidden values and the immediate goal
path; the supervised baseline reads the action, the response and the goal as
target human movements at 0.36 m/s. All of them go through the one action
mapping (linear_policy.map_action), so nothing they say leaves the wheel range
the HPPN was trained on. The classical guide (guide_policy.classical) learns nothing:
it pursues the goal on the robot's odometry and the depth camera's person, and fits its
wheels into the same range itself.

Policies are saved like the HPPN (guide_hppn.checkpoint: weights_only, a
SHA-256 of the tensors, config and provenance) and carry the SHA-256 of the HPPN
they were trained with; loading one with another HPPN is refused.
"""

from dataclasses import dataclass

import numpy as np
import torch

from guide_common import paper
from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError
from guide_policy import goal_paths, linear_policy

KIND = 'policy'
TYPES = ('linear', 'baseline', 'classical')


@dataclass
class Observation:
    """What a policy sees of B episodes at one step.

    hidden (B, 144): HPPN hidden values; human_pose (B, 3): the predicted person pose
    (m, m, rad) in the goal's frame; response (B, 18): force (N) and latent; action (B, 2):
    the wheel speeds (rad/s) sent last; robot_pose (B, 3): the robot's odometry in the
    goal's frame; person_xy (B, 2): the person as the depth camera sees them
    (guide_hppn.depth_person), m, base_link, NaN where not seen. The last two only the
    classical guide reads; None where a caller has no such measurement.
    """

    hidden: np.ndarray
    human_pose: np.ndarray
    response: np.ndarray
    action: np.ndarray
    robot_pose: np.ndarray | None = None
    person_xy: np.ndarray | None = None


class LinearGuide:
    """G Only, G + H or G + F: the paper's linear policy on hidden values + immediate goal path.

    wheels: the (lo, hi) wheel range, rad/s, its commands map into: the range of the data its
    HPPN was trained on (the paper's unless trained otherwise).
    """

    def __init__(self, params, name='linear', wheels=linear_policy.WHEEL_RANGE):
        self.params = np.asarray(params, dtype=np.float64).reshape(paper.POLICY_PARAMS)
        self.w_t, self.b = linear_policy.stack(self.params[None], np.float64)
        self.name = name
        self.wheels = linear_policy.wheel_range(*wheels)
        self.goal = None

    def reset(self, goal_xy):
        """Start B episodes on goals (B, N, 2) placed in the HPPN frame, GOAL_SPACING_M apart."""
        self.goal = np.asarray(goal_xy, dtype=np.float64)
        self.track = goal_paths.GoalTrack(self.goal)
        self.length = self.track.length
        self.progress = np.zeros(len(self.goal))

    def act(self, obs: Observation):
        """Return wheel speeds (B, 2) rad/s, stop degree (B,), the immediate goal (B, 16, 2)."""
        points, self.progress = self.track.immediate(obs.human_pose, self.progress)
        feature = linear_policy.features(obs.hidden, points.astype(np.float64))
        raw = linear_policy.apply_stacked(self.w_t, self.b, feature[None])[0]
        wheels, stop = linear_policy.map_action(raw, self.wheels)
        return wheels, stop, points

    def reached_end(self):
        return goal_paths.reached_end(self.progress, self.length)


def save_linear(path, params, config: dict, metrics=None, data=None):
    """Save a linear policy (531 parameters) as a checked checkpoint."""
    w, b = linear_policy.unflatten(np.asarray(params, dtype=np.float32))
    layer = torch.nn.Linear(paper.FEATURE_SIZE, paper.POLICY_ACTION_SIZE)
    with torch.no_grad():
        layer.weight.copy_(torch.as_tensor(w))
        layer.bias.copy_(torch.as_tensor(b))
    checkpoint.save(path, KIND, layer, {'model': {'type': 'linear'}, **config}, metrics, data)


def load_policy(path, hppn_ckpt: dict = None):
    """Load any policy; refuse one trained (or tuned) on another HPPN than hppn_ckpt."""
    ckpt = checkpoint.load_raw(path, KIND)
    model = ckpt['config'].get('model', {})
    kind = model.get('type') if isinstance(model, dict) else None
    if kind not in TYPES:
        raise CheckpointError(f'{path}: policy type {kind!r}, expected one of {TYPES}')
    if hppn_ckpt is not None:
        trained_on = ckpt.get('data', {}).get('hppn_sha256')
        if trained_on != hppn_ckpt.get('sha256'):
            raise CheckpointError(f'{path} was trained with another HPPN (sha256 '
                                  f'{str(trained_on)[:12]}), not this one '
                                  f'({str(hppn_ckpt.get("sha256"))[:12]})')
    if kind == 'baseline':
        from guide_policy.baseline import BaselineGuide

        return BaselineGuide.from_checkpoint(ckpt, path)
    if kind == 'classical':
        from guide_policy import classical

        return classical.from_checkpoint(ckpt, path)
    sd = ckpt['state_dict']
    if set(sd) != {'weight', 'bias'} or tuple(sd['weight'].shape) != \
            (paper.POLICY_ACTION_SIZE, paper.FEATURE_SIZE) or \
            tuple(sd['bias'].shape) != (paper.POLICY_ACTION_SIZE,):
        raise CheckpointError(f'{path}: not a 3 x 176 linear policy')
    params = linear_policy.flatten(sd['weight'].numpy(), sd['bias'].numpy())
    if not np.all(np.isfinite(params)):
        raise CheckpointError(f'{path}: non-finite policy weights')
    train = ckpt['config'].get('train', {})
    try:
        wheels = linear_policy.wheel_range(train.get('wheel_min_radps'),
                                           train.get('wheel_max_radps'))
    except ValueError as err:
        raise CheckpointError(f'{path}: {err}') from None
    return LinearGuide(params, name=train.get('reward', 'linear'), wheels=wheels)
