"""Named random streams: one generator per (population, participant, policy, path, trial, purpose).

numpy's SeedSequence drops trailing zeros, so [s, i, 1, 0] and [s, i, 1] are one seed,
and short ad-hoc vectors collide across purposes. Every seed vector here has one
length and ends in a non-zero purpose tag, so two different keys never give the same
vector, and so never the same stream (up to a 128-bit hash collision).

Common random numbers: a purpose that belongs to the person and the world (gait,
depth noise, start) takes policy SHARED, so the same person on the same path and
trial meets the same noise under every policy, and adding a policy changes no other
policy's draws.
"""

from dataclasses import dataclass
import enum

import numpy as np

ROOT = 0x6775_6964
"""The workspace's root entropy word ('guid')."""


class Population(enum.IntEnum):
    """Who the stream's people are (../shared/design/experiment.md)."""

    TRAINING = 1
    DEVELOPMENT = 2
    CONFIRMATION = 3
    NEW_DEVELOPMENT = 4
    """New people of the adaptation experiment, in and outside the training ranges: the
    draw its design is tried on."""
    NEW_CONFIRMATION = 5
    """A second such draw, for the adaptation experiment's figures only."""


class Purpose(enum.IntEnum):
    """What the stream draws; never 0, so it can end a seed vector."""

    TRAITS = 1
    WORLD = 2
    GAIT = 3
    DEPTH_NOISE = 4
    START = 5
    SCHEDULE = 6
    GUIDANCE = 7
    MEASUREMENT = 8
    """A side measurement of a run (the depth-resolution check), apart from its episodes."""


SHARED = 0
"""The policy slot of a stream every policy shares (common random numbers)."""
NONE = 0
"""The slot of a key part that does not apply (no path, no trial)."""


@dataclass(frozen=True)
class StreamKey:
    """Where a stream belongs; every field a non-negative integer."""

    population: Population
    run: int
    """Which draw of the population (a data seed, a reproduction run)."""
    participant: int
    purpose: Purpose
    policy: int = SHARED
    path: int = NONE
    trial: int = NONE

    def vector(self) -> tuple[int, ...]:
        """Return the seed vector: fixed length, the purpose last."""
        parts = (ROOT, int(self.population), self.run, self.participant, self.policy,
                 self.path, self.trial, int(Purpose(self.purpose)))
        if any(not isinstance(v, int) or v < 0 for v in parts):
            raise ValueError(f'stream key parts must be integers >= 0, not {self}')
        return parts


SEED_LENGTH = 8
"""Length of every seed vector."""


def seed_sequence(key: StreamKey) -> np.random.SeedSequence:
    return np.random.SeedSequence(key.vector())


def generator(key: StreamKey) -> np.random.Generator:
    """Return the stream's generator (PCG64): the same draws on every machine."""
    return np.random.default_rng(seed_sequence(key))


def training(seed: int, participant: int, purpose: Purpose, episode: int | None = None):
    """Return a generator of the training population (the bags' people, P00..).

    seed is the data seed (collect --seed); episode, when the stream is one episode's,
    from 0 (stored as trial episode + 1, so it never reads as "no trial").
    """
    trial = NONE if episode is None else episode + 1
    return generator(StreamKey(Population.TRAINING, seed, participant, purpose, trial=trial))
