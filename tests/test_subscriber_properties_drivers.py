"""Property tests of the drivers' subscriber cores with generated messages (issue 28).

stella_b2_driver (wheel_cmd, handle/grip): command.stamp_age_s and StellaB2Driver on an
in-memory B2; omega7_spring's simulated handle (sim/hand_force, sim/hand_grip,
sim/haptic_fault): SimulatedOmega7 and HapticLoop on a hand-driven clock; xtion_depth's
simulated camera (sim/person_pose): SimulatedXtion. No exception escapes, nothing
non-finite reaches a topic, a bad message ends in the node's safe state with its
cause, and the next good message is served.
"""

import math

from geometry_msgs.msg import Point, Pose, PoseStamped, Vector3, Wrench, WrenchStamped
from hypothesis import example, given
from hypothesis import strategies as st
import numpy as np
import pytest

from guide_common import command
from guide_common.command import CommandLimits, CommandRefused, judge_command
from guide_common.geometry import yaw_of_quaternion
from guide_drivers.omega7.device import MAX_HAND_FORCE_N, SimulatedOmega7
from guide_drivers.omega7.haptic_loop import HapticLoop
from guide_drivers.omega7.spring import Spring2D
from guide_drivers.stella_b2 import protocol
from guide_drivers.stella_b2.causes import Cause
from guide_drivers.stella_b2.driver import DriverConfig, StellaB2Driver
from guide_drivers.stella_b2.health import HealthConfig
from guide_drivers.stella_b2.protocol import BaseState, FrameDecoder
from guide_drivers.stella_b2.safety import REFUSAL_CAUSES
from guide_drivers.stella_b2.units import wheel_to_cv
from guide_drivers.xtion.depth_render import CameraModel
from guide_drivers.xtion.device import SimulatedXtion
from guide_msgs.msg import WheelCommand
from helpers.msg_strategies import finite, fuzz, poses_stamped, wheel_commands, wrenches

NOW_S = 1_700_000_000.0
"""The receiver's ROS clock in the driver tests, s (stamps are drawn around it)."""


class MemoryB2:
    """A B2 controller in memory: answers each request at once, keeps the wheels' CVs."""

    timeout = 0.0

    def __init__(self):
        self._replies = bytearray()
        self._decoder = FrameDecoder()
        self.cv = (0, 0)
        self.counts = [0, 0]

    @property
    def in_waiting(self):
        return len(self._replies)

    def reset_input_buffer(self):
        self._replies.clear()

    def flush(self):
        pass

    def close(self):
        pass

    def read(self, n):
        out = bytes(self._replies[:n])
        del self._replies[:n]
        return out

    def write(self, data):
        for payload in self._decoder.feed(data):
            cmd = protocol.parse_command(payload)
            if cmd.name == 'CSTOP':
                self.cv = (0, 0)
                continue
            if cmd.name == 'CV':
                self.cv = (cmd.right_cv, cmd.left_cv)
            self.counts = [c + 10 * v for c, v in zip(self.counts, self.cv)]
            state = BaseState.RUNNING if any(self.cv) else BaseState.NORMAL
            self._replies += (protocol.state_reply(state) if cmd.name == 'GSTATE' else
                              protocol.encoder_reply(*self.counts,
                                                     state if cmd.name == 'CV' else None))


LIMITS = CommandLimits(command_timeout_s=0.5, stamp_tolerance_s=0.1)


def b2_driver(grip_check=False):
    """Return a driver connected to a MemoryB2, its link trusted (the gate open but grip)."""
    port = MemoryB2()
    config = DriverConfig(limits=LIMITS, reply_timeout_s=0.005, grip_check=grip_check,
                          health=HealthConfig(recover_exchanges=1))
    logs = []
    driver = StellaB2Driver(config, lambda level, text, cause: logs.append((level, cause)),
                            open_port=lambda *_: port, supervise=None)
    assert driver.connect(0.0)
    driver.tick(0.05)
    return driver, port, logs


def age_of(msg):
    stamp = msg.header.stamp
    return command.stamp_age_s(int(NOW_S * 1e9), stamp.sec, stamp.nanosec)


def good_command(driver, t):
    return driver.command(2.0, 2.5, 0.0, t, 0.01)


