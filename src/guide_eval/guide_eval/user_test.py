"""user_test: the paper's user test, run on simulated people that no model ever saw.

`ros2 run guide_eval user_test --hppn runs/hppn.pt --vae runs/vae.pt --policy
baseline=runs/baseline.pt g_only=runs/g_only/policy.pt g_plus_h=runs/g_plus_h/policy.pt
--out runs/user_test`. Eight participants are drawn from a population of their own
(POPULATIONS: development T00.. for trying things, confirmation C00.. for the
reproduction only; the training population is P00..), so none of them is in any bag the
HPPN, the VAE or the baseline learnt from. Each walks the seven 4 m goal paths under
each policy three times, in a seeded random order (63 episodes a person, as in the
paper).

An episode is what the robot does: the live HPPN core (hppn_node's) watches the person
stand for PRE_ROLL_STEPS, then the policy controller's own core (ControllerCore) takes
the goal, places it on the HPPN's estimate of the person, and decides every command
from the HPPN's states alone: its goal-end stop, its step cap, its refusals. The robot
senses the simulated handle force and the rendered depth image; the world executes each
command as the base would (the command contract). The true (motion-capture) paths feed
only the metrics: completion time (robot start to stop), Fréchet distance of the
person's path to the goal placed at their true start, SPARC of the person's speed, and
why the episode ended.

Common random numbers: every episode has its own world, person noise and depth noise,
drawn from streams keyed by (population, run, participant, path, trial) and shared by
the policies (guide_common.streams), so one policy's episodes do not depend on which
other policies run, nor on the order.

Depth (DEPTH_MODES): by default the robot senses the VAE's 80 x 60 block means of the
camera's full 640 x 480 image drawn directly from the sensor model (guide_sim.depth_blocks,
'blocks'), about 3x cheaper than rendering the image and reducing it as hppn_node does
('image', at DEPTH_STEP, as in the training bags). Every report measures how far the
latents of the block means, and of coarser renderings (AGREEMENT_STEPS), are from those of
full images on the same scenes, against a second full image with fresh sensor noise.
Participants run in parallel jobs.
"""

import argparse
from dataclasses import dataclass, field
import json
import math
import pathlib
import sys
import time

import numpy as np

from guide_common import paper
from guide_common.command import executed_action
from guide_common.geometry import relative_poses
from guide_common.streams import SHARED, Population, Purpose, StreamKey, generator
from guide_drivers.xtion.depth_render import CameraModel, SensorNoise, render_scene
from guide_hppn.depth_preprocess import downsample
from guide_sim.depth_blocks import BLOCK_SHAPE, render_block_means
from guide_sim.participant import NEW_KINDS, draw_new_person, draw_traits

POPULATIONS = {'development': (Population.DEVELOPMENT, 'T'),
               'confirmation': (Population.CONFIRMATION, 'C'),
               'new_development': (Population.NEW_DEVELOPMENT, 'ND'),
               'new_confirmation': (Population.NEW_CONFIRMATION, 'NC')}
"""Test populations by name: their stream and their participants' id prefix. The
development population is for trying things; the confirmation population is drawn
only by the reproduction (guide_eval.reproduce), a fresh one for every run. The new
people (guide_eval.adaptation) are of the kinds of guide_sim.participant.NEW_KINDS,
in and outside the training ranges: a development draw and a confirmation draw."""
DEPTH_STEP = 1
"""Render every pixel, as the camera does and as the training bags hold: the VAE then
reads the 8x block mean of the same image it was trained on. Rendering only its 80 x 60
grid (step 8) is 6x cheaper but moves the latents by ~20 % of their spread, step 2 by ~1 %,
where the sensor noise alone moves them by ~0.1 % (latent_agreement, in every report)."""
DEPTH_MODES = ('blocks', 'image')
"""How the robot's depth is simulated: block means drawn directly, or the 640 x 480 image."""
AGREEMENT_STEPS = (2, 4, 8)
"""Render steps latent_agreement compares with full resolution."""
BLOCKS_AGREEMENT = 1.5
"""The block means' latents may be at most this far from a full image's, in units of a
second full image's (fresh sensor noise)."""
SUBSTEPS = 5
"""World steps of 50 ms per 250 ms control step."""
PRE_ROLL_STEPS = 4
"""HPPN steps (1 s) on the person standing behind the stopped robot before the goal
arrives: what hppn_node has seen when the operator sends a goal."""
POST_STOP_S = 2.0
"""How long the world runs on after the robot stops, s: the person still walking on
toward it (the closest approach after the stop, contacts)."""
POST_STOP_STEPS = int(round(POST_STOP_S / paper.STEP_S))
POLICIES = ('baseline', 'g_only', 'g_plus_h', 'g_plus_f', 'classical')


