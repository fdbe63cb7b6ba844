"""adapt_policy: a personalised guide, CMA-ES warm-started at the generic guide.

`ros2 run guide_policy adapt_policy --generic runs/policy_g_only/policy.pt --hppn
runs/hppn_U1.pt --vae runs/vae.pt --data bags/calib_U1 --out runs/policy_g_only_U1`

The search starts at the generic guide's parameters with the step size its own search
ended with, and runs a few generations (GENERATIONS) of train_policy's CMA-ES with the
generic guide's reward, comfort weight and wheel range on the personalised HPPN
(adapt_hppn), its recorded starts drawn from the person's calibration episodes. The guide
written is train_policy's (the search's mean), so it loads wherever a generic one does; it
records the generic guide (init, init_sha256), the person, their bags and the generic HPPN.

Refused: an HPPN that is not personalised, and a generic guide trained on another HPPN
than the generic one the personalised HPPN was adapted from (a foreign generic model).
"""

from dataclasses import dataclass
import pathlib

from guide_common.cli_config import ConfigArguments, Option
from guide_common.dataset import dataset_participants
from guide_hppn import checkpoint, checks
from guide_policy import train_policy as tp

GENERATIONS = 12
"""Generations of the fine-tuning (about a tenth of the generic search's 100 at the demo's
sizes, ~0.5 s each on two cores)."""


@dataclass
class AdaptPolicyConfig:
    generic: str
    """The generic linear guide (train_policy's policy.pt) to start from."""
    hppn: str
    """The personalised HPPN (adapt_hppn) of the person."""
    vae: str
    """The VAE the HPPN was trained with (encodes the recorded starts' depth)."""
    data: list
    """Folders of the person's calibration bags (the recorded starts)."""
    out: str
    """Folder for the personalised guide (train_policy's files)."""
    generations: int = GENERATIONS
    """Generations of CMA-ES."""
    sigma: float = 0.0
    """Initial step size (0: the step size the generic guide's search ended with)."""
    seed: int = 0
    """Seed of the goals, the starts and CMA-ES."""
    jobs: int = 2
    """Processes that share a generation's candidates."""
    show_progress: bool = True
    """Show a progress bar over the generations."""


class AdaptError(ValueError):
    """A generic guide and an HPPN that cannot be adapted together; the message says why."""


def generic_of(hppn_ckpt: dict, hppn_path) -> str:
    """Return the SHA-256 of the generic HPPN a personalised one came from, or refuse."""
    sha = hppn_ckpt['data'].get('generic_sha256')
    if not sha:
        raise AdaptError(f'{hppn_path} is not personalised (it records no generic model); '
                         "run adapt_hppn on the person's calibration bags first")
    return sha


def check_generic(policy_ckpt: dict, policy_path, hppn_ckpt: dict, hppn_path):
    """Refuse a generic guide not trained on the generic HPPN the personalised one came from."""
    generic = generic_of(hppn_ckpt, hppn_path)
    trained_on = policy_ckpt['data'].get('hppn_sha256')
    if policy_ckpt['data'].get('generic_hppn_sha256'):
        raise AdaptError(f'{policy_path} is already personalised (to '
                         f'{policy_ckpt["data"].get("person")}); start from the generic guide')
    if trained_on != generic:
        raise AdaptError(f'{policy_path} was trained on another HPPN (sha256 '
                         f'{str(trained_on)[:12]}), not on the generic model {hppn_path} was '
                         f'personalised from ({generic[:12]}): a foreign generic guide')


