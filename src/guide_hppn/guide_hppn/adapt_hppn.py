"""adapt_hppn: a personalised HPPN from a generic one and a calibration session of one person.

`ros2 run guide_hppn adapt_hppn --generic runs/hppn.pt --vae runs/vae.pt --data bags/calib_U1
--out runs/hppn_U1.pt` (the calibration session: `ros2 launch guide_bringup
data_collection.launch.py bag:=bags/calib_U1/U1 participant_id:=U1 episodes:=5`, five
random-guidance episodes of 15-30 s).

What is personal (PERSONAL) and why: the human part's gate biases of both LSTM layers
(2 x 4 x 64) and its output head (64 x 21 + 21), 1,877 of the HPPN's ~52K values. A
per-user embedding fed into an LSTM layer acts on it exactly as a shift of that layer's
gate biases, so the biases are the embedding of Moon & Seo (2021) without an extra input;
the head says how this person's pose and push follow from the shared dynamics. Shared,
and never changed: the robot part (the robot's own motion does not depend on who holds
the handle), the LSTM weights and the normalisers, so the 144 hidden values the policy
reads keep their meaning and scale, and the generic guide is a start that means the same
on the personalised HPPN (adapt_policy fine-tunes from it; a guide still runs only with the
HPPN it was trained on).

The generic model is the prior: the loss is the closed-loop stage's (train_hppn: a
warm-up on recorded steps, then a free run on its own predicted responses; the pose and
response error over it) on the person's windows, plus PRIOR_WEIGHT x REFERENCE_WINDOWS /
windows times the mean squared distance of the personal values from the generic ones (a
Gaussian prior centred on the generic model: a MAP estimate, whose data term grows with
the windows while the prior's does not, so with one short episode the prior holds the
model near the generic one and with ten the person's own error weighs more). The budget
is a fixed number of Adam steps: there is no validation split of a calibration session as
short as one episode. The checkpoint is an ordinary HPPN checkpoint (it loads wherever the
generic one does) whose data section names the generic model (its SHA-256), the person and
the bags (each with its SHA-256).
"""

from dataclasses import asdict, dataclass, field
import hashlib
import pathlib
import time

import torch

from guide_common.cli_config import ConfigArguments, Option
from guide_hppn import checkpoint, checks
from guide_hppn.data import load_episodes, make_windows, participant_ids
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.train_hppn import _closed_loop_loss, _Tensors, latents_of
from guide_hppn.training import DEVICES, device_of, say, seed_everything

PRIOR_WEIGHT = 10.0
"""Weight of the prior at REFERENCE_WINDOWS windows (the mean squared distance of the
personal values from the generic ones, beside a normalised loss of ~0.3-1.5): set before
any adaptation ran, so that a shift of 0.1 in every personal value costs 0.1, about a
tenth of the data loss."""
REFERENCE_WINDOWS = 100
"""Windows at which the prior weighs PRIOR_WEIGHT: about five calibration episodes' (48-step
windows at stride 2); at n windows it weighs PRIOR_WEIGHT x REFERENCE_WINDOWS / n."""
STEPS = 150
"""Adam steps of an adaptation (at batch 64, ~90 passes over five episodes' ~110 windows)."""


def personal_names(model: HPPN) -> list:
    """Return the names of the personal parameters (module docstring): biases and the head."""
    layers = model.config.layers
    return ([f'human.lstm.bias_ih_l{k}' for k in range(layers)]
            + ['human.head.weight', 'human.head.bias'])


