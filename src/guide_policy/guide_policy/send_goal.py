"""send_goal: send one goal path to policy_controller, wait for the episode, print its metrics.

`ros2 run guide_policy send_goal straight` (or --csv path.csv) publishes the
goal on goal_path (nav_msgs/Path) in frame `goal_start`: in its own frame,
starting at (0, 0) heading +x, placed by the controller at the person's
predicted pose (--frame hppn_episode sends a CSV path as is). It waits for
the controller's START and STOP (or ABORT) on episode and measures, from
mocap/human (geometry_msgs/PoseStamped) between them:

- completion time: STOP stamp - START stamp, s;
- Fréchet distance of the person's path, in the frame of their pose at START,
  to the goal (guide_policy.metrics.frechet_distance), m;
- SPARC of the person's speed resampled at the 4 Hz step
  (guide_policy.metrics.spectral_arc_length).

Prints them, then one JSON line with the same figures (an episode that ended
before two mocap/human poses came gets the line too, its figures null and an
`error`). Exit 0 on STOP, 1 on ABORT, an unmeasured episode or a timeout, 2 on
bad arguments (checked before any ROS work).
"""

import argparse
import json
import math
import pathlib
import sys
import time

import numpy as np

from guide_common import paper
from guide_common.geometry import relative_poses, yaw_of_quaternion
from guide_policy import goal_paths, metrics

FRAMES = ('goal_start', 'hppn_episode')


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        print(f'send_goal: error: {message}', file=sys.stderr)
        sys.exit(2)


def _positive(text):
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f'must be a finite number > 0, not {text}')
    return value


