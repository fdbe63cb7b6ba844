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

Bad input never kills the node: a depth image that is not a 640 x 480
little-endian 16UC1 image with height x width x 2 bytes of data, or a wheel
command the driver would refuse, is refused (a WARN log line, at most one a
second per kind, with the count), counted in /diagnostics and never fresh: the
step after a refused image is flagged depth_stale. With no valid wheel command
for more than stale_steps steps the driver has stopped the base, so the HPPN
steps a zero action and flags action_stale instead of dead-reckoning motion.
An exception inside a step is an ERROR diagnostic and a state reset, not a
crash.

With depth_latent_topic set (the virtual human's sim/depth_latent), the depth
latent comes from that guide_msgs/HumanResponse topic instead of encoding
camera/depth/image_raw: the HPPN world's own predicted latent, with no decode
and encode round trip. Off ('') by default, and on the robot.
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

from guide_common import paper, params, ros_util
from guide_hppn.checks import check_pair
from guide_hppn.live import BadInput, LiveHppn, depth_image, depth_latent, hand_force, wheel_action
from guide_msgs.msg import EpisodeEvent, HppnState, HumanResponse, WheelCommand


class _LatentFed(LiveHppn):
    """LiveHppn fed the depth latent itself (depth_latent_topic) in place of a depth image."""

    def step(self, action, force, latent, latent_age_steps, force_age_steps,
             action_age_steps=0.0):
        ok = latent is not None and np.shape(latent) == (self.latent_size,) and bool(
            np.all(np.isfinite(latent)))
        self._given = np.asarray(latent, dtype=np.float64) if ok else None
        image = np.zeros(self.depth_shape, np.uint16) if ok else None
        return super().step(action, force, image, latent_age_steps, force_age_steps,
                            action_age_steps)

    def encode(self, depth_mm):
        return self._given


P = params.Param
PARAMETERS = (
    P('hppn_checkpoint', 'runs/hppn.pt', 'HPPN checkpoint (train_hppn)', params.ExistingFile()),
    P('vae_checkpoint', 'runs/vae.pt', 'VAE checkpoint (train_vae)', params.ExistingFile()),
    P('step_s', paper.STEP_S, 'HPPN step period, s', params.positive(10.0, 's')),
    P('stale_steps', 2, 'inputs older than this many steps are stale', params.Integer(1, 1000)),
    P('horizon_s', 2.0, 'length of the predicted path, s', params.positive(60.0, 's')),
    P('episode_frame', 'hppn_episode', 'frame of the dead-reckoned poses (robot at episode '
      'start)', params.FrameId()),
    P('depth_height_px', paper.DEPTH_HEIGHT_PX, "accepted depth image height, px (the "
      "Xtion's)", params.Integer(1, 4096, 'px')),
    P('depth_width_px', paper.DEPTH_WIDTH_PX, "accepted depth image width, px (the Xtion's)",
      params.Integer(1, 4096, 'px')),
    P('depth_latent_topic', '', "take the depth latent from this HumanResponse topic instead "
      "of encoding depth images ('': off; the virtual human's sim/depth_latent)",
      params.Topic(empty=True)),
)
"""Every parameter with its default and the values allowed (guide_common.params)."""


def _horizon(p):
    """Refuse a predicted path shorter than one step."""
    if p['horizon_s'] < p['step_s']:
        return [f'horizon_s ({p["horizon_s"]:g} s) must not be below step_s '
                f'({p["step_s"]:g} s)']
    return []


CROSS_CHECKS = (_horizon,)


class HppnNode(Node):
    def __init__(self):
        super().__init__('hppn_node')
        p = ros_util.declare_parameters(self, PARAMETERS, CROSS_CHECKS)
        hppn_path, vae_path, stale, horizon_s = (p.hppn_checkpoint, p.vae_checkpoint,
                                                 p.stale_steps, p.horizon_s)
        self.step_s, self.episode_frame = p.step_s, p.episode_frame
        self.depth_shape = (p.depth_height_px, p.depth_width_px)
        latent_topic = p.depth_latent_topic
        pair = check_pair(hppn_path, vae_path)
        model, vae = pair.hppn.model, pair.vae.model
        torch.set_num_threads(1)
        core = _LatentFed if latent_topic else LiveHppn
        self.core = core(model, vae, stale, int(round(horizon_s / self.step_s)),
                         self.depth_shape)
        self.action = self.action_t = None
        self.force = self.force_t = self.depth = self.depth_t = None
        self.depth_refused_t = None
        self.refused = {'depth': 0, 'command': 0, 'force': 0}
        self.refusal = {}
        self.step_errors = 0
        self.last = {'ok': True, 'depth_stale': True, 'force_stale': True, 'action_stale': True,
                     'step_ms': 0.0, 'error': ''}
        self.state_pub = self.create_publisher(HppnState, 'hppn/state', ros_util.COMMAND_QOS)
        self.response_pub = self.create_publisher(HumanResponse, 'hppn/response',
                                                  ros_util.COMMAND_QOS)
        self.path_pub = self.create_publisher(Path, 'hppn/predicted_path', ros_util.COMMAND_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(WheelCommand, 'wheel_cmd', self._on_cmd, ros_util.COMMAND_QOS)
        self.create_subscription(WrenchStamped, 'handle/force', self._on_force,
                                 ros_util.COMMAND_QOS)
        if not latent_topic:
            self.create_subscription(Image, 'camera/depth/image_raw', self._on_depth,
                                     ros_util.SENSOR_QOS)
        self.create_subscription(EpisodeEvent, 'episode', self._on_episode, ros_util.COMMAND_QOS)
        if latent_topic:
            self.create_subscription(HumanResponse, latent_topic, self._on_latent,
                                     ros_util.COMMAND_QOS)
        self.create_timer(self.step_s, self._step)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'HPPN {hppn_path} with VAE {vae_path}; stepping every '
                               f'{self.step_s:.2f} s')

    def _refuse(self, kind, reason):
        """Count and log a refused input (WARN, at most once a second per kind)."""
        self.refused[kind] += 1
        self.refusal[kind] = reason
        self.get_logger().warn(f'refused {kind} #{self.refused[kind]}: {reason}',
                               throttle_duration_sec=1.0)

    def _on_cmd(self, msg: WheelCommand):
        action, refusal = wheel_action(msg.left_wheel_radps, msg.right_wheel_radps,
                                       msg.stop_degree)
        if refusal:
            self._refuse('command', refusal)
        self.action, self.action_t = action, time.monotonic()

    def _on_force(self, msg: WrenchStamped):
        try:
            self.force = hand_force(msg.wrench.force.x, msg.wrench.force.y)
        except BadInput as err:
            self._refuse('force', str(err))
            return
        self.force_t = time.monotonic()

    def _on_depth(self, msg: Image):
        try:
            image = depth_image(msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step,
                                msg.data, self.depth_shape)
        except BadInput as err:
            self.depth_refused_t = time.monotonic()
            self._refuse('depth', f'depth image {err}')
            return
        self.depth, self.depth_t = image, time.monotonic()
        self.depth_refused_t = None

    def _on_latent(self, msg: HumanResponse):
        try:
            latent = depth_latent(msg.depth_latent, self.core.latent_size)
        except BadInput as err:
            self.depth_refused_t = time.monotonic()
            self._refuse('depth', str(err))
            return
        self.depth, self.depth_t = latent, time.monotonic()
        self.depth_refused_t = None

    def _on_episode(self, msg: EpisodeEvent):
        if msg.event == EpisodeEvent.START:
            self.core.reset()
            self.get_logger().info(f'episode {msg.episode_id} start: HPPN state reset')

    def _age(self, t):
        return math.inf if t is None else (time.monotonic() - t) / self.step_s

    def _depth_age(self):
        """Age of the newest depth image in steps; inf when the newest one was refused."""
        return math.inf if self.depth_refused_t is not None else self._age(self.depth_t)

    def _step(self):
        try:
            self._step_once()
        except Exception as err:  # a bug or an input no check foresaw must not kill the node
            self.step_errors += 1
            self.core.reset()
            self.last = dict(self.last, ok=False, error=f'{type(err).__name__}: {err}')
            self.get_logger().error(f'HPPN step failed ({type(err).__name__}: {err}); state '
                                    'reset, nothing published this step')
            self._publish_diagnostics()

    def _step_once(self):
        began = time.perf_counter()
        result = self.core.step(self.action, self.force, self.depth, self._depth_age(),
                                self._age(self.force_t), self._age(self.action_t))
        self.last = {'ok': result.ok, 'depth_stale': result.depth_stale,
                     'force_stale': result.force_stale, 'action_stale': result.action_stale,
                     'step_ms': 1e3 * (time.perf_counter() - began),
                     'error': '' if result.ok else 'non-finite HPPN output'}
        if not result.ok:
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
                        depth_stale=result.depth_stale, force_stale=result.force_stale,
                        action_stale=result.action_stale)
        msg.header.stamp = stamp
        msg.header.frame_id = 'base_link'
        self.state_pub.publish(msg)
        resp = HumanResponse(force_x_n=float(c.response[0]), force_y_n=float(c.response[1]),
                             depth_latent=c.response[2:].astype(np.float32),
                             depth_stale=result.depth_stale, force_stale=result.force_stale)
        resp.header = msg.header
        self.response_pub.publish(resp)
        rollout = c.rollout()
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
        if result.depth_stale or result.force_stale or result.action_stale:
            self._publish_diagnostics()

    def _publish_diagnostics(self):
        last = self.last
        stale = [name for name in ('depth', 'force', 'action') if last[f'{name}_stale']]
        if not last['ok']:
            level, message = ros_util.ERROR, f'{last["error"]}; state reset'
        elif stale:
            held = 'held' if stale != ['action'] else 'zero action'
            message = f'stale input: {", ".join(stale)} ({held})'
            if 'depth' in stale and self.depth_refused_t is not None:
                message += f'; refused {self.refusal["depth"]}'
            level = ros_util.WARN
        else:
            level, message = ros_util.OK, 'stepping'
        values = {'step': self.core.step_index, 'step_ms': last['step_ms'],
                  'depth_age_steps': self._depth_age(),
                  'force_age_steps': self._age(self.force_t),
                  'action_age_steps': self._age(self.action_t),
                  'step_errors': self.step_errors}
        for kind, count in self.refused.items():
            values[f'{kind}_refused'] = count
            values[f'last_{kind}_refusal'] = self.refusal.get(kind, '')
        self.diag_pub.publish(ros_util.diagnostic(self, 'hppn', level, message, values))


def main(args=None):
    sys.exit(ros_util.spin_node(HppnNode, args))
