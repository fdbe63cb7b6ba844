"""policy_controller: a trained guidance policy driving the robot, one command per HPPN step.

Loads a policy (linear G Only, linear G + H, the baseline or the classical guide) and the HPPN
checkpoint it was trained with (a policy trained on another HPPN is refused:
exit 1 with the reason). Subscribes hppn/state (guide_msgs/HppnState),
hppn/response (guide_msgs/HumanResponse, for the baseline) and goal_path
(nav_msgs/Path, frame `goal_start` or `hppn_episode`: guide_policy.controller
says how each is placed); publishes wheel_cmd (guide_msgs/WheelCommand,
stamped, base_link) once per HPPN state (4 Hz) and a stop once a step when
there is nothing to act on, episode (guide_msgs/EpisodeEvent START / STOP /
ABORT: hppn_node resets on START) and /diagnostics (every decision with its
level: at once when it changes, and once a second).

With the classical guide (guide_policy.classical), or with person_check for the
others, it also subscribes camera/depth/image_raw (sensor_msgs/Image 16UC1,
depth_height_px x depth_width_px), finding the person in each image itself
(guide_hppn.depth_person); the person check (guide_policy.person_trust) judges the
HPPN's person against it every step, says its verdict on /diagnostics (WARN while the
estimate is not trusted: slower, no early stop) and needs no camera to run (without
images it judges nothing). The classical guide also subscribes odom
(nav_msgs/Odometry, the driver's wheel odometry, which that guide pursues on); a
state is acted on with the newest detection and odometry no older than stale_steps
steps: an older detection is "not seen", no fresh odometry ABORTs the episode. A
refused image is a WARN line and counts as not seen.

A watchdog timer at check_rate_hz re-decides between states, so a state
older than stale_steps steps stops the robot within one check period of
turning stale. On shutdown the last command is a stop.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image

from guide_common import paper, params, ros_util
from guide_common.geometry import yaw_of_quaternion
from guide_hppn import checkpoint
from guide_hppn.depth_preprocess import downsample
from guide_hppn.live import BadInput, depth_image
from guide_msgs.msg import EpisodeEvent, HppnState, HumanResponse, WheelCommand
from guide_policy.controller import ABORT, EPISODE_FRAME, START, ControllerCore, State
from guide_policy.person_trust import TrustConfig, see_person
from guide_policy.policy import load_policy

LEVELS = {0: ros_util.OK, 1: ros_util.WARN, 2: ros_util.ERROR}
RESPONSE_WAIT_S = 0.05
"""How long a state waits for its hppn/response (same stamp) before it is acted on, s."""


def _stamp_s(stamp):
    return stamp.sec + 1e-9 * stamp.nanosec


def state_of(msg: HppnState, resp: HumanResponse | None, person_xy=None,
             odom_pose=None) -> State:
    """Return the core's State of an hppn/state and what is taken with it.

    resp: the hppn/response of the same stamp (or None); person_xy: the depth camera's
    person (or None: not seen); odom_pose: the driver's odometry (or None: none fresh).
    """
    response = None
    if resp is not None:
        response = np.concatenate([[resp.force_x_n, resp.force_y_n],
                                   np.asarray(resp.depth_latent, dtype=np.float64)])
    return State(_stamp_s(msg.header.stamp), int(msg.step),
                 np.asarray(msg.hidden, dtype=np.float64),
                 np.array([msg.human_x_m, msg.human_y_m, msg.human_theta_rad]),
                 np.array([msg.robot_x_m, msg.robot_y_m, msg.robot_theta_rad]),
                 bool(msg.depth_stale), bool(msg.force_stale), response, person_xy, odom_pose)


def odom_pose_of(msg: Odometry):
    """Return (x, y, yaw) of an odom message, or None when any of it is not finite."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    pose = np.array([p.x, p.y, yaw_of_quaternion(q)], dtype=np.float64)
    return pose if np.all(np.isfinite(pose)) else None


