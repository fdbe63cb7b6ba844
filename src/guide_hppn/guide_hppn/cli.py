"""Argument checks the trainers and evaluators share: done before any heavy work.

Each check ends a user error with parser.error: one `NAME: error: ...` line saying what
is wrong and what to do, exit status 2, no traceback.
"""

import math
import pathlib

from guide_common.dataset import DatasetError, dataset_participants
from guide_hppn import checkpoint

WRITERS = {'hppn': 'train_hppn', 'vae': 'train_vae', 'policy': 'train_policy or train_baseline'}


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


def check_checkpoint(parser, option, path, kind):
    """Refuse a missing checkpoint or one of another kind; return its dict."""
    if not pathlib.Path(path).is_file():
        parser.error(f'{option}: {path} does not exist; give the checkpoint '
                     f'{WRITERS.get(kind, kind)} wrote')
    try:
        return checkpoint.load_raw(path, kind)
    except checkpoint.CheckpointError as err:
        parser.error(f'{option} {err}; give the checkpoint {WRITERS.get(kind, kind)} wrote')


def check_pair(parser, hppn, vae):
    """Refuse an HPPN and a VAE that were not trained together."""
    from guide_hppn.live import check_pair as pair

    check_checkpoint(parser, '--hppn', hppn, 'hppn')
    check_checkpoint(parser, '--vae', vae, 'vae')
    try:
        pair(hppn, vae)
    except checkpoint.CheckpointError as err:
        parser.error(f'{err}; give --vae the VAE that --hppn was trained with')


def check_out_file(parser, out):
    """Refuse an output file path that is a folder."""
    if pathlib.Path(out).is_dir():
        parser.error(f'--out {out} is a folder; give the checkpoint file to write')
