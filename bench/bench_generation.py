"""One CMA-ES generation (32 candidates x 16 goals = 512 episodes, 100 steps) three ways.

- batched: guide_policy.simulate.Generations, the trainer's own code (float32 HPPN with
  the torch cell kernel, the 32 policies one batched matmul per step, rewards), its
  candidates shared over two worker processes (one per core) as train_policy does, and
  for reference in one process (all 512 episodes in one rollout);
- one at a time: the obvious loop over episodes and steps (float64 numpy step at batch 1,
  the same policy and goal slicing per episode); timed on a subset and scaled to 512;
  the target's ratio is against this, the fastest batch-1 loop here (the live node's);
  the same loop stepping the torch HPPN module itself is timed beside it;
- floor: the same number of float32 LSTM gate matmuls and activations alone, at the same
  batch and steps, in one process at numpy's default BLAS threads (two here; at these
  sizes barely faster than one: 0.075 against 0.083 s when measured).
Times are the best of several runs (the batched one's median is reported too): the
machine's own cost with the least disturbance from whatever shares the cores.
The candidates never stop (their stop bias is very negative), so every episode runs the
full 100 steps: the worst case. Weights: the HPPN checkpoint given as the first argument
(default runs/demo/hppn.pt when it exists), else random weights (the cost does not
depend on training). Ends with one JSON line of its figures.
"""

import json
import pathlib
import sys
import tempfile
import time

import numpy as np
import torch

from guide_common import paper
from guide_common.geometry import compose_poses
from guide_hppn import checkpoint
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.hppn_numpy import NumpyHppn
from guide_policy import goal_paths, linear_policy
from guide_policy.simulate import Generations, StartBank

STEPS = paper.EPISODE_CAP_STEPS
P, G = paper.CMA_POPULATION, paper.CMA_PATHS_PER_CANDIDATE
ONE_AT_A_TIME_EPISODES = 8
BATCHED_REPEATS = 15


def hppn_checkpoint():
    path = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else 'runs/demo/hppn.pt')
    if path.exists():
        return checkpoint.load_raw(path, 'hppn'), str(path)
    torch.manual_seed(0)
    model = HPPN(HppnConfig()).eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / 'hppn.pt'
        checkpoint.save(path, 'hppn', model, {'model': model.config.as_dict()})
        return checkpoint.load_raw(path, 'hppn'), 'random weights'


def candidates(rng):
    params = rng.normal(0, 0.05, size=(P, paper.POLICY_PARAMS))
    w, b = linear_policy.unflatten(params)
    b[:, 2] = -50.0
    return linear_policy.flatten(w, b)


class NumpyStep:
    """The live node's step: the float64 numpy HPPN at batch 1."""

    def __init__(self, model64):
        self.model = model64

    def start(self, start):
        return start.state, start.response

    def hidden(self, state):
        return self.model.hidden_values(state)

    def __call__(self, wheels, r, state):
        return self.model.step(wheels, r, state)


class TorchStep:
    """The plain PyTorch way: the trained module itself (HPPN.step, batch 1, float32)."""

    def __init__(self, hppn):
        self.hppn = hppn

    def start(self, start):
        return None, torch.as_tensor(start.response, dtype=torch.float32)

    def hidden(self, state):
        return np.zeros((1, paper.HIDDEN_SIZE)) if state is None else \
            HPPN.hidden_values(state).numpy()

    def __call__(self, wheels, r, state):
        with torch.no_grad():
            motion, rel, r, state = self.hppn.step(torch.as_tensor(wheels, dtype=torch.float32),
                                                   r, state)
        return motion.numpy(), rel.numpy(), r, state


def one_at_a_time(step, model64, bank, params, goals, starts, episodes):
    """Run the obvious loop: every episode alone, step by step, batch 1 (the first `episodes`).

    step: NumpyStep or TorchStep, the HPPN that moves the robot and the person.
    """
    w, b = linear_policy.unflatten(params)
    for e in range(episodes):
        cand, g = e // G, e % G
        start = bank.starts(model64, [starts[g]])
        track = goal_paths.GoalTrack(goal_paths.place(goals[g][None], start.human_pose))
        progress = np.zeros(1)
        state, r = step.start(start)
        robot, human = start.robot_pose, start.human_pose
        for _ in range(STEPS):
            points, progress = track.immediate(human, progress)
            f = linear_policy.features(step.hidden(state), points.astype(np.float64))
            raw = f @ w[cand].T + b[cand]
            wheels, _ = linear_policy.map_action(raw)
            motion, rel, r, state = step(wheels, r, state)
            robot = compose_poses(robot, motion)
            human = compose_poses(robot, rel)


def floor(model32, batch):
    """Run the gate matmuls and activations alone, float32, at batch for STEPS steps."""
    rng = np.random.default_rng(0)
    parts = []
    for lstm in (model32.robot, model32.human):
        x0 = rng.normal(size=(batch, lstm.layers[0][0].shape[0])).astype(np.float32)
        parts.append((lstm.layers, lstm.hidden, x0, np.zeros((batch, lstm.hidden), np.float32)))
    for _ in range(STEPS):
        for layers, n, x0, h in parts:
            x = x0
            for w_ih, w_hh, bias in layers:
                t = x @ w_ih
                t += h @ w_hh
                t += bias
                np.tanh(t, out=t)
                x = t[:, 3 * n:] * np.tanh(t[:, n:2 * n])


