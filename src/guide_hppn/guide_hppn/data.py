"""Training data for the VAE and the HPPN, from session bags through the dataset reader.

Depth is reduced to the VAE's 60 x 80 input as each frame is read (float16,
~9.6 KB a frame), so a paper-sized dataset (~130K frames) fits in ~1.3 GB.
"""

from dataclasses import dataclass

import numpy as np

from guide_common import paper
from guide_common.dataset import Report, read_dataset
from guide_hppn.depth_preprocess import downsample


def _reduce(image):
    return downsample(image).astype(np.float16)


def load_episodes(roots, participants=None, depth=True, report=None, depth_frames=None):
    """Episodes of the bags under roots (depth as 60 x 80 float16 frames, or none).

    depth_frames: only each episode's first frames (None: all), for a reader of starts.
    """
    report = report if report is not None else Report()
    episodes = list(read_dataset(roots, depth_transform=_reduce if depth else False,
                                 report=report, participants=participants,
                                 depth_frames=depth_frames))
    return episodes, report


def participant_ids(episodes):
    return sorted({e.participant_id for e in episodes})


def split_by_participant(episodes, held_out):
    """(train, held-out) episodes: held-out participants are never seen in training."""
    held_out = set(held_out)
    return ([e for e in episodes if e.participant_id not in held_out],
            [e for e in episodes if e.participant_id in held_out])


VALIDATION_STREAM = 0x76616c
"""Tag of the validation split's draw ('val'), beside the trainer's seed."""


def validation_split(episodes, held_out, share: float, seed: int, given=()):
    """Return the validation participants: `given`, else drawn from the training ones.

    The training participants are those not held out; the draw takes round(share * n)
    of them, at least one when share > 0 and at least two train, and always leaves one
    to train on. It depends only on the seed and the sorted participant ids, never on
    the held-out ones, which score the model and are never a validation participant.
    """
    held_out = set(held_out)
    if given:
        overlap = sorted(held_out & set(given))
        if overlap:
            raise ValueError(f'validation participants {", ".join(overlap)} are held out')
        return sorted(given)
    train = [p for p in participant_ids(episodes) if p not in held_out]
    if share <= 0 or len(train) < 2:
        return []
    count = min(max(1, round(share * len(train))), len(train) - 1)
    rng = np.random.default_rng([seed, VALIDATION_STREAM])
    return sorted(str(p) for p in rng.permutation(train)[:count])


def frames(episodes) -> np.ndarray:
    """All depth frames (N, 1, 60, 80) float16."""
    return np.concatenate([e.depth for e in episodes])[:, None]


def responses(episode, latents) -> np.ndarray:
    """Response at every boundary: force (2) then latent (16), (T + 1, 18)."""
    return np.concatenate([episode.force, latents], axis=1).astype(np.float32)


@dataclass
class Windows:
    """Training windows, each (N, W, ...): inputs at step k, targets after step k."""

    action: np.ndarray
    response: np.ndarray
    motion: np.ndarray
    next_pose: np.ndarray
    next_response: np.ndarray

    def __len__(self):
        return len(self.action)


def make_windows(episodes, latents, length: int = paper.HPPN_WINDOW_STEPS,
                 stride: int = 1) -> Windows:
    """Slice every episode into length-step windows (the paper's 20 steps = 5 s)."""
    parts = {k: [] for k in ('action', 'response', 'motion', 'next_pose', 'next_response')}
    for episode, latent in zip(episodes, latents):
        r = responses(episode, latent)
        for s in range(0, episode.steps - length + 1, stride):
            sl = slice(s, s + length)
            parts['action'].append(episode.action[sl])
            parts['response'].append(r[sl])
            parts['motion'].append(episode.robot_motion[sl])
            parts['next_pose'].append(episode.relative_pose[s + 1:s + 1 + length])
            parts['next_response'].append(r[s + 1:s + 1 + length])
    if not parts['action']:
        raise ValueError(f'no episode is {length} steps long')
    return Windows(**{k: np.asarray(v, dtype=np.float32) for k, v in parts.items()})


def provenance(episodes, train_episodes, held_out, **extra) -> dict:
    """Return what a checkpoint was trained on: bags, participants, who was held out, extra."""
    return {'bags': sorted({e.bag for e in episodes}),
            'participants': participant_ids(train_episodes), 'held_out': sorted(held_out),
            'episodes': len(train_episodes), **extra}
