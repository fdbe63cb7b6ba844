"""train_hppn: fit the HPPN's two parts on windows of session bags.

`ros2 run guide_hppn train_hppn --data bags/sim --vae runs/vae.pt --out runs/hppn.pt`
(the paper: Adam, lr 0.01, robot part 500 epochs, human part 80 epochs, ~100K
20-step windows). The depth of every step is encoded by the trained VAE first;
the two parts are trained independently.

Two ways to train the human part (`--training`):
- `teacher_forced` (the paper): every step is fed the recorded response, and
  the loss is the next step's error;
- `closed_loop` (the default, a departure from the paper): the teacher-forced
  stage first, then the human part is fine-tuned as the simulator it is used
  as. Each longer window is warmed up on `warmup` recorded steps, then runs free
  for `horizon` steps on its own predicted responses (fed back in torch, so the
  gradient flows back through the feedback), and the loss is the pose and
  response error over the whole free run (a multi-step loss, as in Venkatraman
  et al. 2015 and Lambert et al. 2021 on compounding one-step errors). Its
  learning rate decays to zero (cosine) from 3e-4: at 1e-3 (this stage's first
  setting) it was stable on the demo's windows but lost what the teacher-forced
  stage had learnt on 4x as many.
"""

from dataclasses import asdict, dataclass, field
import math
import time

import torch
from torch.nn import functional

from guide_common import paper
from guide_common.cli_config import ConfigArguments, Option
from guide_hppn import checkpoint, checks
from guide_hppn.data import load_episodes, make_windows, provenance, split_by_participant
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.training import DEVICES, batches, budget, device_of, progress, seed_everything
from guide_hppn.vae import VAE, VaeConfig, encode_frames

TRAININGS = ('closed_loop', 'teacher_forced')


@dataclass
class TrainHppnConfig:
    data: list
    """Folders of session bags (collect, live_session), datasets or single bags."""
    vae: str
    """VAE checkpoint (train_vae) that encodes the depth frames."""
    out: str
    """HPPN checkpoint file to write."""
    robot_epochs: int = paper.HPPN_ROBOT_EPOCHS
    """Epochs of the robot part over the teacher-forced windows."""
    human_epochs: int = paper.HPPN_HUMAN_EPOCHS
    """Epochs of the human part's teacher-forced stage (the paper's whole training)."""
    lr: float = paper.HPPN_LR
    """Adam learning rate of the robot part and the teacher-forced stage."""
    batch: int = 256
    """Windows per batch."""
    window: int = paper.HPPN_WINDOW_STEPS
    """Steps of a teacher-forced window (the paper: 20 = 5 s)."""
    stride: int = 1
    """Steps between teacher-forced window starts (1: every window, as in the paper)."""
    response_noise: float = 0.0
    """Std of noise added to the normalised response inputs while training (0: the paper)."""
    training: str = 'closed_loop'
    """How the human part is trained: 'closed_loop' (default) or 'teacher_forced' (paper)."""
    closed_loop_epochs: int = 80
    """Epochs of the closed-loop stage (closed_loop only)."""
    closed_loop_lr: float = 3e-4
    """Adam learning rate at the start of the closed-loop stage; it decays to 0 (cosine).
    At 1e-3 the first steps on 4x the demo's windows undid the teacher-forced stage
    (closed-loop loss 3.3 in the first epoch against 1.2 at 3e-4)."""
    warmup: int = 8
    """Recorded (teacher-forced) steps at the start of a closed-loop window, steps."""
    horizon: int = 40
    """Free-running steps after the warm-up of a closed-loop window (40 = 10 s)."""
    closed_loop_stride: int = 2
    """Steps between closed-loop window starts."""
    response_weight: float = 0.5
    """Weight of the free-run response error beside the pose error (normalised units)."""
    seed: int = 0
    """Seed of the weights and the batch order."""
    device: str = 'cpu'
    """Torch device."""
    held_out: list = field(default_factory=list)
    """Participants never trained on, e.g. P10 P11 (the evaluation's)."""
    validation: list = field(default_factory=list)
    """Training participants set aside to score the closed-loop error after each epoch
    (for choosing hyper-parameters; not trained on; empty: none)."""
    teacher_forced_out: str = ''
    """Also write the model as it stands after the teacher-forced stage here: the same
    checkpoint `training='teacher_forced'` gives, for comparing the two from one run."""
    model: dict = field(default_factory=lambda: HppnConfig().as_dict())
    show_progress: bool = True
    """Show progress bars over the epochs (on stderr)."""


