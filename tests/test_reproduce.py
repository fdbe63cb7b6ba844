"""The reproduction: run index -> seeds, run folders that resume, the nested pooling (issue 23)."""

import json
import math

import pytest

from guide_eval import reproduce as rp


def test_the_run_index_maps_to_one_data_seed_and_one_cma_seed_and_back():
    m = 3
    pairs = [rp.seeds_of(i, m) for i in range(9)]
    assert pairs == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1), (1, 2), (2, 0), (2, 1), (2, 2)]
    assert [rp.run_index(d, c, m) for d, c in pairs] == list(range(9))
    assert rp.seeds_of(4, 2) == (2, 0)
    assert rp.folder_name(2, 1) == 'd2_c1'
    with pytest.raises(ValueError):
        rp.seeds_of(-1, 3)
    with pytest.raises(ValueError):
        rp.run_index(0, 3, 3)


MANIFEST = {'run': 4, 'data_seed': 1, 'cma_seed': 1, 'sizes': {'episodes': 6}}


def test_a_folder_without_its_finished_marker_is_redone_and_a_finished_one_skipped(tmp_path):
    folder = tmp_path / 'd1_c1'
    assert rp.state(folder, MANIFEST) == 'new'
    assert rp.start(folder, MANIFEST) == 'new'
    (folder / 'g_only').mkdir()
    assert rp.state(folder, MANIFEST) == 'partial'   # killed here: no marker
    assert rp.start(folder, MANIFEST) == 'partial'   # redone, keeping its stamped stages
    assert (folder / 'g_only').exists()
    rp.finish(folder, MANIFEST)
    assert rp.state(folder, MANIFEST) == 'finished'
    assert rp.start(folder, MANIFEST) == 'finished'  # skipped, left alone
    other = {**MANIFEST, 'sizes': {'episodes': 24}}
    assert rp.state(folder, other) == 'partial'      # another run's folder: not this one
    assert rp.start(folder, other) == 'partial'
    assert not (folder / 'g_only').exists(), 'another manifest empties the folder'
    assert json.loads((folder / 'manifest.json').read_text()) == other
    (folder / 'manifest.json').write_text(json.dumps(MANIFEST))
    assert rp.state(folder, other) == 'partial', 'a marker of another manifest is no marker'


def _finding(fid, diff, holds, kind='difference'):
    return {'id': fid, 'finding': f'{fid} wording', 'kind': kind, 'metric': 'frechet_m',
            'a': 'g_only', 'b': 'baseline', 'mean_diff': diff, 'ci': [diff - 1, diff + 1],
            'p_holm': 0.01, 'holds': holds, 'margin': 0.05 if kind == 'equivalence' else None}


def _write_run(root, d, c, m, diffs_holds, hppn_10s=0.1):
    folder = root / rp.folder_name(d, c)
    manifest = {'run': rp.run_index(d, c, m), 'data_seed': d, 'cma_seed': c,
                'sizes': {'episodes': 6}}
    rp.start(folder, manifest)
    report = {'findings': [_finding(fid, diff, holds) for fid, (diff, holds) in
                           diffs_holds.items()]}
    (folder / 'report.json').write_text(json.dumps(report))
    (folder / 'hppn_eval.json').write_text(json.dumps({'table': {'hppn_closed_loop': {
        '1s': {'position_m': 0.05}, '10s': {'position_m': hppn_10s}}}}))
    (folder / 'times.json').write_text(json.dumps({'commit': 'abc', 'machine': 'cpu, 2 cores',
                                                   'stages': {'data.hppn': {'seconds': 60.0},
                                                              'g_only': {'seconds': 10.0}}}))
    rp.finish(folder, manifest)


def test_the_merge_counts_holds_and_pools_cma_seeds_within_data_seeds_first(tmp_path):
    # Data seed 0: differences 1 and 3 (mean 2); seed 1: 4 and 6 (mean 5); seed 2: 2 and 2.
    diffs = {(0, 0): 1.0, (0, 1): 3.0, (1, 0): 4.0, (1, 1): 6.0, (2, 0): 2.0, (2, 1): 2.0}
    for (d, c), x in diffs.items():
        _write_run(tmp_path, d, c, 2, {'frechet_g_only_below_baseline': (x, x > 1.5),
                                       'only_in_some': (0.0, True)} if c == 0 else
                   {'frechet_g_only_below_baseline': (x, x > 1.5)}, hppn_10s=0.1 + d / 100)
    (tmp_path / 'd2_c1' / rp.MARKER).unlink()   # a killed run: left out of the merge
    runs, missing = rp.read_runs(tmp_path, 3, 2)
    assert missing == ['d2_c1'] and len(runs) == 5
    diffs.pop((2, 1))
    for (d, c), x in diffs.items():
        _write_run(tmp_path, d, c, 2, {'frechet_g_only_below_baseline': (x, x > 1.5)},
                   hppn_10s=0.1 + d / 100)
    _write_run(tmp_path, 2, 1, 2, {'frechet_g_only_below_baseline': (2.0, True)}, 0.12)
    runs, missing = rp.read_runs(tmp_path, 3, 2)
    merged = rp.merge(runs, 3, 2, missing)
    (f,) = merged['findings']
    assert (f['holds'], f['runs'], f['data_seeds']) == (5, 6, 3)
    assert f['per_data_seed'] == {'0': 2.0, '1': 5.0, '2': 2.0}
    # By hand: mean 3, sd sqrt(((2-3)^2 + (5-3)^2 + (2-3)^2) / 2) = sqrt(3), se = 1,
    # t(0.975, df 2) = 4.302653: 3 -/+ 4.302653.
    assert f['mean_diff'] == pytest.approx(3.0)
    assert f['ci'] == pytest.approx([3 - 4.302653, 3 + 4.302653], abs=1e-5)
    # Not the naive interval over the six runs as if independent (df 5).
    assert f['ci'][1] - f['ci'][0] > 2 * 2.571 * math.sqrt(3.2 / 6)
    hppn = merged['hppn_closed_loop_m']['10s']
    assert hppn['per_data_seed'] == pytest.approx({'0': 0.1, '1': 0.11, '2': 0.12})
    assert hppn['min'] == pytest.approx(0.1) and hppn['max'] == pytest.approx(0.12)
    assert merged['stage_seconds']['data.hppn']['count'] == 3, 'a shared stage counts once'
    assert merged['stage_seconds']['g_only']['count'] == 6


