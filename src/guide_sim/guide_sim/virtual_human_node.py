"""virtual_human: a trained HPPN replayed as the person and the robot, on the drivers' topics.

Subscribes wheel_cmd (guide_msgs/WheelCommand, judged as stella_b2_driver
judged by the command contract as stella_b2_driver judges it: refused or stop
-> zero, clamped to its max_wheel_radps; none for command_timeout_s -> zero,
the driver's watchdog) and episode
(guide_msgs/EpisodeEvent: START resets the HPPN and puts the person behind
the robot at start_relative_pose with start_response). One 250 ms step per
control step (guide_sim.virtual_human says why a step is taken when the next
command arrives; with no command for 1.5 steps the timer takes it). Each step
publishes what the robot's drivers and sensors would:

- handle/force (geometry_msgs/WrenchStamped, frame handle): the predicted force;
- odom (nav_msgs/Odometry, odom -> base_link) and robot_motion
  (guide_msgs/RobotMotion): the robot part's predicted motion;
- mocap/robot, mocap/human (geometry_msgs/PoseStamped, frame mocap): the
  world poses (the mocap frame is the odom frame here);
- depth, by depth_output: `image`: camera/depth/image_raw (sensor_msgs/Image
  16UC1, 640 x 480, sensor QoS) decoded from the predicted latent by the VAE;
  `latent`: the response itself (guide_msgs/HumanResponse) on latent_topic,
  which hppn_node reads instead of depth when its depth_latent_topic is set
  (exact: no decode / encode round trip); `both`.
"""

import math
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image
import torch

from guide_common import bag_layout, paper, params, ros_util
from guide_common.command import COMMAND_TIMEOUT_S, executed_action
from guide_common.geometry import quaternion_of_yaw
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.vae import load_vae
from guide_msgs.msg import EpisodeEvent, HumanResponse, RobotMotion, WheelCommand
from guide_sim.virtual_human import VirtualHuman, decode_depth

DEPTH_OUTPUTS = ('image', 'latent', 'both')


