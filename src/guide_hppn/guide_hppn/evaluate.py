"""evaluate_hppn: prediction errors on held-out participants, against two baselines.

From many start steps of every held-out episode (after a warm-up with the
recorded inputs), the HPPN predicts the person's position and heading 1, 2
and 5 s ahead:
- open loop: the recorded responses (force, depth latent) keep feeding it;
- closed loop (simulator mode): only the actions; it feeds its own responses back.
The robot's path comes from the HPPN's robot part in both. Two baselines need
no learning: constant velocity (the person keeps their last step's motion),
and follow (the robot dead-reckoned from the commanded wheel speeds, the
person at the mean offset they kept during the warm-up). Writes a markdown
table, a JSON file and plots of predicted against true paths.
"""

import argparse
import json
import math
import pathlib

import numpy as np

from guide_common import paper
from guide_common.diff_drive import DiffDriveGeometry, body_twist
from guide_common.geometry import Pose2D, compose_poses, wrap_angle
from guide_hppn import probe
from guide_hppn.data import load_episodes, responses
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.vae import encode_frames, load_vae

HORIZONS_S = (1.0, 2.0, 5.0)
METHODS = ('hppn_open_loop', 'hppn_closed_loop', 'constant_velocity', 'follow')


def _warm_states(model: NumpyHppn, episode, resp, starts):
    """HPPN state after the recorded inputs of steps [0, s) for each start s."""
    state = model.zero_state(1)
    states = {}
    for k in range(max(starts)):
        if k in starts:
            states[k] = state
        _, _, _, state = model.step(episode.action[k:k + 1], resp[k:k + 1], state)
    states[max(starts)] = state
    return states


def _stack(states):
    def cat(i, j):
        return np.concatenate([s[i][j] for s in states], axis=1)
    return (cat(0, 0), cat(0, 1)), (cat(1, 0), cat(1, 1))


def rollouts(model: NumpyHppn, episode, latent, warmup: int, horizon: int, stride: int):
    """Predicted human world poses (B, horizon, 3) for each method, and the truth."""
    resp = responses(episode, latent)
    starts = list(range(warmup, episode.steps - horizon + 1, stride))
    if not starts:
        return None
    warm = _warm_states(model, episode, resp, set(starts))
    b = len(starts)
    robot0 = episode.robot_pose[starts]
    truth = np.stack([episode.human_pose[s + 1:s + 1 + horizon] for s in starts])
    out = {}
    for method, closed in (('hppn_open_loop', False), ('hppn_closed_loop', True)):
        state = _stack([warm[s] for s in starts])
        robot = robot0.copy()
        r = resp[starts].astype(np.float64)
        path = np.empty((b, horizon, 3))
        for k in range(horizon):
            a = episode.action[[s + k for s in starts]]
            motion, pose, nxt, state = model.step(a, r, state)
            robot = compose_poses(robot, motion)
            path[:, k] = compose_poses(robot, pose)
            r = nxt if closed else resp[[s + k + 1 for s in starts]]
        out[method] = path
    # Constant velocity: the last step's world displacement and turn, repeated.
    last = episode.human_pose[starts] - episode.human_pose[[s - 1 for s in starts]]
    steps = np.arange(1, horizon + 1)[None, :, None]
    cv = episode.human_pose[starts][:, None, :] + last[:, None, :] * steps
    out['constant_velocity'] = cv
    # Follow: kinematic dead reckoning of the commanded speeds; the warm-up mean offset.
    geom = DiffDriveGeometry()
    follow = np.empty((b, horizon, 3))
    for i, s in enumerate(starts):
        offset = episode.relative_pose[:s + 1].mean(axis=0)
        pose = Pose2D(*robot0[i])
        for k in range(horizon):
            v, w = body_twist(*episode.action[s + k], geom)
            pose = pose.compose(v * paper.STEP_S * math.cos(w * paper.STEP_S / 2),
                                v * paper.STEP_S * math.sin(w * paper.STEP_S / 2),
                                w * paper.STEP_S)
            h = pose.compose(*offset)
            follow[i, k] = (h.x_m, h.y_m, h.theta_rad)
    out['follow'] = follow
    return out, truth


def errors(pred, truth):
    """Position (m) and heading (rad) error, (B, horizon) each."""
    pos = np.hypot(pred[..., 0] - truth[..., 0], pred[..., 1] - truth[..., 1])
    head = np.abs(np.vectorize(wrap_angle)(pred[..., 2] - truth[..., 2]))
    return pos, head


def latent_probe(vae, train_episodes, test_episodes):
    """R^2 of a linear probe from the latent to the relative pose (fit on train)."""
    def stack(episodes):
        return (np.concatenate([encode_frames(vae, e.depth[:, None]) for e in episodes]),
                np.concatenate([e.relative_pose for e in episodes]))
    return probe.probe(*stack(train_episodes), *stack(test_episodes))


