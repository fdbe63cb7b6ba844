"""guide-collect: the offline data-collection path, without DDS.

Runs the same robot, handle and participant models as the live graph, drives
them with the same random guidance, and writes bags with the same topics,
types and layout: bags/<dataset>/<participant>/ (one rosbag2 bag per
participant session), plus participants.json with the traits that made them.
"""

import argparse
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
import json
import pathlib
import sys
import time

from guide_collect.random_guidance import GuidanceConfig, session_rng, session_ticks
from guide_common import bag_layout as layout
from guide_common import paper, streams
from guide_common.bag_writer import SessionWriter
from guide_common.command import MAX_WHEEL_RADPS, check_wheel_range
from guide_common.depth_codec import encode_png
from guide_common.messages import MessageFactory
from guide_drivers.xtion.depth_render import CameraModel, render_scene
from guide_sim.participant import episode_rng, participant_traits
from guide_sim.world import HandleSim, World

SUBSTEPS = 5
"""World steps of 50 ms per 250 ms control step."""
REST_S = 2.0
"""Pause between episodes, s (the robot stops; the person lets the handle rest)."""


@dataclass
class Summary:
    participants: int = 0
    episodes: int = 0
    steps: int = 0
    frames: int = 0
    bytes: int = 0
    seconds: float = 0.0
    contacts: int = 0
    """World steps (50 ms) in which a person's torso touched the robot (layout.CONTACT)."""

    def line(self):
        return (f'{self.participants} participants, {self.episodes} episodes, {self.steps} '
                f'steps, {self.frames} depth frames, {self.contacts} contact steps, '
                f'{self.bytes / 1e6:.1f} MB in '
                f'{self.seconds:.1f} s ({self.episodes / max(self.seconds, 1e-9):.2f} '
                f'episodes/s, {self.frames / max(self.seconds, 1e-9):.1f} frames/s, '
                f'{self.bytes / max(self.frames, 1):.0f} bytes/frame)')


class EncodeAhead:
    """A session writer whose depth frames are PNG-encoded in a thread while the world steps on.

    The encode is half of a frame's CPU time and releases the GIL, so one
    session uses a second core where one is free (a session alone, or the last
    of an odd number on two jobs). Writes reach the bag in exactly the order
    they were made, so the bag is byte for byte what a plain writer makes;
    at most `ahead` frames wait, and close() writes everything before the
    bag closes (also on an error, so what was recorded is kept).
    """

    def __init__(self, writer, ahead: int = 4):
        self.writer = writer
        self.ahead = ahead
        self.pool = ThreadPoolExecutor(1, thread_name_prefix='png')
        self.queue = deque()
        self.frames = 0

    def write(self, topic, stamp_ns, data):
        """Queue a write; data is bytes, or a Future of bytes (a frame being encoded)."""
        self.queue.append((topic, stamp_ns, data))
        self._drain(block_over=self.ahead)

    def encode(self, topic, stamp_ns, make):
        """Queue a write whose bytes make() computes in the encode thread."""
        self.frames += 1
        self.write(topic, stamp_ns, self.pool.submit(make))

    def _drain(self, block_over):
        while self.queue:
            topic, stamp_ns, data = self.queue[0]
            if isinstance(data, Future):
                if not data.done() and self.frames <= block_over:
                    return
                data = data.result()
                self.frames -= 1
            self.queue.popleft()
            self.writer.write(topic, stamp_ns, data)

    def close(self):
        try:
            self._drain(block_over=-1)
        finally:
            self.pool.shutdown(wait=True, cancel_futures=True)

    @property
    def bytes(self):
        return self.writer.bytes


def render_person(person, robot_pose, camera, rng, step):
    """Return the depth image (uint16, mm) the robot's camera sees of the person."""
    return render_scene(person.depth_scene(robot_pose), camera, rng=rng, step=step)


@dataclass(frozen=True)
class SessionModels:
    """The handle, camera and PNG encoder a session records through.

    The defaults are the product's; another implementation goes in here to be compared
    with it on the same seeds (guide_sim.collect_pre13: the path before issue 13).
    """

    handle: Callable = HandleSim
    """Build the world's handle: advance(duration_s, hand_force_n), user_force_n(), reset()."""
    render: Callable = render_person
    """(person, robot pose, camera, rng, step) -> uint16 depth image, mm."""
    encode: Callable = encode_png
    """uint16 depth image -> compressedDepth bytes."""