def stream(population: str, run: int, participant: int, purpose: Purpose, path: int = 0,
           trial: int = 0) -> np.random.Generator:
    """Return the generator of one purpose of a test participant (path, trial from 1; 0: none).

    Every policy shares it (SHARED): common random numbers.
    """
    return generator(stream_key(population, run, participant, purpose, path, trial))


def stream_key(population, run, participant, purpose, path=0, trial=0) -> StreamKey:
    return StreamKey(POPULATIONS[population][0], run, participant, purpose, SHARED, path,
                     trial)


def run_streams(population: str, run: int, participants: int, paths: int, trials: int):
    """Every stream key one user-test run draws from (for the test that none collide)."""
    keys = []
    for i in range(participants):
        keys += [stream_key(population, run, i, Purpose.TRAITS),
                 stream_key(population, run, i, Purpose.SCHEDULE)]
        keys += [stream_key(population, run, i, purpose, g + 1, k + 1)
                 for g in range(paths) for k in range(trials)
                 for purpose in (Purpose.WORLD, Purpose.GAIT, Purpose.DEPTH_NOISE)]
    keys.append(stream_key(population, run, 0, Purpose.MEASUREMENT))
    return keys


def test_traits(population: str, run: int, index: int):
    """Return the index-th participant of a test population (T00.. or C00..)."""
    prefix = POPULATIONS[population][1]
    rng = stream(population, run, index, Purpose.TRAITS)
    if population.startswith('new_'):
        return draw_new_person(rng, f'{prefix}{index:02d}', NEW_KINDS[index % len(NEW_KINDS)])
    return draw_traits(rng, f'{prefix}{index:02d}')


test_traits.__test__ = False


def schedule(population: str, run: int, participant: int, policies, paths, trials: int):
    """Return the seeded random order of (policy, path, trial) for one participant."""
    order = [(p, g, t) for p in policies for g in paths for t in range(trials)]
    rng = stream(population, run, participant, Purpose.SCHEDULE)
    return [order[i] for i in rng.permutation(len(order))]


@dataclass
class Episode:
    participant: str
    policy: str
    path: str
    trial: int
    steps: int
    stopped: bool
    stop_reason: str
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
    start_estimate: list
    handle_at_wall: bool
    """Whether the handle reached its workspace's wall while the robot guided."""
    contacts: int
    """Control steps in which the person's torso touched the robot while it guided."""
    contacts_after_stop: int
    """The same over the POST_STOP_S after the robot stopped."""
    closest_m: float
    """Closest the torso's centre came to the robot's centre while it guided, m."""
    closest_after_stop_m: float
    """The same over the POST_STOP_S after the stop, m."""
    peak_force_n: float
    """Largest pull of the hand on the handle while guided, N (what the person feels)."""
    rms_force_n: float
    """Its RMS over the guided world steps, N."""
    force_rate_rms_nps: float
    """RMS of the pull's rate of change over the guided world steps, N/s."""
    sparc_world: float
    """SPARC of the person's speed at the world's 20 Hz over the guided steps (the 4 Hz
    SPARC sees only 0-2 Hz); NaN for an episode too short to have a speed."""
    person_check: dict = field(default_factory=dict)
    """The controller's person check in this episode (ControllerCore.episode_check; empty
    with the check off or for the classical guide)."""


