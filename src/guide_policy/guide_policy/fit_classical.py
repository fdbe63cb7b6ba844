"""fit_classical: set the classical guide's few parameters from the training participants.

`ros2 run guide_policy fit_classical --data bags/sim --hppn runs/hppn.pt --vae runs/vae.pt
--held-out P10 P11 --out runs/classical.pt`. Nothing here is learnt by gradient or
search over many weights, and no test person is used:

- From the training participants' bags: the depth detector's offsets (the torso centre
  from its front, guide_hppn.depth_person.fit_offsets, against motion capture) and
  lead_m, the median distance the person walks behind the robot while it moves.
- On the HPPN simulator, from the training participants' recorded starts and random
  goals (the same draw CMA-ES makes at its first generation, so every setting sees the
  same episodes): a grid over cruise speed, lookahead and the shift's time constant
  (GRID, 36 settings), the one with the best goal-only reward (the reward G Only is
  trained on) kept. The HPPN's predicted person stands in for the camera's there.

The checkpoint is a policy checkpoint (type classical) that carries the HPPN's SHA-256,
the grid and every setting's score.
"""

from dataclasses import asdict, dataclass, field, replace
import itertools
import pathlib
import time

import numpy as np
import torch

from guide_common.cli_config import ConfigArguments, Option
from guide_hppn import checks, depth_person
from guide_hppn.data import load_episodes, participant_ids, split_by_participant
from guide_hppn.hppn_numpy import NumpyHppn
from guide_policy.classical import ClassicalGuide, ClassicalParams, save_classical
from guide_policy.simulate import run_guide
from guide_policy.train_policy import generation_draw, start_bank

GRID = {'cruise_mps': (0.30, 0.34, 0.37), 'lookahead_m': (0.6, 0.9, 1.2),
        'shift_tau_s': (2.0, 4.0, 8.0, 1000.0)}
"""The settings tried on the HPPN simulator (1000 s: the shift stays where it starts)."""
REWARD = 'g_only'
MOVING_MPS = 0.1
"""A step counts for lead_m when the robot moved at least this fast over it, m/s."""


@dataclass
class FitClassicalConfig:
    data: list
    """Folders of session bags: the training participants' episodes."""
    hppn: str
    """HPPN checkpoint: the simulator the grid is scored on."""
    vae: str
    """The VAE the HPPN was trained with (encodes the recorded starts' depth)."""
    out: str
    """The classical guide's checkpoint to write."""
    held_out: list = field(default_factory=list)
    """Participants never used, e.g. P10 P11 (the evaluation's)."""
    paths: int = 128
    """Goal paths (with recorded starts) each setting is scored on."""
    seed: int = 0
    """Seed of the goals and starts drawn."""
    every: int = 2
    """Use every n-th depth frame to fit the detector's offsets."""


CLI = ConfigArguments(FitClassicalConfig, {
    'data': Option(metavar='FOLDER'), 'held_out': Option(metavar='ID')})


def lead_from_episodes(episodes, moving_mps=MOVING_MPS):
    """Return the median distance (m) of the person behind the robot at steps it moved."""
    behind = []
    for ep in episodes:
        speed = np.hypot(ep.robot_motion[:, 0], ep.robot_motion[:, 1]) / np.diff(ep.time_s)
        moving = np.flatnonzero(speed >= moving_mps) + 1
        behind.extend(np.hypot(*ep.relative_pose[moving, :2].T))
    if not behind:
        raise ValueError('no step of these episodes has the robot moving')
    return float(np.median(behind))


def score_grid(model, bank, base: ClassicalParams, goals, starts, grid=GRID):
    """Return [(params, mean reward, Fréchet m, time s)] of every grid setting."""
    rows = []
    for values in itertools.product(*grid.values()):
        params = replace(base, **dict(zip(grid, values)))
        scores, _, _ = run_guide(model, bank, ClassicalGuide(params), goals, starts)
        rows.append((params, float(scores.reward(REWARD).mean()),
                     float(scores.frechet_m.mean()), float(scores.time_s.mean())))
    return rows


def fit_classical(cfg: FitClassicalConfig, pair=None, episodes=None) -> dict:
    """Fit and save the classical guide; return its metrics."""
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    pair = pair or checks.check_pair(cfg.hppn, cfg.vae)
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    train_eps, _ = split_by_participant(episodes, cfg.held_out)
    if not train_eps:
        raise ValueError('no training episodes: every participant is held out')
    offsets, detector = depth_person.fit_offsets(train_eps, every=cfg.every)
    lead = lead_from_episodes(train_eps)
    base = ClassicalParams(lead_m=lead, offset_x_m=offsets.x_m, offset_y_m=offsets.y_m,
                           half_width_m=offsets.half_width_m)
    bank, _ = start_bank(cfg, pair.vae.model, episodes)
    goals, starts = generation_draw(cfg.seed, 0, cfg.paths, len(bank))
    rows = score_grid(NumpyHppn(pair.hppn.ckpt), bank, base, goals, starts)
    best = max(rows, key=lambda r: r[1])
    metrics = {'detector': detector, 'lead_m': lead, 'reward': REWARD,
               'best': {'reward': best[1], 'frechet_m': best[2], 'time_s': best[3]},
               'grid': [{**{k: getattr(r[0], k) for k in GRID}, 'reward': r[1],
                         'frechet_m': r[2], 'time_s': r[3]} for r in rows],
               'seconds': time.perf_counter() - t0}
    provenance = {'hppn': str(cfg.hppn), 'hppn_sha256': pair.hppn.ckpt['sha256'],
                  'vae': str(cfg.vae), 'participants': participant_ids(train_eps),
                  'held_out': sorted(cfg.held_out), 'starts': len(bank),
                  'tuned_on': 'the HPPN simulator (grid), the training bags (lead, detector)'}
    save_classical(cfg.out, best[0], {'train': asdict(cfg), 'grid': {k: list(v) for k, v in
                                                                      GRID.items()}},
                   {k: v for k, v in metrics.items() if k != 'seconds'}, provenance)
    metrics['params'] = best[0].as_dict()
    return metrics


def main(argv=None):
    """Check the arguments, data and checkpoints, then fit; user errors exit 2."""
    p = CLI.parser('fit_classical', __doc__,
                   'fit_classical --data bags/sim --hppn runs/hppn.pt --vae runs/vae.pt '
                   '--held-out P10 P11 --out runs/classical.pt')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('paths', 'every'), non_negative=('seed',))
    checks.check_data(p, a.data, a.held_out)
    pair = checks.pair_argument(p, a.hppn, a.vae)
    out = pathlib.Path(a.out)
    if out.is_dir():
        p.error(f'--out {out} is a folder; give the checkpoint file to write')
    m = fit_classical(CLI.config(a), pair=pair)
    prm = m['params']
    print(f'fit_classical: lead {m["lead_m"]:.2f} m, detector sees the person in '
          f'{m["detector"]["seen_share"]:.0%} of {m["detector"]["frames"]} frames (residual sd '
          f'{m["detector"]["residual_sd_m"][0]:.3f} / {m["detector"]["residual_sd_m"][1]:.3f}'
          f' m); best of {len(m["grid"])} settings: cruise {prm["cruise_mps"]} m/s, lookahead '
          f'{prm["lookahead_m"]} m, shift tau {prm["shift_tau_s"]} s (reward '
          f'{m["best"]["reward"]:.1f}, Fréchet {m["best"]["frechet_m"]:.3f} m on the HPPN); '
          f'{m["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
