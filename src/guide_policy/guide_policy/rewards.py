"""The paper's two cumulative rewards of an episode, batched over episodes.

G Only = -1 x completion time (s) - 100 x Fréchet distance (m, goal vs human
path); G + H = G Only + 30 x SPARC of the human's speed (dimensionless, <= 0).
An episode that reaches the 100-step cap without stopping adds -500. The
weights are guide_common.paper's REWARD_* and TIMEOUT_PENALTY.
"""

import numpy as np

from guide_common import paper


def completion_time_s(steps):
    """Return the completion time (B,), s, of episodes that ran steps (B,) control steps."""
    return np.asarray(steps, dtype=np.float64) * paper.STEP_S


def hit_cap(steps, stopped):
    """Return whether each episode hit the EPISODE_CAP_STEPS cap without the policy stopping it."""
    return (np.asarray(steps) >= paper.EPISODE_CAP_STEPS) & ~np.asarray(stopped, dtype=bool)


def g_only(completion_time_s, frechet_m, timed_out, sparc=None):
    """Return the G Only reward (B,) of episodes: arrays (B,) of time s, Fréchet m, timed-out flag.

    sparc is accepted and ignored, so both rewards share one call.
    """
    t = np.asarray(completion_time_s, dtype=np.float64)
    f = np.asarray(frechet_m, dtype=np.float64)
    late = np.asarray(timed_out, dtype=bool)
    return (paper.REWARD_TIME_WEIGHT * t + paper.REWARD_FRECHET_WEIGHT * f
            + np.where(late, paper.TIMEOUT_PENALTY, 0.0))


def g_plus_h(completion_time_s, frechet_m, timed_out, sparc):
    """Return the G + H reward (B,): G Only + 30 x SPARC (B,) of the human's speed."""
    return (g_only(completion_time_s, frechet_m, timed_out)
            + paper.REWARD_SPARC_WEIGHT * np.asarray(sparc, dtype=np.float64))


REWARDS = {'g_only': g_only, 'g_plus_h': g_plus_h}
"""The rewards by the names train_policy --reward takes."""


def reward(name, completion_time_s, frechet_m, timed_out, sparc=None):
    """Return the reward called name ('g_only' or 'g_plus_h') of episodes (B,)."""
    if name not in REWARDS:
        raise ValueError(f'unknown reward {name!r}; one of {sorted(REWARDS)}')
    if name == 'g_plus_h' and sparc is None:
        raise ValueError('g_plus_h needs the SPARC of each episode')
    return REWARDS[name](completion_time_s, frechet_m, timed_out, sparc)
