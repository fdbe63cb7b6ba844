"""train_baseline: fit the paper's supervised baseline policy on windows of session bags.

`ros2 run guide_policy train_baseline --data bags/sim --vae runs/vae.pt --hppn runs/hppn.pt
--out runs/baseline.pt --held-out P10 P11`

The episodes are the random-guidance ones the HPPN was trained on, the same
held-out participants left out; depth is encoded by the trained VAE. The model
learns to reproduce the recorded next action from the current action, the
response and the person's movement lead_steps later (the alignment is in
guide_policy.baseline's docstring). Adam at the HPPN's learning rate (0.01),
gradient norm clipped to 1, the loss the mean squared wheel-speed error in
units of the range's half-width, through the tanh mapping the wheels use.

Epochs: the paper does not state them. 30 by default: at the demo's scale
(12 participants x 6 episodes, ~3.6K 20-step windows after the lead) the
held-out wheel-speed error stops improving after about 15 epochs while the
training loss keeps creeping down (the model starts to learn the
participants), so 30 is past the knee and no more. On CPU the loop runs on one
torch thread: an 8-unit LSTM's matmuls are too small to share, and on two
shared cores threads cost 4x (0.26 s an epoch at the demo's scale on one).

Progress and resuming are the other trainers' (guide_hppn.training.fit): a bar on a
terminal, else a line an epoch; after every epoch OUT.partial, from which a killed run
rerun with the same settings goes on to the same checkpoint (--no-resume starts over).

The checkpoint records the HPPN it is paired with (--hppn, its SHA-256): the
baseline does not read the HPPN, but the controller runs one beside it and
policy.load_policy refuses a mismatched pair.
"""

from dataclasses import asdict, dataclass, field
import pathlib
import time

import numpy as np
import torch
from torch.nn import functional

from guide_common import paper
from guide_common.cli_config import ConfigArguments, Option
from guide_common.geometry import relative_poses
from guide_hppn import checkpoint, checks, training
from guide_hppn.data import load_episodes, provenance, responses, split_by_participant
from guide_hppn.training import DEVICES, budget, device_of, seed_everything
from guide_hppn.vae import VAE, VaeConfig, encode_frames
from guide_policy import linear_policy
from guide_policy.baseline import Baseline, BaselineConfig, wheels_of_raw

DEFAULT_EPOCHS = 30


@dataclass
class TrainBaselineConfig:
    data: list
    """Folders of session bags (collect, live_session) of random guidance."""
    vae: str
    """VAE checkpoint (train_vae) that encodes the depth frames (the HPPN's)."""
    out: str
    """Policy checkpoint file to write."""
    epochs: int = DEFAULT_EPOCHS
    """Passes over the training windows (the paper does not say; see the module docstring)."""
    lr: float = paper.HPPN_LR
    """Adam learning rate."""
    batch: int = 256
    """Windows per batch."""
    window: int = paper.HPPN_WINDOW_STEPS
    """Decisions per training window, steps of 0.25 s (20 = 5 s, as the HPPN's)."""
    seed: int = 0
    """Seed of the weights and the batch order."""
    held_out: list = field(default_factory=list)
    """Participants never trained on, e.g. P10 P11 (the evaluation's; the HPPN's held-out
    ones)."""
    device: str = 'cpu'
    """Torch device."""
    show_progress: bool = True
    """Show a progress bar on a terminal (else, and with --no-progress, a log line per
    epoch)."""
    resume: bool = True
    """Continue from OUT.partial (written after every epoch) when it holds a run of these
    settings."""
    hppn: str = ''
    """HPPN checkpoint (train_hppn) the policy is paired with, trained with the VAE
    (required; only its SHA-256 is used, and recorded)."""
    lead: int = 0
    """Steps of 0.25 s from a decision to the movement fed as its target (0: estimate it
    from the turn-to-heading lag of the data)."""
    stride: int = 1
    """Steps of 0.25 s between window starts."""


CLI = ConfigArguments(TrainBaselineConfig, {
    'data': Option(metavar='FOLDER'), 'held_out': Option(metavar='ID'),
    'device': Option(choices=DEVICES), 'show_progress': Option(flag='--no-progress'),
    'hppn': Option(required=True)})


