"""hppn_node: the HPPN served live, one step every 250 ms.

Subscribes wheel_cmd (guide_msgs/WheelCommand), handle/force
(geometry_msgs/WrenchStamped) and camera/depth/image_raw (sensor_msgs/Image
16UC1, sensor QoS), and episode (guide_msgs/EpisodeEvent: START resets). Every
step it encodes the newest depth image with the VAE, steps the HPPN (numpy)
and publishes hppn/state (guide_msgs/HppnState: the 144 hidden values, the
predicted person pose in base_link, the dead-reckoned robot pose in the
episode frame), hppn/response (guide_msgs/HumanResponse: what it was fed) and
hppn/predicted_path (nav_msgs/Path: a closed-loop rollout of the next
horizon_s with the current action held, in frame `hppn_episode`). A depth
image or force older than stale_steps steps is held, flagged in the state and
reported in /diagnostics; nothing non-finite is ever published.
"""

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image
import torch

from guide_common import paper, ros_util
from guide_common.geometry import compose_poses
from guide_hppn.checkpoint import CheckpointError, load_raw
from guide_hppn.depth_preprocess import downsample
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.vae import load_vae
from guide_msgs.msg import EpisodeEvent, HppnState, HumanResponse, WheelCommand


def check_pair(hppn_path, vae_path):
    """Load both checkpoints; refuse a pair that was not trained together."""
    hppn_ckpt = load_raw(hppn_path, 'hppn')
    vae_ckpt = load_raw(vae_path, 'vae')
    expected = hppn_ckpt.get('data', {}).get('vae_sha256')
    if expected and expected != vae_ckpt['sha256']:
        raise CheckpointError(f'{hppn_path} was trained on the latents of another VAE '
                              f'(sha256 {expected[:12]}), not {vae_path} '
                              f'({vae_ckpt["sha256"][:12]})')
    model = NumpyHppn(hppn_ckpt)
    vae = load_vae(vae_path)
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
        state, robot = self.state, self.robot.copy()
        response = self.response[None]
        path = []
        for _ in range(self.horizon_steps):
            motion, pose, response, state = self.model.step(
                np.asarray(action, dtype=np.float64)[None], response, state)
            robot = compose_poses(robot, motion[0])
            path.append(compose_poses(robot, pose[0]))
        return np.array(path)

    def hidden(self):
        return self.model.hidden_values(self.state)[0]


