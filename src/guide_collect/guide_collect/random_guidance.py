"""The paper's data-collection policy: random wheel-speed pairs held for a few steps.

Left and right speeds uniform in 2.5-5 rad/s, each pair held 4-20 steps
(1-5 s), episodes of 15-30 s. Pure and seeded: the live node and the offline
collector draw the same sequence from the same seed.
"""

from dataclasses import dataclass, field

import numpy as np

from guide_common import paper, streams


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


def participant_id(index: int) -> str:
    """Return the id of a session's participant in its episode events (P00, P01, ...)."""
    return f'P{index:02d}'


def session_rng(seed: int, participant_index: int) -> np.random.Generator:
    """Return the generator of one participant's session of random guidance."""
    return streams.training(seed, participant_index, streams.Purpose.GUIDANCE)


STOP_COMMAND = (0.0, 0.0, 1.0)
"""(left rad/s, right rad/s, stop degree) of a stop."""


@dataclass(frozen=True)
class Tick:
    """What one 250 ms tick of a random-guidance session does.

    command: (left, right, stop degree) sent this tick; event: 'start' (before the
    command), 'stop' (with it) or None; step: the command's index in its episode (-1 when
    it is a stop); steps: the episode's length; done: the session is over.
    """

    command: tuple
    event: str | None
    episode: int
    step: int
    steps: int
    done: bool = False


def session_ticks(rng: np.random.Generator, episodes: int,
                  config: GuidanceConfig = GuidanceConfig(), rest_steps: int = 8):
    """Yield the ticks of a session: each episode's commands, its STOP, then a rest.

    The one schedule of data collection: the live node publishes a tick per timer call,
    the offline collector steps its world a tick at a time, so both record the same
    session. An episode's actions are drawn from rng at its START.
    """
    for episode in range(episodes):
        actions = episode_actions(rng, config)
        for k, (left, right) in enumerate(actions):
            yield Tick((float(left), float(right), 0.0), 'start' if k == 0 else None, episode,
                       k, len(actions))
        yield Tick(STOP_COMMAND, 'stop', episode, -1, len(actions))
        for _ in range(rest_steps):
            yield Tick(STOP_COMMAND, None, episode, -1, len(actions))
    yield Tick(STOP_COMMAND, None, episodes - 1, -1, 0, done=True)


@dataclass
class SensorWatch:
    """Which of a session's streams have gone silent, and whether the guidance itself stalled.

    A recorded episode is only worth keeping while every stream it is read from keeps
    coming: a stalled camera or a dead driver (no odom) would leave steps of held,
    stale data in the bag. The node stops and aborts the episode when `silent` names
    anything, or when its own ticks were further apart than timeout_s (the process was
    frozen, so its commands stopped and the driver's watchdog stopped the base). Times
    are monotonic seconds.
    """

    topics: tuple
    timeout_s: float
    last_s: dict = field(default_factory=dict)
    last_tick_s: float | None = None

    def __post_init__(self):
        if not self.timeout_s > 0.0:
            raise ValueError(f'timeout_s must be positive, not {self.timeout_s}')

    def seen(self, topic: str, now_s: float):
        self.last_s[topic] = now_s

    def silent(self, now_s: float) -> dict:
        """Return {topic: seconds silent} of the streams past the timeout (inf: never seen)."""
        out = {}
        for topic in self.topics:
            age = now_s - self.last_s[topic] if topic in self.last_s else float('inf')
            if age > self.timeout_s:
                out[topic] = age
        return out

    def tick(self, now_s: float) -> float:
        """Record a tick; return the gap since the previous one, s (0 for the first)."""
        gap = 0.0 if self.last_tick_s is None else now_s - self.last_tick_s
        self.last_tick_s = now_s
        return gap

    def fault(self, now_s: float, gap_s: float) -> str | None:
        """Return why the episode in progress must end, or None while everything comes."""
        if gap_s > self.timeout_s:
            return f'random guidance stalled for {gap_s:.2f} s (no commands were sent)'
        silent = self.silent(now_s)
        if silent:
            return 'no ' + ', '.join(f'{t} for {age:.2f} s' for t, age in silent.items())
        return None


def abort_ticks(ticks, episode: int):
    """Consume the rest of an episode's ticks up to and with its STOP; return that STOP.

    The episode's actions stay drawn, so the episodes after it are the ones the seed
    gives (the offline collector's), whether or not one was aborted.
    """
    for tick in ticks:
        if tick.episode != episode or tick.event == 'stop' or tick.done:
            return tick
    return None