def movements(episode) -> np.ndarray:
    """Return the person's movement over each step (T, 3): (dx, dy, dtheta) in their own frame."""
    pose = np.asarray(episode.human_pose, dtype=np.float64)
    return relative_poses(pose[:-1], pose[1:]).astype(np.float32)


def estimate_lead(episodes, max_lead: int):
    """Return (lag, correlation): the lag, steps, of the best turn-rate to heading correlation.

    The commanded turn rate is proportional to right - left wheel speed; the
    person's heading change is movements()[:, 2]. The lag in 1..max_lead where
    their correlation, pooled over episodes, is largest.
    """
    best = (1, float('nan'))
    for lag in range(1, max(1, max_lead) + 1):
        turn, heading = [], []
        for e in episodes:
            if e.steps > lag + 1:
                turn.append(e.action[:e.steps - lag, 1] - e.action[:e.steps - lag, 0])
                heading.append(movements(e)[lag:, 2])
        if not turn:
            break
        turn, heading = np.concatenate(turn), np.concatenate(heading)
        if turn.std() == 0 or heading.std() == 0:
            continue
        corr = float(np.corrcoef(turn, heading)[0, 1])
        if not np.isfinite(best[1]) or corr > best[1]:
            best = (lag, corr)
    return best


def decision_windows(episodes, latents, window: int, lead: int, stride: int = 1) -> dict:
    """Return training windows (N, W, ...) of decisions k = s .. s + W - 1.

    At decision k: the current action action[k - 1], the response at boundary
    k, the person's movement over step k + lead (inputs) and action[k] (the
    target). So 1 <= s and s + W - 1 + lead <= T - 1.
    """
    parts = {k: [] for k in ('action', 'response', 'movement', 'target')}
    for episode, latent in zip(episodes, latents):
        r = responses(episode, latent)
        m = movements(episode)
        a = np.asarray(episode.action, dtype=np.float32)
        for s in range(1, episode.steps - window - lead + 1, stride):
            k = np.arange(s, s + window)
            parts['action'].append(a[k - 1])
            parts['response'].append(r[k])
            parts['movement'].append(m[k + lead])
            parts['target'].append(a[k])
    if not parts['action']:
        raise ValueError(f'no episode is long enough for a {window}-step window with a '
                         f'{lead}-step lead')
    return {k: np.asarray(v, dtype=np.float32) for k, v in parts.items()}


def _tensors(w, device):
    return {k: torch.as_tensor(v).to(device) for k, v in w.items()}


def _loss(model, t, idx):
    raw, _ = model(t['action'][idx], t['response'][idx], t['movement'][idx])
    return functional.mse_loss((wheels_of_raw(raw) - t['target'][idx])
                               / linear_policy.WHEEL_HALF_RADPS,
                               torch.zeros_like(raw))


@torch.no_grad()
def _rmse(model, t):
    """Return (model, hold-the-current-action) wheel-speed RMSE, rad/s, over windows t."""
    raw, _ = model(t['action'], t['response'], t['movement'])
    model_err = torch.sqrt(((wheels_of_raw(raw) - t['target']) ** 2).mean())
    hold_err = torch.sqrt(((t['action'] - t['target']) ** 2).mean())
    return float(model_err), float(hold_err)


LINEAR_RIDGE = 1e-6
"""Ridge of the linear regression, per step and on standardised inputs (a guard, not a prior)."""


def _step_rows(w):
    """Every step of the windows as rows: inputs (n, 23) with a 1 appended, targets (n, 2)."""
    x = np.concatenate([w['action'], w['response'], w['movement']], -1)
    x = x.reshape(-1, x.shape[-1]).astype(np.float64)
    return np.concatenate([x, np.ones((len(x), 1))], 1), \
        w['target'].reshape(-1, w['target'].shape[-1]).astype(np.float64)


