"""hppn_node as its own process: steps every 250 ms on live inputs, flags stale ones."""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Path
import numpy as np
import pytest
from sensor_msgs.msg import Image
import torch

from guide_common.ros_util import SENSOR_QOS
from guide_drivers.xtion.depth_render import render_depth
from guide_hppn import checkpoint
from guide_hppn.vae import VAE, VaeConfig
from guide_msgs.msg import EpisodeEvent, HppnState, WheelCommand
from helpers.procs import wait_for


def start_node(launcher, models, **extra):
    params = {'hppn_checkpoint': str(models['hppn']), 'vae_checkpoint': str(models['vae'])}
    params.update(extra)
    return launcher.run_node('guide_hppn', 'hppn_node', params=params)


BAD_IMAGE_REPEAT = 6
"""Depth ticks (0.25 s) each malformed kind is sent in a row: 1.5 s, longer than the node's
1 s diagnostic period, so every kind is the last refusal of some diagnostic (cycling one
image a tick, six kinds at 4 Hz sampled at 1 Hz can alias onto only three of them)."""


class Inputs:
    """Feeds wheel commands and handle forces at 10 Hz and depth images at 4 Hz."""

    def __init__(self, probe):
        self.send_cmd = True
        self.wheels = (4.0, 3.5)
        self.bad_images = []
        self._next_bad = 0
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
        if self.send_cmd:
            self.cmd.publish(WheelCommand(left_wheel_radps=self.wheels[0],
                                          right_wheel_radps=self.wheels[1]))
        wrench = WrenchStamped()
        wrench.wrench.force.x = -3.0
        self.force.publish(wrench)

    def _tick_depth(self):
        if self.bad_images:
            kind = (self._next_bad // BAD_IMAGE_REPEAT) % len(self.bad_images)
            self.depth.publish(self.bad_images[kind])
            self._next_bad += 1
        elif self.send_depth:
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
        models['hppn'] = tmp_path / 'nothing.pt'   # refused by the start-up validation
        expected = f"hppn_checkpoint must be an existing file (got '{models['hppn']}')"
    node = start_node(launcher, models)
    assert node.popen.wait(60) == 1
    assert expected in node.text()


def bad_images(good: Image):
    """One malformed depth image of each kind, with the words the node's refusal uses.

    Each is small (at most one row of data): the node judges the header before the data
    (live.depth_image), and a best-effort message of 0.6-1.2 MB is the one a loaded
    machine drops, which left a kind never refused within the deadline (under two test
    workers, 2 of 4 runs).
    """
    row = bytes(good.data)[:1280]
    return {
        '1280 data bytes': Image(height=480, width=640, encoding='16UC1', step=1280,
                                 data=row),
        'size 320 x 240': Image(height=240, width=320, encoding='16UC1', step=640,
                                data=row[:640]),
        'big-endian': Image(height=480, width=640, encoding='16UC1', step=1280, is_bigendian=1,
                            data=row),
        'row step': Image(height=480, width=640, encoding='16UC1', step=1300, data=row),
        ' 0 data bytes': Image(height=480, width=640, encoding='16UC1', step=1280, data=b''),
        'encoding': Image(height=480, width=640, encoding='32FC1', step=2560, data=row),
    }


def diag_values(array):
    return [(s.message, {kv.key: kv.value for kv in s.values}) for s in array.status
            if s.name.endswith('hppn')]


def test_the_node_survives_malformed_depth_and_stale_commands(launcher, probe, tiny_models):
    states = probe.record(HppnState, 'hppn/state')
    diagnostics = probe.record(DiagnosticArray, '/diagnostics')
    node = start_node(launcher, tiny_models)
    node.wait_line('stepping every 0.25 s')
    inputs = Inputs(probe)
    probe.wait_subscribers(inputs.depth)
    first = probe.wait_message('hppn/state', lambda m: not m.depth_stale and not m.action_stale)

    # A stream of malformed images only: each refused and counted, depth stale, the node lives.
    kinds = bad_images(inputs.image)
    inputs.bad_images = list(kinds.values())
    mark = len(states)
    probe.wait_message('hppn/state', lambda m: m.depth_stale and not m.force_stale, after=mark)

    def refusals_seen():
        seen = {v.get('last_depth_refusal', '') for a in diagnostics for _, v in diag_values(a)}
        return all(any(kind in text for text in seen) for kind in kinds)
    wait_for(refusals_seen, what='a diagnostic naming each kind of refused depth image')
    wait_for(lambda: any(int(v.get('depth_refused', 0)) >= 2 * len(kinds)
                         for a in diagnostics for _, v in diag_values(a)),
             what='the refusals counted in diagnostics')
    assert any('stale input: depth' in msg and 'refused depth image' in msg
               for a in diagnostics for msg, _ in diag_values(a))
    assert node.popen.poll() is None, f'hppn_node died:\n{node.text()}'
    node.wait_line('refused depth #')
    stale = [m for m in states[mark:] if m.depth_stale]
    assert stale and all(np.all(np.isfinite(m.hidden)) for m in stale)

    # Good images again: the node steps on them as fresh depth.
    inputs.bad_images = []
    mark = len(states)
    fresh = probe.wait_message('hppn/state', lambda m: not m.depth_stale, after=mark)
    probe.wait_message('hppn/state', lambda m: m.step > fresh.step + 4 and not m.depth_stale,
                       after=mark)
    assert fresh.step > first.step

    # No wheel command for more than two steps: the action is stale (the driver has stopped).
    inputs.send_cmd = False
    mark = len(states)
    probe.wait_message('hppn/state', lambda m: m.action_stale, after=mark)
    wait_for(lambda: any('stale input: action' in msg for a in diagnostics
                         for msg, _ in diag_values(a)), what='a stale-action diagnostic')
    inputs.send_cmd = True
    probe.wait_message('hppn/state', lambda m: not m.action_stale, after=len(states))

    # A command the driver would refuse is refused and counted here too.
    inputs.wheels = (40.0, 3.5)  # beyond the contract's 10 rad/s refusal
    wait_for(lambda: any(int(v.get('command_refused', 0)) > 0 for a in diagnostics
                         for _, v in diag_values(a)), what='a refused command in diagnostics')
    node.wait_line('limit 10.0 rad/s); taken as a stop')
    assert node.popen.poll() is None, f'hppn_node died:\n{node.text()}'