def latents_of(vae, episodes):
    """(T + 1, 16) latent means per episode."""
    return [encode_frames(vae, e.depth[:, None]) for e in episodes]


def _fit(module_params, loss_fn, n, cfg, epochs, gen, desc, lr=None, cosine=False,
         after_epoch=None):
    opt = torch.optim.Adam(module_params, lr=cfg.lr if lr is None else lr)
    _, steps = budget(n, cfg.batch, epochs)
    sched = (torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: 0.5 * (1.0 + math.cos(math.pi * min(k, steps) / steps)))
        if cosine else None)
    history = []
    for _ in progress(range(epochs), epochs, desc, cfg.show_progress):
        total = 0.0
        for idx in batches(n, cfg.batch, gen):
            loss = loss_fn(idx)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(module_params, 1.0)
            opt.step()
            if sched is not None:
                sched.step()
            total += loss.item() * len(idx)
        history.append(total / n)
        if after_epoch is not None:
            after_epoch()
    return history


class _Tensors:
    """Windows as normalised tensors: actions, responses and the targets after each step."""

    def __init__(self, model, w, device):
        t = {k: torch.as_tensor(getattr(w, k)).to(device) for k in
             ('action', 'response', 'motion', 'next_pose', 'next_response')}
        self.a = model.norm_action(t['action'])
        self.r = model.norm_response(t['response'])
        self.motion = model.norm_motion(t['motion'])
        self.pose = model.norm_pose(t['next_pose'])
        self.delta = model.norm_delta(t['next_response'] - t['response'])
        self.next_r = model.norm_response(t['next_response'])

    def __len__(self):
        return len(self.a)


def free_run(model: HPPN, a_n, r_n, warmup: int):
    """Run the human part on normalised windows: teacher-forced warm-up, then free.

    a_n (B, W, 2), r_n (B, W, 18): normalised actions and recorded responses at the
    inputs of each step. The first `warmup` steps are fed the recorded responses;
    from step `warmup` on, the response fed is the one the model predicted (the
    recorded one at step `warmup` starts it), as the simulator does. Returns the
    normalised poses (B, W, 3) and next responses (B, W - warmup, 18) of the free run.
    """
    human = model.human
    pose_w, _, state = human(a_n[:, :warmup], r_n[:, :warmup])
    r = r_n[:, warmup:warmup + 1]
    std_r = model.norm_response.std
    poses, nexts = [pose_w], []
    for k in range(warmup, a_n.shape[1]):
        pose, delta, state = human(a_n[:, k:k + 1], r, state)
        # next response = response + delta, in physical units, normalised again
        r = r + model.norm_delta.inverse(delta) / std_r
        poses.append(pose)
        nexts.append(r)
    return torch.cat(poses, 1), torch.cat(nexts, 1)


def _closed_loop_loss(model, t, idx, cfg):
    pose, nxt = free_run(model, t.a[idx], t.r[idx], cfg.warmup)
    loss = functional.mse_loss(pose, t.pose[idx])
    if cfg.response_weight > 0:
        loss = loss + cfg.response_weight * functional.mse_loss(
            nxt, t.next_r[idx][:, cfg.warmup:])
    return loss


def _validation_error(model, t, cfg):
    """Mean free-run relative position error (m) at the end of the validation windows."""
    with torch.no_grad():
        pose, _ = free_run(model, t.a, t.r, cfg.warmup)
        pred = model.norm_pose.inverse(pose[:, -1])
        truth = model.norm_pose.inverse(t.pose[:, -1])
        return float(torch.hypot(*(pred[:, :2] - truth[:, :2]).T).mean())