def read_csv(path):
    """Return the (N, 2) points, m, of a CSV file of x,y rows (a header line is skipped)."""
    rows = []
    for number, line in enumerate(pathlib.Path(path).read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith('#'):
            continue
        cells = [c.strip() for c in line.split(',')]
        try:
            x, y = float(cells[0]), float(cells[1])
        except (ValueError, IndexError):
            if not rows and number == 1:
                continue  # a header
            raise ValueError(f'{path}:{number}: expected x,y in metres, got {line!r}') from None
        rows.append((x, y))
    xy = np.array(rows, dtype=np.float64).reshape(-1, 2)
    if len(xy) < 2:
        raise ValueError(f'{path}: a goal needs at least 2 points, got {len(xy)}')
    if not np.all(np.isfinite(xy)):
        raise ValueError(f'{path}: non-finite point')
    return xy


def parse_args(argv):
    paths = sorted(goal_paths.user_test_paths())
    parser = _Parser(prog='send_goal', description='Send a goal path to policy_controller, '
                     'wait for the episode to end and print its completion time, Fréchet '
                     'distance and SPARC measured from mocap/human.',
                     epilog='example: send_goal curve2 --timeout-s 60')
    parser.add_argument('goal', nargs='?', choices=paths, metavar='GOAL',
                        help=f'one of the seven user-test paths: {", ".join(paths)}')
    parser.add_argument('--csv', metavar='FILE',
                        help='a goal path from a CSV file of x,y rows in metres instead '
                        '(default: none, give GOAL)')
    parser.add_argument('--frame', choices=FRAMES, default='goal_start',
                        help="frame of the path: 'goal_start' (its own frame, placed at the "
                        "person's predicted pose; the seven paths) or 'hppn_episode' (as "
                        'is, the robot at START the origin; CSV only) (default: goal_start)')
    parser.add_argument('--timeout-s', type=_positive, default=60.0,
                        help='longest wait for the episode to end, s (default 60)')
    parser.add_argument('--wait-s', type=_positive, default=30.0,
                        help='longest wait for policy_controller to subscribe and start, s '
                        '(default 30)')
    args = parser.parse_args(argv)
    if (args.goal is None) == (args.csv is None):
        parser.error('give exactly one of GOAL or --csv FILE')
    if args.goal is not None and args.frame != 'goal_start':
        parser.error('the seven paths are in frame goal_start')
    if args.csv is not None:
        try:
            args.xy = read_csv(args.csv)
        except (OSError, ValueError) as err:
            parser.error(str(err))
        args.name = pathlib.Path(args.csv).stem
    else:
        args.xy = goal_paths.user_test_paths()[args.goal]
        args.name = args.goal
    return args


MAX_MOCAP_M = 1e4
"""A motion-capture coordinate beyond this is no pose of a lab, m."""


def usable_poses(rows):
    """Return the (stamp s, x, y, theta) rows worth measuring, in stamp order, one per stamp.

    A motion-capture bridge reports a lost marker as NaN, DDS may deliver out of order and a
    bridge may repeat a sample: non-finite rows and those beyond MAX_MOCAP_M are dropped,
    the rest sorted by stamp with the first of each stamp kept.
    """
    a = np.asarray(rows, dtype=np.float64).reshape(-1, 4)
    a = a[np.isfinite(a).all(axis=1) & (np.abs(a[:, 1:3]) <= MAX_MOCAP_M).all(axis=1)]
    a = a[np.argsort(a[:, 0], kind='stable')]
    return a[np.concatenate([[True], np.diff(a[:, 0]) > 0])] if len(a) else a


def measure(goal_xy, frame, start_s, stop_s, human, robot):
    """Return (completion time s, Fréchet m, SPARC) of an episode from mocap samples.

    human, robot: lists of (stamp s, x, y, theta) in the mocap frame. A goal in
    goal_start is compared in the frame of the person's first pose after START;
    one in hppn_episode is put at the robot's first pose after START.
    """
    h = usable_poses(human)
    h = h[(start_s <= h[:, 0]) & (h[:, 0] <= stop_s)]
    if len(h) < 2:
        raise ValueError('fewer than 2 usable mocap/human poses during the episode')
    if frame == 'hppn_episode':
        r = [p for p in usable_poses(robot) if p[0] >= start_s]
        if not r:
            raise ValueError('no mocap/robot pose during the episode')
        goal_world = goal_paths.place(goal_xy, np.asarray(r[0][1:]))
        origin = h[0, 1:]
        goal_local = relative_poses(origin[None], np.concatenate(
            [goal_world, np.zeros((len(goal_world), 1))], axis=1))[..., :2]
    else:
        goal_local = goal_xy
    path = relative_poses(h[0, 1:][None], h[:, 1:])[..., :2]
    frechet = float(metrics.frechet_distance(goal_local, path))
    t = np.arange(h[0, 0], h[-1, 0] + 1e-9, paper.STEP_S)
    xy = np.stack([np.interp(t, h[:, 0], path[:, 0]), np.interp(t, h[:, 0], path[:, 1])], -1)
    sparc = float(metrics.spectral_arc_length(metrics.path_speed(xy, paper.STEP_S),
                                              1.0 / paper.STEP_S)) if len(xy) > 2 else 0.0
    return stop_s - start_s, frechet, sparc


def _pose_row(msg):
    p = msg.pose
    return (msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, p.position.x,
            p.position.y, yaw_of_quaternion(p.orientation))


def _stamp_s(msg):
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _path_msg(args):
    """Return the goal as a nav_msgs/Path in args.frame (stamped when sent)."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    msg = Path()
    msg.header.frame_id = args.frame
    for x, y in args.xy:
        pose = PoseStamped()
        pose.header.frame_id = args.frame
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def _report(args, start, end, human, robot):
    """Print the episode's outcome and figures (and them as JSON); return the exit status."""
    from guide_msgs.msg import EpisodeEvent

    kind = 'STOP' if end.event == EpisodeEvent.STOP else 'ABORT'
    print(f'send_goal: episode {start.episode_id} {kind}: {end.reason}')
    report = {'goal': args.name, 'episode_id': int(start.episode_id), 'event': kind,
              'reason': end.reason}
    try:
        time_s, frechet, sparc = measure(args.xy, args.frame, _stamp_s(start), _stamp_s(end),
                                         human, robot)
    except ValueError as err:
        # An episode that ended too soon to measure is still reported, with no figures.
        print(f'send_goal: {err}', file=sys.stderr)
        print(json.dumps({**report, 'completion_time_s': None, 'frechet_m': None,
                          'sparc': None, 'error': str(err)}), flush=True)
        return 1
    print(f'completion time: {time_s:.2f} s')
    print(f'Fréchet distance: {frechet:.3f} m')
    print(f'SPARC: {sparc:.3f}')
    print(json.dumps({**report, 'completion_time_s': time_s, 'frechet_m': frechet,
                      'sparc': sparc}), flush=True)
    return 0 if kind == 'STOP' else 1


def run(args):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from guide_common import ros_util
    from guide_msgs.msg import EpisodeEvent

    rclpy.init()
    node = rclpy.create_node('send_goal')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    events, human, robot = [], [], []
    node.create_subscription(EpisodeEvent, 'episode', events.append, ros_util.COMMAND_QOS)
    node.create_subscription(PoseStamped, 'mocap/human', lambda m: human.append(_pose_row(m)),
                             ros_util.COMMAND_QOS)
    node.create_subscription(PoseStamped, 'mocap/robot', lambda m: robot.append(_pose_row(m)),
                             ros_util.COMMAND_QOS)
    pub = node.create_publisher(Path, 'goal_path', ros_util.COMMAND_QOS)

    def spin_until(condition, deadline):
        while not condition() and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        return condition()

    try:
        deadline = time.monotonic() + args.wait_s
        if not spin_until(lambda: pub.get_subscription_count() > 0, deadline):
            print('send_goal: no subscriber on goal_path (is policy_controller running?)',
                  file=sys.stderr)
            return 1
        msg = _path_msg(args)
        sent_s = node.get_clock().now().nanoseconds * 1e-9
        start = None

        def started():
            return next((e for e in events if e.event == EpisodeEvent.START and not e.reason
                         and _stamp_s(e) >= sent_s - 0.05), None)
        while start is None and time.monotonic() < deadline:
            msg.header.stamp = node.get_clock().now().to_msg()
            pub.publish(msg)
            print(f'send_goal: sent {args.name} ({len(args.xy)} points, frame {args.frame})',
                  flush=True)
            start = spin_until(started, min(deadline, time.monotonic() + 3.0))
        if start is None:
            print('send_goal: policy_controller did not start an episode', file=sys.stderr)
            return 1

        def ended():
            return next((e for e in events if e.event != EpisodeEvent.START
                         and e.episode_id == start.episode_id), None)
        end = spin_until(ended, time.monotonic() + args.timeout_s)
        if end is None:
            print(f'send_goal: episode {start.episode_id} did not end within '
                  f'{args.timeout_s:.0f} s', file=sys.stderr)
            return 1
        # The mocap poses up to the STOP may still be on their way.
        spin_until(lambda: False, time.monotonic() + 0.3)
        return _report(args, start, end, human, robot)
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    sys.exit(run(args))

