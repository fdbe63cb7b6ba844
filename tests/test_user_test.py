"""The user test on a tiny run: closed loop on new participants, the report's numbers recomputable.

Two held-out participants, one path, one trial, the two linear policies trained for a few
generations on the tiny HPPN and the classical guide at its default parameters (the
baseline is tested with its own trainer).
"""

import json

import numpy as np
import pytest
from scipy.stats import ttest_rel

from guide_eval.report import write_report
from guide_eval.user_test import run_user_test, schedule, test_traits
from guide_hppn import checkpoint
from guide_policy.classical import ClassicalParams, save_classical
from guide_sim.participant import participant_traits


@pytest.fixture(scope='module')
def tiny_run(tiny_models, tiny_policies, tmp_path_factory):
    out = tmp_path_factory.mktemp('user_test')
    policies = {k: str(v['path']) for k, v in tiny_policies.items()}
    classical = out.parent / 'classical.pt'
    save_classical(classical, ClassicalParams(), {'train': {}}, data={
        'hppn_sha256': checkpoint.load_raw(tiny_models['hppn'], 'hppn')['sha256']})
    policies['classical'] = str(classical)
    result = run_user_test(tiny_models['hppn'], tiny_models['vae'], policies, out,
                           participants=2, trials=1, paths=['curve1'], jobs=2,
                           show_progress=False)
    report = write_report(result, out, hppn=tiny_models['hppn'], vae=tiny_models['vae'],
                          policy_paths=policies)
    return out, result, report


def test_the_test_participants_are_nobody_the_models_saw():
    trained = {tuple(sorted(participant_traits(0, i).as_dict().items())) for i in range(20)}
    for i in range(8):
        for population, prefix in (('development', 'T'), ('confirmation', 'C')):
            t = test_traits(population, 0, i)
            assert t.participant_id == f'{prefix}{i:02d}'
            assert tuple(sorted(t.as_dict().items())) not in trained
    assert test_traits('development', 0, 3).as_dict() == \
        test_traits('development', 0, 3).as_dict()


def test_the_order_is_seeded_random_and_complete():
    names = ['baseline', 'g_only', 'g_plus_h']
    a = schedule('development', 0, 1, names, ['p1', 'p2'], 3)
    assert sorted(a) == sorted((p, g, t) for p in names for g in ('p1', 'p2') for t in range(3))
    assert a == schedule('development', 0, 1, names, ['p1', 'p2'], 3)
    assert a != schedule('development', 0, 2, names, ['p1', 'p2'], 3)
    assert a != schedule('confirmation', 0, 1, names, ['p1', 'p2'], 3)


def test_a_tiny_user_test_runs_closed_loop_and_writes_its_report(tiny_run):
    out, result, report = tiny_run
    eps = result['episodes']
    # participants x paths x policies (G Only, G + H, G + F, classical) x 1 trial
    assert len(eps) == 2 * 1 * 4
    assert {e['participant'] for e in eps} == {'T00', 'T01'}
    for e in eps:
        # A tiny policy may stop at once (0 steps): then the episode has no smoothness.
        assert 0 <= e['steps'] <= 100 and len(e['human_xy']) == e['steps'] + 1
        assert e['time_s'] == pytest.approx(0.25 * e['steps'])
        assert np.isfinite(e['frechet_m'])
        assert (e['sparc'] <= 0) if e['steps'] > 1 else not np.isfinite(e['sparc'])
        assert (e['sparc_world'] <= 0) if e['steps'] >= 1 else np.isnan(e['sparc_world'])
        assert e['stop_reason'] in ('policy', 'goal_end', 'step_cap')
        # What the person felt: a pull, its peak over its RMS, the robot kept at arm's length.
        assert 0 < e['rms_force_n'] <= e['peak_force_n'] < 60.0
        assert e['force_rate_rms_nps'] >= 0 and isinstance(e['handle_at_wall'], bool)
        assert e['closest_m'] > 0.3 and e['closest_after_stop_m'] > 0.3
        assert e['contacts'] >= 0 and e['contacts_after_stop'] >= 0
        start = np.hypot(*np.subtract(e['human_xy'][0], e['robot_xy'][0]))
        assert e['closest_m'] <= start + 1e-6
    # The people moved: the simulated world ran, not a replay.
    moved = [np.hypot(*np.subtract(e['human_xy'][-1], e['human_xy'][0])) for e in eps]
    assert max(moved) > 0.3
    # The classical guide needs no trained model: it leads both people to curve1's end and
    # stops itself there.
    for e in [e for e in eps if e['policy'] == 'classical']:
        assert e['stop_reason'] == 'policy' and e['frechet_m'] < 0.4, e
    text = report.read_text()
    for part in ('Paired t-tests', 'What learning buys', 'Sim-to-real', 'Comfort as the person',
                 'What the force reward buys',
                 'metrics_boxplot.png',
                 'human_paths.png',
                 'speed_before_stop.png', 'cma_convergence.png'):
        assert part in text
    for png in ('metrics_boxplot.png', 'human_paths.png', 'speed_before_stop.png'):
        assert (out / png).stat().st_size > 1000