def record_state(writer, factory, world, stamp_ns, rng, depth_step, camera, last,
                 models=SessionModels()):
    """Write what the sensors see at stamp_ns: mocap, handle force, depth, odometry, motion.

    Returns (odometry pose, stamp_ns): where the next step's robot motion starts.
    """
    robot, person = world.robot, world.person
    writer.write(layout.MOCAP_ROBOT, stamp_ns, factory.serialize(
        factory.pose_stamped(stamp_ns, robot.pose), layout.MOCAP_ROBOT))
    writer.write(layout.MOCAP_HUMAN, stamp_ns, factory.serialize(
        factory.pose_stamped(stamp_ns, person.torso_pose()), layout.MOCAP_HUMAN))
    writer.write(layout.HANDLE_FORCE, stamp_ns, factory.serialize(
        factory.wrench(stamp_ns, world.handle.user_force_n()), layout.HANDLE_FORCE))
    depth = models.render(person, robot.pose, camera, rng, depth_step)

    def depth_message():
        return factory.serialize(factory.compressed_depth(stamp_ns, models.encode(depth)),
                                 layout.DEPTH)
    if isinstance(writer, EncodeAhead):
        writer.encode(layout.DEPTH, stamp_ns, depth_message)
    else:
        writer.write(layout.DEPTH, stamp_ns, depth_message())
    odo = robot.odometry
    writer.write(layout.ODOM, stamp_ns, factory.serialize(
        factory.odometry(stamp_ns, odo.pose, odo.v_mps, odo.w_radps), layout.ODOM))
    if last is not None:
        dx, dy, dth = last[0].relative(odo.pose)
        writer.write(layout.ROBOT_MOTION, stamp_ns, factory.serialize(
            factory.robot_motion(stamp_ns, dx, dy, dth, (stamp_ns - last[1]) * 1e-9),
            layout.ROBOT_MOTION))
    return odo.pose, stamp_ns


def collect_session(path, seed: int, participant_index: int, episodes: int,
                    storage='mcap', depth_step: int = 1, guidance=GuidanceConfig(),
                    start_ns: int = 1_700_000_000 * 10 ** 9, progress=None,
                    encode_ahead: int = 4, models: SessionModels = SessionModels()) -> Summary:
    """One participant's session: `episodes` random-guidance episodes into one bag.

    encode_ahead: depth frames PNG-encoded in a thread ahead of the bag (EncodeAhead;
    0 encodes in line). The bag is the same either way. models: the handle, camera
    and encoder it records through (SessionModels).
    """
    def stream(purpose, episode=None):
        if purpose == streams.Purpose.GUIDANCE:
            return session_rng(seed, participant_index)
        if purpose == streams.Purpose.GAIT:
            return episode_rng(seed, participant_index, episode)
        return streams.training(seed, participant_index, purpose)
    return collect_person(path, participant_traits(seed, participant_index), stream, episodes,
                          storage, depth_step, guidance, start_ns, progress, encode_ahead,
                          models)


def collect_person(path, traits, stream, episodes: int, storage='mcap', depth_step: int = 1,
                   guidance=GuidanceConfig(), start_ns: int = 1_700_000_000 * 10 ** 9,
                   progress=None, encode_ahead: int = 4,
                   models: SessionModels = SessionModels()) -> Summary:
    """Record a session of any person: collect_session's, with the traits and streams given.

    stream(purpose, episode=None) -> the Generator of a Purpose: WORLD, GUIDANCE and
    DEPTH_NOISE for the session, GAIT for each episode (from 0). A calibration session of
    a new person (guide_eval.adaptation) is recorded through it.
    """
    world = World(traits, stream(streams.Purpose.WORLD), handle=models.handle)
    actions_rng = stream(streams.Purpose.GUIDANCE)
    depth_rng = stream(streams.Purpose.DEPTH_NOISE)
    camera = CameraModel()
    factory = MessageFactory()
    event = factory.store.types[layout.TOPICS[layout.EPISODE]]
    step_ns = int(round(paper.STEP_S * 1e9))
    summary = Summary(participants=1)
    t_ns = start_ns
    rest_steps = int(round(REST_S / paper.STEP_S))
    with SessionWriter(path, storage) as bag:
        writer = EncodeAhead(bag, encode_ahead) if encode_ahead > 0 else bag
        try:
            last = None
            for tick in session_ticks(actions_rng, episodes, guidance, rest_steps):
                if tick.done:
                    break
                if tick.event == 'start':
                    world.start_episode(stream(streams.Purpose.GAIT, tick.episode))
                    writer.write(layout.EPISODE, t_ns, factory.serialize(factory.episode_event(
                        t_ns, event.START, tick.episode, traits.participant_id), layout.EPISODE))
                    last = None
                left, right, stop_degree = tick.command
                if tick.step >= 0 or tick.event == 'stop':
                    last = record_state(writer, factory, world, t_ns, depth_rng, depth_step,
                                        camera, last, models)
                    summary.frames += 1
                    writer.write(layout.WHEEL_CMD, t_ns, factory.serialize(
                        factory.wheel_command(t_ns, left, right, stop_degree), layout.WHEEL_CMD))
                    world.robot.command(left, right, stop_degree)
                if tick.event == 'stop':
                    writer.write(layout.EPISODE, t_ns, factory.serialize(factory.episode_event(
                        t_ns, event.STOP, tick.episode, traits.participant_id), layout.EPISODE))
                    summary.episodes += 1
                    summary.steps += tick.steps
                    if progress is not None:
                        progress(1)
                    continue
                for k in range(SUBSTEPS):
                    world.step()
                    if world.contact:
                        stamp = t_ns + (k + 1) * step_ns // SUBSTEPS
                        torso = world.person_in_robot_frame()
                        writer.write(layout.CONTACT, stamp, factory.serialize(
                            factory.point(stamp, torso.x_m, torso.y_m), layout.CONTACT))
                        summary.contacts += 1
                t_ns += step_ns
        finally:
            if writer is not bag:
                writer.close()
    summary.bytes = bag.bytes
    return summary


