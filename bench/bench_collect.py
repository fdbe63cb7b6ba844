"""Offline collection speed, old path against new, in one run; PNG level; paper-sized projection.

Writes the same sessions (2 participants, EPISODES episodes each, full 640 x 480
depth, PNG, mcap) four ways: the new path and the pre-#13 path (the reference
renderer, handle loop and PNG settings of guide_sim.collect_pre13.PRE13, each
frame encoded in line), each on one job and on two. The new path encodes frames
in a thread (collect.EncodeAhead), so one job alone may use both cores: the 11th
paper session runs alone. Prints
depth frames/s for each, the new/old ratios, bytes per frame, the PNG encode's size and time per
compression level on rendered frames, and the projected time and size of the
paper-sized dataset (11 participants x 140 episodes); ends with one JSON line.

The machine is shared and noisy: compare figures of one run only. Besides the
wall-clock rates it reports the CPU time per frame (this process and its
reaped workers), and what two cores would give if nobody else used them.
Usage: python bench/bench_collect.py [EPISODES]
"""

import json
import multiprocessing
import os
import pathlib
import resource
import sys
import tempfile
import time
import types

import numpy as np

from guide_common import paper
from guide_common.depth_codec import encode_png
from guide_drivers.xtion.depth_render import CameraModel
from guide_sim.collect import Summary, collect, collect_session, render_person
from guide_sim.collect_pre13 import PRE13, old_encode_png
from guide_sim.participant import participant_traits

EPISODES = int(sys.argv[1]) if len(sys.argv) > 1 else 4
PARTICIPANTS = 2
SEED = 0
TARGET_MIN = 15.0
PNG_LEVELS = (0, 1, 2, 3)


def _old_session(args):
    out, index, episodes = args
    return collect_session(out / participant_traits(SEED, index).participant_id, SEED, index,
                           episodes, encode_ahead=0, models=PRE13)


