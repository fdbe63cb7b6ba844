"""train_vae: fit the depth VAE to the depth frames of session bags.

`ros2 run guide_hppn train_vae --data bags/sim --out runs/vae.pt --epochs 200`
(the paper: 200 epochs, Adam, lr 1e-3, ~130K frames). `--steps` trains for a
number of Adam steps instead, whatever the number of frames: the demo's 12
epochs on 4x the frames (4x the steps) made a VAE whose latent carries the
person's position worse for new people (probe R^2 0.63 against 0.85).
"""

from dataclasses import asdict, dataclass, field
import time

import numpy as np
import torch

from guide_common import paper
from guide_common.cli_config import ConfigArguments, Option
from guide_hppn import checkpoint, checks
from guide_hppn.data import frames, load_episodes, provenance, split_by_participant
from guide_hppn.training import DEVICES, batches, budget, device_of, progress, seed_everything
from guide_hppn.vae import VAE, VaeConfig


@dataclass
class TrainVaeConfig:
    data: list
    """Folders of session bags (collect, live_session), datasets or single bags."""
    out: str
    """VAE checkpoint file to write."""
    epochs: int = paper.VAE_EPOCHS
    """Passes over the training frames when steps is 0 (the paper: 200)."""
    steps: int = 0
    """Adam steps, whatever the number of frames (0: epochs decide)."""
    lr: float = paper.VAE_LR
    """Adam learning rate."""
    batch: int = 64
    """Frames per batch."""
    seed: int = 0
    """Seed of the weights and the batch order."""
    device: str = 'cpu'
    """Torch device."""
    held_out: list = field(default_factory=list)
    """Participants left out, e.g. P10 P11 (for validation; never trained on)."""
    model: dict = field(default_factory=lambda: VaeConfig().as_dict())
    show_progress: bool = True
    """Show a progress bar over the epochs (on stderr, when that is a terminal)."""


CLI = ConfigArguments(TrainVaeConfig, {
    'data': Option(metavar='FOLDER'), 'held_out': Option(metavar='ID'),
    'device': Option(choices=DEVICES), 'show_progress': Option(flag='--no-progress')},
    skip=('model',))


def train_vae(cfg: TrainVaeConfig, episodes=None) -> dict:
    """Train and save; return the metrics. episodes: already loaded (else read cfg.data)."""
    seed_everything(cfg.seed)
    device = device_of(cfg.device)
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    train_eps, val_eps = split_by_participant(episodes, cfg.held_out)
    x_train = torch.as_tensor(frames(train_eps).astype(np.float32))
    x_val = torch.as_tensor(frames(val_eps).astype(np.float32)) if val_eps else None
    model = VAE(VaeConfig(**cfg.model)).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    gen = torch.Generator().manual_seed(cfg.seed)
    history, started, done = [], time.perf_counter(), 0
    passes, steps = budget(len(x_train), cfg.batch, cfg.epochs, cfg.steps or None)
    for _ in progress(range(passes), passes, 'vae epochs', cfg.show_progress):
        model.train()
        total, count = 0.0, 0
        for idx in batches(len(x_train), cfg.batch, gen):
            if done == steps:
                break
            done += 1
            xb = x_train[idx].to(device)
            loss, _ = model.loss(xb)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
            count += len(idx)
        history.append(total / count)
    model.eval()
    metrics = {'train_loss': history, 'seconds': time.perf_counter() - started,
               'frames': len(x_train), 'steps': steps}
    if x_val is not None:
        with torch.no_grad():
            metrics['val_loss'] = float(np.mean([model.loss(x_val[i:i + 256].to(device))[0]
                                                 .item() for i in range(0, len(x_val), 256)]))
    data = provenance(episodes, train_eps, cfg.held_out)
    checkpoint.save(cfg.out, 'vae', model.cpu(), {'model': cfg.model, 'train': asdict(cfg)},
                    metrics, data)
    return metrics


def main(argv=None):
    """Check the arguments and the data, then train; user errors exit 2."""
    p = CLI.parser('train_vae', __doc__,
                   'train_vae --data bags/sim --out runs/vae.pt --epochs 12 --held-out P10 P11')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('epochs', 'batch'), non_negative=('seed', 'steps'),
                        positive_floats=('lr',))
    checks.check_data(p, a.data, a.held_out)
    checks.check_out_file(p, a.out)
    metrics = train_vae(CLI.config(a))
    val = f', held-out loss {metrics["val_loss"]:.5f}' if 'val_loss' in metrics else ''
    print(f'train_vae: {metrics["frames"]} frames, loss {metrics["train_loss"][0]:.5f} -> '
          f'{metrics["train_loss"][-1]:.5f}{val} in {metrics["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
