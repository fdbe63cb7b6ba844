"""A simulated Stella B2 motor controller on the far side of a real pseudo-terminal.

It parses the same frames as the real controller, drives each wheel toward its
commanded speed through a first-order motor lag, counts encoder ticks, reports
GSTATE codes, and can inject the faults a real serial link shows: garbage
bytes, truncated replies, silence, an overload code, the port vanishing.
The wheel driver opens its slave side with pyserial, exactly as it opens
/dev/ttyUSB0 on the robot.
"""

import argparse
from collections import deque
import os
import select
import signal
import threading
import time
import tty

from guide_common import paper
from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.motors import MotorPair
from guide_drivers.stella_b2.protocol import BaseState, FrameDecoder


class SimB2Controller:
    """The controller's firmware and motors, simulated in a thread.

    Speeds are in CV units (motor-shaft rad/s); encoders count
    ENCODER_COUNTS_PER_MOTOR_REV per motor revolution.
    """

    FRAMES_KEPT = 20000
    """Frames kept for inspection: about 8 minutes of a 20 Hz driver, ~2 MB."""

    def __init__(self, link_path: str | None = None, motor_tau_s: float = 0.08,
                 decel_tau_s: float = 0.25, counts_per_motor_rev: int =
                 paper.ENCODER_COUNTS_PER_MOTOR_REV, tick_s: float = 0.002,
                 frames_kept: int = FRAMES_KEPT):
        self.link_path = link_path
        self.motors = MotorPair(motor_tau_s, decel_tau_s, counts_per_motor_rev)
        self.tick_s = tick_s
        self._lock = threading.Lock()
        self.frames = deque(maxlen=frames_kept)
        """(monotonic s, payload) of the latest frames received, in order (bounded)."""
        self.frame_count = 0
        """Frames received since start, including those no longer kept."""
        self.fault_state: BaseState | None = None
        self.fault_garbage = False
        self.fault_truncate = False
        self.fault_no_reply = False
        self.fault_every = 0
        """n > 0: every n-th reply is garbage (an intermittent link)."""
        self.fault_drop_stops = 0
        """Stop frames still to ignore (a lost stop)."""
        self._replies = 0
        self._master = None
        self._slave = None
        self.slave_name = None
        self._stop = threading.Event()
        self._thread = None
        self._open_pty()

    # --- the pseudo-terminal -------------------------------------------------
    def _open_pty(self):
        master, slave = os.openpty()
        tty.setraw(slave)
        self._master, self._slave = master, slave
        self.slave_name = os.ttyname(slave)
        self._decoder = FrameDecoder()
        if self.link_path:
            tmp = f'{self.link_path}.tmp{os.getpid()}'
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.slave_name, tmp)
            os.replace(tmp, self.link_path)

    @property
    def port(self) -> str:
        """The path a driver opens: the link if there is one, else the pty slave."""
        return self.link_path or self.slave_name

    def vanish(self):
        """Close the pty (an unplugged USB adapter); the motors keep their last command."""
        with self._lock:
            if self.link_path and os.path.lexists(self.link_path):
                os.unlink(self.link_path)
            for fd in (self._master, self._slave):
                if fd is not None:
                    os.close(fd)
            self._master = self._slave = None

    def reappear(self):
        """Plug the adapter back in: a new pty behind the same link path."""
        with self._lock:
            if self._master is None:
                self._open_pty()

    # --- lifecycle -----------------------------------------------------------
    def start(self) -> 'SimB2Controller':
        self._thread = threading.Thread(target=self._run, name='sim_b2', daemon=True)
        self._thread.start()
        return self

    def close(self):
        self._stop.set()
        if self._thread:
            self._thread.join(2.0)
        self.vanish()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()

    # --- observation for tests and the simulator -----------------------------
    def wheel_speeds_cv(self):
        """Right, left motor speed, CV units."""
        with self._lock:
            return tuple(self.motors.speed_cv)

    def is_stopped(self, tolerance_cv: float = 0.5) -> bool:
        """Return True when the motors are told to stop and have come to rest."""
        with self._lock:
            return (self.motors.target_cv == [0.0, 0.0]
                    and all(abs(s) < tolerance_cv for s in self.motors.speed_cv))

    def stop_commanded(self) -> bool:
        """Return True when the motors are told to stop (they may still decelerate)."""
        with self._lock:
            return self.motors.target_cv == [0.0, 0.0]

    def received(self, since: int = 0):
        """Return the kept frames numbered since or later (compare with frame_count)."""
        with self._lock:
            first = self.frame_count - len(self.frames)
            return list(self.frames)[max(0, since - first):]

    def state(self) -> BaseState:
        if self.fault_state is not None:
            return self.fault_state
        moving = any(abs(s) > 0.5 for s in self.motors.speed_cv)
        return BaseState.RUNNING if moving else BaseState.NORMAL

    # --- firmware ------------------------------------------------------------
    def _run(self):
        last = time.monotonic()
        while not self._stop.is_set():
            master = self._master
            data = b''
            if master is not None:
                try:
                    ready, _, _ = select.select([master], [], [], self.tick_s)
                    if ready:
                        data = os.read(master, 1024)
                except (OSError, ValueError):
                    data = b''
            else:
                time.sleep(self.tick_s)
            now = time.monotonic()
            with self._lock:
                self.motors.integrate(now - last)
                last = now
                if data and self._master is not None:
                    for payload in self._decoder.feed(data):
                        self.frames.append((now, payload))
                        self.frame_count += 1
                        self._handle(payload)

    def _reply(self, data: bytes):
        if self.fault_no_reply or self._master is None:
            return
        self._replies += 1
        if self.fault_every and self._replies % self.fault_every == 0:
            data = b'\xff#\x17garbage' + data[1:-1]
        if self.fault_truncate:
            data = data[:len(data) // 2]
        if self.fault_garbage:
            data = b'\xff#\x17garbage' + data[1:-1]
        try:
            os.write(self._master, data)
        except OSError:
            pass

    def _handle(self, payload: str):
        try:
            cmd = protocol.parse_command(payload)
        except protocol.ProtocolError:
            return
        if cmd.name == 'CV':
            self.motors.drive(cmd.right_cv, cmd.left_cv)
            if cmd.with_encoders:
                r, left = (int(c) for c in self.motors.counts)
                self._reply(protocol.encoder_reply(r, left, self.state()))
        elif cmd.name == 'CSTOP':
            if self.fault_drop_stops > 0:
                self.fault_drop_stops -= 1
                return
            self.motors.stop(cmd.stop_mode)
        elif cmd.name == 'GENC':
            r, left = (int(c) for c in self.motors.counts)
            self._reply(protocol.encoder_reply(r, left, None))
        elif cmd.name == 'GSTATE':
            self._reply(protocol.state_reply(self.state()))
        elif cmd.name.startswith('GVELOCITY'):
            self._reply(protocol.velocity_reply(*self.motors.speed_cv))
        elif cmd.name == 'GVERSION':
            self._reply(protocol.version_reply('1.00'))
        elif cmd.name.startswith('CRESET') or cmd.name == 'CINIT':
            self.motors.reset()


def main(argv=None):
    parser = argparse.ArgumentParser(description='Serve a simulated Stella B2 controller on a '
                                     'pseudo-terminal, linked at --link.')
    parser.add_argument('--link', default='/tmp/stella_b2', help='symlink to the pty slave')
    args = parser.parse_args(argv)
    done = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    with SimB2Controller(link_path=args.link) as controller:
        print(f'sim_b2_controller: serving on {controller.slave_name} (link {args.link})',
              flush=True)
        done.wait()


if __name__ == '__main__':
    main()
