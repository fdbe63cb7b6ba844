"""The classical guide on the robot's graph over DDS, with the controller's stops.

policy_controller loads a classical-guide checkpoint (default parameters, made for the
tiny HPPN) and then reads the depth camera itself. On the simulated participant graph
(drivers, participant, hppn_node, the controller as processes) it must guide a person
along a path and stop itself there (its own stop degree), report whether it sees the
person, and stop the base as any guide does: the camera killed mid-episode (hppn_node
flags stale depth) and hppn_node killed, each within its bound with its diagnostic's
level.
"""

import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from test_closed_loop_ros import (
    STEADY_STATES,
    Timed,
    _fresh_states,
    _hppn,
    _logs,
    _metrics,
    _still,
    _wait,
    first_stop,
    goal_publisher,
    start_moving,
)

from guide_hppn import checkpoint
from guide_msgs.msg import EpisodeEvent, HppnState, WheelCommand
from guide_policy.classical import ClassicalParams, save_classical
from helpers.procs import wait_for

DEPTH_PX = {'width_px': 320, 'height_px': 240}
STALE_DEPTH_STOP_S = 0.5 + 0.25 + 0.3
"""Camera killed -> stop: hppn_node's depth turns stale after stale_steps (0.5 s), the next
HPPN step flags it (0.25 s), the controller aborts on that state; + 0.3 s for DDS and load."""
HPPN_KILLED_STOP_S = 0.5 + 0.15
"""hppn_node killed -> stop: the controller's stale state (2 steps) + one watchdog period."""


@pytest.fixture(scope='module')
def classical_policy(tiny_models, tmp_path_factory):
    hppn_ckpt = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    path = tmp_path_factory.mktemp('classical') / 'classical.pt'
    save_classical(path, ClassicalParams(), {'train': {'fit': 'defaults, for the test'}},
                   data={'hppn_sha256': hppn_ckpt['sha256']})
    return path


def _policy_status(msg):
    return next((s for s in msg.status if s.name.endswith(': policy')), None)


def test_the_classical_guide_guides_sees_the_person_and_stops_on_faults(
        launcher, probe, tiny_models, classical_policy):
    odom = Timed(probe, Odometry, 'odom')
    cmds = Timed(probe, WheelCommand, 'wheel_cmd')
    states = Timed(probe, HppnState, 'hppn/state')
    events = Timed(probe, EpisodeEvent, 'episode')
    human = Timed(probe, PoseStamped, 'mocap/human')
    diags = Timed(probe, DiagnosticArray, '/diagnostics')
    launcher.run_node('guide_drivers', 'stella_b2_driver', params={'backend': 'sim'})
    launcher.run_node('guide_drivers', 'omega7_spring', params={
        'backend': 'sim', 'haptic_rate_hz': 500.0, 'fast_rate_hz': 0.0})
    camera_params = {'backend': 'sim', 'publish_compressed': False, **DEPTH_PX}
    camera = launcher.run_node('guide_drivers', 'xtion_depth', params=camera_params)
    launcher.run_node('guide_sim', 'participant', params={'participant_index': 2})
    shape = {'depth_width_px': DEPTH_PX['width_px'], 'depth_height_px': DEPTH_PX['height_px']}
    hppn = _hppn(launcher, tiny_models, **shape)
    controller = launcher.run_node('guide_policy', 'policy_controller', params={
        'policy_checkpoint': str(classical_policy), 'hppn_checkpoint': str(tiny_models['hppn']),
        **shape})
    hppn.wait_line('stepping every', 60.0)
    controller.wait_line('waiting for a goal', 60.0)
    _wait(lambda: _fresh_states(states, 0.0, 4), 60.0, 'hppn/state on fresh depth and force',
          launcher.procs)

    # A path guided to its end: the classical guide's own stop, the person seen.
    mark = time.monotonic()
    result = _metrics(launcher.run_node('guide_policy', 'send_goal', args=['straight']))
    print(f'classical guide, participant graph, straight: {result}')
    assert result['event'] == 'STOP' and 'policy stop' in result['reason'], (
        f'{result}\n{_logs(controller, hppn)}')
    walked = [m.pose.position for _, m in human.since(mark)]
    far = max(np.hypot(p.x - walked[0].x, p.y - walked[0].y) for p in walked)
    assert far > 2.5, f'the person walked only {far:.2f} m'
    seen = [kv.value for _, m in diags.since(mark) if (s := _policy_status(m))
            for kv in s.values if kv.key == 'person_seen']
    assert seen and seen.count('True') >= 0.8 * len(seen), seen
    stop_t = time.monotonic()
    wait_for(lambda: _still(odom, stop_t), 10.0, what='the base at rest after the STOP')

    # The camera killed mid-episode: the HPPN steps on stale depth, the controller aborts.
    goal_pub, goal = goal_publisher(probe)
    mark = start_moving(goal_pub, goal, cmds, 'the second episode moving', [controller, hppn])
    camera.signal(signal.SIGKILL)
    killed = time.monotonic()
    stop = first_stop(cmds, killed, 'a stop after the camera was killed')
    print(f'camera killed: stop {stop - killed:.3f} s after the kill')
    assert stop - killed <= STALE_DEPTH_STOP_S
    abort = next((e for _, e in events.since(mark) if e.event == EpisodeEvent.ABORT), None)
    assert abort is not None and 'stale input: depth' in abort.reason, abort
    warned = wait_for(lambda: next((s for _, m in diags.since(killed)
                                    if (s := _policy_status(m)) and 'depth' in s.message), None),
                      5.0, what="the controller's diagnostic of the stale depth")
    assert warned.level == DiagnosticStatus.WARN, warned
    wait_for(lambda: _still(odom, stop), 3.0, what='the base at rest after the stop')

    # The camera back, then hppn_node killed mid-episode: the controller's watchdog stop.
    restarted = time.monotonic()
    launcher.run_node('guide_drivers', 'xtion_depth', params=camera_params)
    _wait(lambda: _fresh_states(states, restarted, STEADY_STATES), 60.0, 'fresh depth again',
          [hppn])
    mark = start_moving(goal_pub, goal, cmds, 'the third episode moving', [controller, hppn])
    hppn.signal(signal.SIGKILL)
    killed = time.monotonic()
    last_state = max(t for t, _ in states.since(mark))
    stop = first_stop(cmds, killed, 'a stop after hppn_node was killed')
    print(f'hppn_node killed: stop {stop - last_state:.3f} s after the last state')
    assert stop - last_state <= HPPN_KILLED_STOP_S
    stale = wait_for(lambda: next((s for _, m in diags.since(killed)
                                   if (s := _policy_status(m)) and 'older than' in s.message),
                                  None), 5.0, what="the controller's stale-state diagnostic")
    assert stale.level == DiagnosticStatus.WARN, stale
    wait_for(lambda: _still(odom, stop), 3.0, what='the base at rest after the stop')
