"""The Omega.7's spring loop: the spring law at a fixed rate in its own thread.

Any exit of the loop, a device error or any other exception, leaves the
device at zero force and the loop marked dead with its error, so the node can
report it (ERROR), stop publishing a frozen force and let go of the grip
heartbeat, which stops the base.
"""

import threading
import time

import numpy as np

from guide_drivers.omega7.spring import Spring2D


class HapticLoop:
    """One step() per period in a thread; the latest sample under a lock."""

    def __init__(self, device, spring: Spring2D, rate_hz: float):
        self.device = device
        self.spring = spring
        self.period_s = 1.0 / rate_hz
        self._lock = threading.Lock()
        self._sample = (np.zeros(3), np.zeros(2), False, True)
        self.error = None
        """The exception that ended the loop; None while it runs."""
        self.loops = 0
        self.inject = None
        """An exception the next step raises (tests of the failure path)."""
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='haptic', daemon=True)

    def start(self):
        self._thread.start()
        return self

    @property
    def alive(self) -> bool:
        return self._thread.is_alive() and self.error is None

    def describe_error(self) -> str:
        err = self.error
        return '' if err is None else f'{type(err).__name__}: {err}'

    def sample(self):
        """(position m, user force N, saturated, gripped) of the latest loop."""
        with self._lock:
            return self._sample

    def step(self):
        """Read the handle, render the spring force, read the grip button."""
        if self.inject is not None:
            raise self.inject
        sample = self.device.haptic_step(self.spring)
        gripped = bool(self.device.button())
        p = sample.position_m
        with self._lock:
            self._sample = (p, self.spring.user_force(p), sample.saturated, gripped)
            self.loops += 1

    def _run(self):
        next_t = time.monotonic()
        try:
            while not self._stop.is_set():
                self.step()
                next_t += self.period_s
                delay = next_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_t = time.monotonic()
        except BaseException as err:  # any exit is a fault: forces off, reported by the node
            self.error = err
            try:
                self.device.set_force([0.0, 0.0, 0.0])
            except Exception:
                pass
            with self._lock:
                p, force, saturated, _ = self._sample
                self._sample = (p, force, saturated, False)

    def stop(self):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(1.0)
