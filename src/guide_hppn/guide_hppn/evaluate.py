"""evaluate_hppn: prediction errors on held-out participants, against three baselines.

From many start steps of every held-out episode (after a warm-up with the
recorded inputs), the HPPN predicts the person's position and heading 1, 2, 5
and 10 s ahead:
- open loop: the recorded responses (force, depth latent) keep feeding it;
- closed loop (simulator mode): only the actions; it feeds its own responses back.
The robot's path comes from the HPPN's robot part in both. Three baselines need
no learning: constant velocity (the person keeps their last step's motion);
follow (the robot dead-reckoned from the commanded wheel speeds, the person at
the mean offset they kept during the warm-up); and the delayed follower (the
"Delayed Harness" of Kim et al. 2023: the person walks the robot's own path a
fixed delay behind at a lateral offset, both fitted per start on the 2 s before
it). From every start it also runs the HPPN as a simulator for 100 steps and
checks the person against where the handle lets them be (handle_bounds: no
nearer the robot than 0.365 m, never further forward than 0.146 m behind its
centre), reporting the nearest distance from each start. Writes a markdown
table, a JSON file and plots of predicted against true paths.
"""

import argparse
import json
import pathlib

import numpy as np

from guide_common import paper
from guide_common.diff_drive import dead_reckon
from guide_common.geometry import compose_poses, relative_poses, wrap_angle
from guide_hppn import checks, probe
from guide_hppn.data import load_episodes, responses
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.rollout import rollout, warm_start
from guide_hppn.vae import encode_frames

HORIZONS_S = (1.0, 2.0, 5.0, 10.0)
METHODS = ('hppn_open_loop', 'hppn_closed_loop', 'constant_velocity', 'follow',
           'delayed_follower')
FIT_STEPS = 8
"""The delayed follower is fitted on this many steps before the start (2 s)."""
DELAYS_STEPS = np.arange(0.0, 12.5, 0.5)
"""Delays the delayed follower may take, steps (0-3 s)."""

# Where the handle lets the person be (guide_sim.participant, guide_drivers.omega7.device,
# docs/participants.md; guide_hppn does not import guide_sim, a test checks these agree).
HANDLE_MOUNT_X_M = -0.25
"""The handle's rest point on the robot, robot frame x, m."""
HANDLE_TRAVEL_M = 0.08
"""The Omega.7 handle moves at most this far from its rest point along each axis, m."""
REACH_MIN_M = 0.35
"""Shortest hand reach ahead of the torso among the traits (0.35-0.55 m), m."""
SWAY_MAX_M = 0.035
"""Largest torso sway among the traits (0.01-0.035 m), m."""
TORSO_FROM_SHOULDER_SWAY = 0.7
"""Share of the sway between the torso centre and the shoulder the arm hangs from."""


def handle_bounds():
    """Where a person who holds the handle can be, in the robot frame.

    The hand is on the handle, which is at most HANDLE_TRAVEL_M nearer the robot than
    its rest point (0.17 m behind the robot's centre); the torso is at least the
    shortest reach behind the hand, less the sway between torso and shoulder. The
    closest the torso gets is with the arm pointing sideways (the person beside the
    handle's nearest point): min distance = hypot(0.17, 0.35) - 0.7 * 0.035 = 0.365 m;
    and the torso is never further forward than the handle's nearest point plus that
    sway: x <= -0.17 + 0.0245 = -0.146 m (behind the robot's centre).
    """
    nearest = -HANDLE_MOUNT_X_M - HANDLE_TRAVEL_M
    give = TORSO_FROM_SHOULDER_SWAY * SWAY_MAX_M
    return {'min_distance_m': float(np.hypot(nearest, REACH_MIN_M) - give),
            'max_x_m': float(-nearest + give)}


