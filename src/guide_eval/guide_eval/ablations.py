"""Why G + H is not smoother here: the ablation cells, their findings, and their table.

Each cell changes one thing of the demo's method and trains G + H (and, where the change
touches it, G Only) with CMA_SEEDS CMA-ES seeds on the demo's HPPN, then runs a reduced
user test on the development population (USER_TEST: its people, every path, one trial).
A cell's G Only is the reference cell's where the cell leaves G Only as it is: the user
test's streams are common random numbers (a policy's episodes do not depend on which
other policies run), so G Only's episodes of seed c are the same in every such cell.

Per (cell, seed) the three questions are one family, Holm-corrected (FINDINGS): is G + H
smoother than G Only by SPARC at 4 Hz (the paper's), by SPARC at the world's 20 Hz, and
does it start slowing earlier before the stop. A cell's verdict: a finding "holds in the
cell" when it holds in at least HOLDS_IN of its seeds. Nothing here is tuned: the cells
and their settings are the issue's, fixed before any ran.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from guide_common import command, paper
from guide_eval import report, statistics

CMA_SEEDS = 5
"""CMA-ES seeds per cell."""
HOLDS_IN = 4
"""Seeds of CMA_SEEDS a finding must hold in for the cell to count it."""
USER_TEST = {'test_participants': 8, 'trials': 1}
"""The reduced user test: 8 development people x 7 paths x 1 trial per policy."""
WIDE_WHEELS = (command.ABLATION_WHEEL_MIN_RADPS, paper.COLLECT_WHEEL_MAX_RADPS)
"""The wide_wheels cell's range, rad/s: its floor lets a guide slow to 40 % of the paper's
2.5 rad/s; its top is the paper's, the base's limit."""


@dataclass(frozen=True)
class Cell:
    """One ablation: what it changes, as train_policy options per reward.

    options: reward -> extra train_policy options; a reward absent from trains is the
    reference cell's (shared, not retrained). wheels: None, the demo's dataset, VAE and
    HPPN; else the (lo, hi) rad/s range of the cell's own dataset (collected with it, and
    the VAE and HPPN retrained on it), into which its guides map.
    """

    name: str
    what: str
    trains: tuple
    options: dict = field(default_factory=dict)
    sizes: dict = field(default_factory=dict)
    wheels: tuple | None = None


CELLS = (
    Cell('reference', "the demo's method: SPARC weight 30, CMA-ES up to the demo's "
         'generations with its patience', ('g_only', 'g_plus_h')),
    Cell('sparc_100', 'SPARC weight 100 (G + H only)', ('g_plus_h',),
         {'g_plus_h': ('--comfort-weight', '100')}),
    Cell('sparc_300', 'SPARC weight 300 (G + H only)', ('g_plus_h',),
         {'g_plus_h': ('--comfort-weight', '300')}),
    Cell('converged', 'CMA-ES to convergence: up to 400 generations, patience 40 (the '
         "paper's 219 / 163)", ('g_only', 'g_plus_h'), sizes={'generations': 400,
                                                              'patience': 40}),
    Cell('wide_wheels', f'the wheel range {WIDE_WHEELS[0]:g}-{WIDE_WHEELS[1]:g} rad/s (the '
         "paper's 2.5-5): data collected with it, the VAE and the HPPN retrained on it, both "
         'guides mapping into it', ('g_only', 'g_plus_h'),
         dict.fromkeys(('g_only', 'g_plus_h'), ('--wheel-min-radps', f'{WIDE_WHEELS[0]:g}',
                                                '--wheel-max-radps', f'{WIDE_WHEELS[1]:g}')),
         wheels=WIDE_WHEELS),
)
"""The cells, in the table's order. SPARC at the world's rate is not a cell: every cell
measures it (the user test's sparc_world) beside the 4 Hz SPARC."""
NOT_RUN = {}
"""Cells of the issue not built, with why (none)."""

FINDINGS = (
    report.Finding('sparc_4hz', 'G + H smoother than G Only (SPARC at 4 Hz)', 'difference',
                   'sparc', 'g_plus_h', 'g_only', 't = 8.236, p < 0.001', 'greater'),
    report.Finding('sparc_20hz', "G + H smoother than G Only (SPARC at the world's 20 Hz)",
                   'difference', 'sparc_world', 'g_plus_h', 'g_only', '(not in the paper)',
                   'greater'),
    report.Finding('slows_earlier', 'G + H starts slowing earlier before the stop than G Only',
                   'difference', 'slowdown_steps', 'g_plus_h', 'g_only',
                   '12-14 steps against 8-10', 'greater'),
)
"""The family of each (cell, seed), Holm-corrected over its three findings."""


AT_ONCE_S = 1.0
"""A cell whose G + H takes less than this on average, s, is read as stopping at once."""


def cell(name) -> Cell:
    for c in CELLS:
        if c.name == name:
            return c
    raise ValueError(f'unknown cell {name!r}; one of {", ".join(c.name for c in CELLS)}')


def evaluate_run(episodes):
    """Return the findings of one (cell, seed): its user-test episodes of G Only and G + H."""
    return report.evaluate_family(episodes, ['g_only', 'g_plus_h'], FINDINGS)


def run_summary(episodes, generations):
    """Return one (cell, seed)'s record: its findings, means per policy, CMA-ES generations."""
    means = {pol: {m: _nanmean([report.metric_value(e, m) for e in episodes
                                if e['policy'] == pol])
                   for m in ('frechet_m', 'time_s', 'sparc', 'sparc_world', 'rms_force_n',
                             'slowdown_steps')}
             for pol in ('g_only', 'g_plus_h')}
    return {'findings': evaluate_run(episodes), 'means': means, 'generations': generations}


def _nanmean(values):
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else math.nan


def pool_cell(records):
    """Return a cell's pooled findings over its seeds' records (run_summary each)."""
    out = []
    for spec in FINDINGS:
        rows = [next(f for f in r['findings'] if f['id'] == spec.id) for r in records]
        diffs = [f['mean_diff'] for f in rows if math.isfinite(f['mean_diff'])]
        ci = statistics.t_interval(diffs) if len(diffs) > 1 else (math.nan, math.nan)
        out.append({'id': spec.id, 'finding': spec.finding, 'holds': sum(f['holds'] for f in rows),
                    'seeds': len(rows), 'mean_diff': _nanmean(diffs), 'ci': list(ci),
                    'in_cell': sum(f['holds'] for f in rows) >= HOLDS_IN})
    return out


def _num(x, digits=3):
    return '–' if x is None or not math.isfinite(x) else f'{x:.{digits}f}'


def body(cells):
    """Return the page's body: cells {name: [run_summary per seed]} (missing cells absent)."""
    lines = [
        f"Each cell trains with {CMA_SEEDS} CMA-ES seeds on the demo's HPPN (wide_wheels: on "
        'its own) and runs the '
        f'user test on {USER_TEST["test_participants"]} development people x 7 paths x '
        f'{USER_TEST["trials"]} trial per policy. Per seed the three findings are one family, '
        "Holm-corrected (one-sided, the paper's direction); a finding holds in the cell when "
        f'it holds in at least {HOLDS_IN} of {CMA_SEEDS} seeds. Mean G + H − G Only over the '
        "seeds, with the 95 % t-interval over seeds. SPARC at 20 Hz is the person's torso "
        "speed at the world's rate (the 4 Hz SPARC sees only 0-2 Hz).", '',
        '| cell | what changes | seeds | ' + ' | '.join(f.finding for f in FINDINGS)
        + ' | Fréchet G + H − G Only (m) | completion time G Only / G + H (s) '
        '| CMA-ES generations (G Only / G + H) |',
        '| --- |' + ' --- |' * (5 + len(FINDINGS))]
    verdicts = []
    for c in CELLS:
        records = cells.get(c.name)
        if not records:
            lines.append(f'| {c.name} | {c.what} | 0 |' + ' not run |' * (len(FINDINGS) + 3))
            continue
        pooled = pool_cell(records)
        frechet = [r['means']['g_plus_h']['frechet_m'] - r['means']['g_only']['frechet_m']
                   for r in records]
        times = [_nanmean([r['means'][p]['time_s'] for r in records])
                 for p in ('g_only', 'g_plus_h')]
        gens = ' / '.join(_num(_nanmean([r['generations'].get(p, math.nan) for r in records]),
                               0) for p in ('g_only', 'g_plus_h'))
        cells_text = [f'{p["holds"]} of {p["seeds"]}: {_num(p["mean_diff"])} '
                      f'[{_num(p["ci"][0])}, {_num(p["ci"][1])}]' for p in pooled]
        lines.append(f'| {c.name} | {c.what} | {len(records)} | ' + ' | '.join(cells_text)
                     + f' | {_num(_nanmean(frechet))} | {_num(times[0], 2)} / '
                     f'{_num(times[1], 2)} | {gens} |')
        held = [p['finding'] for p in pooled if p['in_cell']]
        complete = len(records) >= CMA_SEEDS
        verdicts.append(f'- {c.name}: ' + (
            ('holds in the cell: ' + '; '.join(held)) if held else
            f'none of the three holds in {HOLDS_IN} of {CMA_SEEDS} seeds')
            + ('' if complete else f' (only {len(records)} of {CMA_SEEDS} seeds finished)')
            + (f'. G + H stops at once (mean completion time {times[1]:.2f} s, path error '
               f'{_nanmean(frechet):+.2f} m against G Only): SPARC scores a person who does '
               'not walk 0, its best, so a large enough weight makes not guiding the optimum '
               '(and leaves no SPARC to compare)' if times[1] < AT_ONCE_S else ''))
    lines += ['', '## Reading', '', *verdicts]
    gaps = [r['means'][pol]['sparc_world'] - r['means'][pol]['sparc']
            for records in cells.values() for r in records for pol in ('g_only', 'g_plus_h')]
    gaps = [g for g in gaps if math.isfinite(g)]
    if gaps:
        lines += ['', f'SPARC at 20 Hz minus SPARC at 4 Hz, per policy and seed: mean '
                  f'{_num(float(np.mean(gaps)))}, largest |difference| '
                  f'{_num(float(np.max(np.abs(gaps))))} (over {len(gaps)} policy means). '
                  "Where it is near 0 the person's speed has nothing above 2 Hz that reaches "
                  "SPARC's 5 % amplitude threshold, and the two rates cannot disagree."]
    if NOT_RUN:
        lines += ['', '## Not built', ''] + [f'- {k}: {v}' for k, v in NOT_RUN.items()]
    return '\n'.join(lines)
