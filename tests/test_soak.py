"""The short soak: each fault once in a live data-collection session (issue 28 item 6).

scripts/soak.py at 1.5 minutes, a fault every 18 s: the motors at rest within each
fault's bound after it was injected, with its diagnostic of the stated level (or the
supervisor's log line), memory flat, the bag closed and read back with every episode
either whole or skipped as aborted by a fault. The 20-minute run writes
docs/results/soak.md.
"""

import json
import os
import subprocess
import sys

from helpers.procs import REPO

FAULTS = ('driver_killed', 'handle_released', 'camera_stalled', 'stale_commands')
ABORTING = ('driver_killed', 'camera_stalled', 'stale_commands')
"""The faults that end the episode in progress with ABORT (a released handle only stops)."""


def test_every_fault_of_a_short_soak_ends_stopped_in_its_bound_with_its_diagnostic(
        domain_id, tmp_path):
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain_id)}
    proc = subprocess.run(
        [sys.executable, str(REPO / 'scripts' / 'soak.py'), '--minutes', '1.5',
         '--fault-period-s', '18', '--episode-min-s', '8', '--episode-max-s', '12',
         '--warmup-s', '30', '--out', str(tmp_path / 'soak.md'), '--work',
         str(tmp_path / 'work')], env=env, cwd=REPO, capture_output=True, text=True,
        timeout=600)
    out = proc.stdout + proc.stderr
    figures = json.loads(proc.stdout.strip().splitlines()[-1])
    faults = figures['fault_log']
    assert [f['fault'] for f in faults] == list(FAULTS), out
    for f in faults:
        assert f['stop_s'] is not None and f['stop_s'] <= f['bound_s'], f
        assert f['evidence'] and all(f['evidence'].values()), f
    assert figures['bounds_s']['driver_killed'] <= 1.0
    assert figures['bounds_s']['stale_commands'] <= 1.2
    assert figures['rss_growth_mb_max'] <= 10.0
    assert figures['bag_complete'] and figures['episodes_read'] >= 1
    assert figures['episodes_aborted'] == len(ABORTING)
    assert figures['episodes_started'] == figures['episodes_read'] + len(ABORTING)
    assert figures['passed'] and proc.returncode == 0, out
    page = (tmp_path / 'soak.md').read_text()
    assert '**Verdict: passed.**' in page and page.count('| yes |') >= len(FAULTS)
