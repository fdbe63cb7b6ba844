"""random_guidance: the paper's data-collection driver, live over DDS.

Publishes wheel_cmd (guide_msgs/WheelCommand) every 250 ms with the random
wheel-speed pairs of guide_collect.random_guidance, and episode
(guide_msgs/EpisodeEvent) START/STOP with participant and episode ids. Between
episodes it commands a stop for rest_s. Exits 0 after `episodes` episodes.

The first START waits until the session can record it: something subscribes
wheel_cmd (the driver) and episode, and a first message arrived here on every
sensor topic an episode's first step samples (SENSOR_TOPICS: the handle force,
the depth image, both motion-capture poses); then settle_s more. On a loaded
machine a node can take seconds to start or to discover the others, and a fixed
delay let the first episode start before the participant's mocap existed (the
reader then skips it: "/mocap/robot has no message before START").

During the session it keeps watching those streams and odom (the driver's): when
one is silent for sensor_timeout_s, or its own ticks came further apart than that
(the process was frozen, its commands stopped), it commands a stop and ends the
episode with ABORT and the cause (the reader skips it), says so on /diagnostics
at ERROR, and holds the next START until every stream comes again.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.task import Future

from guide_collect.random_guidance import (
    STOP_COMMAND,
    GuidanceConfig,
    SensorWatch,
    abort_ticks,
    participant_id,
    session_rng,
    session_ticks,
)
from guide_common import bag_layout, command, paper, params, ros_util
from guide_common.dataset import MAX_EPISODE_S as EPISODE_LIMIT_S
from guide_msgs.msg import EpisodeEvent, WheelCommand

SENSOR_TOPICS = tuple(t for t in bag_layout.REQUIRED if t != bag_layout.WHEEL_CMD)
"""The streams an episode's first step samples as their last message before START."""
WATCHED_TOPICS = SENSOR_TOPICS + (bag_layout.ODOM,)
"""The streams whose silence during an episode aborts it (odom: the driver is alive)."""


P = params.Param
PARAMETERS = (
    P('seed', 0, 'session seed (the offline collector draws the same)',
      params.Integer(0, 2 ** 63 - 1)),
    P('participant_index', 0, 'participant index, for ids and the seed',
      params.Integer(0, 10 ** 6)),
    P('participant_id', '', "participant id ('' : P<index>)", params.Text()),
    P('episodes', 10, 'episodes to run, then exit', params.Integer(1, 10 ** 6)),
    P('rest_s', 2.0, 'stopped time between episodes, s', params.Number(0.0, 600.0, unit='s')),
    P('wait_for_subscribers_s', 30.0, 'how long to wait for the subscribers and a first '
      'message on every sensor topic, s', params.positive(3600.0, 's')),
    P('settle_s', 2.0, 'wait after that, before the first episode, s',
      params.Number(0.0, 600.0, unit='s')),
    P('episode_subscribers', 1, 'subscribers of episode to wait for (the recorder and the '
      'participant: 2), so no START is lost', params.Integer(0, 100)),
    P('wheel_min_radps', paper.COLLECT_WHEEL_MIN_RADPS, 'slowest wheel speed drawn, rad/s',
      params.positive(command.MAX_WHEEL_RADPS, 'rad/s')),
    P('wheel_max_radps', paper.COLLECT_WHEEL_MAX_RADPS, 'fastest wheel speed drawn, rad/s (at '
      "most the command contract's limit: faster would be clamped)",
      params.positive(command.MAX_WHEEL_RADPS, 'rad/s')),
    P('hold_min_steps', paper.COLLECT_HOLD_MIN_STEPS, 'shortest hold of a speed pair, steps',
      params.Integer(1, 10 ** 4)),
    P('hold_max_steps', paper.COLLECT_HOLD_MAX_STEPS, 'longest hold of a speed pair, steps',
      params.Integer(1, 10 ** 4)),
    P('episode_min_s', paper.COLLECT_EPISODE_MIN_S, 'shortest episode, s',
      params.positive(EPISODE_LIMIT_S, 's')),
    P('episode_max_s', paper.COLLECT_EPISODE_MAX_S, 'longest episode, s (the dataset reader '
      'drops longer ones)', params.positive(EPISODE_LIMIT_S, 's')),
    P('step_s', paper.STEP_S, 'control period, s', params.positive(10.0, 's')),
    P('sensor_timeout_s', 1.5, 'silence of a watched stream (or between own ticks) that '
      'aborts the episode in progress, s', params.positive(60.0, 's')),
)
"""Every parameter with its default and the values allowed (guide_common.params)."""


