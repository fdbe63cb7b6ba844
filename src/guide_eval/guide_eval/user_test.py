"""user_test: the paper's user test, run on simulated people that no model ever saw.

`ros2 run guide_eval user_test --hppn runs/hppn.pt --vae runs/vae.pt --policy
baseline=runs/baseline.pt g_only=runs/g_only/policy.pt g_plus_h=runs/g_plus_h/policy.pt
--out runs/user_test`. Eight participants are drawn from a seed stream of their own
(ids T00..T07; the training population is P00..), so none of them is in any bag the
HPPN, the VAE or the baseline learnt from. Each walks the seven 4 m goal paths under
each policy three times, in a seeded random order (63 episodes a person, as in the
paper). Each episode runs in closed loop on the participant model of guide_sim (the
simulated person, handle and robot that made the training bags), and the policy sees
only what it would on the robot: the live HPPN core fed with the simulated handle
force and the rendered depth image. The metrics come from the true (motion-capture)
paths: completion time (robot start to stop), Fréchet distance of the person's path
to the goal, SPARC of the person's speed, and whether the policy stopped or the
100-step cap ended it.

Depth is rendered at the camera's full 640 x 480 (DEPTH_STEP), as in the training bags,
and reduced to the VAE's 80 x 60 by the live HPPN core; the report shows how far the
latents of coarser renderings (AGREEMENT_STEPS) are from it on the same scenes.
Participants run in parallel jobs.
"""

import argparse
from dataclasses import dataclass
import json
import pathlib
import sys
import time

import numpy as np

from guide_common import paper
from guide_common.geometry import compose_poses
from guide_drivers.xtion.depth_render import CameraModel, render_scene
from guide_sim.participant import draw_traits, episode_rng

TEST_SEED_STREAM = 7919
"""Seed stream of the test population, apart from every training population's."""
DEPTH_STEP = 1
"""Render every pixel, as the camera does and as the training bags hold: the VAE then
reads the 8x block mean of the same image it was trained on. Rendering only its 80 x 60
grid (step 8) is 6x cheaper but moves the latents by ~20 % of their spread, step 2 by ~1 %,
where the sensor noise alone moves them by ~0.1 % (latent_agreement, in every report)."""
AGREEMENT_STEPS = (2, 4, 8)
"""Render steps latent_agreement compares with full resolution."""
SUBSTEPS = 5
"""World steps of 50 ms per 250 ms control step."""
REST_S = 2.0
"""Pause between episodes, s."""
POLICIES = ('baseline', 'g_only', 'g_plus_h')


def held_out_traits(seed: int, index: int):
    """Return the index-th test participant (T00, T01, ...), from a seed stream of their own."""
    return draw_traits(np.random.default_rng([TEST_SEED_STREAM, seed, index]), f'T{index:02d}')


def schedule(seed: int, participant: int, policies, paths, trials: int):
    """Return the seeded random order of (policy, path, trial) for one participant."""
    order = [(p, g, t) for p in policies for g in paths for t in range(trials)]
    rng = np.random.default_rng([TEST_SEED_STREAM, seed, participant, 3])
    return [order[i] for i in rng.permutation(len(order))]


@dataclass
class Episode:
    participant: str
    policy: str
    path: str
    trial: int
    steps: int
    stopped: bool
    time_s: float
    frechet_m: float
    sparc: float
    human_xy: list
    robot_xy: list
    goal_xy: list
    robot_speed_mps: list
    human_speed_mps: list
    start_response: list
    start_relative_pose: list


