"""Bench: VAE training steps per second at the demo's batch, against a float32 GEMM floor.

A step is what train_vae takes (guide_hppn.training.fit over a Stage: the loss on a
batch of 64 frames of 60 x 80, backward, Adam), timed on random frames (the cost does
not depend on them), best of REPEATS runs of STEPS steps after WARMUP. The floor is the
step's convolution arithmetic at the GEMM rate of this machine measured in the same run:

- FLOPs: each Conv2d 2 x C_in x k_h x k_w x C_out x H_out x W_out x batch, each
  ConvTranspose2d 2 x C_in x k_h x k_w x C_out x H_in x W_in x batch (every input pixel
  scatters a kernel), from the layer shapes of one forward pass; the backward counted as
  2x the forward (input and weight gradients). The first convolution's input gradient is
  not computed (frames need none), so this counts its forward once too many (its share
  is printed); the linear layers, activations and Adam are left out.
- GEMM rate: torch.matmul in float32 at the im2col shape of the largest convolution
  (M = batch x output pixels, K = C_in x k_h x k_w, N = C_out), at torch's thread
  count, best of GEMM_REPEATS.

It prints time-per-step / floor-time and ends with one JSON line.
"""

import json
import time

import torch
from torch import nn

from guide_hppn import training
from guide_hppn.train_vae import TrainVaeConfig
from guide_hppn.vae import VAE, VaeConfig

BATCH = TrainVaeConfig.batch
"""The demo's (and train_vae's) frames per step."""
WARMUP = 3
STEPS = 8
REPEATS = 3
GEMM_REPEATS = 10


def conv_layers(model: VAE, batch: int):
    """Return [(name, forward FLOPs, (M, K, N) of its GEMM)] of each convolution."""
    found = []

    def hook(module, inputs, output):
        b, c_in, h_in, w_in = inputs[0].shape
        _, c_out, h_out, w_out = output.shape
        k = module.kernel_size[0] * module.kernel_size[1]
        if isinstance(module, nn.ConvTranspose2d):
            gemm = (b * h_in * w_in, c_in, c_out * k)
        else:
            gemm = (b * h_out * w_out, c_in * k, c_out)
        found.append((f'{type(module).__name__} {c_in}->{c_out}', 2 * gemm[0] * gemm[1]
                      * gemm[2], gemm))

    handles = [m.register_forward_hook(hook) for m in model.modules()
               if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d))]
    with torch.no_grad():
        model(torch.rand(batch, 1, 60, 80))
    for h in handles:
        h.remove()
    return found


def gemm_rate(m: int, k: int, n: int) -> float:
    """Return the best float32 torch.matmul rate (FLOP/s) at (m, k) @ (k, n)."""
    a, b = torch.rand(m, k), torch.rand(k, n)
    for _ in range(2):
        torch.matmul(a, b)
    best = float('inf')
    for _ in range(GEMM_REPEATS):
        t = time.perf_counter()
        torch.matmul(a, b)
        best = min(best, time.perf_counter() - t)
    return 2 * m * k * n / best


def step_seconds(model: VAE, frames: torch.Tensor) -> float:
    """Return the best seconds per step of STEPS train_vae steps (training.fit), REPEATS runs."""
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    best = float('inf')
    for steps in [WARMUP] + [STEPS] * REPEATS:
        stage = training.Stage('vae', model, opt, lambda idx: model.loss(frames[idx])[0],
                               len(frames), BATCH, steps, training.STOP_STEPS)
        run = training.Run(torch.Generator().manual_seed(0), show_progress=False,
                           say=lambda text: None)
        t = time.perf_counter()
        training.fit(stage, run)
        if steps == STEPS:
            best = min(best, (time.perf_counter() - t) / steps)
    return best


def main():
    torch.manual_seed(0)
    model = VAE(VaeConfig()).train()
    layers = conv_layers(model, BATCH)
    forward = sum(f for _, f, _ in layers)
    step_flops = 3 * forward
    name, _, shape = max(layers, key=lambda layer: layer[1])
    rate = gemm_rate(*shape)
    per_step = step_seconds(model, torch.rand(8 * BATCH, 1, 60, 80))
    floor = step_flops / rate
    figures = {'steps_per_s': 1 / per_step, 'step_ms': 1e3 * per_step,
               'floor_ms': 1e3 * floor, 'step_over_floor': per_step / floor,
               'conv_gflop_per_step': step_flops / 1e9, 'gemm_gflops': rate / 1e9,
               'gemm_shape': list(shape), 'threads': torch.get_num_threads(), 'batch': BATCH,
               'first_conv_share': layers[0][1] / forward}
    print(f'bench_vae: VAE training step (batch {BATCH}, 60 x 80, channels '
          f'{model.config.channels}), {torch.get_num_threads()} torch threads')
    print(f'  step: {figures["step_ms"]:.0f} ms ({figures["steps_per_s"]:.2f} steps/s; best of '
          f'{REPEATS} x {STEPS} steps)')
    print(f'  convolution arithmetic: {forward / 1e9:.2f} GFLOP forward x 3 (backward = 2x '
          f'forward) = {step_flops / 1e9:.2f} GFLOP a step (the first conv, '
          f'{figures["first_conv_share"]:.1%} of the forward, has no input gradient)')
    print(f"  float32 GEMM at {name}'s im2col shape {shape}: {rate / 1e9:.1f} GFLOP/s")
    print(f'  floor: {figures["floor_ms"]:.0f} ms a step; step / floor = '
          f'{figures["step_over_floor"]:.2f}x')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
