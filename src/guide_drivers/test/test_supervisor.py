"""The supervisor writes the stop frame when the heartbeat stops or its pipe closes."""

import os
import select
import subprocess
import sys
import threading
import time

from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.supervisor import SupervisorHandle, supervise

STOP = protocol.stop_command()


def read_all(fd, wait_s=0.0):
    out = b''
    while select.select([fd], [], [], wait_s)[0]:
        chunk = os.read(fd, 4096)
        if not chunk:
            break
        out += chunk
        wait_s = 0.0
    return out


def wait_bytes(fd, deadline_s=10.0):
    ready, _, _ = select.select([fd], [], [], deadline_s)
    assert ready, 'nothing written'
    return os.read(fd, 4096)


class Rig:
    """supervise() in a thread; a pipe stands in for the serial port."""

    def __init__(self, timeout_s=0.1, repeat_s=0.1):
        self.port_r, self.port_w = os.pipe()
        self.hb_r, self.hb_w = os.pipe()
        self.logs = []
        self.result = []
        self.thread = threading.Thread(target=lambda: self.result.append(supervise(
            self.port_w, self.hb_r, STOP, timeout_s, repeat_s, self.logs.append)), daemon=True)
        self.thread.start()

    def beat_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            os.write(self.hb_w, b'.')
            time.sleep(0.01)

    def close(self):
        for fd in (self.port_r, self.port_w, self.hb_r):
            os.close(fd)


def test_a_beating_driver_is_left_alone_and_a_closed_pipe_gets_one_stop():
    rig = Rig()
    rig.beat_for(0.4)
    assert read_all(rig.port_r) == b''
    os.close(rig.hb_w)
    rig.thread.join(5.0)
    assert rig.result == ['eof']
    assert read_all(rig.port_r) == STOP
    assert 'driver is gone' in rig.logs[-1]
    rig.close()


def test_silence_gets_a_stop_within_the_timeout_repeated_until_the_beat_returns():
    rig = Rig(timeout_s=0.1, repeat_s=0.05)
    rig.beat_for(0.1)
    silent_at = time.monotonic()
    first = wait_bytes(rig.port_r)
    assert time.monotonic() - silent_at < 0.1 + 0.5
    assert first.startswith(STOP)
    more = b''
    while more.count(STOP) < 2:
        more += wait_bytes(rig.port_r)
    assert more.count(STOP) >= 2, 'repeated while silent'
    rig.beat_for(0.2)
    read_all(rig.port_r)
    rig.beat_for(0.05)
    assert read_all(rig.port_r) == b''
    assert any('heartbeat back' in line for line in rig.logs)
    os.close(rig.hb_w)
    rig.thread.join(5.0)
    rig.close()


def test_the_supervisor_process_stops_on_close_and_on_silence():
    port_r, port_w = os.pipe()
    sup = SupervisorHandle(port_w, STOP, timeout_s=0.2)
    try:
        for _ in range(30):
            sup.beat()
            time.sleep(0.01)
        assert sup.alive()
        got = wait_bytes(port_r)
        assert got == STOP, 'the heartbeat stopped: one stop'
        sup.close()
        assert sup.proc.returncode == 0
        assert STOP in read_all(port_r, 1.0), 'closing the pipe sends one more'
    finally:
        if sup.alive():
            sup.proc.kill()
        os.close(port_r)
        os.close(port_w)


def test_a_killed_parent_leaves_the_supervisor_to_stop_and_exit():
    port_r, port_w = os.pipe()
    # The parent is a python process that starts a supervisor, beats, and is then killed.
    code = (f'import os, time\n'
            f'from guide_drivers.stella_b2.supervisor import SupervisorHandle\n'
            f's = SupervisorHandle({port_w}, {STOP!r}, 5.0)\n'
            f'print(s.proc.pid, flush=True)\n'
            f'while True:\n    s.beat(); time.sleep(0.01)\n')
    parent = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True,
                              pass_fds=(port_w,))
    try:
        child = int(parent.stdout.readline())
        parent.kill()
        parent.wait(10)
        killed_at = time.monotonic()
        assert wait_bytes(port_r) == STOP
        assert time.monotonic() - killed_at < 1.0, 'EOF, not the 5 s timeout'
        end = time.monotonic() + 10
        while os.path.exists(f'/proc/{child}') and time.monotonic() < end:
            time.sleep(0.02)
        assert not os.path.exists(f'/proc/{child}') or \
            open(f'/proc/{child}/stat').read().split()[2] == 'Z'
    finally:
        parent.kill()
        os.close(port_r)
        os.close(port_w)