@fuzz(80)
@given(st.lists(wheel_commands(now_s=NOW_S), min_size=1, max_size=6))
@example([WheelCommand()])  # all zero, stamped 0: stale
def test_stella_b2_driver_stops_on_every_refused_wheel_cmd_and_takes_the_next_good_one(msgs):
    """wheel_cmd: the base runs only on an accepted command, as the contract clamps it.

    A refused one stops it with the contract's cause, and the next good command
    drives it again.
    """
    driver, port, logs = b2_driver()
    t = 0.1
    for msg in msgs:
        age = age_of(msg)
        assert math.isfinite(age), 'any int32/uint32 stamp has an age'
        decision = driver.command(msg.left_wheel_radps, msg.right_wheel_radps, msg.stop_degree,
                                  t, age)
        try:
            verdict = judge_command(msg.left_wheel_radps, msg.right_wheel_radps,
                                    msg.stop_degree, LIMITS, age)
        except CommandRefused as err:
            assert decision.refused and decision.cause is REFUSAL_CAUSES[err.refusal]
            assert driver.condition()[0] is decision.cause
            assert logs[-1][1] is decision.cause
            verdict = None
        if verdict is None or verdict.stop:
            assert not decision.move and port.cv == (0, 0), 'stopped'
        else:
            assert decision.move and (decision.left_radps, decision.right_radps) == (
                verdict.left_radps, verdict.right_radps)
            gear, cap = driver.config.geometry.gear_ratio, driver._limit_cv
            assert port.cv == (wheel_to_cv(verdict.right_radps, gear, 1, cap),
                               wheel_to_cv(verdict.left_radps, gear, 1, cap))
            assert finite(decision.left_radps, decision.right_radps)
        assert finite(driver.odometry.pose.x_m, driver.odometry.pose.y_m,
                      driver.odometry.pose.theta_rad, *driver.wheel_radps)
        t += 0.05
    after = good_command(driver, t)
    assert after.move and not after.refused and port.cv != (0, 0)


@fuzz(60)
@given(st.lists(st.tuples(st.sampled_from(('grip', 'command', 'silence')), st.booleans()),
                max_size=12))
def test_stella_b2_driver_moves_only_on_a_fresh_grip_and_recovers_when_it_is_back(events):
    """handle/grip: the base moves only while the last heartbeat, a recent one, said held.

    A release or silence stops it with the grip cause; a grip back and a fresh
    command drive it again.
    """
    driver, port, _ = b2_driver(grip_check=True)
    t, last_grip = 0.1, None
    for kind, value in events:
        if kind == 'grip':
            driver.grip(value, t)
            last_grip = (value, t)
        elif kind == 'silence':
            t += 0.2
            driver.tick(t)
        else:
            decision = good_command(driver, t)
            held = last_grip is not None and last_grip[0] and \
                t - last_grip[1] <= driver.config.grip_timeout_s
            assert decision.move == held
            if not held:
                assert port.cv == (0, 0) and decision.cause.group == 'grip'
        t += 0.05
    driver.grip(True, t)
    assert good_command(driver, t + 0.01).move and port.cv != (0, 0)


def test_a_wheel_cmd_stamp_with_a_negative_sec_is_stale_not_an_exception():
    """A negative sec made rclpy's Time raise ValueError, which ended stella_b2_driver."""
    assert command.stamp_age_s(10 ** 9, -1, 0) == 2.0
    assert command.stamp_age_s(0, 2 ** 31 - 1, 2 ** 32 - 1) < 0
    driver, port, _ = b2_driver()
    decision = driver.command(2.0, 2.0, 0.0, 0.1, command.stamp_age_s(10 ** 18, -2 ** 31, 0))
    assert decision.refused and decision.cause is Cause.STALE_COMMAND and port.cv == (0, 0)


# --- omega7_spring, simulated handle -------------------------------------------------------
class Handle:
    """The sim backend of omega7_spring as its callbacks drive it, on a hand-driven clock."""

    def __init__(self):
        self.t = 0.0
        self.device = SimulatedOmega7(clock=lambda: self.t)
        self.device.open()
        self.spring = Spring2D()
        self.loop = HapticLoop(self.device, self.spring, 1000.0)
        self.gripped = True

    def run(self, periods):
        for _ in range(periods):
            self.t += 0.001
            self.loop.step()
        return self.loop.sample()

    def on_hand(self, msg):
        f = msg.wrench.force
        return self.device.set_hand([f.x, f.y, f.z], self.gripped)

    def on_grip(self, held):
        self.gripped = held
        if not held:
            self.device.set_hand([0.0, 0.0, 0.0], False)