def padded(episodes, latents):
    """Episodes as arrays padded to a common length: action (E, T, 2), response, poses."""
    t = max(e.steps for e in episodes)
    e_n = len(episodes)
    action = np.zeros((e_n, t, 2))
    resp = np.zeros((e_n, t + 1, 18))
    robot = np.zeros((e_n, t + 1, 3))
    human = np.zeros((e_n, t + 1, 3))
    for i, (e, z) in enumerate(zip(episodes, latents)):
        n = e.steps
        action[i, :n], resp[i, :n + 1] = e.action, responses(e, z)
        robot[i, :n + 1], human[i, :n + 1] = e.robot_pose, e.human_pose
    return action, resp, robot, human


def _interp_path(path, t):
    """Poses of a sampled path (T + 1, 3) at fractional step times t (...), clamped."""
    t = np.clip(t, 0.0, len(path) - 1)
    k0 = np.minimum(np.floor(t).astype(int), len(path) - 2)
    f = (t - k0)[..., None]
    a, b = path[k0], path[k0 + 1]
    out = a + f * (b - a)
    out[..., 2] = a[..., 2] + f[..., 0] * wrap_angle(b[..., 2] - a[..., 2])
    return out


def delayed_follower(robot_path, human_past, s, horizon):
    """Predict the person (horizon, 3) from the robot's path (past recorded, future dead-reckoned).

    robot_path (s + horizon + 1, 3): the robot's poses from the episode start;
    human_past (s + 1, 3): the person's poses up to the start s. The delay and the
    offset (in the delayed robot pose's frame) minimise the position error over the
    FIT_STEPS steps before s.
    """
    fit_t = np.arange(max(0, s - FIT_STEPS), s + 1, dtype=float)
    best = None
    for d in DELAYS_STEPS:
        if fit_t[0] - d < 0:
            continue
        lead = _interp_path(robot_path, fit_t - d)
        rel = relative_poses(lead, human_past[fit_t.astype(int)])
        offset = rel.mean(axis=0)
        offset[2] = np.arctan2(np.sin(rel[:, 2]).mean(), np.cos(rel[:, 2]).mean())
        err = np.hypot(*(compose_poses(lead, offset)[:, :2] - human_past[fit_t.astype(int),
                                                                         :2]).T).mean()
        if best is None or err < best[0]:
            best = (err, d, offset)
    if best is None:
        best = (0.0, 0.0, relative_poses(robot_path[s], human_past[s]))
    _, d, offset = best
    future_t = np.arange(s + 1, s + horizon + 1, dtype=float) - d
    return compose_poses(_interp_path(robot_path, future_t), offset)


def rollouts(model: NumpyHppn, episode, latent, warmup: int, horizon: int, stride: int):
    """Predicted human world poses (B, horizon, 3) for each method, and the truth."""
    starts = np.arange(warmup, episode.steps - horizon + 1, stride)
    if not len(starts):
        return None
    action, resp, robot_rec, human_rec = (a[0] for a in padded([episode], [latent]))
    b = len(starts)
    rep = np.zeros(b, int)

    def batch(x):
        return x[None][rep]
    start = warm_start(model, batch(action), batch(resp), batch(robot_rec), batch(human_rec),
                       starts)
    future = np.stack([action[s:s + horizon] for s in starts])
    truth = np.stack([human_rec[s + 1:s + 1 + horizon] for s in starts])
    future_resp = np.stack([resp[s:s + horizon + 1] for s in starts])
    out = {
        'hppn_open_loop': rollout(model, start, horizon, actions=future,
                                  responses=future_resp).human_pose[:, 1:],
        'hppn_closed_loop': rollout(model, start, horizon, actions=future).human_pose[:, 1:],
    }
    # Constant velocity: the last step's world displacement and turn, repeated.
    last = human_rec[starts] - human_rec[starts - 1]
    steps = np.arange(1, horizon + 1)[None, :, None]
    out['constant_velocity'] = human_rec[starts][:, None, :] + last[:, None, :] * steps
    # Follow and delayed follower: the robot dead-reckoned from the commanded speeds.
    reckoned = dead_reckon(robot_rec[starts], future, paper.STEP_S)
    offsets = np.stack([episode.relative_pose[:s + 1].mean(axis=0) for s in starts])
    out['follow'] = compose_poses(reckoned[:, 1:], offsets[:, None])
    out['delayed_follower'] = np.stack([
        delayed_follower(np.concatenate([robot_rec[:s], reckoned[i]]), human_rec[:s + 1], s,
                         horizon) for i, s in enumerate(starts)])
    return out, truth


