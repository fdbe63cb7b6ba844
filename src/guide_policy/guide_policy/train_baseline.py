"""train_baseline: fit the paper's supervised baseline policy on windows of session bags.

`ros2 run guide_policy train_baseline --data bags/sim --vae runs/vae.pt --hppn runs/hppn.pt
--out runs/baseline.pt --held-out P10 P11`

The episodes are the random-guidance ones the HPPN was trained on, the same
held-out participants left out; depth is encoded by the trained VAE. The model
learns to reproduce the recorded next action from the current action, the
response and the person's movement lead_steps later (the alignment is in
guide_policy.baseline's docstring). Adam at the HPPN's learning rate (0.01),
gradient norm clipped to 1. The loss: the mean squared wheel-speed error in
units of the range's half-width, through the tanh mapping the wheels use, plus
the stop's balanced binary cross-entropy (the mean over the decisions that are an
episode's end and the mean over those that are not, halved), so one stop an
episode weighs as much as the many decisions that go on.

What makes it generalise (measured on the demo's bags: 8 training, 2 validation and 2
held-out participants; held-out wheel RMSE of holding the action 0.284, of a linear
regression 0.266-0.269 rad/s):

- The depth latent tells the model who the person is: trained on it as the other
  inputs, the LSTM (without the stop output) reached 0.19 rad/s on its training people
  and 0.28-0.31 on new ones; without the latent, 0.26. **Latent dropout**: in training
  the whole latent of a decision is zeroed with probability 0.5 (otherwise doubled), so
  the model leans on the force and the movement, which carry over: 0.255-0.263 (two
  seeds).
- **Early stopping on a validation split** of the training participants
  (data.validation_split; 20 % of them, never a held-out one): the wheel RMSE on their
  windows each epoch, `patience` epochs without improvement end it, the best epoch's
  weights are kept; `epochs` is the cap. Patience 10 stopped it on noise (best epoch
  24, held out 0.288); 25 lets it reach 0.272.
- With the stop output as well (the final model), three seeds: 0.272, 0.294, 0.266,
  against the linear regression's 0.267, 0.269, 0.266: it beats holding the action in
  two and the linear regression in none. The two heads share the LSTM's eight units;
  the stop lands within 2 steps of the recorded end in all 12 held-out episodes.
- Tried and not kept: predicting the change from the current action (a residual
  head, zero at the start: 0.28-0.31), weight decay 1e-3 (it learnt to hold the
  action, 0.283), a linear skip path beside the LSTMs (0.25-0.26 with the dropout,
  no better than the plain network with it and not the paper's), a stop weight of 0.1
  (the wheels no better, 0.267; the stop on time in 58 % of episodes).

Epochs: the paper does not state them; 120 is the cap, the validation split the stop
(the best epochs of the three seeds: 59, 39, 89). On CPU the loop runs on one torch
thread: an 8-unit LSTM's matmuls are too small to share, and on two shared cores threads
cost 4x (0.2 s an epoch at the demo's scale on one).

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
from guide_hppn.data import (
    load_episodes,
    provenance,
    responses,
    split_by_participant,
    validation_split,
)
from guide_hppn.training import DEVICES, budget, device_of, seed_everything
from guide_hppn.vae import VAE, VaeConfig, encode_frames
from guide_policy import linear_policy
from guide_policy.baseline import STOP_GRACE_STEPS, Baseline, BaselineConfig, wheels_of_raw

DEFAULT_EPOCHS = 120
LATENT_DROPOUT = 0.5
"""Probability that a training decision's whole depth latent is zeroed (module docstring)."""
PATIENCE = 25
"""Epochs without improvement that end training: the baseline's validation RMSE wanders
more from epoch to epoch than the other trainers' losses (module docstring)."""
VALIDATION_SHARE = 0.2
"""Share of the training participants the patience is judged on: twice the other
trainers' (training.VALIDATION_SHARE), for one person's windows made the epoch-to-epoch
wheel RMSE too noisy to stop on."""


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
    latent_dropout: float = LATENT_DROPOUT
    """Probability that a training decision's whole depth latent is zeroed (0: none)."""
    validation: list = field(default_factory=list)
    """Training participants the patience is judged on (not trained on; empty: drawn by
    validation_share)."""
    validation_share: float = VALIDATION_SHARE
    """Share of the training participants drawn from the seed as the validation split
    when validation is empty (0: none; train to the epoch cap, keep the last weights)."""
    patience: int = PATIENCE
    """Epochs without improvement of the validation wheel RMSE that end training (0:
    never)."""


