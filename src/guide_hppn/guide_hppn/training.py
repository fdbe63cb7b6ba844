"""Shared pieces of the trainers: seeding, devices, batches, step budgets, progress."""

import math
import random
import sys

import numpy as np
import torch

DEVICES = ('cpu', 'cuda')
"""The torch devices a trainer may be given."""


def seed_everything(seed: int):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def device_of(name: str) -> torch.device:
    if name == 'cuda' and not torch.cuda.is_available():
        raise RuntimeError('device cuda requested but torch sees no CUDA device')
    return torch.device(name)


def batches(n: int, size: int, generator: torch.Generator):
    order = torch.randperm(n, generator=generator)
    for start in range(0, n, size):
        yield order[start:start + size]


def budget(n: int, size: int, epochs: int | None = None, steps: int | None = None):
    """Return (passes, steps) of a run over n items in batches of `size`.

    Either `epochs` passes, or exactly `steps` batches whatever n is (the last pass
    cut short), so an optimisation is as long at any data size.
    """
    per_pass = math.ceil(n / size)
    steps = epochs * per_pass if steps is None else steps
    return math.ceil(steps / per_pass), steps


def progress(iterable, total, desc, enabled=True):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, file=sys.stderr, leave=False)
