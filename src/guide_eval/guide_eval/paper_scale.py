"""The paper's scale projected from measured rates (#24 item 4), for where it cannot run.

DEMO_SCALE=paper is 13 participants x 140 episodes and trainings capped at the paper's
epochs: on two CPU cores, days. scripts/paper_scale.py times each stage's command at two
small sizes in one run (so a fixed cost, imports and start-up, falls out as the intercept)
and projects it linearly to the paper's sizes with project(). A projection at the caps is
an upper bound: the VAE and the HPPN stop on their validation patience, CMA-ES on its
mean reward, and where they would stop at this size no short run can tell.
"""

from dataclasses import dataclass
import math

GOAL_S = 2.5 * 3600.0
"""#24's goal for DEMO_SCALE=paper on two cores: one sitting of a lent machine."""


@dataclass(frozen=True)
class Rate:
    """A command's time as intercept_s + per_unit_s x units, from two timed sizes."""

    unit: str
    per_unit_s: float
    intercept_s: float
    sizes: tuple
    seconds: tuple

    @classmethod
    def fit(cls, unit: str, sizes, seconds) -> 'Rate':
        """Fit the line through two (size, seconds) points; a negative slope is noise: 0."""
        (x1, x2), (t1, t2) = sizes, seconds
        if not x2 > x1:
            raise ValueError(f'the two sizes must grow, not {x1}, {x2}')
        per = max((t2 - t1) / (x2 - x1), 0.0)
        return cls(unit, per, max(t1 - per * x1, 0.0), (x1, x2), (t1, t2))

    def at(self, units: float) -> float:
        return self.intercept_s + self.per_unit_s * units


@dataclass(frozen=True)
class Stage:
    """One stage of the demo at the paper's sizes: its cost as a sum of rates x units."""

    name: str
    work: str
    """What the stage does at the paper's sizes, in words."""
    terms: tuple
    """(Rate, units at the paper's size) per part of the stage."""
    capped: bool = False
    """Whether the units are a cap that a patience may end sooner."""

    def seconds(self) -> float:
        # The intercept (imports, start-up) is counted once per stage, not per part.
        fixed = max((rate.intercept_s for rate, _ in self.terms), default=0.0)
        return fixed + sum(rate.per_unit_s * units for rate, units in self.terms)


def paper_sizes(s: dict, test_trials: int = 3, paths: int = 7, policies: int = 5,
                validation: int = 1) -> dict:
    """Return the counts the projection needs from the demo's PAPER sizes s.

    validation: training participants the trainers set aside to judge their patience on
    (train_vae / train_hppn's default share, 0.1 of ten or eleven, rounds to one).
    """
    held = 2
    training = s['participants'] - held
    return {'participants': s['participants'], 'episodes': s['episodes'],
            'training_episodes': training * s['episodes'],
            'fitted_episodes': (training - validation) * s['episodes'],
            'held_out_episodes': held * s['episodes'],
            'all_episodes': s['participants'] * s['episodes'],
            'vae_steps': s['vae_steps'], 'robot_epochs': s['robot_epochs'],
            'human_epochs': s['human_epochs'], 'closed_loop_epochs': 80,
            'generations': s['generations'], 'baseline_epochs': s['baseline_epochs'],
            'user_test_episodes': s['test_participants'] * test_trials * paths * policies,
            'rewards': 3}


def collect_rounds(participants: int, jobs: int = 2) -> int:
    """Return the rounds of collect's jobs: each job one participant at a time, all episodes."""
    return math.ceil(participants / jobs)


def fmt_s(seconds: float) -> str:
    if seconds >= 3600:
        return f'{seconds / 3600:.1f} h'
    if seconds >= 120:
        return f'{seconds / 60:.0f} min'
    return f'{seconds:.0f} s'


def table(stages) -> list:
    """Markdown lines: each stage, what it does, its measured rate(s), its projection."""
    lines = ["| stage | at the paper's size | measured rate | projected |",
             '| --- | --- | --- | --- |']
    for st in stages:
        rates = '; '.join(f'{rate.per_unit_s:.3g} s per {rate.unit}' for rate, _ in st.terms)
        fixed = max((rate.intercept_s for rate, _ in st.terms), default=0.0)
        cap = ' (cap)' if st.capped else ''
        lines.append(f'| {st.name} | {st.work} | {rates} + {fixed:.0f} s fixed | '
                     f'{fmt_s(st.seconds())}{cap} |')
    return lines


def summary(stages, goal_s: float = GOAL_S) -> dict:
    """Total, the largest stage, and what the rest leaves the capped stages within goal_s."""
    total = sum(st.seconds() for st in stages)
    largest = max(stages, key=lambda st: st.seconds())
    uncapped = sum(st.seconds() for st in stages if not st.capped)
    return {'total_s': total, 'goal_s': goal_s, 'within_goal': total <= goal_s,
            'largest': largest.name, 'largest_s': largest.seconds(),
            'uncapped_s': uncapped, 'left_for_capped_s': goal_s - uncapped}