def timings(fn, repeat):
    """Return the wall times, s, of repeat calls of fn."""
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return np.array(out)


def timed(fn, repeat=3):
    """Return the best of repeat wall times, s: the machine's own cost, least disturbed."""
    return float(timings(fn, repeat).min())


def main():
    torch.set_num_threads(1)
    ckpt, source = hppn_checkpoint()
    model32, model64 = NumpyHppn(ckpt, np.float32), NumpyHppn(ckpt)
    rng = np.random.default_rng(0)
    bank = StartBank(rng.normal(0, 0.3, size=(64, 18)),
                     np.tile([-0.7, 0.0, 0.0], (64, 1)), list(range(64)))
    params = candidates(rng)
    goals = goal_paths.random_goal_paths(rng, G)
    starts = rng.integers(0, len(bank), G)
    result = {}
    with Generations(ckpt, bank, jobs=2) as two, Generations(ckpt, bank, jobs=1) as one:
        two(params, goals, starts, 'g_plus_h')  # the workers' first call imports and warms up

        def batched(run=two):
            result['fit'], result['scores'] = run(params, goals, starts, 'g_plus_h')
        # Two processes share two cores with whatever else runs: the spread is wide, so
        # the best of many and their median are both kept.
        batched_runs = timings(batched, BATCHED_REPEATS)
        t_batched = float(batched_runs.min())
        t_one_process = timed(lambda: batched(one), 5)
    steps_run = float(result['scores'].steps.mean())
    # The first call in this process loads the float64 compiled kernels: not timed.
    numpy_step = NumpyStep(model64)
    one_at_a_time(numpy_step, model64, bank, params, goals, starts, 1)
    t_one = timed(lambda: one_at_a_time(numpy_step, model64, bank, params, goals, starts,
                                        ONE_AT_A_TIME_EPISODES), repeat=1)
    t_one_gen = t_one * (P * G) / ONE_AT_A_TIME_EPISODES
    torch_step = TorchStep(checkpoint.build(ckpt, 'hppn', HPPN, HppnConfig, source).eval())
    t_torch = timed(lambda: one_at_a_time(torch_step, model64, bank, params, goals, starts,
                                          ONE_AT_A_TIME_EPISODES), repeat=1)
    t_torch_gen = t_torch * (P * G) / ONE_AT_A_TIME_EPISODES
    t_floor = timed(lambda: floor(model32, P * G), 5)
    figures = {
        'weights': source, 'episodes': P * G, 'steps_per_episode': steps_run,
        'batched_s': t_batched, 'batched_median_s': float(np.median(batched_runs)),
        'batched_one_process_s': t_one_process,
        'one_at_a_time_s': t_one_gen, 'floor_s': t_floor,
        'batched_episodes_per_s': P * G / t_batched,
        'one_at_a_time_episodes_per_s': P * G / t_one_gen,
        'one_at_a_time_torch_s': t_torch_gen,
        'speedup_over_one_at_a_time': t_one_gen / t_batched,
        'speedup_over_one_at_a_time_torch': t_torch_gen / t_batched,
        'floor_speedup_over_one_at_a_time': t_one_gen / t_floor,
        'batched_over_floor': t_batched / t_floor,
        'paper_219_generations_s': 219 * t_batched,
        'paper_219_generations_median_s': 219 * float(np.median(batched_runs)),
    }
    print(f'bench_generation: one generation of {P} x {G} = {P * G} episodes x '
          f'{steps_run:.0f} steps ({source}), two cores')
    print(f'  batched (Generations, float32, 2 worker processes): {t_batched:.3f} s '
          f'({figures["batched_episodes_per_s"]:.0f} episodes/s; best of {BATCHED_REPEATS}, '
          f'median {figures["batched_median_s"]:.3f} s); in one process: '
          f'{t_one_process:.3f} s')
    print(f'  one episode at a time (float64, batch 1; {ONE_AT_A_TIME_EPISODES} episodes '
          f'timed, scaled to {P * G}): {t_one_gen:.1f} s '
          f'({figures["one_at_a_time_episodes_per_s"]:.1f} episodes/s)')
    print(f'  the same loop on the torch HPPN (HPPN.step at batch 1, the plain PyTorch way): '
          f'{t_torch_gen:.1f} s; batched is {figures["speedup_over_one_at_a_time_torch"]:.0f}x '
          'faster than it')
    print(f"  floor (float32 gate matmuls + activations alone, one process, numpy's "
          f'default BLAS threads): {t_floor:.3f} s, itself '
          f'{figures["floor_speedup_over_one_at_a_time"]:.0f}x the one-at-a-time loop')
    print(f'  batched / one at a time: {figures["speedup_over_one_at_a_time"]:.0f}x faster '
          f'(target >= 300x); batched / floor: {figures["batched_over_floor"]:.2f}x '
          f"(target <= 2x); the paper's 219 generations: "
          f'{figures["paper_219_generations_s"]:.0f} s (target <= 30 s; at the median '
          f'{figures["paper_219_generations_median_s"]:.0f} s)')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
