"""live_session: one data-collection session on the live graph, every node its own process.

Starts the three drivers with their simulated devices, a simulated
participant and the bag recorder; waits until the recorder has a message of
every sensor topic in its bag and the participant and the recorder subscribe
episode; then starts random guidance, waits for the session to end, and stops
the recorder (closing the bag) and the rest. On the robot laptop the same nodes
run with real backends and `ros2 bag record`.

Waiting on the recorder's own counts, not a fixed delay, is what keeps a loaded
machine (where a node takes seconds to start and discover the others) from
starting the first episode before its sensors are in the bag.
"""

import argparse
import os
import signal
import subprocess
import sys
import time

from guide_sim.participant import participant_traits


def executable(package, name):
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix(package), 'lib', package, name)


def ros_args(params):
    out = ['--ros-args']
    for key, value in params.items():
        out += ['-p', f'{key}:={value}']
    return out


RECORDED_BEFORE_START = ('/odom', '/handle/force', '/camera/depth/image_raw/compressedDepth',
                         '/mocap/robot', '/mocap/human')
"""Topics the bag must hold a message of before random guidance starts."""
EPISODE_SUBSCRIBERS = ('participant', 'bag_recorder')
"""Nodes that must receive every START (the participant resets its person on it)."""


def wait_until_recording(deadline_s, log=print, recorder='bag_recorder',
                         topics=RECORDED_BEFORE_START, subscribers=EPISODE_SUBSCRIBERS,
                         alive=lambda: True):
    """Wait until the recorder's diagnostics count every topic and subscribers take episode.

    Returns True when ready, False after deadline_s or when alive() turns False.
    """
    from diagnostic_msgs.msg import DiagnosticArray
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    # This process keeps its own SIGINT behaviour (stop the session's children in order).
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node('live_session', context=context)
    recorded = set()

    def on_diagnostics(msg):
        for status in msg.status:
            if status.name == f'{recorder}: bag':
                recorded.update(kv.key for kv in status.values if kv.key in topics
                                and kv.value.isdigit() and int(kv.value) > 0)

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    start = time.monotonic()

    def missing():
        names = {i.node_name for i in node.get_subscriptions_info_by_topic('/episode')}
        return ([f'{t} in the bag' for t in topics if t not in recorded]
                + [f'{n} on /episode' for n in subscribers if n not in names])
    try:
        while missing():
            if time.monotonic() - start > deadline_s or not alive():
                log(f'live_session: not ready after {time.monotonic() - start:.0f} s; '
                    f'still waiting for {", ".join(missing())}')
                return False
            executor.spin_once(timeout_sec=0.1)
        log(f'live_session: recording every sensor after {time.monotonic() - start:.1f} s')
        return True
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def session_nodes(out, seed=0, participant_index=0, storage='mcap', driver=None):
    """Return (package, executable, parameters) of a session's nodes before its guidance.

    driver: the B2 driver's parameters (default: its simulated controller in-process).
    """
    traits = participant_traits(seed, participant_index)
    return [
        ('guide_drivers', 'stella_b2_driver', driver or {'backend': 'sim'}),
        ('guide_drivers', 'omega7_spring', {'backend': 'sim', 'haptic_rate_hz': 500.0,
                                            'publish_rate_hz': 20.0, 'fast_rate_hz': 0.0}),
        ('guide_drivers', 'xtion_depth', {'backend': 'sim', 'seed': seed,
                                          'sim_torso_half_width_m': traits.torso_half_width_m,
                                          'sim_hand_side': traits.hand_side}),
        ('guide_sim', 'participant', {'seed': seed, 'participant_index': participant_index}),
        ('guide_collect', 'bag_recorder', {'path': out, 'storage': storage}),
    ]


def guidance_params(seed, participant_index, episodes, episode_min_s, episode_max_s, rest_s):
    """random_guidance's parameters in a session (the recorder and participant take episode)."""
    return {'seed': seed, 'participant_index': participant_index, 'episodes': episodes,
            'episode_min_s': episode_min_s, 'episode_max_s': episode_max_s,
            'rest_s': rest_s, 'episode_subscribers': len(EPISODE_SUBSCRIBERS)}


