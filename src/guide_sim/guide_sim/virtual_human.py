"""The virtual human's core, without ROS: a trained HPPN playing the person and the robot.

The HPPN in simulator mode (closed loop, its own predicted response fed back:
guide_hppn.rollout, one step at a time) is the world: the robot moves by the
robot part's predicted motion, the person stands at the human part's predicted
pose, and the predicted response (handle force and depth latent) is what the
sensors measure. virtual_human_node publishes it on the drivers' topics.

Step order, so that hppn_node (running the same HPPN on these outputs) steps
exactly as this world does: the values at boundary k (poses, response) are
published, then the step's action moves the world to boundary k + 1. The node
takes a step when the next wheel command arrives (the controller sends one
right after each hppn/state), applying the command before it: hppn_node then
reads boundary k's response before its own step k, with the same action.
"""

import numpy as np
import torch

from guide_common import paper
from guide_common.geometry import compose_poses, relative_poses
from guide_hppn.depth_preprocess import FACTOR, MAX_RANGE_MM
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.rollout import Start, rollout


class VirtualHuman:
    """The HPPN world of one robot and one person.

    start_response (18,): force (N) and depth latent at each episode's start;
    start_relative_pose (3,): where the person stands in the robot frame then.
    The robot keeps its world pose across episodes (like odometry); the person
    is placed behind it and the HPPN state zeroed at each reset(). A zero
    action (a stop) leaves the robot where it is.
    """

    def __init__(self, model: NumpyHppn, start_response, start_relative_pose):
        self.model = model
        self.start_response = np.asarray(start_response, dtype=np.float64).reshape(-1)
        self.start_relative = np.asarray(start_relative_pose, dtype=np.float64).reshape(3)
        size = paper.FORCE_SIZE + model.config.latent
        if self.start_response.shape != (size,):
            raise ValueError(f'start_response needs {size} values, got '
                             f'{self.start_response.size}')
        self.robot = np.zeros(3)
        self.motion = np.zeros(3)
        self.step_index = 0
        self.reset()

    def reset(self):
        """Start an episode where the robot stands: zero HPPN state, the start response."""
        self.state = self.model.zero_state(1)
        self.response = self.start_response.copy()
        self.human = compose_poses(self.robot, self.start_relative)
        self.motion = np.zeros(3)
        self.step_index = 0

    def advance(self, action):
        """Move the world one step under the wheel speeds (2,), rad/s; return the motion."""
        start = Start(self.state, self.response[None], self.robot[None], self.human[None])
        actions = np.asarray(action, dtype=np.float64).reshape(1, 1, 2)
        run = rollout(self.model, start, 1, actions=actions)
        final = run.final
        if not (np.all(np.isfinite(final.robot_pose)) and np.all(np.isfinite(final.response))
                and np.all(np.isfinite(final.human_pose))):
            raise FloatingPointError('the HPPN world produced a non-finite value')
        self.state = final.state
        if np.any(actions != 0.0):
            self.motion = relative_poses(self.robot[None], final.robot_pose)[0]
            self.robot = final.robot_pose[0]
            self.human = final.human_pose[0]
        else:
            # Stopped wheels do not move the base, whatever the robot part predicts for an
            # action outside its trained 2.5-5 rad/s; the person moves relative to it.
            rel = relative_poses(final.robot_pose, final.human_pose)[0]
            self.motion = np.zeros(3)
            self.human = compose_poses(self.robot, rel)
        self.response = final.response[0]
        self.step_index += 1
        return self.motion

    def force(self):
        return self.response[:paper.FORCE_SIZE]

    def latent(self):
        return self.response[paper.FORCE_SIZE:]


@torch.no_grad()
def decode_depth(vae, latent, shape=(paper.DEPTH_HEIGHT_PX, paper.DEPTH_WIDTH_PX)):
    """Return the uint16 mm depth image (H, W) the VAE's decoder makes of a latent (16,).

    The decoder's 60 x 80 image (in units of MAX_RANGE_MM) is repeated over each
    8 x 8 block, so the node's 8x block mean (depth_preprocess.downsample) gives
    it back to within 1 mm; values under 1 mm are no depth (0).
    """
    z = torch.as_tensor(np.asarray(latent, dtype=np.float32)).reshape(1, -1)
    small = vae.decode(z)[0, 0].clamp(0.0, 1.0).numpy() * MAX_RANGE_MM
    image = np.repeat(np.repeat(small, FACTOR, axis=0), FACTOR, axis=1)
    out = np.zeros(shape, np.uint16)
    h, w = min(shape[0], image.shape[0]), min(shape[1], image.shape[1])
    out[:h, :w] = np.rint(image[:h, :w]).astype(np.uint16)
    return out
