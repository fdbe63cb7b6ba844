"""random_guidance: the paper's data-collection driver, live over DDS.

Publishes wheel_cmd (guide_msgs/WheelCommand) every 250 ms with the random
wheel-speed pairs of guide_sim.random_guidance, and episode
(guide_msgs/EpisodeEvent) START/STOP with participant and episode ids. Between
episodes it commands a stop for rest_s. Exits 0 after `episodes` episodes.
"""

import sys
import time

from rclpy.node import Node
from rclpy.task import Future

from guide_common import paper, ros_util
from guide_msgs.msg import EpisodeEvent, WheelCommand
from guide_sim.participant import participant_traits
from guide_sim.random_guidance import GuidanceConfig, episode_actions, session_rng


class RandomGuidanceNode(Node):
    def __init__(self):
        super().__init__('random_guidance')
        d = ros_util.declare
        seed = d(self, 'seed', 0, 'session seed (the offline collector draws the same)')
        index = d(self, 'participant_index', 0, 'participant index, for ids and the seed')
        self.participant_id = d(self, 'participant_id', '', "participant id ('' : P<index>)") \
            or participant_traits(seed, index).participant_id
        self.episodes = d(self, 'episodes', 10, 'episodes to run, then exit')
        self.rest_s = d(self, 'rest_s', 2.0, 'stopped time between episodes, s')
        self.wait_s = d(self, 'wait_for_subscribers_s', 30.0,
                        'how long to wait for the driver (and a recorder) to subscribe, s')
        self.settle_s = d(self, 'settle_s', 2.0, 'wait after they subscribed, so every sensor '
                          'is publishing before the first episode, s')
        self.config = GuidanceConfig(
            wheel_min_radps=d(self, 'wheel_min_radps', paper.COLLECT_WHEEL_MIN_RADPS,
                              'slowest wheel speed drawn, rad/s'),
            wheel_max_radps=d(self, 'wheel_max_radps', paper.COLLECT_WHEEL_MAX_RADPS,
                              'fastest wheel speed drawn, rad/s'),
            hold_min_steps=d(self, 'hold_min_steps', paper.COLLECT_HOLD_MIN_STEPS,
                             'shortest hold of a speed pair, steps'),
            hold_max_steps=d(self, 'hold_max_steps', paper.COLLECT_HOLD_MAX_STEPS,
                             'longest hold of a speed pair, steps'),
            episode_min_s=d(self, 'episode_min_s', paper.COLLECT_EPISODE_MIN_S,
                            'shortest episode, s'),
            episode_max_s=d(self, 'episode_max_s', paper.COLLECT_EPISODE_MAX_S,
                            'longest episode, s'),
            step_s=d(self, 'step_s', paper.STEP_S, 'control period, s'))
        self.rng = session_rng(seed, index)
        self.cmd_pub = self.create_publisher(WheelCommand, 'wheel_cmd', ros_util.COMMAND_QOS)
        self.event_pub = self.create_publisher(EpisodeEvent, 'episode', ros_util.COMMAND_QOS)
        self.done = Future()
        self._episode = -1
        self._actions = None
        self._k = 0
        self._rest_until = None
        self._started = time.monotonic()
        self._subscribed_at = None
        self.create_timer(self.config.step_s, self._tick)

    def _ready(self):
        subscribed = self.cmd_pub.get_subscription_count() > 0 and \
            self.event_pub.get_subscription_count() > 0
        if subscribed:
            if self._subscribed_at is None:
                self._subscribed_at = time.monotonic()
                self.get_logger().info(f'subscribers present; starting in {self.settle_s:.1f} s')
            return time.monotonic() - self._subscribed_at >= self.settle_s
        if time.monotonic() - self._started > self.wait_s:
            self.get_logger().error(f'nobody subscribed to wheel_cmd and episode within '
                                    f'{self.wait_s:.0f} s; giving up')
            self.done.set_result(1)
        return False

    def _command(self, left, right, stop_degree=0.0):
        msg = WheelCommand(left_wheel_radps=float(left), right_wheel_radps=float(right),
                           stop_degree=float(stop_degree))
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'base_link'
        self.cmd_pub.publish(msg)

    def _event(self, kind):
        msg = EpisodeEvent(event=kind, episode_id=self._episode,
                           participant_id=self.participant_id)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.event_pub.publish(msg)

    def _tick(self):
        if self.done.done():
            return
        if self._episode < 0 and not self._ready():
            return
        if self._actions is None:
            if self._rest_until is not None and time.monotonic() < self._rest_until:
                self._command(0.0, 0.0, 1.0)
                return
            if self._episode + 1 >= self.episodes:
                self._command(0.0, 0.0, 1.0)
                self.get_logger().info(f'session done: {self.episodes} episodes')
                self.done.set_result(0)
                return
            self._episode += 1
            self._actions = episode_actions(self.rng, self.config)
            self._k = 0
            self._event(EpisodeEvent.START)
            self.get_logger().info(f'episode {self._episode} start: {len(self._actions)} steps')
        if self._k < len(self._actions):
            self._command(*self._actions[self._k])
            self._k += 1
            return
        self._command(0.0, 0.0, 1.0)
        self._event(EpisodeEvent.STOP)
        self.get_logger().info(f'episode {self._episode} stop')
        self._actions = None
        self._rest_until = time.monotonic() + self.rest_s

    def shutdown(self):
        self._command(0.0, 0.0, 1.0)


def main(args=None):
    sys.exit(ros_util.spin_node(RandomGuidanceNode, args))