def linear_regression(w, ridge=LINEAR_RIDGE):
    """Fit next action = [action, response, movement, 1] @ W by least squares; return W.

    The baseline's inputs at one decision, without its memory: what a linear model of the
    same measurements predicts, for its RMSE to stand beside the LSTM's.
    """
    x, y = _step_rows(w)
    scale = x.std(axis=0)
    scale[(scale == 0) | ~np.isfinite(scale)] = 1.0
    scale[-1] = 1.0
    xs = x / scale
    penalty = ridge * len(xs) * np.eye(xs.shape[1])
    penalty[-1, -1] = 0.0
    return np.linalg.solve(xs.T @ xs + penalty, xs.T @ y) / scale[:, None]


def linear_rmse(weights, w):
    """Return the linear regression's wheel-speed RMSE, rad/s, over windows w."""
    x, y = _step_rows(w)
    return float(np.sqrt(((x @ weights - y) ** 2).mean()))


def latents_of(vae, episodes):
    return [encode_frames(vae, e.depth[:, None]) for e in episodes]


def train_baseline(cfg: TrainBaselineConfig, episodes=None, hppn_ckpt=None,
                   vae_ckpt=None, stop_after=None) -> dict:
    """Train the baseline, save the checkpoint to cfg.out; return the metrics.

    hppn_ckpt, vae_ckpt: cfg.hppn and cfg.vae as checkpoint.load_raw read them (main
    hands on check_pair's); read here when None. stop_after: raise
    training.Interrupted after that many epochs, OUT.partial written (for tests).
    """
    if not cfg.hppn:
        raise ValueError('hppn: the HPPN checkpoint the baseline is paired with is required')
    if cfg.window < 1 or cfg.epochs < 1 or cfg.batch < 1 or cfg.lead < 0:
        raise ValueError('window, epochs and batch must be >= 1 and lead >= 0')
    hppn_ckpt = hppn_ckpt or checkpoint.load_raw(cfg.hppn, 'hppn')
    vae_ckpt = vae_ckpt or checkpoint.load_raw(cfg.vae, 'vae')
    seed_everything(cfg.seed)
    device = device_of(cfg.device)
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    train_eps, held_eps = split_by_participant(episodes, cfg.held_out)
    if not train_eps:
        raise ValueError('no training episodes (all held out?)')
    started = time.perf_counter()
    lead, lead_corr = ((cfg.lead, None) if cfg.lead else
                       estimate_lead(train_eps, max(1, min(cfg.window - 1, 15))))
    # Built after seeding, as it always was: its initialisation draws from torch's
    # generator before the baseline's does, so a seed gives the weights it gave before.
    vae = checkpoint.build(vae_ckpt, 'vae', VAE, VaeConfig, cfg.vae, verified=True)
    w = decision_windows(train_eps, latents_of(vae, train_eps), cfg.window, lead, cfg.stride)
    model = Baseline(BaselineConfig(latent=vae.config.latent, lead_steps=lead))
    model.norm_input.fit(np.concatenate([w['action'], w['response'], w['movement']], -1))
    model.to(device)
    t = _tensors(w, device)
    data = provenance(episodes, train_eps, cfg.held_out, vae=str(cfg.vae),
                      vae_sha256=vae_ckpt['sha256'], hppn=str(cfg.hppn),
                      hppn_sha256=hppn_ckpt['sha256'])
    partial = training.Partial(cfg.out, {**training.settings_of(cfg), 'data': data,
                                         'windows': len(w['action']), 'lead': lead})
    history = _fit(model, t, cfg, partial, stop_after)
    model.eval()
    rmse, hold = _rmse(model, t)
    linear = linear_regression(w)
    metrics = {'loss': history, 'windows': len(w['action']), 'lead_steps': lead,
               'lead_correlation': lead_corr, 'train_rmse_radps': rmse,
               'train_hold_rmse_radps': hold, 'train_linear_rmse_radps': linear_rmse(linear, w),
               'human_speed_p80_mps': _speed_p80_mps(train_eps)}
    metrics.update(_held_out_rmse(model, vae, held_eps, cfg.window, lead, device, linear))
    metrics['seconds'] = time.perf_counter() - started
    model.cpu()
    checkpoint.save(cfg.out, 'policy', model,
                    {'model': {'type': 'baseline', **model.config.as_dict()},
                     'train': asdict(cfg)}, metrics, data)
    partial.remove()
    return metrics