def run_episode(world, live, guide, goal_local, depth_rng, camera, steps=paper.EPISODE_CAP_STEPS):
    """One guided episode on the participant model; the true paths and what the policy did."""
    from guide_policy import goal_paths
    from guide_policy.linear_policy import should_stop
    from guide_policy.policy import Observation

    live.reset()
    start_rel = np.array(world.person_in_robot_frame().as_array())
    goal_hppn = goal_paths.place(goal_local[None], start_rel[None])
    guide.reset(goal_hppn)
    human_path = [world.person.torso_pose().as_array()]
    robot_path = [world.robot.pose.as_array()]
    action = np.full(2, 0.5 * (paper.COLLECT_WHEEL_MIN_RADPS + paper.COLLECT_WHEEL_MAX_RADPS))
    k, stopped = 0, False
    start_response = None
    while k < steps:
        force = world.handle.user_force_n()
        depth = render_scene(world.person.depth_scene(world.robot.pose), camera, rng=depth_rng,
                             step=DEPTH_STEP)
        human_est = start_rel if k == 0 else compose_poses(live.robot, live.pose)
        response = np.concatenate([force, live.encode(depth)])
        if start_response is None:
            start_response = response
        wheels, stop, _ = guide.act(Observation(live.hidden()[None], human_est[None],
                                                response[None], action[None]))
        if should_stop(stop[0]):
            stopped = True
            break
        action = np.asarray(wheels[0], dtype=np.float64)
        world.robot.command(*action)
        live.step(action, force, depth, 0.0, 0.0)
        for _ in range(SUBSTEPS):
            world.step()
        human_path.append(world.person.torso_pose().as_array())
        robot_path.append(world.robot.pose.as_array())
        k += 1
    world.robot.command(0.0, 0.0, 1.0)
    for _ in range(int(REST_S / world.dt_s)):
        world.step()
    human = np.array(human_path)
    robot = np.array(robot_path)
    goal_world = goal_paths.place(goal_local, human[0])
    return k, stopped, human, robot, goal_world, (start_response, start_rel)


def _score(human_xy, goal_xy, steps):
    from guide_policy import metrics

    frechet = metrics.frechet_distance(goal_xy, human_xy) if len(human_xy) > 1 else \
        float(np.hypot(*(goal_xy[-1] - human_xy[0])))
    speed = metrics.path_speed(human_xy, paper.STEP_S)
    sparc = metrics.spectral_arc_length(speed, 1.0 / paper.STEP_S) if len(speed) else 0.0
    return frechet, sparc, speed