def train_hppn(cfg: TrainHppnConfig, episodes=None, vae_ckpt=None) -> dict:
    """Train both parts and save the checkpoint; return the metrics.

    episodes: already loaded (else read cfg.data); vae_ckpt: cfg.vae as
    checkpoint.load_raw read it (else read here).
    """
    if cfg.training not in TRAININGS:
        raise ValueError(f'training must be one of {TRAININGS}, not {cfg.training!r}')
    if vae_ckpt is None:
        vae_ckpt = checkpoint.load_raw(cfg.vae, 'vae')
    seed_everything(cfg.seed)
    device = device_of(cfg.device)
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    # Built after seeding, as it always was: its initialisation draws from torch's
    # generator before the HPPN's does, so a seed gives the weights it gave before.
    vae = checkpoint.build(vae_ckpt, 'vae', VAE, VaeConfig, cfg.vae, verified=True)
    train_eps, _ = split_by_participant(episodes, list(cfg.held_out) + list(cfg.validation))
    model, t = _normalised_model(cfg, train_eps, vae, device)
    gen = torch.Generator().manual_seed(cfg.seed)
    started = time.perf_counter()
    val = _validation_windows(cfg, episodes, model, vae, device)
    val_hist = []

    def score():
        if val is not None:
            val_hist.append(_validation_error(model, val, cfg))

    model.train()
    metrics = _teacher_forced(model, t, cfg, gen, score)
    data = provenance(episodes, train_eps, cfg.held_out, validation=sorted(cfg.validation),
                      vae=str(cfg.vae), vae_sha256=vae_ckpt['sha256'])
    if cfg.teacher_forced_out:
        _save(cfg.teacher_forced_out, model, _with(cfg, training='teacher_forced',
                                                   teacher_forced_out=''),
              {**metrics, 'training': 'teacher_forced',
               'seconds': time.perf_counter() - started,
               **({'validation_position_m': list(val_hist)} if val is not None else {})},
              data)
    if cfg.training == 'closed_loop' and cfg.closed_loop_epochs > 0:
        metrics.update(_closed_loop(model, cfg, train_eps, vae, device, gen, score))
    if val is not None:
        metrics['validation_position_m'] = val_hist
    metrics['seconds'] = time.perf_counter() - started
    _save(cfg.out, model, cfg, metrics, data)
    return metrics


def _normalised_model(cfg, train_eps, vae, device):
    """Return a new HPPN with its normalisers fitted to the training windows, and them."""
    w = make_windows(train_eps, latents_of(vae, train_eps), cfg.window, cfg.stride)
    model = HPPN(HppnConfig(**cfg.model))
    model.norm_action.fit(w.action)
    model.norm_response.fit(w.response)
    model.norm_motion.fit(w.motion)
    model.norm_pose.fit(w.next_pose)
    model.norm_delta.fit(w.next_response - w.response)
    model.to(device)
    return model, _Tensors(model, w, device)


def _validation_windows(cfg, episodes, model, vae, device):
    """Return the validation participants' free-run windows (None without any)."""
    if not cfg.validation:
        return None
    val_eps = [e for e in episodes if e.participant_id in set(cfg.validation)]
    length = cfg.warmup + cfg.horizon
    if max(e.steps for e in val_eps) < length:
        length = max(e.steps for e in val_eps)
    return _Tensors(model, make_windows(val_eps, latents_of(vae, val_eps), length, 4), device)