CLI = ConfigArguments(TrainBaselineConfig, {
    'data': Option(metavar='FOLDER'), 'held_out': Option(metavar='ID'),
    'device': Option(choices=DEVICES), 'show_progress': Option(flag='--no-progress'),
    'hppn': Option(required=True), 'validation': Option(metavar='ID')})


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


def decision_windows(episodes, latents, window: int, lead: int, stride: int = 1,
                     ends: bool = True) -> dict:
    """Return training windows (N, W, ...) of decisions k = s .. s + W - 1.

    At decision k: the current action action[k - 1], the response at boundary
    k, the person's movement over step k + lead (inputs), action[k] and stop 0
    (the targets). So 1 <= s and s + W - 1 + lead <= T - 1.

    With ends, each episode of at least W steps adds its end window, decisions
    T - W + 1 .. T: the movements past the recording (k + lead >= T) are fed as
    zero, the stop target is 1 at decision T (after the last action, where the
    robot stopped) and 0 before, and decision T has no action target (act_mask 0).
    """
    parts = {k: [] for k in ('action', 'response', 'movement', 'target', 'stop', 'act_mask')}

    def add(a, r, m, k, stop, mask):
        parts['action'].append(a[k - 1])
        parts['response'].append(r[k])
        parts['movement'].append(m[k + lead])
        parts['target'].append(a[k])
        parts['stop'].append(stop)
        parts['act_mask'].append(mask)

    zeros, ones = np.zeros(window, np.float32), np.ones(window, np.float32)
    for episode, latent in zip(episodes, latents):
        r = responses(episode, latent)
        m = movements(episode)
        a = np.asarray(episode.action, dtype=np.float32)
        for s in range(1, episode.steps - window - lead + 1, stride):
            add(a, r, m, np.arange(s, s + window), zeros, ones)
        if ends and episode.steps >= window:
            t = episode.steps
            last = np.zeros(window, np.float32)
            last[-1] = 1.0
            add(np.concatenate([a, a[-1:]]), r,
                np.concatenate([m, np.zeros((lead + 1, m.shape[1]), m.dtype)]),
                np.arange(t - window + 1, t + 1), last, 1.0 - last)
    if not parts['action']:
        raise ValueError(f'no episode is long enough for a {window}-step window with a '
                         f'{lead}-step lead')
    return {k: np.asarray(v, dtype=np.float32) for k, v in parts.items()}


def _tensors(w, device):
    return {k: torch.as_tensor(v).to(device) for k, v in w.items()}


def _latent_keep(shape, p, device):
    """Return the latent dropout's multiplier (B, W, 1): 0 with probability p, else 1 / (1 - p)."""
    if p <= 0:
        return None
    return (torch.rand(shape + (1,), device=device) >= p).float() / (1.0 - p)


def _loss(model, t, idx, latent_dropout=0.0):
    """Masked wheel MSE (half-width units) plus the stop's balanced cross-entropy."""
    keep = _latent_keep(tuple(t['action'][idx].shape[:2]), latent_dropout,
                        t['action'].device)
    raw, _ = model(t['action'][idx], t['response'][idx], t['movement'][idx],
                   latent_keep=keep)
    mask = t['act_mask'][idx]
    err = ((wheels_of_raw(raw[..., :2]) - t['target'][idx])
           / linear_policy.WHEEL_HALF_RADPS) ** 2
    wheels = (err * mask[..., None]).sum() / (2.0 * mask.sum().clamp(min=1.0))
    return wheels + _stop_loss(raw[..., 2], t['stop'][idx])


def _stop_loss(logit, target):
    """Return the mean cross-entropy of the stop decisions and of the others, halved."""
    bce = functional.binary_cross_entropy_with_logits(logit, target, reduction='none')
    pos, neg = target > 0.5, target <= 0.5
    parts = [bce[sel].mean() for sel in (pos, neg) if bool(sel.any())]
    return sum(parts) / 2.0


@torch.no_grad()
def _rmse(model, t):
    """Return (model, hold-the-current-action) wheel-speed RMSE, rad/s, over windows t.

    Over the decisions with an action target (act_mask), the end's stop decision left out.
    """
    raw, _ = model(t['action'], t['response'], t['movement'])
    mask = t['act_mask'][..., None].expand_as(t['target'])
    model_err = torch.sqrt(((wheels_of_raw(raw[..., :2]) - t['target'])[mask > 0] ** 2).mean())
    hold_err = torch.sqrt(((t['action'] - t['target'])[mask > 0] ** 2).mean())
    return float(model_err), float(hold_err)