def goal_xy(msg: Path) -> np.ndarray:
    """Return the (N, 2) points of a goal_path, m (the core checks them)."""
    return np.array([[p.pose.position.x, p.pose.position.y] for p in msg.poses],
                    dtype=np.float64).reshape(-1, 2)


P = params.Param
PARAMETERS = (
    P('policy_checkpoint', 'runs/policy_g_only/policy.pt', 'policy checkpoint (train_policy '
      'or train_baseline)', params.ExistingFile()),
    P('hppn_checkpoint', 'runs/hppn.pt', 'the HPPN the policy was trained with (the one '
      'hppn_node runs)', params.ExistingFile()),
    P('step_s', paper.STEP_S, 'control step, s (the HPPN step)', params.positive(10.0, 's')),
    P('stale_steps', 2, 'a state older than this many steps stops', params.Integer(1, 1000)),
    P('max_steps', paper.EPISODE_CAP_STEPS, 'an episode stops after this many commands',
      params.Integer(1, 1_000_000)),
    P('start_timeout_s', 1.0, 'wait for hppn_node to reset after START before resending, s',
      params.positive(60.0, 's')),
    P('start_retries', 3, 'START resends before the episode aborts', params.Integer(0, 100)),
    P('stop_on_stale_input', True, 'abort the episode when the HPPN stepped on stale depth or '
      'force', params.Flag()),
    P('check_rate_hz', 20.0, 'watchdog re-decisions per second', params.positive(1000.0, 'Hz')),
    P('depth_height_px', paper.DEPTH_HEIGHT_PX, 'accepted depth image height, px (the '
      'classical guide only)', params.Integer(60, 4800)),
    P('depth_width_px', paper.DEPTH_WIDTH_PX, 'accepted depth image width, px (the '
      'classical guide only)', params.Integer(80, 6400)),
    P('person_check', True, "judge the HPPN's person against the depth camera's every step "
      '(guide_policy.person_trust; not for the classical guide)', params.Flag()),
    P('person_agree_m', TrustConfig.agree_m, 'camera and HPPN agree within this, m',
      params.positive(5.0, 'm')),
    P('person_slow_mean_radps', TrustConfig.slow_mean_radps, 'mean wheel speed at most this '
      'while a stop is refused or the estimate is not trusted, rad/s',
      params.positive(20.0, 'rad/s')),
    P('person_stop_left_m', TrustConfig.stop_left_m, 'a stop with more than this of the goal '
      'ahead by measurement is refused (not with the robot at the end), m',
      params.Number(0.0, 100.0, unit='m')),
    P('person_lead_m', TrustConfig.lead_m, 'how far the person walks behind the robot, m',
      params.Number(0.0, 5.0, unit='m')),
    P('participant_id', '', 'participant id put in episode events', params.Text()),
    P('goal_path_id', '', 'goal id put in episode events', params.Text()),
)
"""Every parameter with its default and the values allowed (guide_common.params)."""


def _watchdog(p):
    """Refuse a watchdog slower than a step: a stale state is seen within a step."""
    if 1.0 / p['check_rate_hz'] > p['step_s']:
        return [f'check_rate_hz ({p["check_rate_hz"]:g} Hz) must re-decide at least once a '
                f'step (>= {1.0 / p["step_s"]:g} Hz for step_s {p["step_s"]:g} s)']
    return []


CROSS_CHECKS = (_watchdog,)