def test_the_ids_of_the_findings_are_data_and_a_finding_missing_from_a_run_is_counted_apart():
    runs = [{'data_seed': 0, 'cma_seed': 0, 'report': {'findings': [
        _finding('x', 1.0, True), _finding('new_one', 0.5, False, 'equivalence')]}},
            {'data_seed': 1, 'cma_seed': 0, 'report': {'findings': [_finding('x', 3.0, True)]}}]
    pooled = {f['id']: f for f in rp.pool(runs)}
    assert list(pooled) == ['x', 'new_one']
    assert (pooled['new_one']['holds'], pooled['new_one']['runs']) == (0, 1)
    assert pooled['new_one']['ci'] is None, 'one data seed: no interval'
    assert pooled['new_one']['margin'] == 0.05
    assert pooled['x']['mean_diff'] == pytest.approx(2.0)


def test_the_confirmation_draw_depends_on_the_seeds_not_on_the_grid():
    draws = {rp.population_run(d, c) for d in range(5) for c in range(7)}
    assert len(draws) == 35
    assert rp.population_run(1, 2) == rp.population_run(1, 2) != rp.population_run(2, 1)
    with pytest.raises(ValueError):
        rp.population_run(0, rp.MAX_CMA_SEEDS)


def test_a_finished_run_of_other_settings_or_code_is_not_merged(tmp_path):
    _write_run(tmp_path, 0, 0, 1, {'x': (1.0, True)})
    runs, missing = rp.read_runs(tmp_path, 1, 1, expect={'sizes': {'episodes': 6}})
    assert len(runs) == 1 and not missing
    runs, missing = rp.read_runs(tmp_path, 1, 1, expect={'sizes': {'episodes': 24}})
    assert not runs and missing == ['d0_c0']
    runs, missing = rp.read_runs(tmp_path, 1, 1, expect={'code': {'user_test': 'new'}})
    assert not runs and missing == ['d0_c0']


def test_a_run_without_a_difference_does_not_poison_the_pooled_estimate():
    runs = [{'data_seed': d, 'cma_seed': 0, 'report': {'findings': [_finding('x', v, True)]}}
            for d, v in enumerate([1.0, math.nan, 3.0])]
    (f,) = rp.pool(runs)
    assert f['per_data_seed'] == {'0': 1.0, '2': 3.0}
    assert f['mean_diff'] == pytest.approx(2.0) and math.isfinite(f['ci'][0])


def _summary(episodes, frechet, own_stops):
    return {'episodes': episodes, 'stopped_share': 1.0,
            'ended_by': {'policy': own_stops, 'goal_end': episodes - own_stops},
            **{m: {'mean': v, 'std': 0.0} for m, v in
               (('frechet_m', frechet), ('sparc', -2.0), ('time_s', 11.0))}}


def test_the_learning_family_is_pooled_with_the_direction_of_each_difference_shown():
    """Two-sided: a run holds either way; better / worse count the runs by direction."""
    def learning(diff, holds, metric='frechet_m'):
        f = _finding('frechet_g_only_vs_classical', diff, holds)
        return [{**f, 'b': 'classical', 'metric': metric}]

    runs = [{'data_seed': d, 'cma_seed': 0, 'report': {'findings': [], 'learning': learning(
        x, h)}} for d, (x, h) in enumerate([(0.3, True), (0.2, True), (-0.1, True),
                                           (0.05, False)])]
    (f,) = rp.pool(runs, 'learning')
    assert (f['holds'], f['runs'], f['better'], f['worse']) == (3, 4, 1, 2)
    assert f['mean_diff'] == pytest.approx(0.1125)
    sparc = [{**r, 'report': {'learning': learning(0.1, True, 'sparc')}} for r in runs[:2]]
    (s,) = rp.pool(sparc, 'learning')
    assert (s['better'], s['worse']) == (2, 0), 'SPARC: higher is smoother'


def test_the_policies_are_pooled_per_run_and_per_path_with_their_own_stops():
    runs = [{'data_seed': d, 'cma_seed': 0, 'report': {
        'summary': {'baseline': _summary(10, 1.0 + d, 6), 'classical': _summary(10, 0.1, 10)},
        'per_path': {'baseline': {'curve1': {'frechet_m': 2.0 * d},
                                  'curve1_mirror': {'frechet_m': 1.0}},
                     'classical': {'curve1': {'frechet_m': 0.1}}}}} for d in range(2)]
    pooled = rp.pool_policies(runs)
    base = pooled['summary']['baseline']
    assert base['runs'] == 2 and base['frechet_m'] == pytest.approx(1.5)
    assert base['own_stop_share'] == pytest.approx(0.6) and base['stopped_share'] == 1.0
    assert pooled['summary']['classical']['own_stop_share'] == 1.0
    assert pooled['per_path']['baseline'] == {'curve1': 1.0, 'curve1_mirror': 1.0}
    assert pooled['per_path']['classical'] == {'curve1': pytest.approx(0.1)}
