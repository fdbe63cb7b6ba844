"""The checks every command runs before its heavy work: arguments, data and checkpoints.

One place, below the trainers, evaluators and nodes that share them (guide_hppn
and guide_policy, guide_sim's user test, the HPPN node). Two kinds:
- check_hppn, check_vae, check_pair read a checkpoint once, verify it, build its
  model and return both (a Checked, a Pair), so a caller hands them on rather than
  reading the file again; a fault is a CheckpointError naming the file.
- the argument checks (check_counts, check_share, check_data, check_checkpoint,
  pair_argument, check_out_file) end a user error with parser.error: one
  `NAME: error: ...` line saying what is wrong and what to do, exit status 2, no
  traceback.
"""

from dataclasses import dataclass
import math
import pathlib

from guide_common.dataset import DatasetError, dataset_participants
from guide_hppn import checkpoint
from guide_hppn.checkpoint import CheckpointError
from guide_hppn.hppn_numpy import NumpyHppn
from guide_hppn.vae import VAE, VaeConfig

WRITERS = {'hppn': 'train_hppn', 'vae': 'train_vae', 'policy': 'train_policy or train_baseline'}


@dataclass(frozen=True)
class Checked:
    """A checkpoint read and verified once: its dict and the model built from it."""

    path: str
    ckpt: dict
    model: object

    @property
    def sha256(self) -> str:
        return self.ckpt['sha256']


@dataclass(frozen=True)
class Pair:
    """An HPPN and the VAE it was trained with, each read and verified once."""

    hppn: Checked
    """Its model is the float64 NumpyHppn (the live node's)."""
    vae: Checked


class PairError(CheckpointError):
    """check_pair's refusal, with the checkpoint at fault.

    part: 'hppn' or 'vae' when that one is unusable; None when each is usable but
    they were not trained together.
    """

    def __init__(self, message, part=None):
        super().__init__(message)
        self.part = part


def check_hppn(path) -> Checked:
    """Read an HPPN checkpoint once and build its float64 NumpyHppn (verifying it)."""
    ckpt = checkpoint.read(path)
    return Checked(str(path), ckpt, NumpyHppn(ckpt, source=pathlib.Path(path)))


def check_vae(path) -> Checked:
    """Read a VAE checkpoint once and build the VAE (verifying it), in eval mode."""
    ckpt = checkpoint.read(path)
    return Checked(str(path), ckpt,
                   checkpoint.build(ckpt, 'vae', VAE, VaeConfig, pathlib.Path(path)))


def check_pair(hppn_path, vae_path) -> Pair:
    """Read and verify both checkpoints once; refuse a pair that was not trained together.

    The HPPN must record the SHA-256 of the VAE whose latents it was trained on
    (train_hppn stores it in data.vae_sha256), and that must be vae_path's: an
    HPPN that records none is refused too, since nothing then ties it to the VAE.
    """
    parts = {}
    for part, path, check in (('hppn', hppn_path, check_hppn), ('vae', vae_path, check_vae)):
        try:
            parts[part] = check(path)
        except CheckpointError as err:
            raise PairError(str(err), part) from None
    hppn, vae = parts['hppn'], parts['vae']
    expected = hppn.ckpt['data'].get('vae_sha256')
    if not isinstance(expected, str) or not expected:
        raise PairError(f'{hppn_path}: records no VAE SHA-256 (data.vae_sha256), so nothing '
                        f'shows it was trained on the latents of {vae_path}; retrain it with '
                        'train_hppn')
    if expected != vae.sha256:
        raise PairError(f'{hppn_path} was trained on the latents of another VAE (sha256 '
                        f'{expected[:12]}), not {vae_path} ({vae.sha256[:12]})')
    if vae.model.config.latent != hppn.model.config.latent:
        raise PairError(f'latent sizes differ: VAE {vae.model.config.latent}, HPPN '
                        f'{hppn.model.config.latent}')
    return Pair(hppn, vae)


def check_counts(parser, args, at_least_one=(), non_negative=(), positive_floats=()):
    """Refuse counts below 1 (or 0) and non-positive or non-finite rates."""
    for name in at_least_one:
        if getattr(args, name) < 1:
            parser.error(f'--{name.replace("_", "-")} must be at least 1, not '
                         f'{getattr(args, name)}')
    for name in non_negative:
        if getattr(args, name) < 0:
            parser.error(f'--{name.replace("_", "-")} must be 0 or more, not '
                         f'{getattr(args, name)}')
    for name in positive_floats:
        value = getattr(args, name)
        if not (value > 0 and math.isfinite(value)):
            parser.error(f'--{name.replace("_", "-")} must be positive, not {value}')


def check_share(parser, args, name):
    """Refuse a share that is not in [0, 1)."""
    value = getattr(args, name)
    if not 0 <= value < 1:
        parser.error(f'--{name.replace("_", "-")} must be 0 or more and below 1, not {value}')


def check_data(parser, roots, participants=(), option='--held-out', need_others=True):
    """Refuse missing bag folders and participants the data does not hold; return the ids."""
    for root in roots:
        if not pathlib.Path(root).is_dir():
            parser.error(f'--data {root} does not exist; give a folder of session bags '
                         '(collect or live_session writes them)')
    try:
        known = dataset_participants(roots)
    except DatasetError as err:
        parser.error(f'--data: {err}; give a folder of session bags (collect or '
                     'live_session writes them)')
    if not known:
        parser.error(f'--data {" ".join(map(str, roots))}: no participant in these bags')
    unknown = [pid for pid in participants if pid not in known]
    if unknown:
        parser.error(f'{option} {", ".join(unknown)}: not in {" ".join(map(str, roots))}, '
                     f'whose participants are {", ".join(known)}')
    if need_others and not set(known) - set(participants):
        parser.error(f'{option} leaves no participant to train on (the data has only '
                     f'{", ".join(known)})')
    return known


def _refuse_missing(parser, option, path, kind):
    if not pathlib.Path(path).is_file():
        parser.error(f'{option}: {path} does not exist; give the checkpoint '
                     f'{WRITERS.get(kind, kind)} wrote')


def check_checkpoint(parser, option, path, kind) -> dict:
    """Refuse a missing checkpoint or one of another kind; return its verified dict."""
    _refuse_missing(parser, option, path, kind)
    try:
        return checkpoint.load_raw(path, kind)
    except CheckpointError as err:
        parser.error(f'{option} {err}; give the checkpoint {WRITERS.get(kind, kind)} wrote')


def pair_argument(parser, hppn, vae) -> Pair:
    """check_pair for --hppn and --vae; a refusal names the option at fault."""
    _refuse_missing(parser, '--hppn', hppn, 'hppn')
    _refuse_missing(parser, '--vae', vae, 'vae')
    try:
        return check_pair(hppn, vae)
    except PairError as err:
        if err.part is None:
            parser.error(f'{err}; give --vae the VAE that --hppn was trained with')
        parser.error(f'--{err.part} {err}; give the checkpoint {WRITERS[err.part]} wrote')


def check_out_file(parser, out):
    """Refuse an output file path that is a folder."""
    if pathlib.Path(out).is_dir():
        parser.error(f'--out {out} is a folder; give the checkpoint file to write')