def _stamp_s(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def _pose(msg, pose):
    msg.position.x, msg.position.y = float(pose[0]), float(pose[1])
    _, _, msg.orientation.z, msg.orientation.w = quaternion_of_yaw(float(pose[2]))


P = params.Param
PARAMETERS = (
    P('hppn_checkpoint', 'runs/hppn.pt', 'HPPN checkpoint (the world)', params.ExistingFile()),
    P('vae_checkpoint', 'runs/vae.pt', "the HPPN's VAE (decodes depth)", params.ExistingFile(),
      when=('depth_output', ('image', 'both'))),
    P('step_s', paper.STEP_S, 'HPPN step period, s', params.positive(10.0, 's')),
    P('depth_output', 'image', "'image' (decoded depth), 'latent' (HumanResponse on "
      "latent_topic) or 'both'", params.OneOf(*DEPTH_OUTPUTS)),
    P('latent_topic', 'sim/depth_latent', 'HumanResponse topic of the latent output',
      params.Topic()),
    P('start_response', [0.0] * paper.RESPONSE_SIZE, 'force (2, N) and depth latent (16) at '
      'each episode start', params.Vector(paper.RESPONSE_SIZE)),
    P('start_relative_pose', [-0.7, 0.0, 0.0], 'person pose at each episode start in the '
      'robot frame (x, y m, rad)', params.Vector(3)),
    P('command_timeout_s', COMMAND_TIMEOUT_S, "no wheel command for this long is a stop (the "
      "driver's watchdog)", params.positive(2.0, 's')),
)
"""Every parameter with its default and the values allowed (guide_common.params)."""


class VirtualHumanNode(Node):
    def __init__(self):
        super().__init__('virtual_human')
        p = ros_util.declare_parameters(self, PARAMETERS)
        hppn_path, vae_path, latent_topic = p.hppn_checkpoint, p.vae_checkpoint, p.latent_topic
        response, relative = p.start_response, p.start_relative_pose
        self.step_s, self.depth_output, self.timeout_s = (p.step_s, p.depth_output,
                                                          p.command_timeout_s)
        torch.set_num_threads(1)
        self.world = VirtualHuman(NumpyHppn.load(hppn_path), list(response), list(relative))
        self.vae = None
        if self.depth_output != 'latent':
            self.vae = load_vae(vae_path)  # checked, in eval mode
        self.pending = None  # (action (2,), receipt time, stamp s): what the next step applies
        self.first = False
        self.last_step_t = -math.inf
        self.episode_start_s = -math.inf
        self.steps = 0
        q = ros_util.COMMAND_QOS
        self.force_pub = self.create_publisher(WrenchStamped, 'handle/force', q)
        self.odom_pub = self.create_publisher(Odometry, 'odom', q)
        self.motion_pub = self.create_publisher(RobotMotion, 'robot_motion', q)
        self.mocap_robot = self.create_publisher(PoseStamped, 'mocap/robot', q)
        self.mocap_human = self.create_publisher(PoseStamped, 'mocap/human', q)
        self.depth_pub = self.latent_pub = None
        if self.depth_output != 'latent':
            self.depth_pub = self.create_publisher(Image, 'camera/depth/image_raw',
                                                   ros_util.SENSOR_QOS)
        if self.depth_output != 'image':
            self.latent_pub = self.create_publisher(HumanResponse, latent_topic, q)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(WheelCommand, 'wheel_cmd', self._on_cmd, q)
        self.create_subscription(EpisodeEvent, 'episode', self._on_episode, q)
        self.create_timer(self.step_s / 5.0, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'virtual human: HPPN {hppn_path}, depth output '
                               f'{self.depth_output}; stepping every {self.step_s:.2f} s')
        self._publish()

    def _on_cmd(self, msg: WheelCommand):
        now = time.monotonic()
        stamp_s = _stamp_s(msg.header.stamp)
        if stamp_s < self.episode_start_s:
            return  # decided before this episode started
        action = executed_action(msg.left_wheel_radps, msg.right_wheel_radps, msg.stop_degree)
        # The command before this one moves the world; commands faster than a step only
        # replace it (the newest wins), except the first after START, which never waits.
        if self.pending is not None and (self.first or
                                         now - self.last_step_t >= 0.8 * self.step_s):
            fresh = now - self.pending[1] <= self.timeout_s
            self._step(self.pending[0] if fresh else np.zeros(2))
        self.pending = (action, now, stamp_s)

    def _on_episode(self, msg: EpisodeEvent):
        if msg.event != EpisodeEvent.START:
            return
        self.world.reset()
        self.episode_start_s = _stamp_s(msg.header.stamp)
        # A command of this episode may have overtaken its START: keep it.
        if self.pending is not None and self.pending[2] < self.episode_start_s:
            self.pending = None
        self.first = True
        self.last_step_t = time.monotonic()
        self.get_logger().info(f'episode {msg.episode_id} start: person placed, HPPN reset')
        self._publish()

    def _tick(self):
        now = time.monotonic()
        if now - self.last_step_t < 1.5 * self.step_s:
            return
        action = np.zeros(2)
        if self.pending is not None and now - self.pending[1] <= self.timeout_s:
            action = self.pending[0]
        self.pending = None
        self._step(action)

    def _step(self, action):
        self.first = False
        self.world.advance(action)
        self.last_step_t = time.monotonic()
        self.steps += 1
        self._publish()

    def _publish(self):
        w = self.world
        stamp = self.get_clock().now().to_msg()
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, 'handle'
        wrench.wrench.force.x, wrench.wrench.force.y = (float(v) for v in w.force())
        self.force_pub.publish(wrench)
        odom = Odometry()
        odom.header.stamp, odom.header.frame_id = stamp, 'odom'
        odom.child_frame_id = 'base_link'
        _pose(odom.pose.pose, w.robot)
        odom.twist.twist.linear.x = float(w.motion[0] / self.step_s)
        odom.twist.twist.linear.y = float(w.motion[1] / self.step_s)
        odom.twist.twist.angular.z = float(w.motion[2] / self.step_s)
        self.odom_pub.publish(odom)
        motion = RobotMotion(dx_m=float(w.motion[0]), dy_m=float(w.motion[1]),
                             dtheta_rad=float(w.motion[2]), dt_s=float(self.step_s))
        motion.header.stamp, motion.header.frame_id = stamp, 'base_link'
        self.motion_pub.publish(motion)
        for pub, pose in ((self.mocap_robot, w.robot), (self.mocap_human, w.human)):
            msg = PoseStamped()
            msg.header.stamp, msg.header.frame_id = stamp, bag_layout.MOCAP_FRAME
            _pose(msg.pose, pose)
            pub.publish(msg)
        if self.latent_pub is not None:
            resp = HumanResponse(force_x_n=float(w.force()[0]), force_y_n=float(w.force()[1]),
                                 depth_latent=w.latent().astype(np.float32))
            resp.header.stamp, resp.header.frame_id = stamp, 'handle'
            self.latent_pub.publish(resp)
        if self.depth_pub is not None:
            image = decode_depth(self.vae, w.latent())
            msg = Image(height=image.shape[0], width=image.shape[1], encoding='16UC1',
                        is_bigendian=0, step=2 * image.shape[1], data=image.tobytes())
            msg.header.stamp, msg.header.frame_id = stamp, 'camera_depth_optical_frame'
            self.depth_pub.publish(msg)

    def _publish_diagnostics(self):
        w = self.world
        values = {'steps': self.steps, 'episode_step': w.step_index,
                  'robot_x_m': float(w.robot[0]), 'robot_y_m': float(w.robot[1]),
                  'human_x_m': float(w.human[0]), 'human_y_m': float(w.human[1])}
        self.diag_pub.publish(ros_util.diagnostic(self, 'world', ros_util.OK, 'stepping',
                                                  values))


def main(args=None):
    sys.exit(ros_util.spin_node(VirtualHumanNode, args))
