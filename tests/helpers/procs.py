"""Start workspace executables as real processes, wait on conditions, clean up.

Tests never sleep a fixed time: they wait for a condition with a generous
deadline, because CI machines are shared and sometimes slow.
"""

import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

from guide_bringup.middleware import middleware_env, without_profile

REPO = pathlib.Path(__file__).resolve().parents[2]
INSTALL = REPO / 'install'
DEFAULT_DEADLINE_S = 60.0


def executable(package, name):
    """Path of an installed executable, exactly what `ros2 run package name` runs."""
    path = INSTALL / package / 'lib' / package / name
    if not path.exists():
        raise FileNotFoundError(f'{path} is not built; run make setup')
    return path


def wait_for(condition, deadline_s=DEFAULT_DEADLINE_S, interval_s=0.05, what='condition'):
    """Poll condition() until it returns a truthy value; return it or fail after deadline_s."""
    end = time.monotonic() + deadline_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > end:
            raise TimeoutError(f'timed out after {deadline_s:.0f} s waiting for {what}')
        time.sleep(interval_s)


class Proc:
    """A child process whose output lines are collected by a reader thread."""

    def __init__(self, argv, env, name):
        self.name = name
        self.lines = []
        self._lock = threading.Lock()
        self.popen = subprocess.Popen(
            [str(a) for a in argv], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL, text=True, bufsize=1, start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self.popen.stdout:
            with self._lock:
                self.lines.append(line.rstrip('\n'))

    def output(self):
        with self._lock:
            return list(self.lines)

    def text(self):
        return '\n'.join(self.output())

    def wait_line(self, needle, deadline_s=DEFAULT_DEADLINE_S):
        """Wait until a line containing needle was printed; return that line."""
        def found():
            return next((ln for ln in self.output() if needle in ln), None)
        try:
            return wait_for(found, deadline_s, what=f'{self.name} to print {needle!r}')
        except TimeoutError as err:
            raise TimeoutError(f'{err}\n--- {self.name} output ---\n{self.text()}') from None

    def signal(self, sig):
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, sig)

    def stop(self, timeout_s=20.0):
        """SIGINT, then SIGKILL if it does not exit; return the exit code."""
        if self.popen.poll() is None:
            self.signal(signal.SIGINT)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.signal(signal.SIGKILL)
                self.popen.wait(timeout_s)
        self._reader.join(timeout_s)
        return self.popen.returncode


class Launcher:
    """Starts processes in one ROS domain and kills all of them at teardown."""

    def __init__(self, domain_id, tmp_path):
        self.domain_id = domain_id
        self.tmp_path = tmp_path
        self.procs = []

    def env(self, extra=None):
        """Return the robot's discovery settings (guide_bringup.middleware) in this domain.

        Fast DDS runs its default transports here: with the robot's profile (16 MB shared
        memory) the virtual-human closed loop of test_closed_loop_ros came out 0.63-3.36x
        its offline path error over five runs, against 0.56-1.15x over three without it
        (not understood yet); tests of the full-resolution depth pass middleware_env() as
        env, with the profile.
        """
        env = without_profile(dict(os.environ))
        env.update(middleware_env(profile=False))
        env['ROS_DOMAIN_ID'] = str(self.domain_id)
        env['PYTHONUNBUFFERED'] = '1'
        env['RCUTILS_COLORIZED_OUTPUT'] = '0'
        env['ROS_LOG_DIR'] = str(self.tmp_path / 'ros_log')
        env['PYTHONPATH'] = os.pathsep.join(
            [str(REPO / 'tests')] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
        env.update(extra or {})
        return env

    def run_node(self, package, name, params=None, args=(), env=None):
        """Start an installed node with `-p name:=value` parameter overrides."""
        argv = [executable(package, name), *args]
        if params:
            argv += ['--ros-args'] + [x for k, v in params.items() for x in ('-p', f'{k}:={v}')]
        return self._start(argv, env, name)

    def run_python(self, script, *args, env=None):
        return self._start([sys.executable, script, *args], env, pathlib.Path(script).stem)

    def _start(self, argv, env, name):
        proc = Proc(argv, self.env(env), name)
        self.procs.append(proc)
        return proc

    def close(self):
        for proc in reversed(self.procs):
            proc.stop()