class HppnNode(Node):
    def __init__(self):
        super().__init__('hppn_node')
        d = ros_util.declare
        hppn_path = d(self, 'hppn_checkpoint', 'runs/hppn.pt', 'HPPN checkpoint (train_hppn)')
        vae_path = d(self, 'vae_checkpoint', 'runs/vae.pt', 'VAE checkpoint (train_vae)')
        self.step_s = d(self, 'step_s', paper.STEP_S, 'HPPN step period, s')
        stale = d(self, 'stale_steps', 2, 'inputs older than this many steps are stale')
        horizon_s = d(self, 'horizon_s', 2.0, 'length of the predicted path, s')
        self.episode_frame = d(self, 'episode_frame', 'hppn_episode',
                               'frame of the dead-reckoned poses (robot at episode start)')
        model, vae = check_pair(hppn_path, vae_path)
        torch.set_num_threads(1)
        self.core = LiveHppn(model, vae, stale, int(round(horizon_s / self.step_s)))
        self.action = np.zeros(2)
        self.force = self.force_t = self.depth = self.depth_t = None
        self.last = {'ok': True, 'depth_stale': True, 'force_stale': True, 'step_ms': 0.0}
        self.state_pub = self.create_publisher(HppnState, 'hppn/state', ros_util.COMMAND_QOS)
        self.response_pub = self.create_publisher(HumanResponse, 'hppn/response',
                                                  ros_util.COMMAND_QOS)
        self.path_pub = self.create_publisher(Path, 'hppn/predicted_path', ros_util.COMMAND_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(WheelCommand, 'wheel_cmd', self._on_cmd, ros_util.COMMAND_QOS)
        self.create_subscription(WrenchStamped, 'handle/force', self._on_force,
                                 ros_util.COMMAND_QOS)
        self.create_subscription(Image, 'camera/depth/image_raw', self._on_depth,
                                 ros_util.SENSOR_QOS)
        self.create_subscription(EpisodeEvent, 'episode', self._on_episode, ros_util.COMMAND_QOS)
        self.create_timer(self.step_s, self._step)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'HPPN {hppn_path} with VAE {vae_path}; stepping every '
                               f'{self.step_s:.2f} s')

    def _on_cmd(self, msg: WheelCommand):
        values = (msg.left_wheel_radps, msg.right_wheel_radps)
        if all(math.isfinite(v) for v in values):
            self.action = np.zeros(2) if msg.stop_degree > paper.STOP_THRESHOLD else \
                np.array(values)

    def _on_force(self, msg: WrenchStamped):
        f = (msg.wrench.force.x, msg.wrench.force.y)
        if all(math.isfinite(v) for v in f):
            self.force, self.force_t = np.array(f), time.monotonic()

    def _on_depth(self, msg: Image):
        if msg.encoding != '16UC1':
            self.get_logger().error(f'depth encoding {msg.encoding!r} refused; expected 16UC1')
            return
        self.depth = np.frombuffer(bytes(msg.data), dtype=np.uint16).reshape(msg.height,
                                                                             msg.width)
        self.depth_t = time.monotonic()

    def _on_episode(self, msg: EpisodeEvent):
        if msg.event == EpisodeEvent.START:
            self.core.reset()
            self.get_logger().info(f'episode {msg.episode_id} start: HPPN state reset')

    def _age(self, t):
        return math.inf if t is None else (time.monotonic() - t) / self.step_s

    def _step(self):
        began = time.perf_counter()
        ok, depth_stale, force_stale = self.core.step(
            self.action, self.force, self.depth, self._age(self.depth_t), self._age(self.force_t))
        self.last = {'ok': ok, 'depth_stale': depth_stale, 'force_stale': force_stale,
                     'step_ms': 1e3 * (time.perf_counter() - began)}
        if not ok:
            self.get_logger().error('HPPN produced a non-finite value; state reset, nothing '
                                    'published this step')
            self._publish_diagnostics()
            return
        stamp = self.get_clock().now().to_msg()
        c = self.core
        msg = HppnState(step=c.step_index, hidden=c.hidden().astype(np.float32),
                        human_x_m=float(c.pose[0]), human_y_m=float(c.pose[1]),
                        human_theta_rad=float(c.pose[2]), robot_x_m=float(c.robot[0]),
                        robot_y_m=float(c.robot[1]), robot_theta_rad=float(c.robot[2]),
                        depth_stale=depth_stale, force_stale=force_stale)
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_link'
        self.state_pub.publish(msg)
        resp = HumanResponse(force_x_n=float(c.response[0]), force_y_n=float(c.response[1]),
                             depth_latent=c.response[2:].astype(np.float32),
                             depth_stale=depth_stale, force_stale=force_stale)
        resp.header = msg.header
        self.response_pub.publish(resp)
        rollout = c.rollout(self.action)
        if np.all(np.isfinite(rollout)):
            path = Path()
            path.header.stamp = stamp
            path.header.frame_id = self.episode_frame
            for x, y, theta in rollout:
                pose = PoseStamped()
                pose.header = path.header
                pose.pose.position.x, pose.pose.position.y = float(x), float(y)
                pose.pose.orientation.z = math.sin(theta / 2.0)
                pose.pose.orientation.w = math.cos(theta / 2.0)
                path.poses.append(pose)
            self.path_pub.publish(path)
        if depth_stale or force_stale:
            self._publish_diagnostics()

    def _publish_diagnostics(self):
        last = self.last
        stale = [name for name, flag in (('depth', last['depth_stale']),
                                         ('force', last['force_stale'])) if flag]
        if not last['ok']:
            level, message = ros_util.ERROR, 'non-finite HPPN output; state reset'
        elif stale:
            level, message = ros_util.WARN, f'stale input: {", ".join(stale)} (held)'
        else:
            level, message = ros_util.OK, 'stepping'
        self.diag_pub.publish(ros_util.diagnostic(self, 'hppn', level, message, {
            'step': self.core.step_index, 'step_ms': last['step_ms'],
            'depth_age_steps': self._age(self.depth_t),
            'force_age_steps': self._age(self.force_t)}))


def main(args=None):
    sys.exit(ros_util.spin_node(HppnNode, args))
