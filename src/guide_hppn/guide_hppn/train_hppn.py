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

Each of the three stages (robot part, teacher-forced human part, closed-loop human
part) stops when it is done (guide_hppn.training): its epochs are the cap (the paper's
500 / 80 by default), and after every epoch its own loss is measured on the windows of
a validation split of the training participants (`--validation`, or `--validation-share`
of them drawn from the seed; never a `--held-out` one). After `--patience` epochs without
a 0.1 % improvement the stage ends with its best epoch's weights and the next starts
from them; the metrics' `stop` and the last line say what ended each (patience or epoch
cap) and when. The closed-loop position error of the validation windows is recorded after
every human epoch too (`validation_position_m`). A killed run resumes from
`<out>.partial` (written after every epoch: the stage, the model, the optimiser and
schedule, the random states, the histories, the best weights and the patience count)
when rerun with the same settings (`--no-resume` starts over), and ends as an
uninterrupted one does; `--teacher-forced-out` is written when the teacher-forced stage
ends, so a run resumed after that does not write it again.
"""

from dataclasses import asdict, dataclass, field
import math
import time
from types import SimpleNamespace

import torch
from torch.nn import functional

from guide_common import paper
from guide_common.cli_config import ConfigArguments, Option
from guide_hppn import checkpoint, checks, training
from guide_hppn.data import (
    load_episodes,
    make_windows,
    provenance,
    split_by_participant,
    validation_split,
)
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.training import (
    DEVICES,
    PATIENCE,
    VALIDATION_SHARE,
    budget,
    device_of,
    seed_everything,
)
from guide_hppn.vae import VAE, VaeConfig, encode_frames

TRAININGS = ('closed_loop', 'teacher_forced')
STAGES = ('robot', 'human', 'closed_loop')
"""The stages in their order; each has its loss history, validation and stop in the metrics."""
VALIDATION_CHUNK = 4096
"""Windows per forward pass when a stage's validation loss is measured."""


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
    """Training participants set aside as the validation split: each stage's patience is
    judged on them and their closed-loop error is scored after each epoch (not trained
    on; empty: drawn by validation_share)."""
    validation_share: float = VALIDATION_SHARE
    """Share of the training participants drawn from the seed as the validation split
    when validation is empty (0: none; every stage runs to its cap)."""
    patience: int = PATIENCE
    """Epochs without improvement of a stage's validation loss that end the stage (0:
    never; run the epochs and keep the last weights)."""
    resume: bool = True
    """Continue from OUT.partial when it holds a run of these settings."""
    teacher_forced_out: str = ''
    """Also write the model as it stands after the teacher-forced stage here: the same
    checkpoint `training='teacher_forced'` gives, for comparing the two from one run."""
    model: dict = field(default_factory=lambda: HppnConfig().as_dict())
    show_progress: bool = True
    """Show a progress bar on a terminal (else, and with --no-progress, a log line per
    epoch)."""


def latents_of(vae, episodes):
    """(T + 1, 16) latent means per episode."""
    return [encode_frames(vae, e.depth[:, None]) for e in episodes]


def _stage(name, module, loss, n, cfg, epochs, validation, lr=None, cosine=False):
    """Return a training.Stage of one part: Adam, gradient norm clipped to 1, epochs the cap."""
    opt = torch.optim.Adam(module.parameters(), lr=cfg.lr if lr is None else lr)
    _, steps = budget(n, cfg.batch, epochs)
    sched = (torch.optim.lr_scheduler.LambdaLR(
        opt, lambda k: 0.5 * (1.0 + math.cos(math.pi * min(k, steps) / steps)))
        if cosine else None)
    return training.Stage(f'hppn {name.replace("_", "-")}', module, opt, loss, n, cfg.batch,
                          steps, training.STOP_EPOCHS, validation=validation,
                          patience=cfg.patience, scheduler=sched, clip=1.0)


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


