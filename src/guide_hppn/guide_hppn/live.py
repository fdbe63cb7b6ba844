"""The live HPPN core, without ROS: one step per 250 ms from the newest inputs.

hppn_node wires it to topics; a benchmark, the policy controller's tests or the
virtual human can use it without importing a node (checks.check_pair gives it an
HPPN and the VAE it was trained with). depth_image is the node's depth check: a
malformed image is a BadInput with its reason, never an exception that kills the
node, and never fresh input (commands are judged by the contract,
guide_common.command).
"""

from dataclasses import dataclass

import numpy as np
import torch

from guide_common import paper
from guide_common.command import CommandRefused, judge_command
from guide_common.geometry import compose_poses
from guide_hppn.depth_preprocess import downsample
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.rollout import Start, rollout

DEPTH_ENCODING = '16UC1'
DEPTH_SHAPE = (paper.DEPTH_HEIGHT_PX, paper.DEPTH_WIDTH_PX)
"""(height, width) of the live depth image: the Xtion's 640 x 480."""


class BadInput(ValueError):
    """An input message refused; the message says why."""


def depth_image(height, width, encoding, is_bigendian, step, data,
                shape=DEPTH_SHAPE) -> np.ndarray:
    """Return the (height, width) uint16 mm array of a sensor_msgs/Image, or raise BadInput.

    Refused: an encoding other than 16UC1, big-endian data, a size other than
    shape, a row step other than width * 2, a data length other than
    height * step.
    """
    if encoding != DEPTH_ENCODING:
        raise BadInput(f'encoding {encoding!r}, expected {DEPTH_ENCODING!r}')
    if is_bigendian:
        raise BadInput('big-endian data, expected little-endian 16UC1')
    if (height, width) != tuple(shape):
        raise BadInput(f'size {width} x {height}, expected {shape[1]} x {shape[0]}')
    if step != 2 * width:
        raise BadInput(f'row step {step} bytes, expected {2 * width}')
    if len(data) != height * step:
        raise BadInput(f'{len(data)} data bytes, expected {height} x {step} = {height * step}')
    return np.frombuffer(bytes(data), dtype='<u2').reshape(height, width).copy()


def wheel_action(left_radps, right_radps, stop_degree):
    """Return (action (2,), refusal) of a wheel command: what the base executes, and why not.

    The driver stops the base on a command it refuses, so a refused one is a zero
    action with its reason; refusal is '' for an accepted command.
    """
    try:
        return judge_command(left_radps, right_radps, stop_degree).action, ''
    except CommandRefused as err:
        return np.zeros(2), f'{err}; taken as a stop'


MAX_HANDLE_FORCE_N = 1000.0
"""A handle force beyond this, N, is no reading of the device (its spring renders 12 N and
reads at most 40 N an axis at its workspace wall): refused, so the HPPN never overflows."""


def hand_force(x_n, y_n) -> np.ndarray:
    """Return the handle force (2,), N, of a WrenchStamped's x and y, or raise BadInput."""
    force = np.array([x_n, y_n], dtype=np.float64)
    if not np.all(np.isfinite(force)):
        raise BadInput(f'non-finite force ({x_n}, {y_n})')
    if np.abs(force).max() > MAX_HANDLE_FORCE_N:
        raise BadInput(f'force ({x_n:.3g}, {y_n:.3g}) N beyond {MAX_HANDLE_FORCE_N:g} N')
    return force


def depth_latent(values, size: int) -> np.ndarray:
    """Return a depth latent (size,) given in place of an image, or raise BadInput."""
    latent = np.asarray(values, dtype=np.float64).reshape(-1)
    if latent.shape != (size,) or not np.all(np.isfinite(latent)):
        raise BadInput(f'depth latent of {latent.size} values or non-finite')
    return latent


@dataclass(frozen=True)
class StepResult:
    """What one live step did; the flags say which inputs it could not use fresh."""

    ok: bool
    depth_stale: bool
    force_stale: bool
    action_stale: bool


class LiveHppn:
    """The node's core without ROS: inputs in, one HPPN step, state and rollout out."""

    def __init__(self, model: NumpyHppn, vae, stale_steps: int = 2, horizon_steps: int = 8,
                 depth_shape=DEPTH_SHAPE, depth_dtype=np.uint16):
        """Build the core; depth_shape and depth_dtype say what depth step() takes.

        The node's 640 x 480 uint16 mm by default; a simulation may give (60, 80) float32
        block means in mm (guide_sim.depth_blocks), which downsample passes through.
        """
        self.model = model
        self.depth_shape = tuple(depth_shape)
        self.depth_dtype = np.dtype(depth_dtype)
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
        self.action = np.zeros(2)
        self.response = np.zeros(2 + self.latent_size)

    @torch.no_grad()
    def encode(self, depth_mm: np.ndarray) -> np.ndarray:
        x = torch.as_tensor(downsample(depth_mm))[None, None]
        return self.vae.encode(x)[0][0].numpy().astype(np.float64)

    def step(self, action, force, depth_mm, depth_age_steps, force_age_steps,
             action_age_steps=0.0) -> StepResult:
        """Advance one step from the newest inputs and their ages (in steps).

        An input older than stale_steps (or None, or malformed) is stale: the
        depth latent and force are held, and a stale action is taken as zero,
        since the driver's watchdog has stopped the base by then. A non-finite
        output resets the state and returns ok False.
        """
        depth_ok = (isinstance(depth_mm, np.ndarray) and depth_mm.dtype == self.depth_dtype
                    and depth_mm.shape == self.depth_shape)
        depth_stale = not depth_ok or not depth_age_steps <= self.stale_steps
        force_ok = force is not None and np.shape(force) == (2,) and bool(
            np.all(np.isfinite(force)))
        force_stale = not force_ok or not force_age_steps <= self.stale_steps
        action_ok = action is not None and np.shape(action) == (2,) and bool(
            np.all(np.isfinite(action)))
        action_stale = not action_ok or not action_age_steps <= self.stale_steps
        if not depth_stale:
            self.latent = self.encode(depth_mm)
        if not force_stale:
            self.force = np.asarray(force, dtype=np.float64)
        self.action = np.zeros(2) if action_stale else np.asarray(action, dtype=np.float64)
        response = np.concatenate([self.force, self.latent])[None]
        motion, pose, _, state = self.model.step(self.action[None], response, self.state)
        if not (np.all(np.isfinite(motion)) and np.all(np.isfinite(pose))
                and all(np.all(np.isfinite(a)) for part in state for a in part)):
            self.reset()
            return StepResult(False, depth_stale, force_stale, action_stale)
        self.state = state
        self.robot = compose_poses(self.robot, motion[0])
        self.pose = pose[0]
        self.step_index += 1
        self.response = response[0]
        return StepResult(True, depth_stale, force_stale, action_stale)

    def rollout(self, action=None):
        """Closed-loop prediction of the person's path (horizon, 3) in the episode frame.

        action is held over the horizon; None holds the action the last step used.
        """
        action = self.action if action is None else action
        start = Start(self.state, self.response[None], self.robot[None],
                      compose_poses(self.robot, self.pose)[None])
        actions = np.broadcast_to(np.asarray(action, dtype=np.float64),
                                  (1, self.horizon_steps, 2))
        return rollout(self.model, start, self.horizon_steps, actions=actions).human_pose[0, 1:]

    def hidden(self):
        return self.model.hidden_values(self.state)[0]