def errors(pred, truth):
    """Position (m) and heading (rad) error, (B, horizon) each."""
    pos = np.hypot(pred[..., 0] - truth[..., 0], pred[..., 1] - truth[..., 1])
    head = np.abs(wrap_angle(pred[..., 2] - truth[..., 2]))
    return pos, head


def closed_loop_errors(model: NumpyHppn, episodes, latents, warmup: int = 8, stride: int = 4,
                       horizons_s=HORIZONS_S) -> dict:
    """Return {'1s': m, ...}: the mean closed-loop position error at each horizon.

    The mean is over every start of the episodes that has that much left (None where none
    has), as evaluate's table.
    """
    found = {}
    for h in horizons_s:
        horizon = int(round(h / paper.STEP_S))
        pos = []
        for episode, latent in zip(episodes, latents):
            result = rollouts(model, episode, latent, warmup, horizon, stride)
            if result is not None:
                pos.append(errors(result[0]['hppn_closed_loop'][:, -1], result[1][:, -1])[0])
        found[f'{h:g}s'] = float(np.concatenate(pos).mean()) if pos else None
    return found


def latent_probe(vae, train_episodes, test_episodes):
    """R^2 of a linear probe from the latent to the relative pose (fit on train)."""
    def stack(episodes):
        return (np.concatenate([encode_frames(vae, e.depth[:, None]) for e in episodes]),
                np.concatenate([e.relative_pose for e in episodes]))
    return probe.probe(*stack(train_episodes), *stack(test_episodes))


def evaluate(hppn_path, vae_path, data, participants, out_dir, warmup: int = 8,
             stride: int = 4, episodes=None, plots: int = 4, probe_train_episodes=None,
             closed_loop_steps: int = 100, pair=None):
    """Evaluate on the held-out participants; probe_train_episodes adds the latent probe.

    Each horizon is scored on every start that has that much of its episode left, so the
    10 s figures come from fewer (and later) starts than the 1 s ones. pair: what
    checks.check_pair gave for hppn_path and vae_path (else it is called here).
    """
    pair = pair or checks.check_pair(hppn_path, vae_path)
    model, vae = pair.hppn.model, pair.vae.model
    if episodes is None:
        episodes, _ = load_episodes(data, participants=set(participants))
    latents = [encode_frames(vae, e.depth[:, None]) for e in episodes]
    table = {m: {} for m in METHODS}
    counts = {}
    samples = []
    for h in HORIZONS_S:
        horizon = int(round(h / paper.STEP_S))
        pos_all, head_all = {m: [] for m in METHODS}, {m: [] for m in METHODS}
        for episode, latent in zip(episodes, latents):
            result = rollouts(model, episode, latent, warmup, horizon, stride)
            if result is None:
                continue
            preds, truth = result
            for m in METHODS:
                pos, head = errors(preds[m][:, -1], truth[:, -1])
                pos_all[m].append(pos)
                head_all[m].append(head)
            if h == 5.0 and len(samples) < plots:
                samples.append((episode, preds, truth))
        if not pos_all[METHODS[0]]:
            if h == HORIZONS_S[0]:
                raise ValueError('no held-out episode is long enough to evaluate')
            continue
        counts[f'{h:g}s'] = int(sum(len(x) for x in pos_all[METHODS[0]]))
        for m in METHODS:
            table[m][f'{h:g}s'] = {'position_m': float(np.concatenate(pos_all[m]).mean()),
                                   'heading_rad': float(np.concatenate(head_all[m]).mean())}
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = {'participants': sorted(participants), 'episodes': len(episodes),
              'rollouts': counts[f'{HORIZONS_S[0]:g}s'], 'rollouts_per_horizon': counts,
              'warmup_steps': warmup, 'table': table,
              'closed_loop': closed_loop_plausibility(model, episodes, latents, warmup, stride,
                                                      closed_loop_steps)}
    if probe_train_episodes:
        report['latent_probe_r2'] = latent_probe(vae, probe_train_episodes, episodes)
    (out / 'hppn_eval.json').write_text(json.dumps(report, indent=1))
    (out / 'hppn_eval.md').write_text(markdown(report))
    _plot(samples, out / 'hppn_paths.png')
    return report


