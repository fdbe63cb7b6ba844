"""The ablations' findings and table on synthetic episodes and records whose answers are known."""

import numpy as np
import pytest

from guide_eval import ablations as ab

PEOPLE = [f'T{i:02d}' for i in range(8)]


def _speeds(slow_steps, n=40, cruise=0.35):
    v = np.full(n, cruise)
    if slow_steps:
        v[n - slow_steps:] = cruise * np.linspace(1, 0, slow_steps + 2)[1:-1]
    return v.tolist()


def _episodes(sparc_gap=0.2, world_gap=0.0, slow=(8, 8), seed=0):
    """G Only and G + H on eight people: G + H's 4 Hz SPARC sparc_gap above, 20 Hz world_gap."""
    rng = np.random.default_rng(seed)
    eps = []
    for p in PEOPLE:
        s4, s20 = rng.normal(-2.4, 0.1), rng.normal(-6.0, 0.3)
        for pol, d4, d20, k in (('g_only', 0.0, 0.0, slow[0]),
                                ('g_plus_h', sparc_gap, world_gap, slow[1])):
            eps.append({'participant': p, 'policy': pol, 'stopped': True,
                        'frechet_m': 0.5, 'time_s': 12.0, 'rms_force_n': 3.0,
                        'sparc': s4 + d4 + rng.normal(0, 0.01),
                        'sparc_world': s20 + d20 + rng.normal(0, 0.3),
                        'robot_speed_mps': _speeds(k + int(rng.integers(0, 2)))})
    return eps


def test_a_run_finds_what_its_episodes_hold_and_nothing_else():
    rows = {f['id']: f for f in ab.evaluate_run(_episodes(sparc_gap=0.2))}
    assert set(rows) == {f.id for f in ab.FINDINGS}
    assert rows['sparc_4hz']['holds'] and rows['sparc_4hz']['mean_diff'] == pytest.approx(
        0.2, abs=0.02)
    assert not rows['sparc_20hz']['holds'], 'pure noise at 20 Hz'
    assert not rows['slows_earlier']['holds'], 'the same slow-down'
    # Rougher G + H: the one-sided test in the paper's direction does not hold.
    assert not {f['id']: f for f in ab.evaluate_run(_episodes(sparc_gap=-0.2))}[
        'sparc_4hz']['holds']
    later = {f['id']: f for f in ab.evaluate_run(_episodes(slow=(4, 12)))}
    assert later['slows_earlier']['holds'] and later['slows_earlier']['mean_diff'] > 5


def _records(holds):
    """Return records of seeds whose 4 Hz SPARC finding holds as given (the others never)."""
    out = []
    for seed, h in enumerate(holds):
        r = ab.run_summary(_episodes(sparc_gap=0.2 if h else -0.05, seed=seed),
                           {'g_only': 60, 'g_plus_h': 70})
        out.append({**r, 'seed': seed})
    return out


def test_a_finding_holds_in_a_cell_only_in_four_seeds_of_five():
    four = {p['id']: p for p in ab.pool_cell(_records([True, True, True, True, False]))}
    three = {p['id']: p for p in ab.pool_cell(_records([True, True, True, False, False]))}
    assert four['sparc_4hz']['holds'] == 4 and four['sparc_4hz']['in_cell']
    assert three['sparc_4hz']['holds'] == 3 and not three['sparc_4hz']['in_cell']
    assert not four['sparc_20hz']['in_cell']
    lo, hi = four['sparc_4hz']['ci']
    assert lo < four['sparc_4hz']['mean_diff'] < hi


def test_the_page_reads_each_cell_and_says_what_did_not_run():
    text = ab.body({'reference': _records([True] * 5),
                    'sparc_100': _records([False, True])})
    assert '| reference |' in text and '| 5 |' in text
    assert '- reference: holds in the cell: G + H smoother than G Only (SPARC at 4 Hz)' in text
    assert '- sparc_100: none of the three holds in 4 of 5 seeds (only 2 of 5 seeds ' \
           'finished)' in text
    assert '| sparc_300 |' in text and 'not run' in text
    assert '| wide_wheels |' in text and 'not run' in text
    assert '60 / 70' in text, 'the CMA-ES generations per policy'
    assert '12.00 / 12.00' in text, 'the completion times per policy'
    assert 'stops at once' not in text
    still = _records([False] * 5)
    for r in still:
        r['means']['g_plus_h']['time_s'] = 0.0
    assert 'G + H stops at once (mean completion time 0.00 s' in ab.body({'sparc_300': still})
    assert 'SPARC at 20 Hz minus SPARC at 4 Hz, per policy and seed: mean' in text


def test_cells_are_known_by_name():
    assert ab.cell('sparc_300').options == {'g_plus_h': ('--comfort-weight', '300')}
    assert ab.cell('converged').sizes == {'generations': 400, 'patience': 40}
    with pytest.raises(ValueError, match='unknown cell'):
        ab.cell('sparc_1000')