def train_hppn(cfg: TrainHppnConfig, episodes=None, vae_ckpt=None, stop_after=None) -> dict:
    """Train the three stages and save the checkpoint; return the metrics.

    episodes: already loaded (else read cfg.data); vae_ckpt: cfg.vae as
    checkpoint.load_raw read it (else read here). stop_after: raise
    training.Interrupted after that many epochs in all, the partial state written
    (what a kill leaves; for tests of resuming).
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
    validation = validation_split(episodes, cfg.held_out, cfg.validation_share, cfg.seed,
                                  cfg.validation)
    train_eps, _ = split_by_participant(episodes, list(cfg.held_out) + validation)
    model, t = _normalised_model(cfg, train_eps, vae, device)
    val = _validation_sets(cfg, episodes, validation, model, vae, device)
    data = provenance(episodes, train_eps, cfg.held_out, validation=validation,
                      vae=str(cfg.vae), vae_sha256=vae_ckpt['sha256'])
    state = _resumed(cfg, model, {**training.settings_of(cfg), 'data': data,
                                  'windows': len(t)})
    run = training.Run(torch.Generator().manual_seed(cfg.seed), state.partial,
                       extra=lambda: {'model': model.state_dict(), 'stage': state.current,
                                      'done': state.done, 'val_hist': state.val_hist},
                       show_progress=cfg.show_progress, stop_after=stop_after,
                       evaluations=training.evaluations_of(state.saved))
    model.train()
    teacher_forced_now = 'human' not in state.done
    _teacher_forced(model, t, val, cfg, run, state)
    if cfg.teacher_forced_out and teacher_forced_now:
        _save(cfg.teacher_forced_out, model, _with(cfg, training='teacher_forced',
                                                   teacher_forced_out=''),
              {**_metrics(cfg, state, len(t), validation), 'training': 'teacher_forced',
               'seconds': time.perf_counter() - run.started}, data)
    if cfg.training == 'closed_loop' and cfg.closed_loop_epochs > 0:
        _closed_loop(model, cfg, train_eps, vae, device, val, run, state)
    metrics = _metrics(cfg, state, len(t), validation)
    metrics['seconds'] = time.perf_counter() - run.started
    _save(cfg.out, model, cfg, metrics, data)
    state.partial.remove()
    return metrics


def _resumed(cfg, model, settings):
    """Return the run's progress: its Partial and what the run it resumes had done."""
    partial = training.Partial(cfg.out, settings)
    saved = partial.load() if cfg.resume else None
    if saved is not None:
        model.load_state_dict(saved['model'], strict=True)
    return SimpleNamespace(partial=partial, saved=saved, current=None,
                           done=dict(saved['done']) if saved else {},
                           val_hist=list(saved['val_hist']) if saved else [])


def _run_stage(name, build, run, state):
    """Fit stage `name` (build() makes it) unless the resumed run had; return its result."""
    if name not in state.done:
        state.current = name
        saved = state.saved
        resume = saved['fit'] if saved is not None and saved['stage'] == name else None
        state.done[name] = training.fit(build(), run, resume)
    return state.done[name]


def _metrics(cfg, state, windows, validation):
    """Return the stages' metrics: loss histories, validation losses, what ended each."""
    done = state.done
    names = {'robot': 'robot_loss', 'human': 'human_loss', 'closed_loop': 'closed_loop_loss'}
    m = {names[k]: done[k]['train_loss'] for k in STAGES if k in done}
    m.update(windows=windows, training=cfg.training, validation=validation,
             validation_loss={k: done[k]['validation_loss'] for k in STAGES if k in done},
             stop={k: done[k]['stop'] for k in STAGES if k in done})
    if 'closed_loop' in done:
        m.update(closed_loop_windows=done['closed_loop']['windows'],
                 closed_loop_window_steps=done['closed_loop']['window_steps'])
    if validation:
        m['validation_position_m'] = list(state.val_hist)
    return m


def describe_stops(stop: dict) -> str:
    """Say what ended each stage: 'robot patience at epoch 23, best at epoch 13; ...'."""
    return '; '.join(f'{k.replace("_", "-")} {training.describe_stop(v)}'
                     for k, v in stop.items())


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


def _validation_sets(cfg, episodes, validation, model, vae, device):
    """Return the validation participants' windows (None without any).

    teacher (None when no episode is a window long) judges the robot and teacher-forced
    stages; free (warm-up + horizon steps, or the longest episode's; None when that is
    no longer than the warm-up) the closed-loop stage and the position error.
    """
    if not validation:
        return None
    val_eps = [e for e in episodes if e.participant_id in set(validation)]
    latents = latents_of(vae, val_eps)
    longest = max(e.steps for e in val_eps)
    teacher = (_Tensors(model, make_windows(val_eps, latents, cfg.window, cfg.stride), device)
               if longest >= cfg.window else None)
    length = min(cfg.warmup + cfg.horizon, longest)
    free = (_Tensors(model, make_windows(val_eps, latents, length, 4), device)
            if length > cfg.warmup else None)
    return SimpleNamespace(teacher=teacher, free=free)


