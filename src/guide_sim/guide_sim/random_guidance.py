"""The paper's data-collection policy: random wheel-speed pairs held for a few steps.

Left and right speeds uniform in 2.5-5 rad/s, each pair held 4-20 steps
(1-5 s), episodes of 15-30 s. Pure and seeded: the live node and the offline
collector draw the same sequence from the same seed.
"""

from dataclasses import dataclass

import numpy as np

from guide_common import paper


@dataclass(frozen=True)
class GuidanceConfig:
    wheel_min_radps: float = paper.COLLECT_WHEEL_MIN_RADPS
    wheel_max_radps: float = paper.COLLECT_WHEEL_MAX_RADPS
    hold_min_steps: int = paper.COLLECT_HOLD_MIN_STEPS
    hold_max_steps: int = paper.COLLECT_HOLD_MAX_STEPS
    episode_min_s: float = paper.COLLECT_EPISODE_MIN_S
    episode_max_s: float = paper.COLLECT_EPISODE_MAX_S
    step_s: float = paper.STEP_S


def episode_actions(rng: np.random.Generator, config: GuidanceConfig = GuidanceConfig()):
    """One episode's wheel commands, (steps, 2) array of (left, right) rad/s."""
    duration = rng.uniform(config.episode_min_s, config.episode_max_s)
    steps = int(round(duration / config.step_s))
    actions = np.empty((steps, 2))
    k = 0
    while k < steps:
        hold = int(rng.integers(config.hold_min_steps, config.hold_max_steps + 1))
        pair = rng.uniform(config.wheel_min_radps, config.wheel_max_radps, size=2)
        actions[k:k + hold] = pair
        k += hold
    return actions


def session_rng(seed: int, participant_index: int) -> np.random.Generator:
    """Return the generator of one participant's session of random guidance."""
    return np.random.default_rng([seed, participant_index, 7])
