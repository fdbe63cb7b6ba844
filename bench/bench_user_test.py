"""The user test's episodes per second: the depth as block means (new) against the image (old).

One participant's episodes (every path, one trial, each policy given) run in one
process twice on the same streams: with the robot's depth sensed as the VAE's block
means (guide_sim.depth_blocks, the user test's default) and as the 640 x 480 image
reduced by the live core (hppn_node's path). Episodes and control steps per second,
their ratios, then where a step's time goes in the new path. With the demo's
checkpoints (--models, default runs/demo) the episodes are the demo's; without them,
random weights (a random policy: episode lengths then say little, steps per second
still hold). Ends with one JSON line.
"""

import argparse
import json
import pathlib
import tempfile
import time

import numpy as np
import torch


def _models(folder: pathlib.Path, tmp: pathlib.Path):
    """Return (hppn, vae, {policy: path}, source): the demo's, or random weights."""
    names = {'baseline': 'baseline.pt', 'g_only': 'g_only/policy.pt',
             'g_plus_h': 'g_plus_h/policy.pt'}
    if (folder / 'hppn.pt').is_file() and (folder / 'vae.pt').is_file():
        found = {k: str(folder / v) for k, v in names.items() if (folder / v).is_file()}
        if found:
            return str(folder / 'hppn.pt'), str(folder / 'vae.pt'), found, str(folder)
    from guide_common import paper
    from guide_hppn import checkpoint
    from guide_hppn.hppn import HPPN, HppnConfig
    from guide_hppn.vae import VAE, VaeConfig
    from guide_policy.policy import save_linear

    torch.manual_seed(0)
    hppn, vae = tmp / 'hppn.pt', tmp / 'vae.pt'
    checkpoint.save(vae, 'vae', VAE(VaeConfig()).eval(), {'model': VaeConfig().as_dict()})
    checkpoint.save(hppn, 'hppn', HPPN(HppnConfig()).eval(), {'model': HppnConfig().as_dict()},
                    data={'vae_sha256': checkpoint.load_raw(vae, 'vae')['sha256']})
    sha = checkpoint.load_raw(hppn, 'hppn')['sha256']
    params = np.random.default_rng(0).normal(0.0, 0.05, paper.POLICY_PARAMS)
    save_linear(tmp / 'g_only.pt', params, {'train': {'reward': 'g_only'}},
                data={'hppn_sha256': sha})
    return str(hppn), str(vae), {'g_only': str(tmp / 'g_only.pt')}, 'random weights'


def _run(hppn, vae, policies, paths, depth):
    from guide_eval.user_test import run_participant

    began = time.perf_counter()
    episodes = run_participant(('development', 0, 0, hppn, vae, policies, paths, 1, depth))
    return time.perf_counter() - began, episodes


def _profile_step(hppn, vae):
    """Median ms of a control step's parts in the new path, on one standing person."""
    from guide_drivers.xtion.depth_render import CameraModel, render_scene
    from guide_eval.user_test import live_core, test_traits
    from guide_hppn.checks import check_pair
    from guide_hppn.depth_preprocess import downsample
    from guide_sim.depth_blocks import render_block_means
    from guide_sim.world import World

    pair = check_pair(hppn, vae)
    live = live_core(pair)
    world = World(test_traits('development', 0, 0), np.random.default_rng(0))
    world.start_episode(np.random.default_rng(1))
    world.robot.command(3.0, 3.0)
    camera, rng = CameraModel(), np.random.default_rng(2)

    def scene():
        return world.person.depth_scene(world.robot.pose)

    parts = {'world_step_x5': lambda: [world.step() for _ in range(5)],
             'block_means': lambda: render_block_means(scene(), camera, rng=rng),
             'image_and_downsample': lambda: downsample(render_scene(scene(), camera, rng=rng)),
             'live_step': lambda: live.step(np.array([3.0, 3.0]), world.handle.user_force_n(),
                                            render_block_means(scene(), camera, rng=rng), 0, 0)}
    out = {}
    for name, fn in parts.items():
        times = []
        for _ in range(60):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        out[name] = 1e3 * float(np.median(times[10:]))
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--models', default='runs/demo', help="folder of the demo's checkpoints")
    p.add_argument('--paths', nargs='+', default=None, help='goal paths (default: all seven)')
    a = p.parse_args(argv)
    torch.set_num_threads(1)
    from guide_policy import goal_paths

    paths = a.paths or list(goal_paths.user_test_paths())
    with tempfile.TemporaryDirectory() as tmp:
        hppn, vae, policies, source = _models(pathlib.Path(a.models), pathlib.Path(tmp))
        _run(hppn, vae, policies, paths[:1], 'blocks')  # imports, compiled kernels
        figures = {'models': source, 'policies': list(policies), 'paths': len(paths)}
        for depth in ('image', 'blocks'):
            seconds, episodes = _run(hppn, vae, policies, paths, depth)
            steps = sum(e['steps'] + 4 for e in episodes)  # with the pre-roll
            figures[depth] = {'episodes': len(episodes), 'steps': steps, 'seconds': seconds,
                              'episodes_per_s': len(episodes) / seconds,
                              'steps_per_s': steps / seconds}
            print(f'{depth:>6}: {len(episodes)} episodes, {steps} steps in {seconds:.2f} s: '
                  f'{len(episodes) / seconds:.2f} episodes/s, {steps / seconds:.0f} steps/s')
        step_ms = _profile_step(hppn, vae)
    figures['episodes_per_s_ratio'] = (figures['blocks']['episodes_per_s']
                                       / figures['image']['episodes_per_s'])
    figures['steps_per_s_ratio'] = (figures['blocks']['steps_per_s']
                                    / figures['image']['steps_per_s'])
    figures['step_parts_ms'] = step_ms
    print(f'new / old: {figures["episodes_per_s_ratio"]:.2f}x episodes/s, '
          f'{figures["steps_per_s_ratio"]:.2f}x steps/s (target: 4x)')
    print('a step of the new path, median ms: ' +
          ', '.join(f'{k} {v:.2f}' for k, v in step_ms.items()))
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
