"""The haptic loop renders the spring, and any exit leaves zero force and grip released."""

import time

import numpy as np
import pytest

from guide_drivers.omega7.device import SimulatedOmega7
from guide_drivers.omega7.haptic_loop import HapticLoop
from guide_drivers.omega7.spring import Spring2D


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class BrokenAfter(SimulatedOmega7):
    """Raises a plain error (not a device error) after n position reads."""

    def __init__(self, n, error):
        super().__init__()
        self.n, self.error_to_raise = n, error
        self.forces = []

    def position_m(self):
        self.n -= 1
        if self.n < 0:
            raise self.error_to_raise
        return super().position_m()

    def set_force(self, force_n):
        self.forces.append(np.asarray(force_n, dtype=float))
        super().set_force(force_n)


def test_steps_render_the_spring_and_sample_the_users_push():
    clock = FakeClock()
    dev = SimulatedOmega7(clock=clock)
    dev.open()
    dev.set_hand([3.0, 1.0, 0.0])
    loop = HapticLoop(dev, Spring2D(), 1000.0)
    for _ in range(3000):
        clock.t += 0.001
        loop.step()
    p, force, saturated, gripped = loop.sample()
    assert force == pytest.approx([3.0, 1.0], abs=0.05)
    assert not saturated and gripped and loop.loops == 3000


@pytest.mark.parametrize('error', [ValueError('bad shape'), ZeroDivisionError(),
                                   KeyError('x')])
def test_any_exception_ends_the_loop_with_zero_force_grip_released_and_the_error(error):
    dev = BrokenAfter(50, error)
    dev.open()
    loop = HapticLoop(dev, Spring2D(), 500.0).start()
    deadline = time.monotonic() + 10.0
    while loop.alive and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not loop.alive and loop.error is error
    assert type(error).__name__ in loop.describe_error()
    assert np.all(dev.forces[-1] == 0.0), 'forces off'
    assert loop.sample()[3] is False, 'a dead loop does not say gripped'
    loop.stop()


def test_an_injected_fault_ends_a_running_loop():
    dev = SimulatedOmega7()
    dev.open()
    loop = HapticLoop(dev, Spring2D(), 500.0).start()
    loop.inject = RuntimeError('injected')
    deadline = time.monotonic() + 10.0
    while loop.alive and time.monotonic() < deadline:
        time.sleep(0.01)
    assert 'injected' in loop.describe_error()
    loop.stop()