_progress_queue = None
"""In a worker process: where finished episodes are reported (one item per episode)."""


def _worker_init(queue):
    global _progress_queue
    _progress_queue = queue


def _session_job(args):
    out, seed, index, episodes, storage, depth_step, guidance = args
    report = _progress_queue.put if _progress_queue is not None else None
    return collect_session(out / participant_traits(seed, index).participant_id, seed, index,
                           episodes, storage, depth_step, guidance, progress=report)


def _run_parallel(jobs, jobs_args, progress):
    """Write the sessions in `jobs` worker processes; progress(n) as episodes finish anywhere."""
    import multiprocessing
    import queue as queue_module

    context = multiprocessing.get_context('spawn')
    episodes = context.Queue()
    with context.Pool(jobs, initializer=_worker_init, initargs=(episodes,)) as pool:
        pending = pool.map_async(_session_job, jobs_args, chunksize=1)
        while True:
            try:
                progress(episodes.get(timeout=0.2))
            except queue_module.Empty:
                if pending.ready():
                    break
        sessions = pending.get()
    while True:  # what was reported after the last look
        try:
            progress(episodes.get_nowait())
        except queue_module.Empty:
            break
    return sessions


def collect(out_dir, participants: int, episodes: int, seed: int = 0, storage='mcap',
            depth_step: int = 1, first_participant: int = 0, show_progress=True,
            jobs: int = 1, guidance: GuidanceConfig = GuidanceConfig()) -> Summary:
    """Write a dataset: one session bag per participant, and participants.json.

    jobs > 1 writes that many sessions at once in worker processes; the progress
    bar counts episodes over all of them. The bags do not depend on jobs.
    """
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    total = Summary()
    began = time.perf_counter()
    indices = list(range(first_participant, first_participant + participants))
    traits = {participant_traits(seed, i).participant_id: participant_traits(seed, i).as_dict()
              for i in indices}
    bar = None
    if show_progress:
        from tqdm import tqdm

        bar = tqdm(total=participants * episodes, unit='episode', file=sys.stderr)
    progress = bar.update if bar else (lambda n: None)
    jobs = max(1, min(jobs, participants))
    if jobs > 1:
        sessions = _run_parallel(jobs, [(out, seed, i, episodes, storage, depth_step, guidance)
                                        for i in indices], progress)
    else:
        sessions = [collect_session(out / participant_traits(seed, i).participant_id, seed, i,
                                    episodes, storage, depth_step, guidance, progress=progress)
                    for i in indices]
    for s in sessions:
        total.participants += 1
        total.episodes += s.episodes
        total.steps += s.steps
        total.frames += s.frames
        total.bytes += s.bytes
        total.contacts += s.contacts
    if bar:
        bar.close()
    total.seconds = time.perf_counter() - began
    (out / 'participants.json').write_text(json.dumps(
        {'seed': seed, 'depth_step': depth_step,
         'wheel_range_radps': [guidance.wheel_min_radps, guidance.wheel_max_radps],
         'participants': traits}, indent=1))
    return total