class WorldSensors:
    """The robot's sensors and base on the simulated world; the true paths on the side.

    read() is what the robot measures (handle force, N; depth image, mm), odometry() its
    wheel odometry;
    execute() runs one control step of a wheel command as the base would. The true
    robot and torso poses of every step are kept for the metrics only.
    """

    def __init__(self, world, camera, depth_rng, depth='blocks'):
        self.world, self.camera, self.depth_rng = world, camera, depth_rng
        self.depth = depth
        self.robot_poses = [world.robot.pose.as_array()]
        self.human_poses = [world.person.torso_pose().as_array()]
        self.contacts = [False]
        """Per control step: whether the torso touched the robot in any of its world steps."""
        self.at_wall = [False]
        """Per control step: whether the handle was at its wall in any of its world steps."""
        self.pull_n = [np.array(world.person.pull_world)]
        """Per world step: the hand's pull on the handle (world frame, N)."""
        self.torso_xy = [self.human_poses[0][:2]]
        """Per world step: the torso's position (m), for SPARC at the world's rate."""

    def read(self):
        w = self.world
        scene = w.person.depth_scene(w.robot.pose)
        if self.depth == 'blocks':
            depth = render_block_means(scene, self.camera, rng=self.depth_rng)
        else:
            depth = render_scene(scene, self.camera, rng=self.depth_rng, step=DEPTH_STEP)
        return w.handle.user_force_n(), depth

    def odometry(self):
        """Return the base's wheel odometry (its encoder counts, as the driver's odom)."""
        return self.world.robot.odometry.pose.as_array()

    def execute(self, command):
        self.world.robot.command(*executed_action(*command))
        contact = at_wall = False
        for _ in range(SUBSTEPS):
            self.world.step()
            contact |= self.world.contact
            at_wall |= self.world.handle.at_wall()
            self.pull_n.append(np.array(self.world.person.pull_world))
            self.torso_xy.append(self.world.person.torso_pose().as_array()[:2])
        self.robot_poses.append(self.world.robot.pose.as_array())
        self.human_poses.append(self.world.person.torso_pose().as_array())
        self.contacts.append(contact)
        self.at_wall.append(at_wall)

    def comfort(self, start: int, end: int, after: int):
        """Return what the person felt over steps start..end (guided) and end..after.

        Returns the Episode's comfort fields: wall, contacts, closest approaches (m),
        peak and RMS pull (N), RMS rate of change of the pull (N/s), SPARC at the world's rate.
        """
        from guide_policy import metrics

        human, robot = np.array(self.human_poses), np.array(self.robot_poses)
        gap = np.hypot(*(human[:, :2] - robot[:, :2]).T)
        pull = np.array(self.pull_n[start * SUBSTEPS:end * SUBSTEPS + 1])
        size = np.hypot(pull[:, 0], pull[:, 1])
        rate = np.hypot(*np.diff(pull, axis=0).T) / self.world.dt_s if len(pull) > 1 else \
            np.zeros(1)
        return {'handle_at_wall': bool(any(self.at_wall[start + 1:end + 1])),
                'contacts': int(sum(self.contacts[start + 1:end + 1])),
                'contacts_after_stop': int(sum(self.contacts[end + 1:after + 1])),
                'closest_m': float(gap[start:end + 1].min()),
                'closest_after_stop_m': float(gap[end:after + 1].min()),
                'peak_force_n': float(size.max()),
                'rms_force_n': float(np.sqrt(np.mean(size ** 2))),
                'force_rate_rms_nps': float(np.sqrt(np.mean(rate ** 2))),
                'sparc_world': self._sparc_world(start, end, metrics)}

    def _sparc_world(self, start, end, metrics):
        xy = np.array(self.torso_xy[start * SUBSTEPS:end * SUBSTEPS + 1])
        if len(xy) < 2:
            return math.nan
        return metrics.spectral_arc_length(metrics.path_speed(xy, self.world.dt_s),
                                           1.0 / self.world.dt_s)


@dataclass
class Guided:
    """What the robot did in one episode: its commands, why it ended, its start."""

    commands: list
    stop_reason: str
    start_estimate: np.ndarray
    start_response: np.ndarray
    comfort: dict = field(default_factory=dict)
    """What the person felt (WorldSensors.comfort), filled in by run_episode."""
    person_check: dict = field(default_factory=dict)
    """ControllerCore.episode_check, filled in by run_episode."""

    @property
    def steps(self):
        return len(self.commands)


STOP_REASONS = (('policy stop', 'policy'), ("goal's end", 'goal_end'), ('step cap', 'step_cap'))
"""ControllerCore's STOP reasons (their first words) and the user test's codes for them."""


def stop_code(reason: str) -> str:
    """Return the code of a STOP reason of ControllerCore; an unknown one is an error."""
    for text, code in STOP_REASONS:
        if reason.startswith(text):
            return code
    raise ValueError(f'unknown controller stop reason {reason!r}; STOP_REASONS lacks it')


