"""train_vae: fit the depth VAE to the depth frames of session bags.

`ros2 run guide_hppn train_vae --data bags/sim --out runs/vae.pt --epochs 200`
(the paper: 200 epochs, Adam, lr 1e-3, ~130K frames). `--steps` trains for a
number of Adam steps instead, whatever the number of frames: the demo's 12
epochs on 4x the frames (4x the steps) made a VAE whose latent carries the
person's position worse for new people (probe R^2 0.63 against 0.85).

It stops when it is done (guide_hppn.training): the epochs (or steps) are the cap;
every `--eval-every` steps (once an epoch by default) the loss is measured on a
validation split of the training participants (`--validation-share` of them,
drawn from the seed; never the `--held-out` ones, whose loss is measured once at
the end), and after `--patience` evaluations without a 0.1 % improvement the
training ends with the best evaluation's weights. The metrics' `stop` and the
last line say which ended it (patience, epoch cap or step cap) and when. The
validation loss draws the same sampling noise at every evaluation (a fixed
seed), so two evaluations differ only by the weights. A killed run resumes from
`<out>.partial` (written after every evaluation) when rerun with the same
settings (`--no-resume` starts over), and ends as an uninterrupted one does.
"""

from dataclasses import asdict, dataclass, field
import time

import numpy as np
import torch

from guide_common import paper
from guide_common.cli_config import ConfigArguments, Option
from guide_hppn import checkpoint, checks, training
from guide_hppn.data import (
    frames,
    load_episodes,
    provenance,
    split_by_participant,
    validation_split,
)
from guide_hppn.training import DEVICES, budget, device_of, seed_everything
from guide_hppn.vae import VAE, VaeConfig

VALIDATION_CHUNK = 256
"""Frames per forward pass when the validation and held-out losses are measured."""


@dataclass
class TrainVaeConfig:
    data: list
    """Folders of session bags (collect, live_session), datasets or single bags."""
    out: str
    """VAE checkpoint file to write."""
    epochs: int = paper.VAE_EPOCHS
    """Most passes over the training frames when steps is 0 (the paper: 200)."""
    steps: int = 0
    """Most Adam steps, whatever the number of frames (0: epochs decide)."""
    lr: float = paper.VAE_LR
    """Adam learning rate."""
    batch: int = 64
    """Frames per batch."""
    seed: int = 0
    """Seed of the weights, the batch order and the validation split."""
    device: str = 'cpu'
    """Torch device."""
    held_out: list = field(default_factory=list)
    """Participants left out, e.g. P10 P11 (they score the model; never trained on)."""
    validation_share: float = training.VALIDATION_SHARE
    """Share of the training participants set aside to judge the patience on (0: none,
    train to the cap)."""
    patience: int = training.PATIENCE
    """Evaluations without improvement of the validation loss that end the training
    (0: never; train to the cap and keep the last weights)."""
    eval_every: int = 0
    """Adam steps between evaluations of the validation loss (0: once an epoch)."""
    resume: bool = True
    """Continue from OUT.partial when it holds a run of these settings."""
    model: dict = field(default_factory=lambda: VaeConfig().as_dict())
    show_progress: bool = True
    """Show a progress bar on a terminal (else, and with --no-progress, a log line at
    every evaluation)."""


CLI = ConfigArguments(TrainVaeConfig, {
    'data': Option(metavar='FOLDER'), 'held_out': Option(metavar='ID'),
    'device': Option(choices=DEVICES), 'show_progress': Option(flag='--no-progress')},
    skip=('model',))


def train_vae(cfg: TrainVaeConfig, episodes=None, stop_after=None) -> dict:
    """Train and save; return the metrics. episodes: already loaded (else read cfg.data).

    stop_after: raise training.Interrupted after that many evaluations, the partial
    state written (what a kill leaves; for tests of resuming).
    """
    seed_everything(cfg.seed)
    device = device_of(cfg.device)
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    validation = validation_split(episodes, cfg.held_out, cfg.validation_share, cfg.seed)
    train_eps, held_eps = split_by_participant(episodes, cfg.held_out)
    train_eps, val_eps = split_by_participant(train_eps, validation)
    x_train = torch.as_tensor(frames(train_eps).astype(np.float32))
    x_val = torch.as_tensor(frames(val_eps).astype(np.float32)) if val_eps else None
    model = VAE(VaeConfig(**cfg.model)).to(device)
    data = provenance(episodes, train_eps, cfg.held_out, validation=validation)
    partial = training.Partial(cfg.out, {**training.settings_of(cfg), 'data': data,
                                         'frames': len(x_train)})
    saved = partial.load() if cfg.resume else None
    run = training.Run(torch.Generator().manual_seed(cfg.seed), partial,
                       show_progress=cfg.show_progress, stop_after=stop_after,
                       evaluations=training.evaluations_of(saved))
    _, steps = budget(len(x_train), cfg.batch, cfg.epochs, cfg.steps or None)
    stage = training.Stage(
        'vae', model, torch.optim.Adam(model.parameters(), lr=cfg.lr),
        lambda idx: model.loss(x_train[idx].to(device))[0], len(x_train), cfg.batch, steps,
        training.STOP_STEPS if cfg.steps else training.STOP_EPOCHS,
        validation=_loss_on(model, x_val, device, cfg.seed) if x_val is not None else None,
        eval_every=cfg.eval_every, patience=cfg.patience)
    model.train()
    result = training.fit(stage, run, saved['fit'] if saved else None)
    model.eval()
    metrics = {'train_loss': result['train_loss'], 'validation_loss': result['validation_loss'],
               'validation_step': result['validation_step'], 'stop': result['stop'],
               'seconds': time.perf_counter() - run.started,
               'frames': len(x_train), 'validation_frames': len(x_val) if x_val is not None
               else 0, 'steps': result['stop']['step']}
    if held_eps:
        x_held = torch.as_tensor(frames(held_eps).astype(np.float32))
        metrics['held_out_loss'] = _loss_on(model, x_held, device, cfg.seed)()
    checkpoint.save(cfg.out, 'vae', model.cpu(), {'model': cfg.model, 'train': asdict(cfg)},
                    metrics, data)
    partial.remove()
    return metrics


def _loss_on(model, x, device, seed):
    """Return a function measuring the model's mean loss on frames x (no gradient)."""
    def loss():
        was_training = model.training
        model.eval()
        value = training.validation_loss(
            lambda part: model.loss(x[part].to(device))[0], len(x), VALIDATION_CHUNK, seed)
        model.train(was_training)
        return value
    return loss


def main(argv=None):
    """Check the arguments and the data, then train; user errors exit 2."""
    p = CLI.parser('train_vae', __doc__,
                   'train_vae --data bags/sim --out runs/vae.pt --epochs 12 --held-out P10 P11')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('epochs', 'batch'),
                        non_negative=('seed', 'steps', 'patience', 'eval_every'),
                        positive_floats=('lr',))
    checks.check_share(p, a, 'validation_share')
    checks.check_data(p, a.data, a.held_out)
    checks.check_out_file(p, a.out)
    m = train_vae(CLI.config(a))
    val = (f', validation loss best {m["stop"]["best_validation_loss"]:.5f}'
           if m['stop']['best_validation_loss'] is not None else '')
    held = f', held-out loss {m["held_out_loss"]:.5f}' if 'held_out_loss' in m else ''
    print(f'train_vae: {m["frames"]} frames, loss {m["train_loss"][0]:.5f} -> '
          f'{m["train_loss"][-1]:.5f}{val}{held}; stopped by '
          f'{training.describe_stop(m["stop"])} in {m["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