@torch.no_grad()
def stop_offsets(model, episodes, latents, lead: int) -> np.ndarray:
    """Return, per episode, the decision the model first stops at minus the recorded end T.

    The whole episode is fed from decision 1, as the robot would (a fresh state, the
    movements past the recording zero), up to T + lead + STOP_GRACE_STEPS; an episode
    the model never stops in gets that bound's offset plus one.
    """
    out = []
    for episode, latent in zip(episodes, latents):
        r = responses(episode, latent)
        m = movements(episode)
        a = np.asarray(episode.action, dtype=np.float32)
        t = episode.steps
        extra = lead + STOP_GRACE_STEPS
        k = np.arange(1, t + extra + 1)
        a_in = np.concatenate([a, np.repeat(a[-1:], extra, axis=0)])[k - 1]
        r_in = np.concatenate([r, np.repeat(r[-1:], extra, axis=0)])[k]
        m_in = np.concatenate([m, np.zeros((lead + extra + 1, m.shape[1]), m.dtype)])[k + lead]
        raw, _ = model(*(torch.as_tensor(v)[None] for v in (a_in, r_in, m_in)))
        stops = np.flatnonzero(torch.sigmoid(raw[0, :, 2]).numpy() > paper.STOP_THRESHOLD)
        out.append(int(k[stops[0]]) - t if len(stops) else extra + 1)
    return np.asarray(out, dtype=np.int64)


LINEAR_RIDGE = 1e-6
"""Ridge of the linear regression, per step and on standardised inputs (a guard, not a prior)."""


