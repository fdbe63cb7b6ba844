"""The person check over DDS: the camera loses the person, the controller says so and slows.

The HPPN world (virtual_human, hppn_node on its latents) with a simulated Xtion beside it
whose person the test places (sim/person_pose, base_link): where the HPPN says the person
is, then 5 m to the side (out of view), then back. policy_controller runs a hand-built G
Only that drives both wheels at the range's middle (3.75 rad/s) and never stops by itself.
With the person where the HPPN puts them the check trusts the estimate; out of view it
must report "not seen" at WARN on /diagnostics within NOT_SEEN_S and guide slower (the
mean wheel speed at most person_slow_mean_radps) with the episode still running; back in
view, trusted again at OK.
"""

import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from test_closed_loop_ros import Timed, _logs, start_moving, virtual_human_graph

from guide_hppn import checkpoint
from guide_hppn.checks import check_pair
from guide_msgs.msg import EpisodeEvent, HppnState, WheelCommand
from guide_policy import linear_policy
from guide_policy.person_trust import TrustConfig
from guide_policy.policy import save_linear
from guide_policy.train_policy import TrainPolicyConfig, start_bank
from helpers.procs import wait_for

DEPTH_PX = {'width_px': 320, 'height_px': 240}
NOT_SEEN_S = 0.25 + 0.25 + 0.5
"""Person out of view -> the WARN diagnostic: the camera's next frame (4 Hz), the next HPPN
state it is judged with (4 Hz), + 0.5 s for DDS and a loaded machine."""
AWAY = (-0.7, 5.0, 0.0)
"""The person 5 m to the side, base_link: out of the backward camera's view."""
GOAL_M = 15.0
"""A straight goal this long (about 50 s at the guide's 0.3 m/s, under max_steps): no stage
of a slow run finds the episode ended by its goal."""
MAX_STEPS = 400


@pytest.fixture(scope='module')
def forward_graph(tiny_models, tmp_path_factory):
    """Return the tiny models, the recorded starts and a guide at 3.75 rad/s never stopping."""
    hppn_ckpt = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    path = tmp_path_factory.mktemp('forward') / 'policy.pt'
    save_linear(path, linear_policy.flatten(np.zeros((3, 176)), np.array([0.0, 0.0, -5.0])),
                {'train': {'reward': 'hand_built'}}, data={'hppn_sha256': hppn_ckpt['sha256']})
    vae = check_pair(tiny_models['hppn'], tiny_models['vae']).vae.model
    bank, _ = start_bank(TrainPolicyConfig([str(tiny_models['data'])], str(tiny_models['hppn']),
                                           str(tiny_models['vae']), ''), vae)
    return {**tiny_models, 'policy': path, 'bank': bank}


class PersonShown:
    """Publishes sim/person_pose on every hppn/state: the HPPN's person, or a fixed pose."""

    def __init__(self, probe):
        self.pub = probe.publisher(PoseStamped, 'sim/person_pose')
        self.fixed = None
        self.closed = False
        """Set when the test ends: no publishing from a callback while the probe closes."""
        self._lock = threading.Lock()
        probe.node.create_subscription(HppnState, 'hppn/state', self._on_state, 10)

    def show(self, pose):
        with self._lock:
            self.fixed = pose
        if pose is not None:
            self._publish(*pose)

    def _on_state(self, msg):
        with self._lock:
            fixed = self.fixed
        if not self.closed:
            self._publish(*(fixed or (msg.human_x_m, msg.human_y_m, msg.human_theta_rad)))

    def _publish(self, x, y, theta):
        pose = PoseStamped()
        pose.header.frame_id = 'base_link'
        pose.pose.position.x, pose.pose.position.y = float(x), float(y)
        pose.pose.orientation.z, pose.pose.orientation.w = np.sin(theta / 2), np.cos(theta / 2)
        self.pub.publish(pose)


def _policy(msg):
    return next((s for s in msg.status if s.name.endswith(': policy')), None)