def closed_loop_plausibility(model: NumpyHppn, episodes, latents, warmup: int = 8,
                             stride: int = 4, steps: int = 100):
    """Run the HPPN as a simulator for `steps` steps from every held-out start.

    Each start is warmed up on its episode's recorded inputs, then driven by the
    episode's own actions from there on, repeated to fill `steps`. A plausible person
    stays behind the robot at a distance the handle allows: report, over all starts,
    the smallest and largest distance, the smallest per start, and the share of steps
    where the person is ahead of the robot.
    """
    action, resp, robot, human = padded(episodes, latents)
    rows, starts, future = [], [], []
    for i, e in enumerate(episodes):
        for s in range(warmup, e.steps, stride):
            own = e.action[s:]
            reps = int(np.ceil(steps / len(own)))
            rows.append(i)
            starts.append(s)
            future.append(np.tile(own, (reps, 1))[:steps])
    rows = np.array(rows)
    start = warm_start(model, action[rows], resp[rows], robot[rows], human[rows],
                       np.array(starts))
    run = rollout(model, start, steps, actions=np.stack(future))
    rel = run.relative_pose[:, 1:]
    d = np.hypot(rel[..., 0], rel[..., 1])
    per_start_min = d.min(axis=1)
    bound = handle_bounds()
    return {'steps': steps, 'episodes': len(episodes), 'starts': len(rows),
            'bound': bound, 'x_max_m': float(rel[..., 0].max()),
            'share_closer_than_bound': float(np.mean(d < bound['min_distance_m'])),
            'share_past_handle': float(np.mean(rel[..., 0] > bound['max_x_m'])),
            'starts_within_bound': float(np.mean(
                (per_start_min >= bound['min_distance_m'])
                & (rel[..., 0].max(axis=1) <= bound['max_x_m']))),
            'min_distance_per_start_m': [round(float(x), 4) for x in per_start_min],
            'distance_min_m': float(d.min()), 'distance_max_m': float(d.max()),
            'distance_mean_m': float(d.mean()),
            'per_start_min_distance_m': {'min': float(per_start_min.min()),
                                         'median': float(np.median(per_start_min)),
                                         'max': float(per_start_min.max())},
            'share_ahead_of_robot': float(np.mean(rel[..., 0] > 0.0)),
            'finite': bool(np.all(np.isfinite(d)))}


def markdown(report):
    horizons = list(report['rollouts_per_horizon'])
    lines = [f'HPPN on held-out participants {", ".join(report["participants"])}: '
             f'{report["episodes"]} episodes, {report["rollouts"]} rollouts, '
             f'{report["warmup_steps"]}-step warm-up.', '',
             '| method | ' + ' | '.join(f'position at {h} (m)' for h in horizons) + ' | '
             + ' | '.join(f'heading at {h} (rad)' for h in horizons) + ' |',
             '| --- |' + ' --- |' * (2 * len(horizons))]
    for m, row in report['table'].items():
        lines.append(f'| {m} | ' + ' | '.join(f'{row[h]["position_m"]:.3f}' for h in horizons)
                     + ' | ' + ' | '.join(f'{row[h]["heading_rad"]:.3f}' for h in horizons)
                     + ' |')
    cl = report.get('closed_loop')
    if cl:
        lines += ['', f'Closed loop for {cl["steps"]} steps from {cl["episodes"]} episode '
                  f'starts ({cl["starts"]} starts): person {cl["distance_min_m"]:.2f}-'
                  f'{cl["distance_max_m"]:.2f} m from the robot (mean '
                  f'{cl["distance_mean_m"]:.2f} m; the closest per start '
                  f'{cl["per_start_min_distance_m"]["min"]:.2f}-'
                  f'{cl["per_start_min_distance_m"]["max"]:.2f} m), ahead of it in '
                  f'{cl["share_ahead_of_robot"]:.1%} of steps; the handle allows no nearer '
                  f'than {cl["bound"]["min_distance_m"]:.3f} m and no further forward than x = '
                  f'{cl["bound"]["max_x_m"]:.3f} m (furthest forward '
                  f'{cl["x_max_m"]:.3f} m): {cl["starts_within_bound"]:.1%} of starts stay '
                  'within both.']
    if 'latent_probe_r2' in report:
        r2 = report['latent_probe_r2']
        lines += ['', 'Linear probe from the 16-d depth latent (fit on training participants, '
                  'scored on held-out): R^2 ' + ', '.join(f'{k} {v:.3f}' for k, v in r2.items())
                  + '.']
    return '\n'.join(lines) + '\n'


