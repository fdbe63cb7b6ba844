"""The live HPPN core, without ROS: one step per 250 ms from the newest inputs.

hppn_node wires it to topics; a benchmark, the policy controller's tests or the
virtual human can use it without importing a node. check_pair refuses an HPPN
and a VAE that were not trained together.
"""

import numpy as np
import torch

from guide_common.geometry import compose_poses
from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError, load_raw
from guide_hppn.depth_preprocess import downsample
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.rollout import Start, rollout
from guide_hppn.vae import VAE, VaeConfig


def check_pair(hppn_path, vae_path):
    """Load both checkpoints strictly; refuse a pair that was not trained together.

    The HPPN must record the SHA-256 of the VAE whose latents it was trained on
    (train_hppn stores it in data.vae_sha256), and that must be vae_path's: an
    HPPN that records none is refused too, since nothing then ties it to the VAE.
    """
    hppn_ckpt = load_raw(hppn_path, 'hppn')
    vae_ckpt = load_raw(vae_path, 'vae')
    expected = hppn_ckpt['data'].get('vae_sha256')
    if not isinstance(expected, str) or not expected:
        raise CheckpointError(f'{hppn_path}: records no VAE SHA-256 (data.vae_sha256), so '
                              f'nothing shows it was trained on the latents of {vae_path}; '
                              'retrain it with train_hppn')
    if expected != vae_ckpt['sha256']:
        raise CheckpointError(f'{hppn_path} was trained on the latents of another VAE '
                              f'(sha256 {expected[:12]}), not {vae_path} '
                              f'({vae_ckpt["sha256"][:12]})')
    model = NumpyHppn(hppn_ckpt, source=hppn_path)
    vae = checkpoint.build(vae_ckpt, 'vae', VAE, VaeConfig, vae_path)
    if vae.config.latent != model.config.latent:
        raise CheckpointError(f'latent sizes differ: VAE {vae.config.latent}, HPPN '
                              f'{model.config.latent}')
    return model, vae


class LiveHppn:
    """The node's core without ROS: inputs in, one HPPN step, state and rollout out."""

    def __init__(self, model: NumpyHppn, vae, stale_steps: int = 2, horizon_steps: int = 8):
        self.model = model
        self.vae = vae
        self.stale_steps = stale_steps
        self.horizon_steps = horizon_steps
        self.latent_size = model.config.latent
        self.reset()

    def reset(self):
        self.state = self.model.zero_state(1)
        self.step_index = 0
        self.robot = np.zeros(3)
        self.pose = np.zeros(3)
        self.latent = np.zeros(self.latent_size)
        self.force = np.zeros(2)
        self.response = np.zeros(2 + self.latent_size)

    @torch.no_grad()
    def encode(self, depth_mm: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(downsample(depth_mm))[None, None]
        return self.vae.encode(x)[0][0].numpy().astype(np.float64)

    def step(self, action, force, depth_mm, depth_age_steps, force_age_steps):
        """Advance one step; return (ok, depth_stale, force_stale)."""
        depth_stale = depth_mm is None or depth_age_steps > self.stale_steps
        force_stale = force is None or force_age_steps > self.stale_steps
        if depth_mm is not None and not depth_stale:
            self.latent = self.encode(depth_mm)
        if force is not None and not force_stale:
            self.force = np.asarray(force, dtype=np.float64)
        response = np.concatenate([self.force, self.latent])[None]
        motion, pose, _, state = self.model.step(np.asarray(action, dtype=np.float64)[None],
                                                 response, self.state)
        if not (np.all(np.isfinite(motion)) and np.all(np.isfinite(pose))
                and all(np.all(np.isfinite(a)) for part in state for a in part)):
            self.reset()
            return False, depth_stale, force_stale
        self.state = state
        self.robot = compose_poses(self.robot, motion[0])
        self.pose = pose[0]
        self.step_index += 1
        self.response = response[0]
        return True, depth_stale, force_stale

    def rollout(self, action):
        """Closed-loop prediction of the person's path (horizon, 3) in the episode frame."""
        start = Start(self.state, self.response[None], self.robot[None],
                      compose_poses(self.robot, self.pose)[None])
        actions = np.broadcast_to(np.asarray(action, dtype=np.float64),
                                  (1, self.horizon_steps, 2))
        return rollout(self.model, start, self.horizon_steps, actions=actions).human_pose[0, 1:]

    def hidden(self):
        return self.model.hidden_values(self.state)[0]