def training_config(cfg: AdaptPolicyConfig, policy_ckpt: dict,
                    hppn_ckpt: dict) -> tp.TrainPolicyConfig:
    """Return the train_policy run of the fine-tuning: the generic guide's reward and sizes.

    Its starts are the person's episodes only: anyone else in cfg.data is held out.
    """
    person = hppn_ckpt['data'].get('person')
    known = dataset_participants(cfg.data)
    if person not in known:
        raise AdaptError(f'--data holds no episode of {person}, the person {cfg.hppn} was '
                         f'personalised to (it holds {", ".join(known)})')
    train = policy_ckpt['config'].get('train', {})
    if train.get('reward') not in tp.REWARDS:
        raise AdaptError(f'{cfg.generic}: trained with reward {train.get("reward")!r}, not one '
                         f'of {", ".join(tp.REWARDS)}; only a CMA-ES guide can be adapted')
    sigma = cfg.sigma or float(policy_ckpt['metrics'].get('last', {}).get('sigma') or 0.0)
    if not sigma > 0:
        raise AdaptError(f'{cfg.generic} records no final step size; give --sigma')
    defaults = tp.TrainPolicyConfig(data=[], hppn='', vae='', out='')
    return tp.TrainPolicyConfig(
        data=list(cfg.data), hppn=cfg.hppn, vae=cfg.vae, out=cfg.out, reward=train['reward'],
        comfort_weight=train.get('comfort_weight'),
        wheel_min_radps=train.get('wheel_min_radps', defaults.wheel_min_radps),
        wheel_max_radps=train.get('wheel_max_radps', defaults.wheel_max_radps),
        generations=cfg.generations, population=train.get('population', defaults.population),
        paths=train.get('paths', defaults.paths), sigma=sigma, patience=0, seed=cfg.seed,
        held_out=sorted(set(known) - {person}), jobs=cfg.jobs,
        show_progress=cfg.show_progress, init=str(cfg.generic))


def adapt_policy(cfg: AdaptPolicyConfig, episodes=None, pair=None) -> dict:
    """Check the pair and the generic guide, fine-tune, write cfg.out; return the metrics."""
    pair = pair or checks.check_pair(cfg.hppn, cfg.vae)
    policy_ckpt = checkpoint.load_raw(cfg.generic, 'policy')
    check_generic(policy_ckpt, cfg.generic, pair.hppn.ckpt, cfg.hppn)
    run = training_config(cfg, policy_ckpt, pair.hppn.ckpt)
    return tp.train_policy(run, episodes=episodes, pair=pair,
                           saved=tp.resume_state(run, pair.hppn.sha256))


CLI = ConfigArguments(AdaptPolicyConfig, {
    'data': Option(metavar='FOLDER'), 'show_progress': Option(flag='--no-progress'),
    'out': Option(help=f'Output folder: {tp.CHECKPOINT}, {tp.STATE}, {tp.LOG}, {tp.PLOT}.')})


def main(argv=None):
    """Check the arguments, data and checkpoints, then fine-tune; user errors exit 2."""
    p = CLI.parser('adapt_policy', __doc__,
                   'adapt_policy --generic runs/policy_g_only/policy.pt --hppn runs/hppn_U1.pt '
                   '--vae runs/vae.pt --data bags/calib_U1 --out runs/policy_g_only_U1')
    a = p.parse_args(argv)
    checks.check_counts(p, a, at_least_one=('generations', 'jobs'), non_negative=('seed',))
    if not a.sigma >= 0:
        p.error(f"--sigma must be 0 (the generic search's last) or more, not {a.sigma}")
    checks.check_data(p, a.data, need_others=False)
    pair = checks.pair_argument(p, a.hppn, a.vae)
    policy_ckpt = checks.check_checkpoint(p, '--generic', a.generic, 'policy')
    out = pathlib.Path(a.out)
    if out.exists() and not out.is_dir():
        p.error(f'--out {out} is a file; give a folder')
    cfg = CLI.config(a)
    try:
        check_generic(policy_ckpt, a.generic, pair.hppn.ckpt, a.hppn)
        run = training_config(cfg, policy_ckpt, pair.hppn.ckpt)
        tp.initial_params(run)
    except (AdaptError, checkpoint.CheckpointError, ValueError) as err:
        p.error(str(err))
    try:
        saved = tp.resume_state(run, pair.hppn.sha256)
    except (checkpoint.CheckpointError, ValueError) as err:
        p.error(f'{err}; give another --out, or remove it to start over')
    m = tp.train_policy(run, pair=pair, saved=saved)
    print(f'adapt_policy: {run.reward} for {pair.hppn.ckpt["data"].get("person")}, '
          f'{m["generations"]} generations from {a.generic}, mean reward '
          f'{m["first_mean"]:.1f} -> {m["last_mean"]:.1f} in {m["seconds"]:.0f} s; wrote '
          f'{a.out}/{tp.CHECKPOINT}')


if __name__ == '__main__':
    main()