def guide_episode(sensors, live, core, goal_local, pre_roll_steps=PRE_ROLL_STEPS) -> Guided:
    """Run one episode as the robot does, from what sensors.read() gives only.

    The live HPPN steps on the standing person for pre_roll_steps, the goal goes to the
    controller core, which starts (the HPPN resets on START) and then gets one HPPN state
    a step until its decision carries a STOP or ABORT event.
    """
    from guide_policy.controller import ABORT, GOAL_START_FRAME, START, STOP_COMMAND

    see = getattr(core.guide, 'see', None)
    if see is None and core.person_check:
        from guide_policy.person_trust import see_person as see

    def person(depth):
        return None if see is None else see(downsample(depth))

    def odom():
        return sensors.odometry() if getattr(core.guide, 'drives_on_odometry', False) else None

    live.reset()
    for j in range(pre_roll_steps):
        force, depth = sensors.read()
        result = live.step(np.zeros(2), force, depth, 0.0, 0.0)
        core.on_state(_state(live, result, j * paper.STEP_S, person(depth), odom()),
                      j * paper.STEP_S)
        sensors.execute(STOP_COMMAND)
    now = (pre_roll_steps - 1) * paper.STEP_S
    estimate = np.array(core.latest.human_pose) if core.latest is not None else np.zeros(3)
    start_response = np.array(live.response)
    decision = core.set_goal(goal_local, GOAL_START_FRAME, now)
    if START not in [e.kind for e in decision.events]:
        raise RuntimeError(f'the controller did not start on the goal: {decision.message}')
    commands = []
    while True:
        kinds = [e.kind for e in decision.events]
        if START in kinds:
            live.reset()
        ended = [e for e in decision.events if e.kind != START]
        if ended:
            reason = ended[0].reason
            if ended[0].kind == ABORT:
                return Guided(commands, f'abort: {reason}', estimate, start_response)
            return Guided(commands, stop_code(reason), estimate, start_response)
        if decision.command is None:
            raise RuntimeError(f'controller gave no command on a fresh state: {decision}')
        commands.append(decision.command)
        now += paper.STEP_S
        force, depth = sensors.read()
        result = live.step(np.asarray(decision.command[:2]), force, depth, 0.0, 0.0)
        sensors.execute(decision.command)
        decision = core.on_state(_state(live, result, now, person(depth), odom()), now)


def _state(live, result, stamp_s, person_xy=None, odom_pose=None):
    from guide_policy.controller import State

    return State(stamp_s, live.step_index, live.hidden(), np.array(live.pose),
                 np.array(live.robot), result.depth_stale, result.force_stale,
                 np.array(live.response), person_xy, odom_pose)


def run_episode(traits, guide, goal_local, live, camera, streams, depth='blocks',
                person_check=True):
    """One guided episode on a fresh world; the true paths, what the robot did.

    streams: purpose -> generator for this (participant, path, trial), shared by every
    policy. Returns (Guided, human poses, robot poses, goal in the world), the paths
    from the episode's start (after the pre-roll).
    """
    from guide_policy import goal_paths
    from guide_policy.controller import STOP_COMMAND, ControllerCore
    from guide_sim.world import World

    world = World(traits, streams[Purpose.WORLD])
    world.start_episode(streams[Purpose.GAIT])
    sensors = WorldSensors(world, camera, streams[Purpose.DEPTH_NOISE], depth)
    core = ControllerCore(guide, person_check=person_check)
    guided = guide_episode(sensors, live, core, goal_local)
    guided.person_check = dict(core.episode_check)
    end = len(sensors.robot_poses) - 1
    human = np.array(sensors.human_poses[PRE_ROLL_STEPS:])
    robot = np.array(sensors.robot_poses[PRE_ROLL_STEPS:])
    for _ in range(POST_STOP_STEPS):
        sensors.execute(STOP_COMMAND)
    guided.comfort = sensors.comfort(PRE_ROLL_STEPS, end, end + POST_STOP_STEPS)
    return guided, human, robot, goal_paths.place(goal_local, human[0])


def _score(human_xy, goal_xy, steps):
    from guide_policy import metrics

    frechet = metrics.frechet_distance(goal_xy, human_xy) if len(human_xy) > 1 else \
        float(np.hypot(*(goal_xy[-1] - human_xy[0])))
    speed = metrics.path_speed(human_xy, paper.STEP_S)
    # An episode that never moved has no smoothness (not the best one, 0).
    sparc = metrics.spectral_arc_length(speed, 1.0 / paper.STEP_S) if len(speed) else math.nan
    return frechet, sparc, speed


