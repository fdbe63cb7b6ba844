"""The omega7_spring node with its simulated handle: push the handle, read the spring force."""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
import pytest
from std_msgs.msg import Bool

from helpers.procs import wait_for


@pytest.fixture
def omega7(launcher):
    proc = launcher.run_node('guide_drivers', 'omega7_spring', params={
        'backend': 'sim', 'haptic_rate_hz': 500.0, 'grip_check': True})
    proc.wait_line('sim Omega.7 open')
    return proc


def push(probe, x_n, y_n):
    pub = probe.publisher(WrenchStamped, 'sim/hand_force')
    probe.wait_subscribers(pub)
    msg = WrenchStamped()
    msg.wrench.force.x, msg.wrench.force.y = x_n, y_n
    pub.publish(msg)
    return pub


def test_a_push_below_saturation_reads_back_as_the_spring_force(probe, omega7):
    forces = probe.record(WrenchStamped, 'handle/force')
    wait_for(lambda: forces, what='handle/force')
    assert abs(forces[-1].wrench.force.x) < 0.1 and abs(forces[-1].wrench.force.y) < 0.1
    push(probe, 6.0, -3.0)

    def settled():
        f = forces[-1].wrench.force
        return abs(f.x - 6.0) < 0.3 and abs(f.y + 3.0) < 0.3
    wait_for(settled, what='the spring force to balance the 6 N / -3 N push')
    assert forces[-1].header.frame_id == 'handle'


def test_a_push_beyond_12_n_saturates_and_is_reported(probe, omega7):
    forces = probe.record(WrenchStamped, 'handle/force')
    diagnostics = probe.record(DiagnosticArray, '/diagnostics')
    push(probe, 20.0, 0.0)
    # The device renders at most 12 N, so the handle runs on to its workspace limit:
    # the spring (k * displacement) reads far more than 12 N.
    wait_for(lambda: forces and forces[-1].wrench.force.x > 30.0,
             what='the handle to run past the saturation point')
    wait_for(lambda: any('saturated' in s.message for a in diagnostics for s in a.status),
             what='a saturation diagnostic')


def test_the_grip_is_a_heartbeat_and_letting_go_is_reported_on_it(probe, omega7):
    grips = probe.record(Bool, 'handle/grip')
    wait_for(lambda: len(grips) >= 10 and all(g.data for g in grips),
             what='a stream of grip-true heartbeats while the hand holds')
    pub = probe.publisher(Bool, 'sim/hand_grip')
    probe.wait_subscribers(pub)
    pub.publish(Bool(data=False))
    wait_for(lambda: not grips[-1].data, what='grip false after letting go')
    n = len(grips)
    wait_for(lambda: len(grips) > n + 5, what='heartbeats keep coming while let go')
    assert not any(g.data for g in grips[n:])
    omega7.wait_line('grip lost')


def test_without_the_force_dimension_sdk_the_node_exits_with_its_error(launcher):
    proc = launcher.run_node('guide_drivers', 'omega7_spring', params={'backend': 'dhd'})
    assert proc.popen.wait(60) == 1
    assert 'DHD SDK' in proc.text()
