"""hppn_node as its own process: steps every 250 ms on live inputs, flags stale ones."""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from sensor_msgs.msg import Image
import torch

from guide_common.ros_util import SENSOR_QOS
from guide_drivers.depth_render import render_depth
from guide_hppn import checkpoint
from guide_hppn.vae import VAE, VaeConfig
from guide_msgs.msg import EpisodeEvent, HppnState, WheelCommand
from helpers.procs import wait_for


def start_node(launcher, models, **extra):
    params = {'hppn_checkpoint': str(models['hppn']), 'vae_checkpoint': str(models['vae'])}
    params.update(extra)
    return launcher.run_node('guide_hppn', 'hppn_node', params=params)


class Inputs:
    """Feeds wheel commands and handle forces at 10 Hz and depth images at 4 Hz."""

    def __init__(self, probe):
        self.cmd = probe.publisher(WheelCommand, 'wheel_cmd')
        self.force = probe.publisher(WrenchStamped, 'handle/force')
        self.depth = probe.publisher(Image, 'camera/depth/image_raw', SENSOR_QOS)
        self.send_depth = True
        img = render_depth(-0.75, 0.1, 0.0, rng=np.random.default_rng(0))
        self.image = Image(height=480, width=640, encoding='16UC1', step=1280,
                           data=img.tobytes())
        probe.node.create_timer(0.1, self._tick)
        probe.node.create_timer(0.25, self._tick_depth)

    def _tick(self):
        self.cmd.publish(WheelCommand(left_wheel_radps=4.0, right_wheel_radps=3.5))
        wrench = WrenchStamped()
        wrench.wrench.force.x = -3.0
        self.force.publish(wrench)

    def _tick_depth(self):
        if self.send_depth:
            self.depth.publish(self.image)


def test_the_node_publishes_state_and_a_predicted_path(launcher, probe, tiny_models):
    states = probe.record(HppnState, 'hppn/state')
    paths = probe.record(Path, 'hppn/predicted_path')
    diagnostics = probe.record(DiagnosticArray, '/diagnostics')
    node = start_node(launcher, tiny_models)
    node.wait_line('stepping every 0.25 s')
    inputs = Inputs(probe)
    probe.wait_subscribers(inputs.depth)
    state = probe.wait_message('hppn/state', lambda m: not m.depth_stale and not m.force_stale)
    assert len(state.hidden) == 144 and np.all(np.isfinite(state.hidden))
    assert np.abs(np.asarray(state.hidden)).max() > 0
    assert state.human_x_m < 0, 'the person is predicted behind the robot'
    path = probe.wait_message('hppn/predicted_path', lambda m: len(m.poses) == 8)
    assert path.header.frame_id == 'hppn_episode'
    later = probe.wait_message('hppn/state', lambda m: m.step > state.step + 4)
    assert later.robot_x_m > state.robot_x_m, 'the robot part dead-reckons forward motion'

    inputs.send_depth = False
    stale = probe.wait_message('hppn/state', lambda m: m.depth_stale and not m.force_stale)
    assert np.all(np.isfinite(stale.hidden))
    wait_for(lambda: any('stale input: depth' in s.message for a in diagnostics
                         for s in a.status), what='a stale-depth diagnostic')
    assert paths

    reset = probe.publisher(EpisodeEvent, 'episode')
    probe.wait_subscribers(reset)
    reset.publish(EpisodeEvent(event=EpisodeEvent.START, episode_id=3))
    node.wait_line('episode 3 start: HPPN state reset')
    probe.wait_message('hppn/state', lambda m: m.step <= 2, after=len(states))


@pytest.mark.parametrize('problem', ['tampered', 'other_vae', 'missing'])
def test_the_node_refuses_bad_checkpoints_with_a_clear_error(launcher, tiny_models, tmp_path,
                                                             problem):
    models = dict(tiny_models)
    if problem == 'tampered':
        ckpt = torch.load(models['hppn'], weights_only=True)
        ckpt['state_dict']['human.head.bias'] += 1.0
        models['hppn'] = tmp_path / 'tampered.pt'
        torch.save(ckpt, models['hppn'])
        expected = 'SHA-256'
    elif problem == 'other_vae':
        other = VAE(VaeConfig(channels=8))
        models['vae'] = tmp_path / 'other_vae.pt'
        checkpoint.save(models['vae'], 'vae', other, {'model': other.config.as_dict()})
        expected = 'latents of another VAE'
    else:
        models['hppn'] = tmp_path / 'nothing.pt'
        expected = 'no such checkpoint'
    node = start_node(launcher, models)
    assert node.popen.wait(60) == 1
    assert expected in node.text()