def _step_rows(w):
    """Every decision with an action target as rows: inputs (n, 23) and a 1, targets (n, 2)."""
    x = np.concatenate([w['action'], w['response'], w['movement']], -1)
    x = x.reshape(-1, x.shape[-1]).astype(np.float64)
    keep = w['act_mask'].reshape(-1) > 0
    return np.concatenate([x, np.ones((len(x), 1))], 1)[keep], \
        w['target'].reshape(-1, w['target'].shape[-1]).astype(np.float64)[keep]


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
    if not 0.0 <= cfg.latent_dropout < 1.0:
        raise ValueError(f'latent_dropout must be in [0, 1), not {cfg.latent_dropout}')
    hppn_ckpt = hppn_ckpt or checkpoint.load_raw(cfg.hppn, 'hppn')
    vae_ckpt = vae_ckpt or checkpoint.load_raw(cfg.vae, 'vae')
    seed_everything(cfg.seed)
    device = device_of(cfg.device)
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    validation = validation_split(episodes, cfg.held_out, cfg.validation_share, cfg.seed,
                                  cfg.validation)
    train_eps, held_eps = split_by_participant(episodes, cfg.held_out)
    train_eps, val_eps = split_by_participant(train_eps, validation)
    if not train_eps:
        raise ValueError('no training episodes (all held out or validation?)')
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
    val_t = _windows_of(vae, val_eps, cfg.window, lead, device)
    data = provenance(episodes, train_eps, cfg.held_out, validation=validation,
                      vae=str(cfg.vae), vae_sha256=vae_ckpt['sha256'], hppn=str(cfg.hppn),
                      hppn_sha256=hppn_ckpt['sha256'])
    partial = training.Partial(cfg.out, {**training.settings_of(cfg), 'data': data,
                                         'windows': len(w['action']), 'lead': lead})
    fitted = _fit(model, t, cfg, val_t, partial, stop_after)
    model.eval()
    rmse, hold = _rmse(model, t)
    linear = linear_regression(w)
    metrics = {'loss': fitted['train_loss'], 'validation_rmse_radps': fitted['validation_loss'],
               'stop': fitted['stop'], 'validation': validation,
               'windows': len(w['action']), 'lead_steps': lead,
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


def _windows_of(vae, episodes, window, lead, device):
    """Tensors of the episodes' decision windows, or None without any long enough."""
    if not episodes:
        return None
    try:
        return _tensors(decision_windows(episodes, latents_of(vae, episodes), window, lead),
                        device)
    except ValueError:
        return None


def _fit(model, t, cfg, val_t=None, partial=None, stop_after=None):
    """Adam over the windows t, on one torch thread on CPU; the trainers' fit result.

    The trainers' loop (guide_hppn.training.fit): a progress bar on a terminal, else a
    line an epoch, resumable from partial (a training.Partial), stopped by the patience
    on the validation windows' wheel RMSE, rad/s (val_t; None: to the cap).
    """
    n = len(t['action'])
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    _, steps = budget(n, cfg.batch, cfg.epochs)

    def validation():
        model.eval()
        try:
            return _rmse(model, val_t)[0]
        finally:
            model.train()

    stage = training.Stage('baseline', model, opt,
                           lambda idx: _loss(model, t, idx, cfg.latent_dropout), n,
                           cfg.batch, steps, training.STOP_EPOCHS,
                           validation=validation if val_t is not None else None,
                           patience=cfg.patience, clip=1.0)
    saved = partial.load() if partial is not None and cfg.resume else None
    run = training.Run(torch.Generator().manual_seed(cfg.seed), partial,
                       show_progress=cfg.show_progress, stop_after=stop_after,
                       evaluations=training.evaluations_of(saved))
    threads = torch.get_num_threads()
    if next(model.parameters()).device.type == 'cpu':
        torch.set_num_threads(1)
    try:
        model.train()
        return training.fit(stage, run, saved['fit'] if saved else None)
    finally:
        torch.set_num_threads(threads)


def _speed_p80_mps(episodes):
    speeds = np.concatenate([np.hypot(*movements(e)[:, :2].T) for e in episodes])
    speeds /= paper.STEP_S
    return float(np.percentile(speeds, 80))


def _held_out_rmse(model, vae, held_eps, window, lead, device, linear):
    """Return the held-out windows' model, hold and linear-regression RMSE, rad/s, and stops.

    The stops: per held-out episode, where the model stops itself against the recorded
    end (stop_offsets), and the share within STOP_TOLERANCE_STEPS of it. {} without any
    window long enough.
    """
    if not held_eps:
        return {}
    latents = latents_of(vae, held_eps)
    try:
        windows = decision_windows(held_eps, latents, window, lead)
    except ValueError:
        return {}
    rmse, hold = _rmse(model, _tensors(windows, device))
    offsets = stop_offsets(model.cpu(), held_eps, latents, lead)
    model.to(device)
    return {'held_out_rmse_radps': rmse, 'held_out_hold_rmse_radps': hold,
            'held_out_linear_rmse_radps': linear_rmse(linear, windows),
            'held_out_stop_offset_steps': offsets.tolist(),
            'held_out_stop_within_share': float(np.mean(np.abs(offsets)
                                                        <= STOP_TOLERANCE_STEPS))}


STOP_TOLERANCE_STEPS = 2
"""A stop within this many steps (0.5 s) of where the recording ended counts as on time."""


def main(argv=None):
    """Check the arguments, data and checkpoints, then train; user errors exit 2."""
    p = CLI.parser('train_baseline', __doc__,
                   'ros2 run guide_policy train_baseline --data bags/sim --vae runs/vae.pt '
                   '--hppn runs/hppn.pt --out runs/baseline.pt --held-out P10 P11')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('epochs', 'batch', 'window', 'stride'),
                        non_negative=('lead', 'seed', 'patience'), positive_floats=('lr',))
    checks.check_share(p, a, 'validation_share')
    checks.check_share(p, a, 'latent_dropout')
    overlap = sorted(set(a.validation) & set(a.held_out))
    if overlap:
        p.error(f'--validation {", ".join(overlap)}: held out; the validation split is drawn '
                'from the training participants')
    if a.device == 'cuda' and not torch.cuda.is_available():
        p.error('--device cuda: no CUDA device here; use --device cpu')
    checks.check_data(p, a.data, [*a.held_out, *a.validation])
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
            f'{m["held_out_linear_rmse_radps"]:.3f}), its own stop within '
            f'{STOP_TOLERANCE_STEPS} steps of the end in '
            f'{100 * m["held_out_stop_within_share"]:.0f} % of held-out episodes (median '
            f'offset {np.median(m["held_out_stop_offset_steps"]):+.0f})'
            if 'held_out_rmse_radps' in m else '')
    print(f'train_baseline: {m["windows"]} windows, lead {m["lead_steps"]} steps; loss '
          f'{m["loss"][0]:.4f} -> {m["loss"][-1]:.4f}, train RMSE {m["train_rmse_radps"]:.3f} '
          f'rad/s (holding the action: {m["train_hold_rmse_radps"]:.3f}; linear: '
          f'{m["train_linear_rmse_radps"]:.3f}){held}; ended by the '
          f'{training.describe_stop(m["stop"])} in {m["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