def main(argv=None):
    """Check the arguments, then collect; a user error is one line and exit status 2."""
    from guide_common.dataset import DEPTH_SHAPES

    parser = argparse.ArgumentParser(
        prog='collect', description='Offline random-guidance sessions with simulated '
        'participants, written as rosbag2 bags (no DDS): one bag per participant, '
        'OUT/<id>/, and OUT/participants.json with their traits.',
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog='example: ros2 run guide_sim collect bags/sim --participants 12 --episodes 6 '
        '--depth-step 8 --jobs 2')
    parser.add_argument('out', help='dataset folder to write, e.g. bags/sim (created; it must '
                        'not hold a bag of these participants yet)')
    parser.add_argument('--participants', type=int, default=paper.PAPER_PARTICIPANTS,
                        help='simulated participants, one session bag each')
    parser.add_argument('--episodes', type=int, default=paper.PAPER_EPISODES_PER_PARTICIPANT,
                        help='random-guidance episodes per participant (15 to 30 s each)')
    parser.add_argument('--first-participant', type=int, default=0,
                        help='index of the first participant: ids P<index> on (held-out sets '
                        'use others)')
    parser.add_argument('--seed', type=int, default=0,
                        help='seed of the population, their traits and the guidance (>= 0)')
    parser.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap',
                        help='rosbag2 storage plugin')
    steps = {paper.DEPTH_HEIGHT_PX // h: (w, h) for h, w in DEPTH_SHAPES
             if paper.DEPTH_HEIGHT_PX % h == 0}
    parser.add_argument('--depth-step', type=int, default=1,
                        help='render every n-th depth pixel: ' + ', '.join(
                            f'{n} ({w} x {h} px)' for n, (w, h) in sorted(steps.items())))
    parser.add_argument('--jobs', type=int, default=1,
                        help='sessions written in parallel (worker processes)')
    parser.add_argument('--wheel-min-radps', type=float, default=paper.COLLECT_WHEEL_MIN_RADPS,
                        help="slowest wheel speed the random guidance draws, rad/s (the "
                        "paper's; lower: data on which a guide may learn to slow down)")
    parser.add_argument('--wheel-max-radps', type=float, default=paper.COLLECT_WHEEL_MAX_RADPS,
                        help="fastest wheel speed drawn, rad/s (at most the base's "
                        f'{MAX_WHEEL_RADPS:g})')
    parser.add_argument('--no-progress', action='store_true',
                        help='no progress bar (it shows on stderr when that is a terminal)')
    args = parser.parse_args(argv)
    for name in ('participants', 'episodes', 'jobs'):
        if getattr(args, name) < 1:
            parser.error(f'--{name.replace("_", "-")} must be at least 1, not '
                         f'{getattr(args, name)}')
    for name in ('first_participant', 'seed'):
        if getattr(args, name) < 0:
            parser.error(f'--{name.replace("_", "-")} must be 0 or more, not '
                         f'{getattr(args, name)}')
    try:
        check_wheel_range(args.wheel_min_radps, args.wheel_max_radps)
    except ValueError as err:
        parser.error(f'--wheel-min-radps / --wheel-max-radps: {err}')
    if args.depth_step not in steps:
        parser.error(f'--depth-step {args.depth_step}: the dataset reader accepts only '
                     + ' or '.join(f'{n} ({w} x {h} px)' for n, (w, h) in sorted(steps.items())))
    out = pathlib.Path(args.out)
    if out.exists() and not out.is_dir():
        parser.error(f'{out} is a file, not a folder; give a dataset folder to write')
    ids = [participant_traits(args.seed, i).participant_id
           for i in range(args.first_participant, args.first_participant + args.participants)]
    taken = [pid for pid in ids if (out / pid).exists()]
    if taken:
        parser.error(f'{out} already holds {", ".join(taken)}; remove them or write to another '
                     'folder (or collect others with --first-participant)')
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        parser.error(f'cannot create {out} ({err.strerror}); give a folder you can write to')
    summary = collect(args.out, args.participants, args.episodes, args.seed, args.storage,
                      args.depth_step, args.first_participant,
                      not args.no_progress and sys.stderr.isatty(), args.jobs,
                      GuidanceConfig(wheel_min_radps=args.wheel_min_radps,
                                     wheel_max_radps=args.wheel_max_radps))
    print(f'collect: {summary.line()}')


if __name__ == '__main__':
    main()