def test_the_t_test_table_is_recomputed_from_the_episodes(tiny_run):
    out, _, _ = tiny_run
    episodes = json.loads((out / 'episodes.json').read_text())['episodes']
    report = json.loads((out / 'report.json').read_text())
    assert report['pairwise_uncorrected'] and report['findings']

    def participant_means(pol, metric):
        by = {}
        for e in episodes:
            if e['policy'] == pol and np.isfinite(e[metric]):
                by.setdefault(e['participant'], []).append(e[metric])
        return {p: np.mean(v) for p, v in by.items()}

    def paired(pol_a, pol_b, metric):
        ma, mb = participant_means(pol_a, metric), participant_means(pol_b, metric)
        common = sorted(set(ma) & set(mb))
        return [ma[p] for p in common], [mb[p] for p in common]

    rows = [r for r in report['pairwise_uncorrected'] if r['metric'] != 'slowdown_steps']
    assert {r['metric'] for r in report['comfort']} >= {'peak_force_n', 'closest_after_stop_m'}
    rows += report['comfort']
    assert {r['id'] for r in report['force']} == {
        'rms_force_g_plus_f_below_g_only', 'peak_force_g_plus_f_below_g_only',
        'force_rate_g_plus_f_below_g_only', 'frechet_g_plus_f_same_as_g_only'}, 'no baseline'
    rows += [r for r in report['findings'] + report['learning'] + report['force']
             if r['kind'] == 'difference'
             and r['metric'] != 'slowdown_steps']
    assert {r['id'] for r in report['learning']} == {
        'frechet_g_only_vs_classical', 'frechet_g_plus_h_vs_classical',
        'sparc_g_only_vs_classical', 'sparc_g_plus_h_vs_classical'}
    assert rows
    for row in rows:
        a, b = paired(row['a'], row['b'], row['metric'])
        assert row['mean_a'] == pytest.approx(np.mean(a))
        assert row['mean_b'] == pytest.approx(np.mean(b))
        assert row['mean_diff'] == pytest.approx(np.mean(np.subtract(a, b)))
        expected = ttest_rel(a, b, alternative=row.get('alternative', 'two-sided'))
        if np.isfinite(row['t']):
            assert row['t'] == pytest.approx(float(expected.statistic))
            assert row['p_t'] == pytest.approx(float(expected.pvalue))
    ids = [f['id'] for f in report['findings']]
    assert 'frechet_g_only_same_as_g_plus_h' in ids and 'frechet_g_only_below_baseline' \
        not in ids, 'the tiny run has no baseline'
    for f in report['findings']:
        assert {'id', 'holds', 'mean_diff', 'ci', 'metric', 'a', 'b', 'kind'} <= set(f)
