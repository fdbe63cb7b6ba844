"""train_hppn: fit the HPPN's two parts on 20-step windows of session bags.

`ros2 run guide_hppn train_hppn --data bags/sim --vae runs/vae.pt --out runs/hppn.pt`
(the paper: Adam, lr 0.01, robot part 500 epochs, human part 80 epochs, ~100K windows).
The depth of every step is encoded by the trained VAE first; the parts are
trained independently, teacher-forced on recorded inputs.
"""

import argparse
from dataclasses import asdict, dataclass, field
import time

import torch
from torch.nn import functional

from guide_common import paper
from guide_hppn import checkpoint
from guide_hppn.data import load_episodes, make_windows, participant_ids, split_by_participant
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.training import batches, device_of, progress, seed_everything
from guide_hppn.vae import encode_frames, load_vae


@dataclass
class TrainHppnConfig:
    data: list
    vae: str
    """VAE checkpoint that encodes the depth frames."""
    out: str
    robot_epochs: int = paper.HPPN_ROBOT_EPOCHS
    human_epochs: int = paper.HPPN_HUMAN_EPOCHS
    lr: float = paper.HPPN_LR
    batch: int = 256
    window: int = paper.HPPN_WINDOW_STEPS
    stride: int = 1
    """Steps between window starts (1: every window, as in the paper)."""
    response_noise: float = 0.0
    """Std of noise added to the normalised response inputs while training (0: the paper)."""
    seed: int = 0
    device: str = 'cpu'
    held_out: list = field(default_factory=list)
    model: dict = field(default_factory=lambda: HppnConfig().as_dict())
    show_progress: bool = True


def latents_of(vae, episodes):
    """(T + 1, 16) latent means per episode."""
    return [encode_frames(vae, e.depth[:, None]) for e in episodes]


def _fit(module_params, loss_fn, n, cfg, epochs, gen, desc):
    opt = torch.optim.Adam(module_params, lr=cfg.lr)
    history = []
    for _ in progress(range(epochs), epochs, desc, cfg.show_progress):
        total = 0.0
        for idx in batches(n, cfg.batch, gen):
            loss = loss_fn(idx)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(module_params, 1.0)
            opt.step()
            total += loss.item() * len(idx)
        history.append(total / n)
    return history


def train_hppn(cfg: TrainHppnConfig, episodes=None) -> dict:
    seed_everything(cfg.seed)
    device = device_of(cfg.device)
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    vae = load_vae(cfg.vae)
    train_eps, _ = split_by_participant(episodes, cfg.held_out)
    w = make_windows(train_eps, latents_of(vae, train_eps), cfg.window, cfg.stride)
    model = HPPN(HppnConfig(**cfg.model))
    model.norm_action.fit(w.action)
    model.norm_response.fit(w.response)
    model.norm_motion.fit(w.motion)
    model.norm_pose.fit(w.next_pose)
    model.norm_delta.fit(w.next_response - w.response)
    model.to(device)
    t = {k: torch.as_tensor(getattr(w, k)).to(device) for k in
         ('action', 'response', 'motion', 'next_pose', 'next_response')}
    a_n = model.norm_action(t['action'])
    r_n = model.norm_response(t['response'])
    motion_n = model.norm_motion(t['motion'])
    pose_n = model.norm_pose(t['next_pose'])
    delta_n = model.norm_delta(t['next_response'] - t['response'])
    gen = torch.Generator().manual_seed(cfg.seed)
    started = time.perf_counter()

    def robot_loss(idx):
        pred, _ = model.robot(a_n[idx])
        return functional.mse_loss(pred, motion_n[idx])

    def human_loss(idx):
        r_in = r_n[idx]
        if cfg.response_noise > 0:
            r_in = r_in + cfg.response_noise * torch.randn_like(r_in)
        pose, delta, _ = model.human(a_n[idx], r_in)
        return functional.mse_loss(pose, pose_n[idx]) + functional.mse_loss(delta, delta_n[idx])

    model.train()
    robot_hist = _fit(list(model.robot.parameters()), robot_loss, len(w), cfg,
                      cfg.robot_epochs, gen, 'hppn robot epochs')
    human_hist = _fit(list(model.human.parameters()), human_loss, len(w), cfg,
                      cfg.human_epochs, gen, 'hppn human epochs')
    model.eval().cpu()
    metrics = {'robot_loss': robot_hist, 'human_loss': human_hist, 'windows': len(w),
               'seconds': time.perf_counter() - started}
    vae_ckpt = checkpoint.load_raw(cfg.vae, 'vae')
    data = {'bags': sorted({e.bag for e in episodes}), 'participants':
            participant_ids(train_eps), 'held_out': sorted(cfg.held_out),
            'episodes': len(train_eps), 'vae': str(cfg.vae), 'vae_sha256': vae_ckpt['sha256']}
    checkpoint.save(cfg.out, 'hppn', model, {'model': cfg.model, 'train': asdict(cfg)},
                    metrics, data)
    return metrics


def main(argv=None):
    p = argparse.ArgumentParser(prog='train_hppn', description=__doc__.splitlines()[0])
    p.add_argument('--data', nargs='+', required=True)
    p.add_argument('--vae', required=True)
    p.add_argument('--out', required=True)
    p.add_argument('--robot-epochs', type=int, default=paper.HPPN_ROBOT_EPOCHS)
    p.add_argument('--human-epochs', type=int, default=paper.HPPN_HUMAN_EPOCHS)
    p.add_argument('--lr', type=float, default=paper.HPPN_LR)
    p.add_argument('--batch', type=int, default=256)
    p.add_argument('--stride', type=int, default=1)
    p.add_argument('--response-noise', type=float, default=0.0)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--device', default='cpu', choices=['cpu', 'cuda'])
    p.add_argument('--held-out', nargs='*', default=[])
    p.add_argument('--no-progress', action='store_true')
    a = p.parse_args(argv)
    m = train_hppn(TrainHppnConfig(
        a.data, a.vae, a.out, a.robot_epochs, a.human_epochs, a.lr, a.batch,
        stride=a.stride, response_noise=a.response_noise, seed=a.seed, device=a.device,
        held_out=a.held_out, show_progress=not a.no_progress))
    print(f'train_hppn: {m["windows"]} windows; robot loss {m["robot_loss"][0]:.4f} -> '
          f'{m["robot_loss"][-1]:.4f}, human loss {m["human_loss"][0]:.4f} -> '
          f'{m["human_loss"][-1]:.4f} in {m["seconds"]:.0f} s; wrote {a.out}')


if __name__ == '__main__':
    main()
