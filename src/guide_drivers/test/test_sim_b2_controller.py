"""The simulated controller keeps a bounded log of frames, and its injected faults work."""

import os
import time

from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.sim_controller import SimB2Controller


def wait(condition, deadline_s=10.0):
    end = time.monotonic() + deadline_s
    while not condition():
        assert time.monotonic() < end, 'timed out'
        time.sleep(0.005)


def test_the_frame_log_is_bounded_and_counts_every_frame():
    with SimB2Controller(frames_kept=5) as b2:
        fd = os.open(b2.port, os.O_RDWR | os.O_NOCTTY)
        try:
            for k in range(20):
                os.write(fd, protocol.velocity_command(k, k, with_encoders=False))
            wait(lambda: b2.frame_count == 20)
            assert len(b2.received()) == 5
            assert [p for _, p in b2.received()] == [f'CVF{k:03d}F{k:03d}' for k in range(15, 20)]
            assert [p for _, p in b2.received(18)] == ['CVF018F018', 'CVF019F019']
        finally:
            os.close(fd)


def test_a_dropped_stop_leaves_the_motors_running():
    with SimB2Controller() as b2:
        fd = os.open(b2.port, os.O_RDWR | os.O_NOCTTY)
        try:
            os.write(fd, protocol.velocity_command(50, 50, with_encoders=False))
            wait(lambda: min(b2.wheel_speeds_cv()) > 40)
            b2.fault_drop_stops = 1
            os.write(fd, protocol.stop_command())
            wait(lambda: b2.fault_drop_stops == 0)
            assert not b2.stop_commanded()
            os.write(fd, protocol.stop_command())
            wait(b2.is_stopped)
        finally:
            os.close(fd)
