"""live_session: one data-collection session on the live graph, every node its own process.

Starts the three drivers with their simulated devices, a simulated
participant, the bag recorder and random guidance, waits for the session to
end, then stops the recorder (closing the bag) and the rest. On the robot
laptop the same nodes run with real backends and `ros2 bag record`.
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


def run_session(out, seed=0, participant_index=0, episodes=2, storage='mcap',
                episode_min_s=15.0, episode_max_s=30.0, rest_s=2.0, log=print):
    traits = participant_traits(seed, participant_index)
    nodes = [
        ('guide_drivers', 'stella_b2_driver', {'backend': 'sim'}),
        ('guide_drivers', 'omega7_spring', {'backend': 'sim', 'haptic_rate_hz': 500.0,
                                            'publish_rate_hz': 20.0, 'fast_rate_hz': 0.0}),
        ('guide_drivers', 'xtion_depth', {'backend': 'sim', 'seed': seed,
                                          'sim_torso_half_width_m': traits.torso_half_width_m,
                                          'sim_hand_side': traits.hand_side}),
        ('guide_sim', 'participant', {'seed': seed, 'participant_index': participant_index}),
        ('guide_sim', 'bag_recorder', {'path': out, 'storage': storage}),
    ]
    procs = []
    try:
        for package, name, params in nodes:
            procs.append((name, subprocess.Popen([executable(package, name),
                                                  *ros_args(params)])))
        guidance = subprocess.Popen([executable('guide_sim', 'random_guidance'), *ros_args({
            'seed': seed, 'participant_index': participant_index, 'episodes': episodes,
            'episode_min_s': episode_min_s, 'episode_max_s': episode_max_s,
            'rest_s': rest_s})])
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
    parser = argparse.ArgumentParser(description='Record one simulated data-collection '
                                     'session on the live DDS graph.')
    parser.add_argument('out', help='bag folder to create')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--participant', type=int, default=0, help='participant index')
    parser.add_argument('--episodes', type=int, default=2)
    parser.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap')
    parser.add_argument('--episode-min-s', type=float, default=15.0)
    parser.add_argument('--episode-max-s', type=float, default=30.0)
    parser.add_argument('--rest-s', type=float, default=2.0)
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    sys.exit(run_session(args.out, args.seed, args.participant, args.episodes, args.storage,
                         args.episode_min_s, args.episode_max_s, args.rest_s))


if __name__ == '__main__':
    main()
