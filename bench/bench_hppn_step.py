"""The live HPPN step on CPU at batch 1: depth encode (VAE) + HPPN step + policy, vs 250 ms.

Also the numpy step against the torch step, and the 4,800-step rollout cost a
CMA-ES generation needs per candidate-path batch. Random weights: the cost
does not depend on training. Prints medians and ratios from one run.
"""

import json
import pathlib
import tempfile
import time

import numpy as np
import torch

from guide_common import paper
from guide_drivers.xtion.depth_render import render_depth
from guide_hppn import checkpoint
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.live import LiveHppn
from guide_hppn.vae import VAE, VaeConfig
from guide_policy import goal_paths
from guide_policy.policy import LinearGuide, Observation


def median_ms(fn, n=300, warmup=20):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def main():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    hppn = HPPN(HppnConfig()).eval()
    with tempfile.TemporaryDirectory() as tmp:  # through the strict loader, as a node does
        path = pathlib.Path(tmp) / 'hppn.pt'
        checkpoint.save(path, 'hppn', hppn, {'model': hppn.config.as_dict()})
        np_hppn = NumpyHppn.load(path)
    vae = VAE(VaeConfig()).eval()
    live = LiveHppn(np_hppn, vae)
    depth = render_depth(-0.75, 0.1, 0.1, rng=np.random.default_rng(0))
    action, force = np.array([4.0, 3.5]), np.array([-3.0, 0.2])

    live_ms = median_ms(lambda: live.step(action, force, depth, 0, 0))
    guide = LinearGuide(np.random.default_rng(0).normal(0, 0.05, paper.POLICY_PARAMS))
    guide.reset(goal_paths.place(goal_paths.user_test_paths()['curve2'][None],
                                 np.array([[-0.7, 0.0, 0.0]])))

    def live_and_policy():
        live.step(action, force, depth, 0, 0)
        guide.act(Observation(live.hidden()[None], live.pose[None], live.response[None],
                              action[None]))
    policy_ms = median_ms(live_and_policy)
    encode_ms = median_ms(lambda: live.encode(depth))
    state = np_hppn.zero_state(1)
    response = np.zeros((1, 18))
    np_ms = median_ms(lambda: np_hppn.step(action[None], response, state), n=2000)
    a_t, r_t = torch.as_tensor(action[None], dtype=torch.float32), torch.zeros(1, 18)

    def torch_step():
        with torch.no_grad():
            hppn.step(a_t, r_t, None)
    torch_ms = median_ms(torch_step, n=2000)
    batch_state = np_hppn.zero_state(512)
    batch_ms = median_ms(lambda: np_hppn.step(np.tile(action, (512, 1)), np.zeros((512, 18)),
                                              batch_state), n=100)
    period_ms = 1e3 * paper.STEP_S
    print('bench_hppn_step: CPU, batch 1, one thread, median of many calls')
    print(f'  live step (encode 640x480 depth + HPPN step): {live_ms:.2f} ms '
          f'= {live_ms / period_ms:.3%} of the {period_ms:.0f} ms control period '
          f'(target < 5 ms: {"met" if live_ms < 5 else "MISSED"})')
    print(f'  live step + the linear policy (immediate goal, 531 parameters): '
          f'{policy_ms:.2f} ms (target <= 3 ms: {"met" if policy_ms <= 3 else "MISSED"})')
    print(f'  of which the VAE encode (downsample + encoder): {encode_ms:.2f} ms')
    print(f'  HPPN step alone: numpy {np_ms * 1e3:.0f} us, torch {torch_ms * 1e3:.0f} us '
          f'(torch / numpy = {torch_ms / np_ms:.1f}x)')
    print(f'  numpy step at batch 512 (a CMA-ES population x paths): {batch_ms:.2f} ms, '
          f'{batch_ms * 1e3 / 512:.1f} us per simulated person-step')
    print(json.dumps({'live_step_ms': live_ms, 'live_step_and_policy_ms': policy_ms,
                      'vae_encode_ms': encode_ms, 'numpy_step_us': np_ms * 1e3,
                      'torch_step_us': torch_ms * 1e3, 'batch512_step_ms': batch_ms}))


if __name__ == '__main__':
    main()