def _ordered(p):
    """Refuse a range whose upper end is below its lower end."""
    return [f'{hi} ({p[hi]:g}) must not be below {lo} ({p[lo]:g})'
            for lo, hi in (('wheel_min_radps', 'wheel_max_radps'),
                           ('hold_min_steps', 'hold_max_steps'),
                           ('episode_min_s', 'episode_max_s')) if p[hi] < p[lo]]


CROSS_CHECKS = (_ordered,)


class RandomGuidanceNode(Node):
    def __init__(self):
        super().__init__('random_guidance')
        p = ros_util.declare_parameters(self, PARAMETERS, CROSS_CHECKS)
        seed, index = p.seed, p.participant_index
        self.participant_id = p.participant_id or participant_id(index)
        self.episodes, self.rest_s, self.wait_s = p.episodes, p.rest_s, p.wait_for_subscribers_s
        self.settle_s, self.episode_subscribers = p.settle_s, p.episode_subscribers
        self.config = GuidanceConfig(
            wheel_min_radps=p.wheel_min_radps, wheel_max_radps=p.wheel_max_radps,
            hold_min_steps=p.hold_min_steps, hold_max_steps=p.hold_max_steps,
            episode_min_s=p.episode_min_s, episode_max_s=p.episode_max_s, step_s=p.step_s)
        self._ticks = session_ticks(session_rng(seed, index), self.episodes, self.config,
                                    int(round(self.rest_s / self.config.step_s)))
        self.cmd_pub = self.create_publisher(WheelCommand, 'wheel_cmd', ros_util.COMMAND_QOS)
        self.event_pub = self.create_publisher(EpisodeEvent, 'episode', ros_util.COMMAND_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.done = Future()
        self._episode = -1
        self._active = False
        self._pending = None
        self._held = None
        self.aborted = 0
        self._status = (ros_util.OK, 'waiting for the session')
        self._started = time.monotonic()
        self._ready_at = None
        self._last_missing = None
        self.watch = SensorWatch(WATCHED_TOPICS, p.sensor_timeout_s)
        self.streams = {}
        for topic in WATCHED_TOPICS:
            # Raw: the bytes are never deserialised, only their arrival counts.
            qos = ros_util.SENSOR_QOS if topic == bag_layout.DEPTH else ros_util.COMMAND_QOS
            self.streams[topic] = self.create_subscription(
                ros_util.message_class(bag_layout.TOPICS[topic]), topic.lstrip('/'),
                lambda _data, topic=topic: self._on_stream(topic), qos, raw=True)
        self.create_timer(self.config.step_s, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)

    @property
    def _seen(self):
        """The streams heard from at least once (the watch keeps their last arrival)."""
        return set(self.watch.last_s)

    def _on_stream(self, topic):
        self.watch.seen(topic, time.monotonic())

    def _publish_diagnostics(self):
        level, message = self._status
        self.diag_pub.publish(ros_util.diagnostic(self, 'session', level, message, {
            'episode': self._episode, 'aborted': self.aborted,
            'sensor_timeout_s': self.watch.timeout_s}))

    def _say(self, level, message):
        """Set the session's status; a change is published at once."""
        changed = (level, message) != self._status
        self._status = (level, message)
        if changed:
            self._publish_diagnostics()

    def _missing(self):
        """Return what the first START still waits for, one phrase each."""
        out = []
        if self.cmd_pub.get_subscription_count() == 0:
            out.append('a subscriber of wheel_cmd')
        have = self.event_pub.get_subscription_count()
        if have < self.episode_subscribers:
            out.append(f'{self.episode_subscribers} subscribers of episode (have {have})')
        silent = [t for t in SENSOR_TOPICS if t not in self._seen]
        if silent:
            out.append(f'a first message on {", ".join(silent)}')
        return out

    def _ready(self):
        if self._ready_at is not None:
            return time.monotonic() - self._ready_at >= self.settle_s
        missing = self._missing()
        if not missing:
            self._ready_at = time.monotonic()
            self.get_logger().info(f'session ready after '
                                   f'{self._ready_at - self._started:.1f} s; starting in '
                                   f'{self.settle_s:.1f} s')
            return self.settle_s <= 0
        if missing != self._last_missing:
            self._last_missing = missing
            self.get_logger().info(f'waiting for {"; ".join(missing)}')
        if time.monotonic() - self._started > self.wait_s:
            self.get_logger().error(f'session not ready within {self.wait_s:.0f} s, still '
                                    f'waiting for {"; ".join(missing)}; giving up')
            self.done.set_result(1)
        return False

    def _command(self, left, right, stop_degree=0.0):
        msg = WheelCommand(left_wheel_radps=float(left), right_wheel_radps=float(right),
                           stop_degree=float(stop_degree))
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = 'base_link'
        self.cmd_pub.publish(msg)

    def _event(self, kind, reason=''):
        msg = EpisodeEvent(event=kind, episode_id=self._episode,
                           participant_id=self.participant_id, reason=reason)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.event_pub.publish(msg)

    def _abort(self, cause):
        """Stop, end the episode in progress with ABORT and its cause, and say so."""
        self._command(*STOP_COMMAND)
        abort_ticks(self._ticks, self._episode)
        self._event(EpisodeEvent.ABORT, cause)
        self._active = False
        self.aborted += 1
        self.get_logger().error(f'episode {self._episode} aborted: {cause}; stopped')
        self._say(ros_util.ERROR, f'episode {self._episode} aborted: {cause}')

    def _hold(self, tick, silent):
        """Keep the robot stopped before a START while a watched stream is silent."""
        self._pending = tick
        self._command(*STOP_COMMAND)
        cause = ', '.join(silent)
        if cause != self._held:
            self._held = cause
            self.get_logger().warning(f'episode {tick.episode} held: no {cause}')
            self._say(ros_util.WARN, f'episode {tick.episode} held: no {cause}')

    def _tick(self):
        if self.done.done():
            return
        now = time.monotonic()
        gap = self.watch.tick(now)
        if self._episode < 0 and not self._ready():
            return
        if self._active:
            cause = self.watch.fault(now, gap)
            if cause is not None:
                self._abort(cause)
                return
        tick, self._pending = self._pending or next(self._ticks), None
        if tick.event == 'start':
            silent = self.watch.silent(now)
            if silent:
                self._hold(tick, silent)
                return
            self._held = None
        if tick.done:
            self._command(*tick.command)
            self.get_logger().info(f'session done: {self.episodes} episodes')
            self.done.set_result(0)
            return
        self._episode = tick.episode
        if tick.event == 'start':
            self._event(EpisodeEvent.START)
            self._active = True
            self.get_logger().info(f'episode {self._episode} start: {tick.steps} steps')
            self._say(ros_util.OK, f'episode {self._episode}')
        self._command(*tick.command)
        if tick.event == 'stop':
            self._event(EpisodeEvent.STOP)
            self._active = False
            self.get_logger().info(f'episode {self._episode} stop')

    def shutdown(self):
        self._command(0.0, 0.0, 1.0)


def main(args=None):
    sys.exit(ros_util.spin_node(RandomGuidanceNode, args))
