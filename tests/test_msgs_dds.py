"""Every guide_msgs type crosses real DDS between two processes unchanged."""

import json
import pathlib

from helpers.msg_samples import GUIDE_MSG_TYPES, sample, to_plain
from helpers.procs import wait_for

HELPERS = pathlib.Path(__file__).parent / 'helpers'


def test_every_guide_msg_type_round_trips_between_processes(launcher):
    seed = 7
    publisher = launcher.run_python(HELPERS / 'publish_samples.py', str(seed))
    listener = launcher.run_python(HELPERS / 'listen_samples.py')

    def received():
        lines = [ln for ln in listener.output() if ln.startswith('{')]
        return lines if len(lines) == len(GUIDE_MSG_TYPES) else None

    lines = wait_for(received, 90, what='one sample of every type')
    got = {rec['type']: rec['msg'] for rec in map(json.loads, lines)}
    assert set(got) == set(GUIDE_MSG_TYPES)
    for name in GUIDE_MSG_TYPES:
        sent = to_plain(sample(name, seed))
        assert got[name] == sent, name
    assert publisher.popen.poll() is None


def test_samples_differ_by_seed():
    """Guards the round-trip test: different seeds give different field values."""
    for name in GUIDE_MSG_TYPES:
        assert to_plain(sample(name, 1)) != to_plain(sample(name, 2))
