"""The robot's depth stream through the real middleware: 640 x 480 at 4 Hz, under CPU load.

A real xtion_depth process (simulated backend, the robot's resolution and rate, PNG copy on)
and a real subscriber process (guide_bringup's depth_probe), both in guide_bringup's
middleware environment, while two busy loops a core compete with them. The probe counts the
frames stamped between two of the camera's /diagnostics reports WINDOW_S apart against the
camera's own count. Without the Fast DDS profile about four frames in five were lost here
(bench/bench_depth_dds.py measures both, and the latency; this test only counts).
"""

import contextlib
import json
import os
import re
import subprocess
import sys

from guide_bringup import depth_probe
from guide_bringup.middleware import middleware_env

WINDOW_S = 30.0
RATE_HZ = 4.0
SEGMENT_BYTES = 16 * 1024 * 1024
"""The profile's shared-memory segment (config/fastdds_profiles.xml)."""


@contextlib.contextmanager
def cpu_load(processes):
    """Busy-loop processes for the duration of the block, killed after it."""
    burn = [subprocess.Popen([sys.executable, '-c', 'while True: pass'],
                             stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
            for _ in range(processes)]
    try:
        yield
    finally:
        for p in burn:
            p.kill()
            p.wait()


def shm_segments(pid):
    """{name: (mapped bytes, resident bytes)} of the Fast DDS segments mapped into process pid.

    Resident bytes are the pages touched: a segment the process sends its frames through
    fills up; a peer's segment it only reads discovery data from stays mostly untouched.
    """
    sizes, current = {}, None
    for line in open(f'/proc/{pid}/smaps'):
        match = re.match(r'([0-9a-f]+)-([0-9a-f]+) .* /dev/shm/(fastrtps_[0-9a-f]+)$', line)
        if match:
            start, end, current = match.groups()
            sizes[current] = [int(end, 16) - int(start, 16), 0]
        elif re.match(r'[0-9a-f]+-[0-9a-f]+ ', line):
            current = None
        elif current and line.startswith('Rss:'):
            sizes[current][1] = int(line.split()[1]) * 1024
    return {name: tuple(v) for name, v in sizes.items()}


def test_full_resolution_depth_arrives_under_cpu_load(launcher):
    env = middleware_env()
    camera = launcher.run_node('guide_drivers', 'xtion_depth', env=env, params={
        'backend': 'sim', 'rate_hz': RATE_HZ, 'width_px': 640, 'height_px': 480,
        'publish_compressed': True})
    camera.wait_line('sim depth camera open')
    probe = launcher.run_node('guide_bringup', 'depth_probe', env=env,
                              args=['listen', '--window-s', str(WINDOW_S)])
    probe.wait_line('listening for')
    with cpu_load(2 * (os.cpu_count() or 1)):
        code = probe.popen.wait(WINDOW_S + 60)
    assert code == 0, probe.text()
    result = json.loads(next(ln for ln in reversed(probe.output()) if ln.startswith('{')))
    print(f'640 x 480 depth under load: {result}')
    # The camera kept (most of) its rate under the load, so the frames were offered ...
    assert result['published'] >= 0.75 * RATE_HZ * WINDOW_S, result
    # ... and the subscriber got 99 % of them, and of their PNG copies.
    assert result['ratio'] >= 0.99, result
    assert result['compressed_received'] >= 0.99 * result['published'], result
    # The profile was in force: the camera sent its frames through a segment of the profile's
    # size (mapped and filled past one frame), not only the default 512 KB one.
    segments = shm_segments(camera.popen.pid)
    assert any(mapped >= SEGMENT_BYTES and resident > 614_400
               for mapped, resident in segments.values()), segments
    assert 'XMLPARSER' not in camera.text() + probe.text()


def test_the_probe_counts_only_the_window_between_two_reports():
    """Frames stamped at or before the opening report, or after the closing one, are outside."""
    s = 1_000_000_000
    reports = [(1 * s, 2), (2 * s, 6), (3 * s, 10)]
    assert depth_probe.frame_window(reports, 1.5 * s, 2.0) is None   # not closed yet
    reports += [(4 * s, 14), (5 * s, 18)]
    opening, closing = depth_probe.frame_window(reports, 1.5 * s, 2.0)
    assert (opening, closing) == ((2 * s, 6), (4 * s, 14))
    stamps = [int(t * s) for t in (1.9, 2.0, 2.25, 2.5, 3.0, 3.75, 4.0, 4.25)]
    frames = [(t, t + 20_000_000) for t in stamps]
    result = depth_probe.summary(frames, opening, closing, compressed=stamps[:3])
    assert result['published'] == 8 and result['received'] == 5   # 2.25 ... 4.0
    assert result['ratio'] == 5 / 8 and result['compressed_received'] == 1
    assert result['latency_ms_median'] == 20.0