PUSH = WrenchStamped()
PUSH.wrench.force.x = 5.0


@fuzz(40)
@given(st.lists(st.one_of(wrenches(), st.booleans()), min_size=1, max_size=5))
@example([WrenchStamped()])
@example([WrenchStamped(wrench=Wrench(force=Vector3(x=math.nan)))])  # was NaN for good
def test_omega7_sim_handle_never_publishes_a_non_finite_force_and_follows_the_next_push(msgs):
    """sim/hand_force, sim/hand_grip: handle/force and handle/position stay finite.

    What they publish (the loop's sample) stays in the workspace; a non-finite or
    huge push is refused with its reason; a later good push moves the handle as a
    push should.
    """
    handle = Handle()
    bound = handle.spring.k_npm * handle.device.workspace_m * math.sqrt(2) + 1e-9
    for msg in msgs:
        if isinstance(msg, bool):
            handle.on_grip(msg)
        else:
            f = msg.wrench.force
            refusal = handle.on_hand(msg)
            bad = not finite(f.x, f.y, f.z) or math.hypot(f.x, f.y, f.z) > MAX_HAND_FORCE_N
            assert bool(refusal) == bad
            if bad:
                assert 'refused hand force' in refusal and handle.device.hand_force_n.tolist() \
                    == [0.0, 0.0, 0.0]
        p, force, _, _ = handle.run(30)
        assert finite(p, force), 'handle/position and handle/force are finite'
        assert np.all(np.abs(p) <= handle.device.workspace_m) and np.hypot(*force) <= bound
    handle.on_grip(True)
    handle.device.set_hand([0.0, 0.0, 0.0])
    handle.run(300)
    assert handle.on_hand(PUSH) == ''
    _, force, _, gripped = handle.run(500)
    assert gripped and 4.0 < force[0] < 6.0 and abs(force[1]) < 0.5


@fuzz(15)
@given(st.one_of(st.text(max_size=30), st.sampled_from(('', 'x' * 100_000, '\0', '\udcff'))))
def test_omega7_haptic_fault_text_ends_the_loop_with_forces_off_and_grip_released(text):
    """sim/haptic_fault: any text (empty, huge, odd) ends the haptic loop as a fault.

    The node's safe state follows: forces off, grip false, the error described.
    """
    handle = Handle()
    handle.run(5)
    handle.device.set_force([3.0, 0.0, 0.0])
    handle.loop.inject = RuntimeError(text or 'injected haptic fault')
    handle.loop.start()
    handle.loop.stop()
    assert not handle.loop.alive and handle.loop.sample()[3] is False
    assert handle.device._device_force.tolist() == [0.0, 0.0, 0.0]
    assert handle.loop.describe_error().startswith('RuntimeError: ')


# --- xtion_depth, simulated camera ---------------------------------------------------------
CAMERA = CameraModel(width_px=40, height_px=30)
BEHIND = PoseStamped()
BEHIND.pose.position.x, BEHIND.pose.orientation.w = -0.7, 1.0


def person_in_view(image):
    return int(np.count_nonzero((image > 0) & (image < 1200)))


@pytest.mark.filterwarnings('ignore::RuntimeWarning')  # the renderer's, on 1e308 poses
@fuzz(30)
@given(st.lists(poses_stamped(), min_size=1, max_size=3))
@example([PoseStamped(pose=Pose(position=Point(x=math.nan)))])
def test_xtion_sim_renders_a_valid_depth_image_for_any_person_pose(msgs):
    """sim/person_pose: every image published is uint16 mm of the camera's size.

    No exception escapes the renderer; a non-finite pose is refused with its reason
    and shows nobody; the next good pose shows the person again.
    """
    camera = SimulatedXtion(CAMERA, seed=0)
    camera.open()
    for msg in msgs:
        p = msg.pose.position
        yaw = yaw_of_quaternion(msg.pose.orientation)
        refusal = camera.set_person(p.x, p.y, yaw)
        assert bool(refusal) == (not finite(p.x, p.y, yaw))
        image = camera.read_mm()
        assert image.dtype == np.uint16 and image.shape == (CAMERA.height_px, CAMERA.width_px)
        if refusal:
            assert 'refused person pose' in refusal and person_in_view(image) == 0
    p = BEHIND.pose.position
    assert camera.set_person(p.x, p.y, yaw_of_quaternion(BEHIND.pose.orientation)) == ''
    assert person_in_view(camera.read_mm()) > 50