def bag_digest(path) -> str:
    """SHA-256 over a bag folder's files (their names and bytes, in name order)."""
    digest = hashlib.sha256()
    path = pathlib.Path(path)
    files = sorted(p for p in path.rglob('*') if p.is_file()) if path.is_dir() else [path]
    for f in files:
        digest.update(str(f.relative_to(path) if path.is_dir() else f.name).encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


@dataclass
class AdaptHppnConfig:
    generic: str
    """The generic HPPN checkpoint (train_hppn) to personalise."""
    vae: str
    """The VAE the generic HPPN was trained with (encodes the calibration depth)."""
    data: list
    """Folders of the calibration session's bags: one person's."""
    out: str
    """Personalised HPPN checkpoint file to write."""
    participant: str = ''
    """The person in the data to adapt to ('': the data must hold exactly one)."""
    steps: int = STEPS
    """Adam steps."""
    lr: float = 1e-3
    """Adam learning rate of the personal values."""
    batch: int = 64
    """Windows per step."""
    prior_weight: float = PRIOR_WEIGHT
    """Weight of the generic model as the prior at REFERENCE_WINDOWS windows (0: no prior)."""
    stride: int = 2
    """Steps between window starts."""
    warmup: int = 8
    """Recorded steps at the start of each window before the free run."""
    horizon: int = 40
    """Free-running steps after the warm-up (40 = 10 s; shorter when the episodes are)."""
    response_weight: float = 0.5
    """Weight of the free-run response error beside the pose error (train_hppn's)."""
    episodes: int = 0
    """Use only the first EPISODES calibration episodes (0: all; for a learning curve)."""
    seed: int = 0
    """Seed of the batch order."""
    device: str = 'cpu'
    """Torch device."""
    personal: list = field(default_factory=list)
    """Filled in by the adaptation: the names of the parameters it changed."""


def refuse_personalised(ckpt: dict, path):
    """Refuse a generic model that is itself personalised: a prior is the population's."""
    if ckpt['data'].get('generic_sha256'):
        raise checkpoint.CheckpointError(
            f'{path} is already personalised (to {ckpt["data"].get("person")}); adapt the '
            f'generic HPPN it came from ({str(ckpt["data"].get("generic"))})')


def _person(episodes, wanted: str):
    ids = participant_ids(episodes)
    if wanted:
        if wanted not in ids:
            raise ValueError(f'participant {wanted} is not in the data (it holds '
                             f'{", ".join(ids) or "nobody"})')
        return wanted
    if len(ids) != 1:
        raise ValueError(f'the calibration data holds {len(ids)} people ({", ".join(ids)}); '
                         'give --participant')
    return ids[0]


def calibration_episodes(cfg: AdaptHppnConfig, episodes=None):
    """Return (person, their episodes in bag order, cut to cfg.episodes when > 0)."""
    if episodes is None:
        episodes, _ = load_episodes(cfg.data)
    person = _person(episodes, cfg.participant)
    mine = [e for e in episodes if e.participant_id == person]
    return person, (mine[:cfg.episodes] if cfg.episodes > 0 else mine)


def adapt_hppn(cfg: AdaptHppnConfig, episodes=None, pair=None) -> dict:
    """Personalise cfg.generic on the person's episodes and write cfg.out; return the metrics.

    pair: checks.check_pair(cfg.generic, cfg.vae) already read (else read here).
    """
    started = time.perf_counter()
    torch.set_num_threads(1)  # batches of tiny LSTM steps: a second thread only contends
    pair = pair or checks.check_pair(cfg.generic, cfg.vae)
    refuse_personalised(pair.hppn.ckpt, cfg.generic)
    person, mine = calibration_episodes(cfg, episodes)
    seed_everything(cfg.seed)
    device = device_of(cfg.device)
    model = checkpoint.build(pair.hppn.ckpt, 'hppn', HPPN, HppnConfig, cfg.generic).to(device)
    longest = max(e.steps for e in mine)
    length = min(cfg.warmup + cfg.horizon, longest)
    if length <= cfg.warmup:
        raise ValueError(f'no calibration episode is longer than the {cfg.warmup}-step warm-up')
    run_cfg = _LossSettings(cfg.warmup, cfg.response_weight)
    windows = _Tensors(model, make_windows(mine, latents_of(pair.vae.model, mine), length,
                                           cfg.stride), device)
    names = personal_names(model)
    params = dict(model.named_parameters())
    for p in model.parameters():
        p.requires_grad_(False)
    personal = [params[n].requires_grad_(True) for n in names]
    prior = [p.detach().clone() for p in personal]
    size = sum(p.numel() for p in personal)
    prior_weight = cfg.prior_weight * REFERENCE_WINDOWS / len(windows)
    opt = torch.optim.Adam(personal, lr=cfg.lr)
    generator = torch.Generator().manual_seed(cfg.seed)
    model.train()
    before = _data_loss(model, windows, run_cfg)
    for step in range(cfg.steps):
        idx = torch.randint(len(windows), (min(cfg.batch, len(windows)),), generator=generator)
        distance = sum(((p - q) ** 2).sum() for p, q in zip(personal, prior)) / size
        loss = _closed_loop_loss(model, windows, idx, run_cfg) + prior_weight * distance
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(personal, 1.0)
        opt.step()
        if (step + 1) % 50 == 0 or step + 1 == cfg.steps:
            say(f'adapt_hppn {person}: step {step + 1}/{cfg.steps}, loss {loss.item():.4f}')
    after = _data_loss(model, windows, run_cfg)
    with torch.no_grad():
        distance = float(sum(((p - q) ** 2).sum() for p, q in zip(personal, prior)) / size)
    metrics = {'person': person, 'episodes': len(mine), 'windows': len(windows),
               'window_steps': length, 'personal_values': size, 'prior_weight': prior_weight,
               'loss_before': before,
               'loss_after': after, 'prior_distance': distance,
               'seconds': time.perf_counter() - started}
    _save(cfg, model, pair, person, mine, names, metrics)
    return metrics


@dataclass(frozen=True)
class _LossSettings:
    """What train_hppn's closed-loop loss reads of its config."""

    warmup: int
    response_weight: float


def _data_loss(model, windows, run_cfg) -> float:
    """Return the closed-loop loss over all of the person's windows (no prior)."""
    with torch.no_grad():
        return float(_closed_loop_loss(model, windows, torch.arange(len(windows)), run_cfg))


def _save(cfg, model, pair, person, mine, names, metrics):
    generic = pair.hppn.ckpt
    bags = sorted({e.bag for e in mine})
    data = {**generic['data'], 'generic': str(cfg.generic), 'generic_sha256': generic['sha256'],
            'person': person, 'person_bags': bags,
            'person_bags_sha256': [bag_digest(b) for b in bags],
            'participants': [person], 'episodes': len(mine), 'held_out': []}
    model.eval().cpu()
    for p in model.parameters():
        p.requires_grad_(False)
    settings = {**asdict(cfg), 'personal': names}
    kept = {k: v for k, v in metrics.items() if k not in checkpoint.WALL_CLOCK_KEYS}
    checkpoint.save(cfg.out, 'hppn', model, {**generic['config'], 'adapt': settings},
                    {'adaptation': kept}, data)


CLI = ConfigArguments(AdaptHppnConfig, {
    'data': Option(metavar='FOLDER'), 'device': Option(choices=DEVICES),
    'participant': Option(metavar='ID')}, skip=('personal',))


def main(argv=None):
    """Check the arguments, data and checkpoints, then adapt; user errors exit 2."""
    p = CLI.parser('adapt_hppn', __doc__,
                   'adapt_hppn --generic runs/hppn.pt --vae runs/vae.pt --data bags/calib_U1 '
                   '--out runs/hppn_U1.pt')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('steps', 'batch', 'stride', 'horizon'),
                        non_negative=('seed', 'warmup', 'episodes'),
                        positive_floats=('lr',))
    for name in ('prior_weight', 'response_weight'):
        if not getattr(a, name) >= 0:
            p.error(f'--{name.replace("_", "-")} must be 0 or more, not {getattr(a, name)}')
    known = checks.check_data(p, a.data, [a.participant] if a.participant else [],
                              option='--participant', need_others=False)
    if not a.participant and len(known) != 1:
        p.error(f'--data holds {len(known)} people ({", ".join(known)}); a calibration '
                "session is one person's: give --participant")
    pair = _pair(p, a)
    checks.check_out_file(p, a.out)
    if pathlib.Path(a.out).resolve() == pathlib.Path(a.generic).resolve():
        p.error('--out is the generic checkpoint; write the personalised one elsewhere')
    m = adapt_hppn(CLI.config(a), pair=pair)
    print(f'adapt_hppn: {m["person"]}, {m["episodes"]} episodes ({m["windows"]} windows of '
          f'{m["window_steps"]} steps), {m["personal_values"]} personal values; closed-loop '
          f'loss {m["loss_before"]:.4f} -> {m["loss_after"]:.4f} in {m["seconds"]:.0f} s; '
          f'wrote {a.out}')


def _pair(parser, a):
    """checks.pair_argument for --generic and --vae (its refusals name --generic)."""
    try:
        pair = checks.check_pair(a.generic, a.vae)
        refuse_personalised(pair.hppn.ckpt, a.generic)
        return pair
    except checks.PairError as err:
        if err.part == 'vae':
            parser.error(f'--vae {err}; give the VAE checkpoint train_vae wrote')
        if err.part == 'hppn':
            parser.error(f'--generic {err}; give the HPPN checkpoint train_hppn wrote')
        parser.error(f'{err}; give --vae the VAE that --generic was trained with')
    except checkpoint.CheckpointError as err:
        parser.error(f'--generic {err}')


if __name__ == '__main__':
    main()