def _plot(samples, path):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    if not samples:
        return
    fig, axes = plt.subplots(1, len(samples), figsize=(4 * len(samples), 4), squeeze=False)
    for ax, (episode, preds, truth) in zip(axes[0], samples):
        ax.plot(episode.robot_pose[:, 0], episode.robot_pose[:, 1], color='0.6', label='robot')
        ax.plot(episode.human_pose[:, 0], episode.human_pose[:, 1], 'k', label='person')
        i = len(truth) // 2
        for m, style in (('hppn_closed_loop', 'r-'), ('constant_velocity', 'b:'),
                         ('delayed_follower', 'g--')):
            ax.plot(preds[m][i, :, 0], preds[m][i, :, 1], style, label=m)
        ax.set_title(f'{episode.participant_id} episode {episode.episode_id}')
        ax.axis('equal')
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None):
    """Check the arguments, data and checkpoints, then evaluate; user errors exit 2."""
    p = argparse.ArgumentParser(
        prog='evaluate_hppn', description=__doc__.splitlines()[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog='example: evaluate_hppn --data bags/sim --hppn runs/hppn.pt --vae runs/vae.pt '
        '--participants P10 P11 --out runs/eval')
    required = {'required': True, 'default': argparse.SUPPRESS}
    p.add_argument('--data', nargs='+', metavar='FOLDER', **required,
                   help='folders of session bags (collect, live_session)')
    p.add_argument('--hppn', **required, help='HPPN checkpoint (train_hppn)')
    p.add_argument('--vae', **required, help='the VAE the HPPN was trained with (train_vae)')
    p.add_argument('--participants', nargs='+', metavar='ID', **required,
                   help='held-out participant ids to evaluate on, e.g. P10 P11')
    p.add_argument('--out', **required, help='folder for the table, JSON and plots')
    p.add_argument('--probe-episodes', type=int, default=200,
                   help='training-participant episodes to fit the latent probe on (0: none)')
    a = p.parse_args(argv)
    checks.check_counts(p, a, non_negative=('probe_episodes',))
    checks.check_data(p, a.data, a.participants, option='--participants', need_others=False)
    pair = checks.pair_argument(p, a.hppn, a.vae)
    trained_on = set(pair.hppn.ckpt['data'].get('participants', []))
    seen = sorted(trained_on & set(a.participants))
    if seen:
        p.error(f'--participants {", ".join(seen)}: the HPPN was trained on them; evaluate on '
                'held-out participants')
    train_eps = None
    if a.probe_episodes:
        trained_on = set(pair.vae.ckpt['data'].get('participants', []))
        train_eps, _ = load_episodes(a.data, participants=trained_on)
        train_eps = train_eps[:a.probe_episodes]
    try:
        report = evaluate(a.hppn, a.vae, a.data, a.participants, a.out,
                          probe_train_episodes=train_eps, pair=pair)
    except ValueError as err:
        p.error(f'{err}; episodes must be longer than the warm-up and the 1 s horizon')
    print(markdown(report))


if __name__ == '__main__':
    main()