def cpu_s():
    """CPU seconds used so far by this process and its finished (reaped) workers."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), \
        resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run(out, jobs: int, old: bool, episodes: int = EPISODES):
    """Collect PARTICIPANTS x episodes into out, by the old or new path; (Summary, CPU s)."""
    cpu = cpu_s()
    summary = _run(out, jobs, old, episodes)
    return summary, cpu_s() - cpu


def _run(out, jobs: int, old: bool, episodes: int) -> Summary:
    if not old:
        return collect(out, PARTICIPANTS, episodes, seed=SEED, show_progress=False, jobs=jobs)
    began = time.perf_counter()
    args = [(out, i, episodes) for i in range(PARTICIPANTS)]
    if jobs == 1:
        sessions = [_old_session(a) for a in args]
    else:  # as collect(jobs=2) does it: spawned workers, one session each
        context = multiprocessing.get_context('spawn')
        with context.Pool(jobs) as pool:
            sessions = pool.map(_old_session, args, chunksize=1)
    total = Summary()
    for s in sessions:
        total.participants += 1
        total.episodes += s.episodes
        total.steps += s.steps
        total.frames += s.frames
        total.bytes += s.bytes
    total.seconds = time.perf_counter() - began
    return total


def png_levels(frames=12, repeats=3):
    """Return {level: (bytes per frame, ms per frame)} of encode_png on rendered frames."""
    from guide_sim.world import World

    world = World(participant_traits(SEED, 0), np.random.default_rng(0))
    world.start_episode()
    rng = np.random.default_rng(1)
    images = []
    for k in range(frames):
        world.robot.command(3.0 + 0.1 * k, 3.5)
        for _ in range(5):
            world.step()
        images.append(render_person(world.person, world.robot.pose, CameraModel(), rng, 1))
    def measure(encode):
        sizes = [len(encode(img)) for img in images]
        best = np.inf
        for _ in range(repeats):
            began = time.process_time()
            for img in images:
                encode(img)
            best = min(best, (time.process_time() - began) / len(images))
        return float(np.mean(sizes)), best * 1e3

    out = {str(level): measure(lambda img, level=level: encode_png(img, level))
           for level in PNG_LEVELS}
    # What encode_png did before #13: level 1, libpng's adaptive filter, default strategy.
    out['1-pre13'] = measure(old_encode_png)
    return out


def main():
    load = os.getloadavg()[0]
    results, cpu, start = _runs()
    levels = png_levels()
    m = _rates(results, cpu, start)
    _print_rates(results, start, levels, load, m)
    print(json.dumps(_figures(start, levels, load, m)))


def _runs():
    """Run both paths on 1 and 2 jobs, with episodes and without; return their measures."""
    results, cpu, start = {}, {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for old in (True, False):
            for jobs in (1, 2):
                name = f'{"old" if old else "new"}_{jobs}'
                results[name], cpu[name] = run(pathlib.Path(tmp) / name, jobs, old)
                # The same with no episodes: start-up (workers, imports, bags), once a run.
                empty, empty_cpu = run(pathlib.Path(tmp) / f'{name}_empty', jobs, old, 0)
                start[name] = (empty.seconds, empty_cpu)
    return results, cpu, start


def _rates(results, cpu, start):
    """Return the rates measured and what they project for a paper-sized dataset."""
    paper_sessions = paper.PAPER_PARTICIPANTS
    paper_episodes = paper_sessions * paper.PAPER_EPISODES_PER_PARTICIPANT
    fps = {k: s.frames / s.seconds for k, s in results.items()}
    cpu_ms = {k: cpu[k] / s.frames * 1e3 for k, s in results.items()}
    # Steady state: without the start-up, which a paper-sized run pays once.
    steady_fps = {k: s.frames / max(s.seconds - start[k][0], 1e-9) for k, s in results.items()}
    steady_cpu_ms = {k: (cpu[k] - start[k][1]) / s.frames * 1e3 for k, s in results.items()}
    # What two cores would do if they were all ours: 2 / CPU time per frame (2 jobs).
    free_fps = {k: 2e3 / steady_cpu_ms[f'{k}_2'] for k in ('old', 'new')}
    new1, new2 = results['new_1'], results['new_2']
    frames_per_episode = new1.frames / new1.episodes
    paper_frames = paper_episodes * frames_per_episode
    bytes_per_frame = new2.bytes / new2.frames
    # Sessions are the unit of parallel work: 11 sessions on 2 jobs are 5 rounds of two,
    # then one session alone (at the one-job rate).
    session_frames = paper_frames / paper_sessions
    pairs, alone = divmod(paper_sessions, 2)
    # At the rates measured here (steady state: a paper-sized run starts its workers once).
    projected_s = (pairs * 2 * session_frames / steady_fps['new_2']
                   + alone * session_frames / steady_fps['new_1'])
    balanced_s = paper_frames / steady_fps['new_2']
    free_s = (pairs * 2 * session_frames + alone * 2 * session_frames) / free_fps['new']
    return types.SimpleNamespace(
        paper_episodes=paper_episodes, fps=fps, cpu_ms=cpu_ms, steady_fps=steady_fps,
        steady_cpu_ms=steady_cpu_ms, free_fps=free_fps, paper_frames=paper_frames,
        bytes_per_frame=bytes_per_frame, session_frames=session_frames, pairs=pairs,
        alone=alone, projected_s=projected_s, balanced_s=balanced_s, free_s=free_s)


def _print_rates(results, start, levels, load, m):
    print(f'bench_collect: offline collection, {PARTICIPANTS} participants x {EPISODES} '
          f'episodes, full 640 x 480 depth, PNG level 1, mcap; {os.cpu_count()} cores, '
          f'load average {load:.1f} at the start (others share them)')
    for k, s in results.items():
        print(f'  {k.replace("_", " path, ")} job(s): {s.line()}; '
              f'{m.cpu_ms[k]:.1f} ms CPU/frame; '
              f'without the start-up ({start[k][0]:.1f} s, {start[k][1]:.1f} CPU s): '
              f'{m.steady_fps[k]:.1f} frames/s, {m.steady_cpu_ms[k]:.1f} ms CPU/frame')
    print(f'  new/old: {m.fps["new_1"] / m.fps["old_1"]:.2f}x on 1 job, '
          f'{m.fps["new_2"] / m.fps["old_2"]:.2f}x on 2 jobs; 2 jobs/1 job: '
          f'{m.fps["old_2"] / m.fps["old_1"]:.2f}x old, '
          f'{m.fps["new_2"] / m.fps["new_1"]:.2f}x new')
    print(f'  steady state new/old: '
          f'{m.steady_fps["new_1"] / m.steady_fps["old_1"]:.2f}x on 1 job, '
          f'{m.steady_fps["new_2"] / m.steady_fps["old_2"]:.2f}x on 2 jobs; CPU time per frame '
          f'{m.steady_cpu_ms["old_2"] / m.steady_cpu_ms["new_2"]:.2f}x less; on 2 free cores '
          f'(2 / CPU time per frame): {m.free_fps["old"]:.0f} frames/s old, '
          f'{m.free_fps["new"]:.0f} new')
    print('  PNG encode (rendered frames, CPU time; the bags use level 1):')
    for level, (size, ms) in levels.items():
        what = ('level 1, pre-#13 settings (adaptive filter)' if level == '1-pre13'
                else f'level {level}')
        print(f'    {what}: {size / 1e3:6.1f} KB/frame, {ms:5.2f} ms/frame, '
              f'{m.paper_frames * size / 1e9:5.1f} GB for the paper-sized dataset')
    print(f'  paper-sized dataset ({paper.PAPER_PARTICIPANTS} x '
          f'{paper.PAPER_EPISODES_PER_PARTICIPANT} = {m.paper_episodes} episodes, '
          f'~{m.paper_frames / 1e3:.0f}K frames, '
          f'{m.paper_frames * m.bytes_per_frame / 1e9:.1f} GB):')
    print(f'    new path on 2 jobs at the rates measured here: {m.projected_s / 60:.1f} min '
          f'({m.pairs} rounds of two sessions, {m.alone} alone; {m.balanced_s / 60:.1f} min if '
          f'perfectly balanced); target <= {TARGET_MIN:.0f} min, '
          f'>= {m.paper_frames / (TARGET_MIN * 60):.0f} frames/s')
    print(f'    old path on 2 jobs at the rates measured here: '
          f'{m.paper_frames / m.steady_fps["old_2"] / 60:.1f} min (balanced)')
    print(f'    on 2 free cores (from CPU time): {m.free_s / 60:.1f} min new, '
          f'{m.paper_frames / m.free_fps["old"] / 60:.1f} min old')


def _figures(start, levels, load, m):
    """Return the figures of the run as the JSON line the bench prints last."""
    return {
        'bench': 'collect', 'participants': PARTICIPANTS, 'episodes': EPISODES,
        'frames_per_s_old_1job': round(m.fps['old_1'], 1),
        'frames_per_s_old_2jobs': round(m.fps['old_2'], 1),
        'frames_per_s_new_1job': round(m.fps['new_1'], 1),
        'frames_per_s_new_2jobs': round(m.fps['new_2'], 1),
        'ratio_new_old_1job': round(m.fps['new_1'] / m.fps['old_1'], 2),
        'ratio_new_old_2jobs': round(m.fps['new_2'] / m.fps['old_2'], 2),
        'cpu_ms_per_frame': {k: round(v, 2) for k, v in m.cpu_ms.items()},
        'steady_frames_per_s': {k: round(v, 1) for k, v in m.steady_fps.items()},
        'steady_cpu_ms_per_frame': {k: round(v, 2) for k, v in m.steady_cpu_ms.items()},
        'startup_s': {k: round(v[0], 2) for k, v in start.items()},
        'frames_per_s_2_free_cores_old': round(m.free_fps['old'], 1),
        'frames_per_s_2_free_cores_new': round(m.free_fps['new'], 1),
        'load_average': round(load, 1),
        'bytes_per_frame': round(m.bytes_per_frame),
        'png_levels': {k: {'bytes': round(v[0]), 'ms': round(v[1], 2)}
                       for k, v in levels.items()},
        'paper_frames': round(m.paper_frames),
        'paper_minutes_2jobs': round(m.projected_s / 60, 1),
        'paper_minutes_2jobs_balanced': round(m.balanced_s / 60, 1),
        'paper_minutes_2_free_cores': round(m.free_s / 60, 1),
        'paper_gb': round(m.paper_frames * m.bytes_per_frame / 1e9, 1),
        'target_frames_per_s_2jobs': round(m.paper_frames / (TARGET_MIN * 60)),
    }


if __name__ == '__main__':
    main()