def run_participant(args) -> list:
    """All episodes of one test participant (a worker's job)."""
    import torch

    from guide_hppn.checks import check_pair
    from guide_hppn.live import LiveHppn
    from guide_policy import goal_paths
    from guide_policy.policy import load_policy
    from guide_sim.world import World

    torch.set_num_threads(1)
    seed, index, hppn, vae, policy_paths, path_names, trials = args
    pair = check_pair(hppn, vae)
    guides = {name: load_policy(path, pair.hppn.ckpt) for name, path in policy_paths.items()}
    live = LiveHppn(pair.hppn.model, pair.vae.model,
                    depth_shape=(paper.DEPTH_HEIGHT_PX // DEPTH_STEP,
                                 paper.DEPTH_WIDTH_PX // DEPTH_STEP))
    traits = held_out_traits(seed, index)
    world = World(traits, np.random.default_rng([TEST_SEED_STREAM, seed, index, 1]))
    depth_rng = np.random.default_rng([TEST_SEED_STREAM, seed, index, 2])
    camera = CameraModel()
    goals = goal_paths.user_test_paths()
    out = []
    for n, (policy, path, trial) in enumerate(schedule(seed, index, list(guides), path_names,
                                                       trials)):
        world.start_episode(episode_rng(TEST_SEED_STREAM + seed, index, n))
        k, stopped, human, robot, goal_world, (r0, rel0) = run_episode(
            world, live, guides[policy], goals[path], depth_rng, camera)
        frechet, sparc, h_speed = _score(human[:, :2], goal_world, k)
        r_speed = np.hypot(*np.diff(robot[:, :2], axis=0).T) / paper.STEP_S
        out.append(Episode(traits.participant_id, policy, path, trial, k, stopped,
                           k * paper.STEP_S, frechet, sparc, human[:, :2].tolist(),
                           robot[:, :2].tolist(), goal_world.tolist(), r_speed.tolist(),
                           h_speed.tolist(), r0.tolist(), rel0.tolist()).__dict__)
    return out


def latent_agreement(vae_path, seed=0, frames=24, steps=AGREEMENT_STEPS):
    """Measure how far latents of coarser renderings are from those of 640 x 480 ones.

    Same scenes (test participants at random poses behind the robot), same sensor
    noise model. For each render step: the mean |latent difference| from a full
    rendering, also relative to the spread of the latents across the scenes; and
    the same for a second full rendering with fresh noise (the sensor's own floor).
    """
    from guide_common.geometry import Pose2D
    from guide_hppn.depth_preprocess import downsample
    from guide_hppn.vae import encode_frames, load_vae
    from guide_sim.participant import Participant

    vae = load_vae(vae_path)
    rng = np.random.default_rng([TEST_SEED_STREAM, seed, 99])
    camera = CameraModel()
    variants = (1, *steps)
    images = {v: [] for v in ('full', *variants)}
    for i in range(frames):
        person = Participant(held_out_traits(seed, i % 8), rng)
        robot = Pose2D()
        person.reset(robot)
        person.pose = Pose2D(-rng.uniform(0.55, 0.95), rng.uniform(-0.25, 0.25),
                             rng.uniform(-0.4, 0.4))
        scene = person.depth_scene(robot)
        images['full'].append(downsample(render_scene(scene, camera, rng=rng, step=1)))
        for step in variants:
            images[step].append(downsample(render_scene(scene, camera, rng=rng, step=step)))
    z = {k: encode_frames(vae, np.array(v, dtype=np.float16)[:, None])
         for k, v in images.items()}
    spread = float(z['full'].std(axis=0).mean())
    by_step = {}
    for step in variants:
        diff = float(np.abs(z['full'] - z[step]).mean())
        by_step[str(step)] = {'mean_abs_latent_difference': diff,
                              'relative_difference': diff / spread}
    return {'frames': frames, 'latent_spread_std': spread, 'steps': by_step,
            'step_used': DEPTH_STEP}


def run_user_test(hppn, vae, policy_paths: dict, out_dir, participants: int = 8,
                  trials: int = 3, paths=None, seed: int = 0, jobs: int = 2,
                  show_progress: bool = True) -> dict:
    """Run the user test; write episodes.json and return the episodes and the run's facts."""
    from guide_policy import goal_paths

    path_names = list(paths or goal_paths.user_test_paths())
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs_args = [(seed, i, str(hppn), str(vae), {k: str(v) for k, v in policy_paths.items()},
                  path_names, trials) for i in range(participants)]
    began = time.perf_counter()
    bar = None
    if show_progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=participants, unit='participant', desc='user test', file=sys.stderr)
    results = []
    if jobs > 1 and participants > 1:
        import multiprocessing

        with multiprocessing.get_context('spawn').Pool(min(jobs, participants)) as pool:
            for r in pool.imap(run_participant, jobs_args):
                results.append(r)
                if bar:
                    bar.update(1)
    else:
        for a in jobs_args:
            results.append(run_participant(a))
            if bar:
                bar.update(1)
    if bar:
        bar.close()
    episodes = [e for r in results for e in r]
    people = [held_out_traits(seed, i) for i in range(participants)]
    facts = {'participants': [t.participant_id for t in people],
             'traits': [t.as_dict() for t in people],
             'paths': path_names, 'trials': trials, 'policies': list(policy_paths),
             'seed': seed, 'seconds': time.perf_counter() - began, 'depth_step': DEPTH_STEP}
    (out / 'episodes.json').write_text(json.dumps({'facts': facts, 'episodes': episodes}))
    return {'facts': facts, 'episodes': episodes}


def _policy_arg(text):
    if '=' not in text:
        raise argparse.ArgumentTypeError(f'{text!r}: expected NAME=CHECKPOINT')
    name, path = text.split('=', 1)
    if name not in POLICIES:
        raise argparse.ArgumentTypeError(f'{name!r}: policy names are {", ".join(POLICIES)}')
    return name, path


def main(argv=None):
    """Check the arguments and checkpoints, then run the user test; user errors exit 2."""
    from guide_policy import goal_paths

    known = list(goal_paths.user_test_paths())
    p = argparse.ArgumentParser(
        prog='user_test', description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog='example: user_test --hppn runs/demo/hppn.pt --vae runs/demo/vae.pt --policy '
               'baseline=runs/demo/baseline.pt g_only=runs/demo/g_only/policy.pt '
               'g_plus_h=runs/demo/g_plus_h/policy.pt --out runs/demo/user_test')
    p.add_argument('--hppn', required=True, default=argparse.SUPPRESS,
                   help='HPPN checkpoint (train_hppn) the policies were trained on')
    p.add_argument('--vae', required=True, default=argparse.SUPPRESS,
                   help="the HPPN's VAE checkpoint (train_vae)")
    p.add_argument('--policy', nargs='+', type=_policy_arg, required=True,
                   default=argparse.SUPPRESS, metavar='NAME=CHECKPOINT',
                   help=f'a policy checkpoint by name, each name once; names: '
                   f'{", ".join(POLICIES)}')
    p.add_argument('--out', required=True, default=argparse.SUPPRESS,
                   help='folder for episodes.json and the report (created)')
    p.add_argument('--participants', type=int, default=8,
                   help='simulated test participants (T00, T01, ...)')
    p.add_argument('--trials', type=int, default=3, help='trials per policy and path')
    p.add_argument('--paths', nargs='+', default=known, metavar='PATH',
                   help='goal paths by name (4 m each)')
    p.add_argument('--seed', type=int, default=0,
                   help='seed of the test population and order (>= 0)')
    p.add_argument('--jobs', type=int, default=2,
                   help='participants run in parallel (worker processes)')
    p.add_argument('--no-progress', action='store_true',
                   help='no progress bar (it shows on stderr when that is a terminal)')
    a = p.parse_args(argv)
    from guide_hppn import checkpoint, checks
    from guide_policy.policy import load_policy

    checks.check_counts(p, a, at_least_one=('participants', 'trials', 'jobs'),
                        non_negative=('seed',))
    for name in a.paths:
        if name not in known:
            p.error(f'unknown path {name!r}; the seven are {", ".join(known)}')
    names = [name for name, _ in a.policy]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        p.error(f'--policy {", ".join(twice)} given more than once; give each name once')
    policies = dict(a.policy)
    for name, path in policies.items():
        if not pathlib.Path(path).is_file():
            p.error(f'--policy {name}: {path} does not exist; give the checkpoint '
                    f'{checks.WRITERS["policy"]} wrote')
    pair = checks.pair_argument(p, a.hppn, a.vae)
    for name, path in policies.items():
        try:
            load_policy(path, pair.hppn.ckpt)
        except checkpoint.CheckpointError as err:
            p.error(f'--policy {name}: {err}; give a policy trained on {a.hppn}')
    out = pathlib.Path(a.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        p.error(f'cannot create --out {out} ({err.strerror}); give a folder you can write to')
    result = run_user_test(a.hppn, a.vae, policies, a.out, a.participants, a.trials, a.paths,
                           a.seed, a.jobs, not a.no_progress)
    from guide_eval.report import write_report

    report = write_report(result, a.out, hppn=a.hppn, vae=a.vae, policy_paths=policies)
    print(f'user_test: {len(result["episodes"])} episodes in {result["facts"]["seconds"]:.0f} '
          f's; report {report}')


if __name__ == '__main__':
    main()
