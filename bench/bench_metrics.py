"""Bench: the CMA-ES reward's metrics for one generation (512 episodes) on this machine.

Times frechet_distance_batch (5 cm resampling) for 512 human paths of up to 101
steps against their 4 m goals, SPARC of their speeds, and one step of
immediate_goal at batch 512; measures how far the 5 cm batch Fréchet reads
from the 5 mm scalar one on the same reward-like paths. Ends with one JSON line.
"""

import json
import time

import numpy as np

from guide_common import paper
from guide_policy.goal_paths import GoalTrack, place, random_goal_paths
from guide_policy.metrics import (
    arc_length,
    frechet_distance,
    frechet_distance_batch,
    path_speed,
    spectral_arc_length_batch,
)

EPISODES = paper.CMA_POPULATION * paper.CMA_PATHS_PER_CANDIDATE
MAX_POINTS = paper.EPISODE_CAP_STEPS + 1


def reward_like_paths(rng, goals):
    """Return human paths (B, 101, 2) and lengths (B,): the goal walked at 0.15-0.4 m/s, off it."""
    batch = goals.shape[0]
    speed = rng.uniform(0.15, 0.4, batch)
    steps = np.minimum(np.ceil(4.0 / (speed * paper.STEP_S)).astype(int), paper.EPISODE_CAP_STEPS)
    s = np.minimum(np.arange(MAX_POINTS)[None, :] * speed[:, None] * paper.STEP_S, 4.0)
    goal_s = arc_length(goals)
    on_goal = np.stack([np.stack([np.interp(s[k], goal_s[k], goals[k, :, c]) for c in (0, 1)],
                                 axis=-1) for k in range(batch)])
    t = np.linspace(0.0, 1.0, MAX_POINTS)[None, :]
    wave = np.sin(np.pi * t * rng.uniform(0.5, 2, (batch, 1)))
    lateral = rng.uniform(-0.3, 0.3, (batch, 1)) * wave
    offset = np.stack([0.02 * rng.normal(size=(batch, MAX_POINTS)),
                       lateral + 0.01 * rng.normal(size=(batch, MAX_POINTS))], axis=-1)
    return on_goal + offset, steps + 1


def median_ms(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main():
    rng = np.random.default_rng(0)
    # A generation: 16 goal paths, each walked by the 32 candidates' episodes.
    unique = place(random_goal_paths(rng, paper.CMA_PATHS_PER_CANDIDATE),
                   np.zeros((paper.CMA_PATHS_PER_CANDIDATE, 3)))
    goal_index = np.tile(np.arange(paper.CMA_PATHS_PER_CANDIDATE), paper.CMA_POPULATION)
    goals = unique[goal_index]
    paths, lengths = reward_like_paths(rng, goals)
    u32, g32, p32 = (x.astype(np.float32) for x in (unique, goals, paths))
    frechet_ms = median_ms(lambda: frechet_distance_batch(u32, p32, lengths, goal_index), 9)
    per_episode_ms = median_ms(lambda: frechet_distance_batch(g32, p32, lengths), 5)
    frechet64_ms = median_ms(lambda: frechet_distance_batch(unique, paths, lengths,
                                                            goal_index), 5)
    speeds = path_speed(paths, paper.STEP_S)
    sparc_ms = median_ms(lambda: spectral_arc_length_batch(speeds, 1 / paper.STEP_S,
                                                           lengths - 1), 7)
    speeds32 = speeds.astype(np.float32)
    sparc32_ms = median_ms(lambda: spectral_arc_length_batch(speeds32, 1 / paper.STEP_S,
                                                             lengths - 1), 7)
    pose = np.concatenate([p32[:, 5], np.zeros((EPISODES, 1), np.float32)], axis=1)
    progress = np.full(EPISODES, 0.2, np.float32)
    track = GoalTrack(g32)  # built once per generation, as the simulator does
    goal_ms = median_ms(lambda: track.immediate(pose, progress), 50)
    batch = frechet_distance_batch(u32, p32, lengths, goal_index)
    check = rng.choice(EPISODES, 48, replace=False)
    fine = np.array([frechet_distance(goals[k], paths[k, :lengths[k]]) for k in check])
    err = np.abs(batch[check] - fine)
    figures = {
        'episodes': EPISODES,
        'mean_points': float(lengths.mean()),
        'frechet_batch_ms_f32': round(frechet_ms, 2),
        'frechet_batch_ms_f64': round(frechet64_ms, 2),
        'frechet_batch_ms_per_episode_goals': round(per_episode_ms, 2),
        'frechet_target_ms': 50.0,
        'frechet_batch_vs_5mm_max_err_m': round(float(err.max()), 5),
        'frechet_batch_vs_5mm_mean_err_m': round(float(err.mean()), 5),
        'frechet_mean_m': round(float(batch.mean()), 4),
        'sparc_batch_ms': round(sparc_ms, 2),
        'sparc_batch_ms_f32': round(sparc32_ms, 2),
        'immediate_goal_step_ms': round(goal_ms, 3),
    }
    print(f'bench_metrics: {EPISODES} episodes (mean {lengths.mean():.0f} points) '
          f'against 4 m goals, median of repeats')
    print(f'  Fréchet batch (5 cm), 16 goals by index: {frechet_ms:.1f} ms float32, '
          f'{frechet64_ms:.1f} ms float64 (target <= 50 ms: '
          f'{"met" if frechet_ms <= 50 else "MISSED"}); 512 goals given: {per_episode_ms:.1f} ms')
    print(f'  vs the 5 mm scalar form on {check.size} episodes: max {1e3 * err.max():.1f} mm, '
          f'mean {1e3 * err.mean():.1f} mm (distances average {batch.mean():.2f} m)')
    print(f'  SPARC batch: {sparc_ms:.1f} ms float64, {sparc32_ms:.1f} ms float32 (the '
          f'reward); immediate goal, one step: {goal_ms:.2f} ms')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
