"""The haptic device behind the omega7_spring node: an interface and two backends.

HapticDevice is the handful of DHD calls the node needs. ForceDimensionOmega7
makes them through the forcedimension-core bindings (Force Dimension's SDK
must be installed); SimulatedOmega7 is a handle with mass and damping that a
simulated hand pushes, with the same workspace and force limit.
"""

import threading

import numpy as np

from guide_drivers import limits


class HapticDeviceError(RuntimeError):
    """The device or its SDK failed; the message carries the SDK's own text."""


class HapticDevice:
    """Interface: open/close, read the handle, command a force, read the grip button."""

    def open(self):
        raise NotImplementedError

    def position_m(self) -> np.ndarray:
        """Handle position (x forward, y left, z up) from the workspace centre, m."""
        raise NotImplementedError

    def velocity_mps(self) -> np.ndarray:
        raise NotImplementedError

    def set_force(self, force_n):
        """Command the force (x, y, z) the handle renders, N."""
        raise NotImplementedError

    def button(self) -> bool:
        """Return True while the user presses the deadman button (holds the handle)."""
        raise NotImplementedError

    def close(self):
        raise NotImplementedError


class SimulatedOmega7(HapticDevice):
    """A handle of mass mass_kg in a box workspace, pushed by hand_force_n.

    Integrates its own dynamics whenever the haptic loop reads or writes it,
    so the node's loop timing is the simulation's timing, as with a real device.
    """

    def __init__(self, mass_kg: float = 0.3, damping_nspm: float = 3.0,
                 workspace_m: float = 0.08, max_force_n: float = limits.OMEGA7_MAX_FORCE_N,
                 clock=None):
        import time

        self.mass_kg = mass_kg
        self.damping_nspm = damping_nspm
        self.workspace_m = workspace_m
        self.max_force_n = max_force_n
        self._clock = clock or time.monotonic
        self._lock = threading.Lock()
        self._p = np.zeros(3)
        self._v = np.zeros(3)
        self._device_force = np.zeros(3)
        self.hand_force_n = np.zeros(3)
        self.gripped = True
        self._t = None
        self.is_open = False

    def open(self):
        self.is_open = True
        self._t = self._clock()

    def _advance(self):
        now = self._clock()
        dt = min(now - self._t, 0.01) if self._t is not None else 0.0
        self._t = now
        steps = max(1, int(np.ceil(dt / 0.0005)))
        h = dt / steps
        for _ in range(steps):
            f = self._device_force + self.hand_force_n - self.damping_nspm * self._v
            self._v += h * f / self.mass_kg
            self._p += h * self._v
            over = np.abs(self._p) > self.workspace_m
            self._p = np.clip(self._p, -self.workspace_m, self.workspace_m)
            self._v[over] = 0.0

    def set_hand(self, force_n, gripped: bool = True):
        """Set what the simulated hand does: its force on the handle (N), whether it holds it."""
        with self._lock:
            self.hand_force_n = np.asarray(force_n, dtype=float).reshape(3) if gripped \
                else np.zeros(3)
            self.gripped = gripped

    def position_m(self):
        with self._lock:
            self._advance()
            return self._p.copy()

    def velocity_mps(self):
        with self._lock:
            return self._v.copy()

    def set_force(self, force_n):
        f = np.asarray(force_n, dtype=float)
        norm = float(np.linalg.norm(f))
        if norm > self.max_force_n:
            f = f * (self.max_force_n / norm)
        with self._lock:
            self._advance()
            self._device_force = f

    def button(self):
        return self.gripped

    def close(self):
        with self._lock:
            self._device_force = np.zeros(3)
        self.is_open = False


class ForceDimensionOmega7(HapticDevice):
    """An Omega.7 through Force Dimension's DHD SDK (forcedimension-core bindings).

    The opening sequence and the retrying stop follow ICube-Robotics'
    forcedimension_ros2 hardware interface: open, set the force limit, enable
    forces, gravity compensation on, zero force; on close, stop until it
    succeeds, then close.
    """

    def __init__(self, device_index: int = -1, max_force_n: float = limits.OMEGA7_MAX_FORCE_N,
                 stop_retries: int = 50):
        self.device_index = device_index
        self.max_force_n = max_force_n
        self.stop_retries = stop_retries
        self._dhd = None
        self._id = -1
        self._buf = None

    def _sdk(self):
        try:
            from forcedimension_core import dhd
        except ImportError as err:
            raise HapticDeviceError(
                'the Omega.7 backend needs the forcedimension-core bindings and Force '
                "Dimension's DHD SDK >= 3.14 (libdhd, libdrd) with its udev rules; "
                f'import failed: {err}') from err
        return dhd

    def _check(self, result, what):
        if result is not None and result < 0:
            raise HapticDeviceError(f'{what} failed: {self._dhd.errorGetLastStr()}')

    def open(self):
        dhd = self._dhd = self._sdk()
        self._id = dhd.open() if self.device_index < 0 else dhd.openID(self.device_index)
        if self._id < 0:
            raise HapticDeviceError(f'cannot open the Omega.7: {dhd.errorGetLastStr()}')
        self._check(dhd.setMaxForce(self.max_force_n, ID=self._id), 'setMaxForce')
        self._check(dhd.enableForce(True, ID=self._id), 'enableForce')
        self._check(dhd.setGravityCompensation(True, ID=self._id), 'setGravityCompensation')
        self._check(dhd.setForce([0.0, 0.0, 0.0], ID=self._id), 'setForce')
        self._buf = [0.0, 0.0, 0.0]

    def position_m(self):
        out = [0.0, 0.0, 0.0]
        self._check(self._dhd.getPosition(out=out, ID=self._id), 'getPosition')
        return np.array(out)

    def velocity_mps(self):
        out = [0.0, 0.0, 0.0]
        self._check(self._dhd.getLinearVelocity(out=out, ID=self._id), 'getLinearVelocity')
        return np.array(out)

    def set_force(self, force_n):
        f = [float(v) if np.isfinite(v) else 0.0 for v in force_n]
        self._check(self._dhd.setForce(f, ID=self._id), 'setForce')

    def button(self):
        return bool(self._dhd.getButton(index=0, ID=self._id))

    def close(self):
        if self._dhd is None or self._id < 0:
            return
        for _ in range(self.stop_retries):
            if self._dhd.stop(ID=self._id) >= 0:
                break
        self._dhd.close(self._id)
        self._id = -1
