"""Full-resolution depth over DDS under CPU load: received ratio and latency, profile or not.

A 640 x 480 16UC1 image (614 400 bytes) at 4 Hz, best effort (the camera's sensor QoS),
from one process to another on this machine, while LOAD busy-loop processes (default: two
per core) compete for the CPU. Each case runs twice in fresh processes: with Fast DDS's
defaults (no profile file) and with guide_bringup's profile (16 MB shared-memory segment).
The publisher is `depth_probe send` (stamps each frame just before publishing it, and a
PNG-sized copy beside it, as the camera does), or with --source camera the simulated
xtion_depth itself (its stamp precedes the render, so its latency includes the render).
`depth_probe listen` counts the frames stamped inside a WINDOW_S window against the
publisher's own /diagnostics count and measures stamp-to-arrival latency on the one clock.

Prints a line per case and ends with one JSON line: per case published, received, ratio,
latency median/p95/max (ms); and the profile's effect (received ratios, latency ratios).
The machine is shared: compare the figures of one run only.
Usage: python bench/bench_depth_dds.py [--window-s 30] [--load N] [--source sender|camera]
"""

import argparse
import contextlib
import fcntl
import json
import os
import pathlib
import subprocess
import sys
import tempfile

from guide_bringup.middleware import middleware_env, without_profile

INSTALL = pathlib.Path(__file__).resolve().parents[1] / 'install'
DOMAINS = range(201, 233)
"""ROS domains for benches (the tests take 1-200)."""


def _exe(package, name):
    return str(INSTALL / package / 'lib' / package / name)


@contextlib.contextmanager
def _domain():
    """Hold a ROS_DOMAIN_ID that no test or other bench on this machine holds."""
    for domain in DOMAINS:
        handle = open(os.path.join(tempfile.gettempdir(), f'guide-ros-domain-{domain}.lock'), 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        try:
            yield domain
        finally:
            handle.close()
        return
    raise RuntimeError('every bench ROS domain is in use')


@contextlib.contextmanager
def _started(argvs, env):
    procs = [subprocess.Popen(a, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              stdin=subprocess.DEVNULL, text=True, start_new_session=True)
             for a in argvs]
    try:
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()


def _publisher(source):
    if source == 'camera':
        return [_exe('guide_drivers', 'xtion_depth'), '--ros-args', '-p', 'backend:=sim',
                '-p', 'rate_hz:=4.0', '-p', 'width_px:=640', '-p', 'height_px:=480'], \
            'xtion_depth'
    return [_exe('guide_bringup', 'depth_probe'), 'send', '--rate-hz', '4'], 'depth_sender'


def run_case(profile, source, window_s, load):
    """One publisher and one listener under load; the listener's JSON summary."""
    with _domain() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1',
                   ROS_LOG_DIR=tempfile.mkdtemp(prefix='bench-depth-dds-'))
        env.update(middleware_env())
        if not profile:
            env = without_profile(env)
        publisher, name = _publisher(source)
        burn = [sys.executable, '-c', 'while True: pass']
        listen = [_exe('guide_bringup', 'depth_probe'), 'listen', '--window-s', str(window_s),
                  '--camera', name]
        with _started([publisher] + [burn] * load, env), _started([listen], env) as (probe,):
            out, _ = probe.communicate(timeout=window_s * 3 + 90)
    lines = [ln for ln in out.splitlines() if ln.startswith('{')]
    if probe.returncode != 0 or not lines:
        raise RuntimeError(f'depth_probe listen failed:\n{out}')
    return json.loads(lines[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--window-s', type=float, default=30.0)
    parser.add_argument('--load', type=int, default=2 * (os.cpu_count() or 1),
                        help='busy-loop processes beside the publisher and the listener')
    parser.add_argument('--source', choices=('sender', 'camera'), default='sender')
    args = parser.parse_args()
    cases = {}
    for profile in (False, True):
        key = 'with_profile' if profile else 'without_profile'
        cases[key] = run_case(profile, args.source, args.window_s, args.load)
        c = cases[key]
        print(f'{key:16s} received {c["received"]}/{c["published"]} ({100 * c["ratio"]:.1f} %), '
              f'compressed {c["compressed_received"]}, latency median '
              f'{c.get("latency_ms_median", float("nan")):.1f} ms, p95 '
              f'{c.get("latency_ms_p95", float("nan")):.1f} ms', flush=True)
    off, on = cases['without_profile'], cases['with_profile']
    effect = {'ratio_without': off['ratio'], 'ratio_with': on['ratio']}
    for stat in ('latency_ms_median', 'latency_ms_p95'):
        if stat in off and stat in on and on[stat] > 0:
            effect[stat.replace('latency_ms_', 'latency_ratio_without_over_with_')] = \
                round(off[stat] / on[stat], 3)
    print(json.dumps({'bench': 'depth_dds', 'source': args.source, 'width': 640, 'height': 480,
                      'rate_hz': 4.0, 'load_procs': args.load, 'cpus': os.cpu_count(),
                      'window_s': args.window_s, **cases, 'effect': effect}))


if __name__ == '__main__':
    main()