def run_session(out, seed=0, participant_index=0, episodes=2, storage='mcap',
                episode_min_s=15.0, episode_max_s=30.0, rest_s=2.0, log=print,
                ready_timeout_s=120.0):
    nodes = session_nodes(out, seed, participant_index, storage)
    procs = []
    try:
        for package, name, params in nodes:
            procs.append((name, subprocess.Popen([executable(package, name),
                                                  *ros_args(params)])))
        if not wait_until_recording(ready_timeout_s, log,
                                    alive=lambda: all(p.poll() is None for _, p in procs)):
            return 1
        guidance = subprocess.Popen([executable('guide_collect', 'random_guidance'), *ros_args(
            guidance_params(seed, participant_index, episodes, episode_min_s, episode_max_s,
                            rest_s))])
        code = guidance.wait()
        log(f'live_session: random_guidance exited with {code}')
        return code
    finally:
        for _name, proc in reversed(procs):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 20.0
        for name, proc in reversed(procs):
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log(f'live_session: {name} did not stop; killing it')
                proc.kill()
                proc.wait()


def main(argv=None):
    """Check the arguments, then record the session; a user error is one line, exit status 2."""
    from guide_common import paper
    from guide_common.dataset import MAX_EPISODE_S

    parser = argparse.ArgumentParser(
        prog='live_session', description='Record one simulated data-collection session on '
        'the live DDS graph: the drivers, a simulated participant, the bag recorder and '
        'random guidance, each its own process.',
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog='example: ros2 run guide_sim live_session bags/live/P00 --participant 0 '
        '--episodes 2')
    parser.add_argument('out', help='rosbag2 bag folder to create (it must not exist; its '
                        'parent is created)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the participant population and the guidance (>= 0)')
    parser.add_argument('--participant', type=int, default=0,
                        help='participant index (0 is P00) in the seeded population')
    parser.add_argument('--episodes', type=int, default=2, help='random-guidance episodes')
    parser.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap',
                        help='rosbag2 storage plugin')
    parser.add_argument('--episode-min-s', type=float, default=15.0,
                        help='shortest episode, s')
    parser.add_argument('--episode-max-s', type=float, default=30.0,
                        help=f'longest episode, s (the dataset reader drops one past '
                        f'{MAX_EPISODE_S:.0f} s)')
    parser.add_argument('--rest-s', type=float, default=2.0,
                        help='stopped time between episodes, s')
    parser.add_argument('--ready-timeout-s', type=float, default=120.0,
                        help='how long the nodes may take to be recording every sensor, s')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    for name in ('seed', 'participant'):
        if getattr(args, name) < 0:
            parser.error(f'--{name} must be 0 or more, not {getattr(args, name)}')
    if args.episodes < 1:
        parser.error(f'--episodes must be at least 1, not {args.episodes}')
    shortest = 2 * paper.STEP_S
    if not args.episode_min_s >= shortest:
        parser.error(f'--episode-min-s must be at least {shortest} s (two 0.25 s steps), not '
                     f'{args.episode_min_s}')
    if not args.episode_min_s <= args.episode_max_s <= MAX_EPISODE_S:
        parser.error(f'--episode-max-s must be from --episode-min-s ({args.episode_min_s} s) '
                     f'to {MAX_EPISODE_S:.0f} s, not {args.episode_max_s}')
    if not 0.0 <= args.rest_s < float('inf'):
        parser.error(f'--rest-s must be 0 s or more, not {args.rest_s}')
    if not 0.0 < args.ready_timeout_s < float('inf'):
        parser.error(f'--ready-timeout-s must be positive, not {args.ready_timeout_s}')
    out = os.path.abspath(args.out)
    if os.path.lexists(out):
        parser.error(f'{args.out} already exists; remove it or give a new bag folder')
    needed = [('guide_drivers', 'stella_b2_driver'), ('guide_drivers', 'omega7_spring'),
              ('guide_drivers', 'xtion_depth'), ('guide_sim', 'participant'),
              ('guide_collect', 'bag_recorder'), ('guide_collect', 'random_guidance')]
    for package, name in needed:
        try:
            path = executable(package, name)
        except Exception:  # PackageNotFoundError, or no ament_index at all
            path = None
        if path is None or not os.access(path, os.X_OK):
            parser.error(f'{package} {name} is not installed here; run make setup and '
                         'source scripts/env.sh')
    try:
        os.makedirs(os.path.dirname(out), exist_ok=True)
    except OSError as err:
        parser.error(f'cannot create the folder of {args.out} ({err.strerror}); give a '
                     'folder you can write to')
    sys.exit(run_session(args.out, args.seed, args.participant, args.episodes, args.storage,
                         args.episode_min_s, args.episode_max_s, args.rest_s,
                         ready_timeout_s=args.ready_timeout_s))


if __name__ == '__main__':
    main()