def _validated(loss_of_chunk, windows, cfg, score=None):
    """Return a stage's validation: its mean loss over windows, and score() after it."""
    if windows is None:
        return None

    def validation():
        value = training.validation_loss(loss_of_chunk, len(windows), VALIDATION_CHUNK,
                                         cfg.seed)
        if score is not None:
            score()
        return value
    return validation


def _teacher_forced(model, t, val, cfg, run, state):
    """Fit the robot part, then the human part teacher-forced (each to its stop)."""
    def robot_loss(tensors, idx):
        pred, _ = model.robot(tensors.a[idx])
        return functional.mse_loss(pred, tensors.motion[idx])

    def human_loss(tensors, idx, noise=0.0):
        r_in = tensors.r[idx]
        if noise > 0:
            r_in = r_in + noise * torch.randn_like(r_in)
        pose, delta, _ = model.human(tensors.a[idx], r_in)
        return (functional.mse_loss(pose, tensors.pose[idx])
                + functional.mse_loss(delta, tensors.delta[idx]))

    teacher = val.teacher if val is not None else None
    score = _scorer(model, val, cfg, state)
    _run_stage('robot', lambda: _stage(
        'robot', model.robot, lambda idx: robot_loss(t, idx), len(t), cfg, cfg.robot_epochs,
        _validated(lambda s: robot_loss(teacher, s), teacher, cfg)), run, state)
    _run_stage('human', lambda: _stage(
        'human', model.human, lambda idx: human_loss(t, idx, cfg.response_noise), len(t), cfg,
        cfg.human_epochs, _validated(lambda s: human_loss(teacher, s), teacher, cfg, score)),
        run, state)


def _scorer(model, val, cfg, state):
    """Return score(): append the validation windows' free-run position error (or None)."""
    if val is None or val.free is None:
        return None
    return lambda: state.val_hist.append(_validation_error(model, val.free, cfg))


def _closed_loop(model, cfg, train_eps, vae, device, val, run, state):
    """Fine-tune the human part on its own free runs (to its stop)."""
    longest = max(e.steps for e in train_eps)
    length = min(cfg.warmup + cfg.horizon, longest)
    if length <= cfg.warmup:
        raise ValueError(f'no training episode is longer than the {cfg.warmup}-step warm-up')
    free = val.free if val is not None else None
    windows = []

    def build():
        cl = _Tensors(model, make_windows(train_eps, latents_of(vae, train_eps), length,
                                          cfg.closed_loop_stride), device)
        run_cfg = cfg if length == cfg.warmup + cfg.horizon else _with(
            cfg, horizon=length - cfg.warmup)
        windows.append(len(cl))
        return _stage('closed_loop', model.human,
                      lambda idx: _closed_loop_loss(model, cl, idx, run_cfg), len(cl), cfg,
                      cfg.closed_loop_epochs, _validated(
                          lambda s: _closed_loop_loss(model, free, s, cfg), free, cfg,
                          _scorer(model, val, cfg, state)),
                      lr=cfg.closed_loop_lr, cosine=True)
    result = _run_stage('closed_loop', build, run, state)
    if 'windows' not in result:
        result.update(windows=windows[0], window_steps=length)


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
                                      'response_weight', 'patience'),
                        positive_floats=('lr', 'closed_loop_lr'))
    checks.check_share(p, a, 'validation_share')
    overlap = sorted(set(a.validation) & set(a.held_out))
    if overlap:
        p.error(f'--validation {", ".join(overlap)}: held out; the validation split is drawn '
                'from the training participants')
    checks.check_data(p, a.data, [*a.held_out, *a.validation])
    vae_ckpt = checks.check_checkpoint(p, '--vae', a.vae, 'vae')
    checks.check_out_file(p, a.out)
    m = train_hppn(CLI.config(a), vae_ckpt=vae_ckpt)
    cl = (f', closed-loop loss {m["closed_loop_loss"][0]:.4f} -> '
          f'{m["closed_loop_loss"][-1]:.4f}' if 'closed_loop_loss' in m else '')
    print(f'train_hppn ({m["training"]}): {m["windows"]} windows; robot loss '
          f'{m["robot_loss"][0]:.4f} -> {m["robot_loss"][-1]:.4f}, human loss '
          f'{m["human_loss"][0]:.4f} -> {m["human_loss"][-1]:.4f}{cl}; stopped: '
          f'{describe_stops(m["stop"])} in {m["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