def _verdict(status):
    return next((kv.value for kv in status.values if kv.key == 'person_check'), None)


def _first(diags, after_t, verdicts):
    """Return (receipt time, status) of the first policy diagnostic after after_t in verdicts."""
    return next(((t, s) for t, m in diags.since(after_t)
                 if (s := _policy(m)) and _verdict(s) in verdicts), None)


def test_a_person_out_of_the_cameras_view_is_reported_and_slows_the_guide(
        launcher, probe, forward_graph):
    cmds = Timed(probe, WheelCommand, 'wheel_cmd')
    events = Timed(probe, EpisodeEvent, 'episode')
    diags = Timed(probe, DiagnosticArray, '/diagnostics')
    shown = PersonShown(probe)
    try:
        _run(launcher, probe, forward_graph, shown, cmds, events, diags)
    finally:
        shown.closed = True


def _run(launcher, probe, forward_graph, shown, cmds, events, diags):
    launcher.run_node('guide_drivers', 'xtion_depth', params={
        'backend': 'sim', 'publish_compressed': False, **DEPTH_PX})
    shape = {'depth_width_px': DEPTH_PX['width_px'], 'depth_height_px': DEPTH_PX['height_px']}
    world, hppn, controller = virtual_human_graph(launcher, probe, forward_graph,
                                                  {**shape, 'max_steps': MAX_STEPS})
    procs = [controller, hppn, world]
    slow = TrustConfig().slow_mean_radps

    def running(stage):
        ended = [e for _, e in events.since(mark) if e.event != EpisodeEvent.START]
        assert not ended, f'the episode ended before {stage}: {ended[0]}\n{_logs(*procs)}'

    goal_pub, goal = long_goal(probe)
    mark = start_moving(goal_pub, goal, cmds, 'the episode moving', procs)
    trusted_t, trusted = wait_for(lambda: _first(diags, mark, ('trusted',)), 10.0,
                                  what='the person check trusting the estimate')
    assert trusted.level == DiagnosticStatus.OK, trusted
    fast = wait_for(lambda: next((m for _, m in cmds.since(trusted_t) if 0.5 * (
        m.left_wheel_radps + m.right_wheel_radps) > slow + 0.2), None), 5.0,
        what='a command faster than the cap while trusted')
    running('the person left the view')

    shown.show(AWAY)
    away_t = time.monotonic()
    t, status = wait_for(lambda: _first(diags, away_t, ('not_seen',)), 5.0,
                         what='the "not seen" diagnostic')
    print(f'person out of view: "not seen" at {status.level} {t - away_t:.3f} s later: '
          f'{status.message}')
    assert t - away_t <= NOT_SEEN_S, f'{t - away_t:.3f} s\n{_logs(controller)}'
    assert status.level == DiagnosticStatus.WARN and 'does not see the person' in status.message
    wait_for(lambda: len(cmds.since(t)) >= 4, 5.0, what='four commands while not seen')
    means = [0.5 * (m.left_wheel_radps + m.right_wheel_radps) for _, m in cmds.since(t)]
    running('four commands while not seen')
    assert all(0.0 < v <= slow + 1e-6 for v in means), (means, fast)

    shown.show(None)
    back_t = time.monotonic()
    t, status = wait_for(lambda: _first(diags, back_t, ('trusted',)), 5.0,
                         what='the estimate trusted again')
    print(f'person back in view: trusted {t - back_t:.3f} s later')
    assert t - back_t <= NOT_SEEN_S and status.level == DiagnosticStatus.OK, status
    running('the person came back')


def long_goal(probe):
    """Return a goal_path publisher with a subscriber, and a straight GOAL_M goal."""
    pub = probe.publisher(Path, 'goal_path')
    goal = Path()
    goal.header.frame_id = 'goal_start'
    for x in np.arange(0.0, GOAL_M + 1e-9, 0.1):
        pose = PoseStamped()
        pose.pose.position.x = float(x)
        goal.poses.append(pose)
    probe.wait_subscribers(pub)
    return pub, goal