def _teacher_forced(model, t, cfg, gen, score):
    """Fit the robot part, then the human part teacher-forced; return their loss histories."""
    def robot_loss(idx):
        pred, _ = model.robot(t.a[idx])
        return functional.mse_loss(pred, t.motion[idx])

    def human_loss(idx):
        r_in = t.r[idx]
        if cfg.response_noise > 0:
            r_in = r_in + cfg.response_noise * torch.randn_like(r_in)
        pose, delta, _ = model.human(t.a[idx], r_in)
        return functional.mse_loss(pose, t.pose[idx]) + functional.mse_loss(delta, t.delta[idx])

    robot_hist = _fit(list(model.robot.parameters()), robot_loss, len(t), cfg,
                      cfg.robot_epochs, gen, 'hppn robot epochs')
    human_hist = _fit(list(model.human.parameters()), human_loss, len(t), cfg,
                      cfg.human_epochs, gen, 'hppn human epochs', after_epoch=score)
    return {'robot_loss': robot_hist, 'human_loss': human_hist, 'windows': len(t),
            'training': cfg.training}


def _closed_loop(model, cfg, train_eps, vae, device, gen, score):
    """Fine-tune the human part on its own free runs; return the stage's metrics."""
    longest = max(e.steps for e in train_eps)
    length = min(cfg.warmup + cfg.horizon, longest)
    if length <= cfg.warmup:
        raise ValueError(f'no training episode is longer than the {cfg.warmup}-step warm-up')
    cl = _Tensors(model, make_windows(train_eps, latents_of(vae, train_eps), length,
                                      cfg.closed_loop_stride), device)
    run_cfg = cfg if length == cfg.warmup + cfg.horizon else _with(cfg, horizon=length
                                                                   - cfg.warmup)
    history = _fit(
        list(model.human.parameters()), lambda idx: _closed_loop_loss(model, cl, idx, run_cfg),
        len(cl), cfg, cfg.closed_loop_epochs, gen, 'hppn closed-loop epochs',
        lr=cfg.closed_loop_lr, cosine=True, after_epoch=score)
    return {'closed_loop_loss': history, 'closed_loop_windows': len(cl),
            'closed_loop_window_steps': length}


def _save(path, model, cfg, metrics, data):
    device = next(model.parameters()).device
    model.eval().cpu()
    checkpoint.save(path, 'hppn', model, {'model': cfg.model, 'train': asdict(cfg)}, metrics,
                    data)
    model.to(device).train()


train = train_hppn


def _with(cfg, **changes):
    return TrainHppnConfig(**{**asdict(cfg), **changes})


CLI = ConfigArguments(TrainHppnConfig, {
    'data': Option(metavar='FOLDER'), 'held_out': Option(metavar='ID'),
    'validation': Option(metavar='ID'), 'training': Option(choices=TRAININGS),
    'device': Option(choices=DEVICES), 'show_progress': Option(flag='--no-progress')},
    skip=('model',))


def main(argv=None):
    """Check the arguments, data and VAE, then train; user errors exit 2."""
    p = CLI.parser('train_hppn', __doc__,
                   'train_hppn --data bags/sim --vae runs/vae.pt --out runs/hppn.pt --held-out '
                   'P10 P11')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('robot_epochs', 'human_epochs', 'batch', 'stride',
                                            'horizon', 'closed_loop_stride'),
                        non_negative=('seed', 'closed_loop_epochs', 'warmup',
                                      'response_weight'),
                        positive_floats=('lr', 'closed_loop_lr'))
    checks.check_data(p, a.data, [*a.held_out, *a.validation])
    vae_ckpt = checks.check_checkpoint(p, '--vae', a.vae, 'vae')
    checks.check_out_file(p, a.out)
    m = train_hppn(CLI.config(a), vae_ckpt=vae_ckpt)
    cl = (f', closed-loop loss {m["closed_loop_loss"][0]:.4f} -> '
          f'{m["closed_loop_loss"][-1]:.4f}' if 'closed_loop_loss' in m else '')
    print(f'train_hppn ({m["training"]}): {m["windows"]} windows; robot loss '
          f'{m["robot_loss"][0]:.4f} -> {m["robot_loss"][-1]:.4f}, human loss '
          f'{m["human_loss"][0]:.4f} -> {m["human_loss"][-1]:.4f}{cl} in '
          f'{m["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