def _fit(model, t, cfg, partial=None, stop_after=None):
    """Adam over the windows t for cfg.epochs, on one torch thread on CPU; the epoch losses.

    The trainers' loop (guide_hppn.training.fit): a progress bar on a terminal, else a
    line an epoch, and resumable from partial (a training.Partial). No validation split:
    the epochs are chosen past the knee (the module docstring), so they are the stop.
    """
    n = len(t['action'])
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    _, steps = budget(n, cfg.batch, cfg.epochs)
    stage = training.Stage('baseline', model, opt, lambda idx: _loss(model, t, idx), n,
                           cfg.batch, steps, training.STOP_EPOCHS, patience=0, clip=1.0)
    saved = partial.load() if partial is not None and cfg.resume else None
    run = training.Run(torch.Generator().manual_seed(cfg.seed), partial,
                       show_progress=cfg.show_progress, stop_after=stop_after,
                       evaluations=training.evaluations_of(saved))
    threads = torch.get_num_threads()
    if next(model.parameters()).device.type == 'cpu':
        torch.set_num_threads(1)
    try:
        model.train()
        return training.fit(stage, run, saved['fit'] if saved else None)['train_loss']
    finally:
        torch.set_num_threads(threads)


def _speed_p80_mps(episodes):
    speeds = np.concatenate([np.hypot(*movements(e)[:, :2].T) for e in episodes])
    speeds /= paper.STEP_S
    return float(np.percentile(speeds, 80))


def _held_out_rmse(model, vae, held_eps, window, lead, device, linear):
    """Return the held-out windows' model, hold and linear-regression RMSE, rad/s.

    {} without any window long enough.
    """
    if not held_eps:
        return {}
    try:
        windows = decision_windows(held_eps, latents_of(vae, held_eps), window, lead)
    except ValueError:
        return {}
    rmse, hold = _rmse(model, _tensors(windows, device))
    return {'held_out_rmse_radps': rmse, 'held_out_hold_rmse_radps': hold,
            'held_out_linear_rmse_radps': linear_rmse(linear, windows)}


def main(argv=None):
    """Check the arguments, data and checkpoints, then train; user errors exit 2."""
    p = CLI.parser('train_baseline', __doc__,
                   'ros2 run guide_policy train_baseline --data bags/sim --vae runs/vae.pt '
                   '--hppn runs/hppn.pt --out runs/baseline.pt --held-out P10 P11')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('epochs', 'batch', 'window', 'stride'),
                        non_negative=('lead', 'seed'), positive_floats=('lr',))
    if a.device == 'cuda' and not torch.cuda.is_available():
        p.error('--device cuda: no CUDA device here; use --device cpu')
    checks.check_data(p, a.data, a.held_out)
    pair = checks.pair_argument(p, a.hppn, a.vae)
    out = pathlib.Path(a.out)
    if out.is_dir():
        p.error(f'--out {out} is a folder; give the checkpoint file to write, e.g. '
                f'{out / "baseline.pt"}')
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        p.error(f'cannot create the folder of --out {out} ({err.strerror}); give a folder you '
                'can write to')
    m = train_baseline(CLI.config(a), hppn_ckpt=pair.hppn.ckpt, vae_ckpt=pair.vae.ckpt)
    held = (f', held-out RMSE {m["held_out_rmse_radps"]:.3f} rad/s (holding the action: '
            f'{m["held_out_hold_rmse_radps"]:.3f}; a linear regression on the same inputs: '
            f'{m["held_out_linear_rmse_radps"]:.3f})' if 'held_out_rmse_radps' in m else '')
    print(f'train_baseline: {m["windows"]} windows, lead {m["lead_steps"]} steps; loss '
          f'{m["loss"][0]:.4f} -> {m["loss"][-1]:.4f}, train RMSE {m["train_rmse_radps"]:.3f} '
          f'rad/s (holding the action: {m["train_hold_rmse_radps"]:.3f}; linear: '
          f'{m["train_linear_rmse_radps"]:.3f}){held} in '
          f'{m["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
