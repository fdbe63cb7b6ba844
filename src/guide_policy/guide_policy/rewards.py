"""The cumulative rewards of an episode, batched over episodes: the paper's two and G + F.

G Only = -1 x completion time (s) - 100 x Fréchet distance (m, goal vs human
path); G + H = G Only + 30 x SPARC of the human's speed (dimensionless, <= 0).
An episode that reaches the 100-step cap without stopping adds -500. The
weights are guide_common.paper's REWARD_* and TIMEOUT_PENALTY.

G + F is not the paper's: its future work names "the amount of kinetic force
applied to a user" as a comfort reward. G + F = G Only - FORCE_WEIGHT x the RMS
of the handle force (N) over the episode, the force the HPPN simulator predicts
(its response's first two values: the spring's pull, which is what the person's
hand feels).
"""

import numpy as np

from guide_common import paper


def completion_time_s(steps):
    """Return the completion time (B,), s, of episodes that ran steps (B,) control steps."""
    return np.asarray(steps, dtype=np.float64) * paper.STEP_S


def hit_cap(steps, stopped):
    """Return whether each episode hit the EPISODE_CAP_STEPS cap without the policy stopping it."""
    return (np.asarray(steps) >= paper.EPISODE_CAP_STEPS) & ~np.asarray(stopped, dtype=bool)


FORCE_WEIGHT = 10.0
"""G + F's weight, reward units per newton of RMS handle force (so 1 N costs as much as
10 s or 0.1 m of path error). Set before any G + F run, not fitted: at the ~3 N RMS pull
of the demo's guides the term is ~-30, the order of G + H's 30 x SPARC (~-70)."""


def g_only(completion_time_s, frechet_m, timed_out, sparc=None, force_rms_n=None):
    """Return the G Only reward (B,) of episodes: arrays (B,) of time s, Fréchet m, timed-out flag.

    sparc and force_rms_n are accepted and ignored, so every reward shares one call.
    """
    t = np.asarray(completion_time_s, dtype=np.float64)
    f = np.asarray(frechet_m, dtype=np.float64)
    late = np.asarray(timed_out, dtype=bool)
    return (paper.REWARD_TIME_WEIGHT * t + paper.REWARD_FRECHET_WEIGHT * f
            + np.where(late, paper.TIMEOUT_PENALTY, 0.0))


def g_plus_h(completion_time_s, frechet_m, timed_out, sparc, force_rms_n=None, weight=None):
    """Return the G + H reward (B,): G Only + weight (default the paper's 30) x SPARC (B,)."""
    weight = paper.REWARD_SPARC_WEIGHT if weight is None else weight
    return (g_only(completion_time_s, frechet_m, timed_out)
            + weight * np.asarray(sparc, dtype=np.float64))


def g_plus_f(completion_time_s, frechet_m, timed_out, sparc=None, force_rms_n=None,
             weight=None):
    """Return the G + F reward (B,): G Only - weight (default FORCE_WEIGHT) x RMS force, N."""
    weight = FORCE_WEIGHT if weight is None else weight
    return (g_only(completion_time_s, frechet_m, timed_out)
            - weight * np.asarray(force_rms_n, dtype=np.float64))


REWARDS = {'g_only': g_only, 'g_plus_h': g_plus_h, 'g_plus_f': g_plus_f}
"""The rewards by the names train_policy --reward takes."""
NEEDS = {'g_plus_h': ('sparc', 'SPARC'), 'g_plus_f': ('force_rms_n', 'RMS handle force')}
"""The per-episode term each comfort reward adds: its argument and its name."""


def reward(name, completion_time_s, frechet_m, timed_out, sparc=None, force_rms_n=None,
           weight=None):
    """Return the reward called name (one of REWARDS) of episodes (B,).

    weight: the comfort term's (G + H's, G + F's; None: its default; G Only has none).
    """
    if name not in REWARDS:
        raise ValueError(f'unknown reward {name!r}; one of {sorted(REWARDS)}')
    terms = {'sparc': sparc, 'force_rms_n': force_rms_n}
    if name in NEEDS and terms[NEEDS[name][0]] is None:
        raise ValueError(f'{name} needs the {NEEDS[name][1]} of each episode')
    if weight is not None:
        if name not in NEEDS:
            raise ValueError(f'{name} has no comfort term to weigh')
        terms['weight'] = weight
    return REWARDS[name](completion_time_s, frechet_m, timed_out, **terms)
