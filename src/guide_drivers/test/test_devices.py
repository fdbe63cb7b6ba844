"""The simulated devices behave like the real ones; the real backends fail with clear errors."""

import numpy as np
import pytest

from guide_drivers.omega7.device import ForceDimensionOmega7, HapticDeviceError, SimulatedOmega7
from guide_drivers.spring import Spring2D
from guide_drivers.xtion.device import DepthDeviceError, OpenNI2Xtion


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_simulated_handle_settles_where_the_spring_balances_the_hand():
    clock = FakeClock()
    dev = SimulatedOmega7(clock=clock)
    spring = Spring2D()
    dev.open()
    dev.set_hand([4.0, -2.0, 0.0])
    for _ in range(3000):
        clock.t += 0.001
        p = dev.position_m()
        dev.set_force(spring.rendered_force(p, dev.velocity_mps())[0])
    assert spring.user_force(dev.position_m()) == pytest.approx([4.0, -2.0], abs=0.05)


def test_simulated_handle_caps_the_device_force_and_stops_at_the_workspace():
    clock = FakeClock()
    dev = SimulatedOmega7(clock=clock, workspace_m=0.08)
    dev.open()
    dev.set_hand([30.0, 0.0, 0.0])
    for _ in range(3000):
        clock.t += 0.001
        dev.set_force(Spring2D().rendered_force(dev.position_m())[0])
    assert dev.position_m()[0] == pytest.approx(0.08)
    dev.set_hand([0.0, 0.0, 0.0], gripped=False)
    assert not dev.button()


def test_force_dimension_backend_names_the_missing_sdk():
    with pytest.raises(HapticDeviceError, match='DHD SDK'):
        ForceDimensionOmega7().open()


def test_openni_backend_fails_clearly_without_a_device_or_library(tmp_path):
    with pytest.raises(DepthDeviceError) as err:
        OpenNI2Xtion(library_path=str(tmp_path)).open()
    assert 'openni' in str(err.value).lower()


def test_simulated_xtion_sees_nobody_until_a_pose_arrives():
    from guide_drivers.xtion.device import SimulatedXtion

    cam = SimulatedXtion(seed=0)
    empty = cam.read_mm()
    cam.set_person(-0.8, 0.0, 0.0)
    person = cam.read_mm()
    assert ((empty > 0) & (empty < 1200)).sum() == 0
    assert ((person > 0) & (person < 1200)).sum() > 10000
    assert np.any(person != empty)