def live_core(pair, depth='blocks'):
    """hppn_node's live core, taking the depth the user test senses (DEPTH_MODES)."""
    from guide_hppn.live import LiveHppn

    if depth == 'blocks':
        return LiveHppn(pair.hppn.model, pair.vae.model, depth_shape=BLOCK_SHAPE,
                        depth_dtype=np.float32)
    return LiveHppn(pair.hppn.model, pair.vae.model,
                    depth_shape=(paper.DEPTH_HEIGHT_PX // DEPTH_STEP,
                                 paper.DEPTH_WIDTH_PX // DEPTH_STEP))


def run_participant(args) -> list:
    """All episodes of one test participant (a worker's job).

    args: (population, run, index, hppn, vae, {policy: checkpoint}, path names, trials,
    depth[, {policy: hppn}[, person_check]]): a policy named in the optional dict reads that
    HPPN (a personalised guide its person's, guide_eval.adaptation), every other one hppn;
    person_check (default True) is ControllerCore's.
    """
    import torch

    from guide_hppn.checks import check_pair
    from guide_policy import goal_paths
    from guide_policy.policy import load_policy

    torch.set_num_threads(1)
    population, run, index, hppn, vae, policy_paths, path_names, trials, depth, *more = args
    hppn_of = {name: more[0].get(name, hppn) if more else hppn for name in policy_paths}
    person_check = bool(more[1]) if len(more) > 1 else True
    pairs = {path: check_pair(path, vae) for path in sorted(set(hppn_of.values()))}
    guides = {name: load_policy(path, pairs[hppn_of[name]].hppn.ckpt)
              for name, path in policy_paths.items()}
    lives = {path: live_core(pair, depth) for path, pair in pairs.items()}
    traits = test_traits(population, run, index)
    camera = CameraModel()
    goals = goal_paths.user_test_paths()
    path_index = {name: i + 1 for i, name in enumerate(goals)}
    out = []
    for policy, path, trial in schedule(population, run, index, list(guides), path_names,
                                        trials):
        streams = {p: stream(population, run, index, p, path_index[path], trial + 1)
                   for p in (Purpose.WORLD, Purpose.GAIT, Purpose.DEPTH_NOISE)}
        guided, human, robot, goal_world = run_episode(traits, guides[policy], goals[path],
                                                       lives[hppn_of[policy]], camera, streams,
                                                       depth, person_check)
        k = guided.steps
        frechet, sparc, h_speed = _score(human[:, :2], goal_world, k)
        r_speed = np.hypot(*np.diff(robot[:, :2], axis=0).T) / paper.STEP_S
        true_rel = relative_poses(robot[0], human[0])
        stopped = guided.stop_reason in ('policy', 'goal_end')
        out.append(Episode(traits.participant_id, policy, path, trial, k, stopped,
                           guided.stop_reason, k * paper.STEP_S, frechet, sparc,
                           human[:, :2].tolist(), robot[:, :2].tolist(), goal_world.tolist(),
                           r_speed.tolist(), h_speed.tolist(), guided.start_response.tolist(),
                           true_rel.tolist(), guided.start_estimate.tolist(),
                           **guided.comfort, person_check=guided.person_check).__dict__)
    return out


def latent_agreement(vae_path, population='development', run=0, frames=48,
                     steps=AGREEMENT_STEPS):
    """Measure how far the latents of the user test's cheaper depth are from full images'.

    Same scenes (test participants at random poses behind the robot), same sensor noise
    model, the VAE fed float32 as the live core feeds it. For the block means drawn
    directly (blocks) and each coarser render step: the mean |latent difference| from a
    full rendering, also relative to the spread of the latents across the scenes and to
    the same difference for a second full rendering with fresh noise (the sensor's own
    floor, step '1'). The blocks' ratio to that floor is what the user test's depth
    stands on (<= BLOCKS_AGREEMENT).
    """
    from guide_common.geometry import Pose2D
    from guide_drivers.xtion.depth_render import scene_depth
    from guide_hppn.depth_preprocess import downsample
    from guide_hppn.vae import encode_frames, load_vae
    from guide_sim.depth_blocks import sense_block_means
    from guide_sim.participant import Participant

    vae = load_vae(vae_path)
    rng = stream(population, run, 0, Purpose.MEASUREMENT)
    camera = CameraModel()
    variants = (1, *steps)
    images = {v: [] for v in ('full', 'blocks', *variants)}
    for i in range(frames):
        person = Participant(test_traits(population, run, i % 8), rng)
        robot = Pose2D()
        person.reset(robot)
        person.pose = Pose2D(-rng.uniform(0.55, 0.95), rng.uniform(-0.25, 0.25),
                             rng.uniform(-0.4, 0.4))
        scene = person.depth_scene(robot)
        images['full'].append(downsample(render_scene(scene, camera, rng=rng, step=1)))
        for step in variants:
            images[step].append(downsample(render_scene(scene, camera, rng=rng, step=step)))
        depth, box = scene_depth(scene, camera)
        images['blocks'].append(downsample(sense_block_means(depth, box, camera,
                                                             SensorNoise(), rng)))
    z = {k: encode_frames(vae, np.array(v, dtype=np.float32)[:, None])
         for k, v in images.items()}
    spread = float(z['full'].std(axis=0).mean())
    floor = float(np.abs(z['full'] - z[1]).mean())
    by_variant = {}
    for name in ('blocks', *variants):
        diff = float(np.abs(z['full'] - z[name]).mean())
        by_variant[str(name)] = {'mean_abs_latent_difference': diff,
                                 'relative_difference': diff / spread,
                                 'to_noise_floor': diff / floor if floor > 0 else math.nan}
    blocks = by_variant.pop('blocks')
    return {'frames': frames, 'latent_spread_std': spread, 'steps': by_variant,
            'blocks': blocks, 'blocks_bound': BLOCKS_AGREEMENT,
            'blocks_hold': bool(blocks['to_noise_floor'] <= BLOCKS_AGREEMENT),
            'step_used': DEPTH_STEP}


def run_user_test(hppn, vae, policy_paths: dict, out_dir, participants: int = 8,
                  trials: int = 3, paths=None, population: str = 'development', run: int = 0,
                  jobs: int = 2, show_progress: bool = True, depth: str = 'blocks',
                  person_check: bool = True) -> dict:
    """Run the user test; write episodes.json (and its wall time to timing.json); return them."""
    from guide_policy import goal_paths

    path_names = list(paths or goal_paths.user_test_paths())
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths_by_name = {k: str(v) for k, v in policy_paths.items()}
    jobs_args = [(population, run, i, str(hppn), str(vae), paths_by_name, path_names, trials,
                  depth, {}, person_check) for i in range(participants)]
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
    people = [test_traits(population, run, i) for i in range(participants)]
    facts = {'participants': [t.participant_id for t in people],
             'traits': [t.as_dict() for t in people],
             'paths': path_names, 'trials': trials, 'policies': list(policy_paths),
             'population': population, 'run': run, 'pre_roll_steps': PRE_ROLL_STEPS,
             'depth': depth, 'depth_step': DEPTH_STEP, 'post_stop_s': POST_STOP_S,
             'person_check': person_check}
    seconds = time.perf_counter() - began
    (out / 'episodes.json').write_text(json.dumps({'facts': facts, 'episodes': episodes}))
    (out / 'timing.json').write_text(json.dumps({'seconds': seconds, 'episodes': len(episodes)}))
    return {'facts': facts, 'episodes': episodes, 'seconds': seconds}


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
    p.add_argument('--population', choices=list(POPULATIONS), default='development',
                   help='which test population: development for trying things, '
                   'confirmation for the reproduction only')
    p.add_argument('--run', type=int, default=0,
                   help='which draw of the population (>= 0): its people, order and noise')
    p.add_argument('--depth', choices=DEPTH_MODES, default=DEPTH_MODES[0],
                   help="the robot's depth: the VAE's block means drawn from the sensor model "
                   '(blocks), or the 640 x 480 image reduced as hppn_node does (image)')
    p.add_argument('--jobs', type=int, default=2,
                   help='participants run in parallel (worker processes)')
    p.add_argument('--no-progress', action='store_true',
                   help='no progress bar (it shows on stderr when that is a terminal)')
    p.add_argument('--no-person-check', action='store_true',
                   help='the controller without its person check (guide_policy.person_trust):'
                   ' for comparing the check against none')
    a = p.parse_args(argv)
    from guide_hppn import checkpoint, checks
    from guide_policy.policy import load_policy

    checks.check_counts(p, a, at_least_one=('participants', 'trials', 'jobs'),
                        non_negative=('run',))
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
                           a.population, a.run, a.jobs, not a.no_progress, a.depth,
                           not a.no_person_check)
    from guide_eval.report import write_report

    report = write_report(result, a.out, hppn=a.hppn, vae=a.vae, policy_paths=policies)
    print(f'user_test: {len(result["episodes"])} episodes in {result["seconds"]:.0f} '
          f's; report {report}')


if __name__ == '__main__':
    main()