class PolicyController(Node):
    def __init__(self):
        super().__init__('policy_controller')
        p = ros_util.declare_parameters(self, PARAMETERS, CROSS_CHECKS)
        policy_path, hppn_path, step_s, check_hz = (p.policy_checkpoint, p.hppn_checkpoint,
                                                    p.step_s, p.check_rate_hz)
        self.participant_id, self.goal_path_id = p.participant_id, p.goal_path_id
        hppn_ckpt = checkpoint.load_raw(hppn_path, 'hppn')
        guide = load_policy(policy_path, hppn_ckpt)
        trust = TrustConfig(p.person_agree_m, p.person_slow_mean_radps, p.person_stop_left_m,
                            p.person_lead_m)
        self.core = ControllerCore(guide, step_s, p.stale_steps, p.max_steps,
                                   p.start_timeout_s, p.start_retries, p.stop_on_stale_input,
                                   p.person_check, trust)
        self.pending = None
        self.pending_t = 0.0
        self.response = None
        self.last_diag = None
        self.last_message = None
        self.counts = {'commands': 0, 'episodes': 0, 'aborts': 0, 'goals_refused': 0}
        self.cmd_pub = self.create_publisher(WheelCommand, 'wheel_cmd', ros_util.COMMAND_QOS)
        self.event_pub = self.create_publisher(EpisodeEvent, 'episode', ros_util.COMMAND_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.goal_pub = self.create_publisher(Path, 'guidance/goal', ros_util.LATCHED_QOS)
        self.create_subscription(HppnState, 'hppn/state', self._on_state, ros_util.COMMAND_QOS)
        self.create_subscription(HumanResponse, 'hppn/response', self._on_response,
                                 ros_util.COMMAND_QOS)
        self.create_subscription(Path, 'goal_path', self._on_goal, ros_util.COMMAND_QOS)
        self.see = getattr(guide, 'see', None)
        if self.see is None and self.core.person_check:
            self.see = see_person
        self.person, self.person_t = None, -np.inf
        if self.see is not None:
            self.depth_shape = (p.depth_height_px, p.depth_width_px)
            self.counts['depth_refused'] = 0
            self.create_subscription(Image, 'camera/depth/image_raw', self._on_depth,
                                     ros_util.SENSOR_QOS)
        self.odom, self.odom_t = None, -np.inf
        if getattr(guide, 'drives_on_odometry', False):
            self.create_subscription(Odometry, 'odom', self._on_odom, ros_util.COMMAND_QOS)
        self.create_timer(1.0 / check_hz, self._tick)
        self.create_timer(1.0, self._publish_diagnostics)
        self.get_logger().info(f'policy {policy_path} ({guide.name}) with HPPN {hppn_path}; '
                               'waiting for a goal on goal_path')

    def _now(self):
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_goal(self, msg: Path):
        xy = goal_xy(msg)
        self.get_logger().info(f'goal of {len(xy)} points in frame {msg.header.frame_id!r}')
        decision = self.core.set_goal(xy, msg.header.frame_id, self._now())
        if decision.message.startswith('refused goal'):
            self.counts['goals_refused'] += 1
        self._apply(decision)

    def _on_response(self, msg: HumanResponse):
        self.response = msg
        if self.pending is not None and msg.header.stamp == self.pending.header.stamp:
            self._act_pending()

    def _on_state(self, msg: HppnState):
        self.pending, self.pending_t = msg, self._now()
        if self.response is not None and self.response.header.stamp == msg.header.stamp:
            self._act_pending()

    def _on_depth(self, msg: Image):
        try:
            image = depth_image(msg.height, msg.width, msg.encoding, msg.is_bigendian, msg.step,
                                msg.data, self.depth_shape)
        except BadInput as err:
            self.person = None
            self.counts['depth_refused'] += 1
            self.get_logger().warn(f'refused depth image #{self.counts["depth_refused"]}: '
                                   f'{err}; the person counts as not seen',
                                   throttle_duration_sec=1.0)
            return
        self.person, self.person_t = self.see(downsample(image)), self._now()

    def _on_odom(self, msg: Odometry):
        self.odom, self.odom_t = odom_pose_of(msg), self._now()

    def _odom_pose(self, now):
        """Return the newest odometry no older than stale_steps steps, else None."""
        if self.odom is None or not 0.0 <= now - self.odom_t <= self.core.stale_s:
            return None
        return self.odom

    def _person_xy(self, now):
        """Return the newest detection no older than stale_steps steps, else None (not seen)."""
        if self.person is None or not 0.0 <= now - self.person_t <= self.core.stale_s:
            return None
        return self.person

    def _act_pending(self):
        msg, self.pending = self.pending, None
        now = self._now()
        person = self._person_xy(now) if self.see is not None else None
        self._apply(self.core.on_state(state_of(msg, self.response, person,
                                                self._odom_pose(now)), now))

    def _tick(self):
        now = self._now()
        # A state waiting for its response is newer than the core's: act on it rather than
        # judge the older one stale (a response a little late is no reason to abort).
        if self.pending is not None and (now - self.pending_t >= RESPONSE_WAIT_S
                                         or not self.core.state_recent(now)):
            self._act_pending()
        else:
            self._apply(self.core.update(now))

    def _publish_goal(self, stamp):
        """Publish the goal as placed at START, in the HPPN's episode frame (for the viewers)."""
        path = Path()
        path.header.stamp, path.header.frame_id = stamp, EPISODE_FRAME
        for x, y in self.core.placed_goal:
            pose = PoseStamped(header=path.header)
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.w = 1.0
            path.poses.append(pose)
        self.goal_pub.publish(path)

    def _apply(self, decision):
        stamp = self.get_clock().now().to_msg()
        for event in decision.events:
            msg = EpisodeEvent(event=event.kind, episode_id=max(event.episode_id, 0),
                               participant_id=self.participant_id,
                               goal_path_id=self.goal_path_id, reason=event.reason)
            msg.header.stamp = stamp
            self.event_pub.publish(msg)
            name = {0: 'START', 1: 'STOP', 2: 'ABORT'}[event.kind]
            self.get_logger().info(f'episode {event.episode_id} {name}'
                                   + (f': {event.reason}' if event.reason else ''))
            if event.kind == ABORT:
                self.counts['aborts'] += 1
            elif event.kind == 0 and not event.reason:
                self.counts['episodes'] += 1
        if decision.command is not None:
            left, right, stop = decision.command
            cmd = WheelCommand(left_wheel_radps=left, right_wheel_radps=right,
                               stop_degree=stop)
            cmd.header.stamp = stamp
            cmd.header.frame_id = 'base_link'
            self.cmd_pub.publish(cmd)
            self.counts['commands'] += 1
        if any(e.kind == START and not e.reason for e in decision.events):
            self._publish_goal(stamp)  # after the command: drawing it must not delay the robot
        verdict = self.core.judgement.verdict if self.core.judgement else ''
        key = (decision.level, decision.message.split(' step ')[0], verdict)
        self.last_message = (decision.level, decision.message)
        if key != self.last_diag:
            self.last_diag = key
            self._publish_diagnostics(decision)

    def _publish_diagnostics(self, decision=None):
        level, message = (decision.level, decision.message) if decision else (
            self.last_message or (0, 'starting'))
        core = self.core
        values = {'phase': core.phase, 'episode': core.episode_id, 'step': core.steps,
                  'left_radps': core.last_command[0], 'right_radps': core.last_command[1],
                  'stop_degree': core.last_command[2], **self.counts}
        if self.see is not None:
            values['person_seen'] = self._person_xy(self._now()) is not None and \
                bool(np.all(np.isfinite(self.person)))
        if core.person_check:
            judged = core.judgement
            values.update(person_check=judged.verdict if judged else 'not judged yet',
                          person_gap_m=judged.gap_m if judged else float('nan'),
                          refused_stop_steps=core.refused_stop_steps)
        self.diag_pub.publish(ros_util.diagnostic(self, 'policy', LEVELS[level], message,
                                                  values))

    def shutdown(self):
        """Leave the robot stopped: end a running episode and send a last stop."""
        self._apply(self.core.abort('policy_controller shut down', self._now()))
        self.get_logger().info('shutdown: stop sent')


def main(args=None):
    sys.exit(ros_util.spin_node(PolicyController, args))
