"""The B2's stop of last resort: a tiny process that outlives a frozen or killed driver.

The B2 has no command timeout, so a driver that dies or hangs would leave the
base at its last speed. The driver starts this process with a duplicate of
the serial port's file descriptor and the read end of a heartbeat pipe, and
writes one byte per control tick. When no byte came for `timeout_s` (a frozen
driver), the supervisor writes the stop frame, and again every `repeat_s`
while the silence lasts; when the pipe reaches end-of-file (the driver exited,
cleanly or killed), it writes the stop frame and exits. It runs in its own
session so signals to the driver's process group do not reach it, and imports
nothing but the standard library, so there is little in it that can fail.

What it cannot cover (a dead USB adapter or controller, a hung kernel, power)
belongs to the hardware e-stop: docs/safety.md.
"""

import argparse
import os
import select
import signal
import subprocess
import sys
import time

HEARTBEAT = b'.'


def write_stop(port_fd: int, stop_frame: bytes, tries: int = 5) -> bool:
    """One write: a tty write this short is not interleaved with the driver's frames.

    The port may be non-blocking (pyserial opens it so): a full buffer is retried.
    """
    for _ in range(tries):
        try:
            os.write(port_fd, stop_frame)
            return True
        except BlockingIOError:
            time.sleep(0.01)
        except OSError:
            return False
    return False


def supervise(port_fd: int, heartbeat_fd: int, stop_frame: bytes, timeout_s: float,
              repeat_s: float, log=lambda text: None, clock=time.monotonic) -> str:
    """Watch the heartbeat until its pipe closes; return why it ended ('eof')."""
    last_beat = clock()
    next_stop = None
    while True:
        now = clock()
        deadline = last_beat + timeout_s if next_stop is None else next_stop
        ready, _, _ = select.select([heartbeat_fd], [], [], max(0.0, deadline - now))
        now = clock()
        if ready:
            try:
                data = os.read(heartbeat_fd, 4096)
            except OSError:
                data = b''
            if not data:
                sent = write_stop(port_fd, stop_frame)
                log(f'the driver is gone (heartbeat pipe closed); stop '
                    f'{"sent" if sent else "could not be written"}')
                return 'eof'
            if next_stop is not None:
                log(f'heartbeat back after {now - last_beat:.2f} s')
            last_beat, next_stop = now, None
        elif now - last_beat >= timeout_s and (next_stop is None or now >= next_stop):
            sent = write_stop(port_fd, stop_frame)
            if next_stop is None:
                log(f'no heartbeat from the driver for {now - last_beat:.2f} s; stop '
                    f'{"sent" if sent else "could not be written"}')
            next_stop = now + repeat_s


class SupervisorHandle:
    """The driver's side: the child process and the write end of its heartbeat pipe."""

    def __init__(self, port_fd: int, stop_frame: bytes, timeout_s: float,
                 repeat_s: float | None = None):
        read_fd, self._write_fd = os.pipe()
        os.set_blocking(self._write_fd, False)
        argv = [sys.executable, '-m', 'guide_drivers.stella_b2.supervisor',
                '--port-fd', str(port_fd), '--heartbeat-fd', str(read_fd),
                '--stop-frame', stop_frame.hex(), '--timeout-s', str(timeout_s),
                '--repeat-s', str(repeat_s or timeout_s)]
        try:
            self.proc = subprocess.Popen(argv, pass_fds=(port_fd, read_fd),
                                         start_new_session=True, stdin=subprocess.DEVNULL)
        except BaseException:
            os.close(self._write_fd)
            raise
        finally:
            os.close(read_fd)

    def beat(self):
        """Tell the supervisor the driver's loop is alive; never blocks."""
        if self._write_fd is None:
            return
        try:
            os.write(self._write_fd, HEARTBEAT)
        except (BlockingIOError, BrokenPipeError):
            pass

    def alive(self) -> bool:
        return self.proc.poll() is None

    def close(self, wait_s: float = 1.0):
        """Close the pipe (the supervisor writes one more stop and exits) and reap it."""
        if self._write_fd is not None:
            os.close(self._write_fd)
            self._write_fd = None
        try:
            self.proc.wait(wait_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(wait_s)


def main(argv=None):
    parser = argparse.ArgumentParser(description='Stop the B2 when its driver stops beating.')
    parser.add_argument('--port-fd', type=int, required=True)
    parser.add_argument('--heartbeat-fd', type=int, required=True)
    parser.add_argument('--stop-frame', required=True, help='the stop frame, hex')
    parser.add_argument('--timeout-s', type=float, required=True)
    parser.add_argument('--repeat-s', type=float, required=True)
    args = parser.parse_args(argv)
    stop_frame = bytes.fromhex(args.stop_frame)

    def log(text):
        print(f'[stella_b2_supervisor {os.getpid()}] {text}', file=sys.stderr, flush=True)

    def terminated(signum, frame):
        write_stop(args.port_fd, stop_frame)
        log(f'{signal.Signals(signum).name}: stop sent; exiting')
        sys.exit(0)

    signal.signal(signal.SIGTERM, terminated)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGPIPE, signal.SIG_IGN)
    supervise(args.port_fd, args.heartbeat_fd, stop_frame, args.timeout_s, args.repeat_s, log)
    return 0


if __name__ == '__main__':
    sys.exit(main())