def evaluate(hppn_path, vae_path, data, participants, out_dir, warmup: int = 8,
             stride: int = 4, episodes=None, plots: int = 4, probe_train_episodes=None,
             closed_loop_steps: int = 100):
    """Evaluate on the held-out participants; probe_train_episodes adds the latent probe."""
    model = NumpyHppn.load(hppn_path)
    vae = load_vae(vae_path)
    if episodes is None:
        episodes, _ = load_episodes(data, participants=set(participants))
    horizon = int(round(max(HORIZONS_S) / paper.STEP_S))
    collected = {m: ([], []) for m in METHODS}
    samples = []
    for episode in episodes:
        latent = encode_frames(vae, episode.depth[:, None])
        result = rollouts(model, episode, latent, warmup, horizon, stride)
        if result is None:
            continue
        preds, truth = result
        for m in METHODS:
            pos, head = errors(preds[m], truth)
            collected[m][0].append(pos)
            collected[m][1].append(head)
        if len(samples) < plots:
            samples.append((episode, preds, truth))
    if not collected[METHODS[0]][0]:
        raise ValueError('no held-out episode is long enough to evaluate')
    table = {}
    for m in METHODS:
        pos = np.concatenate(collected[m][0])
        head = np.concatenate(collected[m][1])
        table[m] = {f'{h:g}s': {'position_m': float(pos[:, int(h / paper.STEP_S) - 1].mean()),
                                'heading_rad': float(head[:, int(h / paper.STEP_S) - 1].mean())}
                    for h in HORIZONS_S}
    n = int(sum(len(p) for p in collected[METHODS[0]][0]))
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = {'participants': sorted(participants), 'episodes': len(episodes), 'rollouts': n,
              'warmup_steps': warmup, 'table': table,
              'closed_loop': closed_loop_plausibility(model, vae, episodes, closed_loop_steps)}
    if probe_train_episodes:
        report['latent_probe_r2'] = latent_probe(vae, probe_train_episodes, episodes)
    (out / 'hppn_eval.json').write_text(json.dumps(report, indent=1))
    (out / 'hppn_eval.md').write_text(markdown(report))
    _plot(samples, out / 'hppn_paths.png')
    return report


def closed_loop_plausibility(model: NumpyHppn, vae, episodes, steps: int = 100):
    """Run the HPPN as a simulator for `steps` steps from each episode's first response.

    Actions are the episode's own, repeated to fill `steps`. A plausible person
    stays behind the robot at a human distance: report the range of the
    predicted distance and the share of steps where the person is ahead of it.
    """
    distances, ahead = [], []
    for episode in episodes:
        first = encode_frames(vae, episode.depth[:1, None])
        r = np.concatenate([episode.force[:1], first], axis=1)
        reps = int(np.ceil(steps / episode.steps))
        actions = np.tile(episode.action, (reps, 1))[:steps]
        state = model.zero_state(1)
        for a in actions:
            _, pose, r, state = model.step(a[None], r, state)
            distances.append(float(np.hypot(pose[0, 0], pose[0, 1])))
            ahead.append(bool(pose[0, 0] > 0.0))
    d = np.array(distances)
    return {'steps': steps, 'episodes': len(episodes), 'distance_min_m': float(d.min()),
            'distance_max_m': float(d.max()), 'distance_mean_m': float(d.mean()),
            'share_ahead_of_robot': float(np.mean(ahead)),
            'finite': bool(np.all(np.isfinite(d)))}


def markdown(report):
    lines = [f'HPPN on held-out participants {", ".join(report["participants"])}: '
             f'{report["episodes"]} episodes, {report["rollouts"]} rollouts, '
             f'{report["warmup_steps"]}-step warm-up.', '',
             '| method | ' + ' | '.join(f'position at {h:g} s (m)' for h in HORIZONS_S) + ' | '
             + ' | '.join(f'heading at {h:g} s (rad)' for h in HORIZONS_S) + ' |',
             '| --- |' + ' --- |' * (2 * len(HORIZONS_S))]
    for m, row in report['table'].items():
        lines.append(f'| {m} | ' + ' | '.join(f'{row[f"{h:g}s"]["position_m"]:.3f}'
                                              for h in HORIZONS_S) + ' | '
                     + ' | '.join(f'{row[f"{h:g}s"]["heading_rad"]:.3f}' for h in HORIZONS_S)
                     + ' |')
    cl = report.get('closed_loop')
    if cl:
        lines += ['', f'Closed loop for {cl["steps"]} steps from {cl["episodes"]} episode '
                  f'starts: person {cl["distance_min_m"]:.2f}-{cl["distance_max_m"]:.2f} m '
                  f'from the robot (mean {cl["distance_mean_m"]:.2f} m), ahead of it in '
                  f'{cl["share_ahead_of_robot"]:.1%} of steps.']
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
                         ('follow', 'g--')):
            ax.plot(preds[m][i, :, 0], preds[m][i, :, 1], style, label=m)
        ax.set_title(f'{episode.participant_id} episode {episode.episode_id}')
        ax.axis('equal')
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(prog='evaluate_hppn', description=__doc__.splitlines()[0])
    p.add_argument('--data', nargs='+', required=True)
    p.add_argument('--hppn', required=True)
    p.add_argument('--vae', required=True)
    p.add_argument('--participants', nargs='+', required=True, help='held-out participant ids')
    p.add_argument('--out', required=True, help='folder for the table and plots')
    p.add_argument('--probe-episodes', type=int, default=200,
                   help='training-participant episodes to fit the latent probe on (0: none)')
    a = p.parse_args(argv)
    train_eps = None
    if a.probe_episodes:
        from guide_hppn.checkpoint import load_raw

        trained_on = set(load_raw(a.vae, 'vae')['data'].get('participants', []))
        train_eps, _ = load_episodes(a.data, participants=trained_on)
        train_eps = train_eps[:a.probe_episodes]
    report = evaluate(a.hppn, a.vae, a.data, a.participants, a.out,
                      probe_train_episodes=train_eps)
    print(markdown(report))


if __name__ == '__main__':
    main()
