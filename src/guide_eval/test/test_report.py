"""The user test's report on synthetic episodes whose answers are known."""

import json
import math

import numpy as np
import pytest

from guide_eval import figures, report, statistics
from guide_policy.goal_paths import user_test_paths

PEOPLE = [f'T{i:02d}' for i in range(8)]
THREE = ['baseline', 'g_only', 'g_plus_h']
CRUISE = 0.35


def speeds(slow_steps, n=40, cruise=CRUISE):
    """Return a speed profile at cruise that ramps down over its last slow_steps steps."""
    v = np.full(n, cruise)
    if slow_steps:
        v[n - slow_steps:] = cruise * np.linspace(1, 0, slow_steps + 2)[1:-1]
    return v.tolist()


def episode(participant, policy, path='straight', trial=0, frechet=0.3, sparc=-2.4, time=12.0,
            stopped=True, slow=0, bias=0.1, deviation=0.0, angle=0.0):
    """One synthetic episode: a straight 4 m goal along the heading `angle` in the world.

    The robot runs `deviation` left of the goal, the person `bias` left of the robot.
    """
    s = np.linspace(0.0, 4.0, 41)
    goal = np.stack([s, np.zeros_like(s)], axis=1)
    robot = np.stack([s, np.full_like(s, deviation)], axis=1)
    human = np.stack([s - 0.4, np.full_like(s, deviation + bias)], axis=1)
    c, sn = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -sn], [sn, c]])
    world = [(p @ rot.T + [1.0, -2.0]).tolist() for p in (goal, robot, human)]
    return {'participant': participant, 'policy': policy, 'path': path, 'trial': trial,
            'steps': 40, 'stopped': stopped, 'time_s': time, 'frechet_m': frechet,
            'sparc': sparc, 'goal_xy': world[0], 'robot_xy': world[1], 'human_xy': world[2],
            'robot_speed_mps': speeds(slow), 'human_speed_mps': speeds(slow),
            'start_response': [0.0] * 18, 'start_relative_pose': [-0.4, bias, 0.0]}


def result(episodes, policies, paths=('straight',), seconds=123.4):
    return {'facts': {'participants': PEOPLE, 'paths': list(paths), 'trials': 1,
                      'policies': list(policies), 'seconds': seconds, 'depth_step': 1,
                      'traits': [{'participant_id': p, 'lateral_offset_m': -0.1 * i}
                                 for i, p in enumerate(PEOPLE)]},
            'episodes': episodes}


def family_episodes(seed=0, frechet_gap=0.5, same_shift=0.0, slow=(8, 8, 13)):
    """Baseline, G Only and G + H on eight people, with the effects the arguments give.

    G Only's Fréchet is the baseline's minus frechet_gap; G + H's is G Only's plus
    same_shift (plus 0.005 m noise); G + H's SPARC is G Only's plus pure noise.
    """
    rng = np.random.default_rng(seed)
    eps = []
    for person in PEOPLE:
        base_f, base_s, base_t = rng.normal(0.9, 0.1), rng.normal(-2.4, 0.1), rng.normal(12, 1)
        g_f = base_f - frechet_gap + rng.normal(0, 0.01)
        values = {'baseline': (base_f, base_s, base_t),
                  'g_only': (g_f, base_s + rng.normal(0, 0.01), base_t * 1.01),
                  'g_plus_h': (g_f + same_shift + rng.normal(0, 0.005),
                               base_s + rng.normal(0, 0.05), base_t * 0.99)}
        jitter = rng.integers(0, 3, len(slow))
        for (pol, (f, s, t)), k, j in zip(values.items(), slow, jitter):
            eps.append(episode(person, pol, frechet=f, sparc=s, time=t, slow=k + j))
    return eps


def by_id(rows):
    return {r['id']: r for r in rows}


def test_a_robot_that_slows_over_six_steps_scores_above_one_that_stops_abruptly():
    assert report.slowdown_steps(speeds(0)) == 0.0
    assert report.slowdown_steps(speeds(6)) == 6.0
    # A 12-step ramp's first step is still at 92 % of cruise: not yet below 90 %.
    assert report.slowdown_steps(speeds(12)) == 11.0
    assert [report.slowdown_steps(speeds(k)) for k in range(0, 20, 2)] == sorted(
        report.slowdown_steps(speeds(k)) for k in range(0, 20, 2))
    assert math.isnan(report.slowdown_steps([0.3, 0.3, 0.3]))


def test_one_noisy_step_neither_starts_nor_ends_a_slowdown():
    v = np.array(speeds(0))
    v[-1] = 0.85 * CRUISE  # one low step at the end: smoothed (2 steps) 0.925 of cruise
    assert report.slowdown_steps(v) == 0.0
    v = np.array(speeds(6))
    v[-10] = 0.8 * CRUISE  # a dip well before the slow-down
    assert report.slowdown_steps(v) == 6.0


def test_the_slowdown_counts_only_episodes_the_policy_stopped():
    e = episode('T00', 'g_only', slow=6, stopped=False)
    assert math.isnan(report.metric_value(e, 'slowdown_steps'))
    assert report.metric_value({**e, 'stopped': True}, 'slowdown_steps') == 6.0


def test_the_family_finds_the_clear_differences_and_not_the_noise():
    rows = report.evaluate_family(family_episodes(), THREE)
    f = by_id(rows)
    assert [r['id'] for r in rows] == [s.id for s in report.FAMILY]
    assert f['frechet_g_only_below_baseline']['holds']
    assert f['frechet_g_plus_h_below_baseline']['holds']
    assert f['frechet_g_only_same_as_g_plus_h']['holds'], 'near-identical: TOST holds'
    assert not f['sparc_g_plus_h_above_g_only']['holds'], 'pure noise'
    assert f['time_g_only_same_as_baseline']['holds']
    assert f['slowdown_g_plus_h_earlier']['holds']
    assert f['slowdown_g_plus_h_earlier']['mean_diff'] == pytest.approx(5.0, abs=1.0)
    gap = f['frechet_g_only_below_baseline']
    assert gap['mean_diff'] == pytest.approx(-0.5, abs=0.02)
    assert gap['ci'][0] < gap['mean_diff'] < gap['ci'][1] < 0


def test_a_shifted_pair_is_not_called_the_same():
    f = by_id(report.evaluate_family(family_episodes(same_shift=0.1), THREE))
    same = f['frechet_g_only_same_as_g_plus_h']
    assert not same['holds'] and same['mean_diff'] == pytest.approx(-0.1, abs=0.01)
    assert same['margin'] == report.FRECHET_MARGIN_M


def test_the_wrong_direction_does_not_hold_however_small_its_p():
    f = by_id(report.evaluate_family(family_episodes(frechet_gap=-0.5), THREE))
    assert f['frechet_g_only_below_baseline']['p_t'] > 0.99
    assert not f['frechet_g_only_below_baseline']['holds']


def test_each_finding_is_the_paired_statistics_holm_corrected_over_the_family():
    eps = family_episodes(seed=2)
    rows = report.evaluate_family(eps, THREE)
    assert [r['p_holm'] for r in rows] == pytest.approx(statistics.holm([r['p_t'] for r in rows]))
    for r in rows:
        for key in ('id', 'finding', 'kind', 'metric', 'a', 'b', 'n', 'mean_a', 'mean_b',
                    'mean_diff', 'ci', 'd_z', 't', 'p_t', 'w', 'p_w', 'p_holm', 'holds'):
            assert key in r, key
        assert r['n'] == 8 and r['p_holm'] >= r['p_t']
        _, x, y = report.paired_means(eps, r['a'], r['b'], r['metric'])
        if r['kind'] == 'difference':
            ref = statistics.paired(x, y, r['alternative'])
            assert (r['t'], r['p_t'], r['p_w']) == pytest.approx((ref.t, ref.p_t, ref.p_w))
        else:
            assert r['p_t'] == pytest.approx(statistics.tost(x, y, r['margin']).p)
    time = by_id(rows)['time_g_plus_h_same_as_baseline']
    assert time['margin'] == pytest.approx(0.1 * time['mean_b'])


def test_findings_whose_policies_the_run_lacks_are_skipped():
    eps = [e for e in family_episodes() if e['policy'] != 'g_plus_h']
    ids = [r['id'] for r in report.evaluate_family(eps, ['baseline', 'g_only'])]
    assert ids == ['frechet_g_only_below_baseline', 'sparc_g_only_same_as_baseline',
                   'time_g_only_same_as_baseline']


def test_the_per_path_table_puts_each_path_beside_its_mirror():
    names = list(user_test_paths())
    shuffled = names[::-1]
    assert report.path_order(shuffled) == ['curve3', 'curve3_mirror', 'curve2',
                                           'curve2_mirror', 'curve1', 'curve1_mirror',
                                           'straight']
    assert report.path_order(names) == names
    eps = [episode(p, pol, path, trial, frechet=0.1 * (i + 1) + 0.01 * trial,
                   stopped=trial == 0)
           for p in PEOPLE[:2] for pol in THREE for i, path in enumerate(names)
           for trial in range(2)]
    table = report.per_path(eps, THREE, names)
    assert list(table['g_only']) == names
    row = table['g_only']['curve1_mirror']
    assert row['episodes'] == 4 and row['stopped_share'] == 0.5
    assert row['frechet_m'] == pytest.approx(0.3 + 0.005)


def test_the_lateral_strategy_recovers_a_known_negative_relation():
    rng = np.random.default_rng(5)
    bias = rng.uniform(-0.2, 0.2, len(PEOPLE))
    eps = [episode(p, 'g_only', bias=b, deviation=-0.5 * b + rng.normal(0, 0.003),
                   angle=0.3 * i) for i, (p, b) in enumerate(zip(PEOPLE, bias))]
    eps += [episode(p, 'baseline', bias=b, deviation=rng.normal(0, 0.05))
            for p, b in zip(PEOPLE, bias)]
    s = report.lateral_strategy(eps, ['baseline', 'g_only'])
    assert s['g_only']['bias_m'] == pytest.approx(bias.tolist())
    assert s['g_only']['slope'] == pytest.approx(-0.5, abs=0.05)
    assert s['g_only']['r'] < -0.95 and s['g_only']['p'] < 0.001
    from scipy.stats import pearsonr

    ref = pearsonr(s['baseline']['bias_m'], s['baseline']['deviation_m'])
    assert (s['baseline']['r'], s['baseline']['p']) == pytest.approx((ref.statistic,
                                                                      ref.pvalue))


def test_the_signed_lateral_distance_of_points_past_the_ends():
    line = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    d = report.signed_lateral([[0.5, 0.2], [1.5, -0.3], [3.0, 0.1], [-1.0, -0.1]], line)
    assert d == pytest.approx([0.2, -0.3, 0.1, -0.1])


def _four_policy_result():
    pols = THREE + ['pure_pursuit']
    eps = [episode(p, pol, path, frechet=0.3 + 0.1 * k + 0.01 * i, slow=k)
           for i, p in enumerate(PEOPLE) for k, pol in enumerate(pols)
           for path in ('curve1', 'curve1_mirror')]
    return result(eps, pols, paths=('curve1', 'curve1_mirror'))


def test_the_markdown_carries_no_seconds_and_every_policy():
    res = _four_policy_result()
    one = report.build_report(res)
    other = {**one, 'facts': {**one['facts'], 'seconds': 9876.5}}
    text = report.markdown(one)
    assert text == report.markdown(other)
    assert '123' not in text and ' s.' not in text
    assert text.count('| pure_pursuit |') >= 3, 'summary, lateral table, ...'
    assert 'pure_pursuit' in one['per_path'] and 'pure_pursuit' in one['lateral_strategy']
    json.dumps(one)


def test_a_fourth_policy_gets_its_own_colour_in_every_figure(tmp_path, monkeypatch):
    res = _four_policy_result()
    seen = {}

    def keep(plt, fig, out, name):
        seen[name] = [t.get_text() for ax in fig.axes for leg in [ax.get_legend()] if leg
                      for t in leg.get_texts()] + \
            [t.get_text() for ax in fig.axes for t in ax.get_xticklabels()] + \
            [ax.get_title() for ax in fig.axes]
        plt.close(fig)
        return name

    monkeypatch.setattr(figures, '_save', keep)
    rep = report.build_report(res)
    figures.write_figures(tmp_path, res['episodes'], rep['policies'], rep, {})
    assert figures.colour(rep['policies'], 'pure_pursuit') == 'C3'
    for name in ('metrics_boxplot.png', 'human_paths.png', 'speed_before_stop.png',
                 'lateral_strategy.png'):
        assert any('pure_pursuit' in text for text in seen[name]), name


def test_write_report_writes_the_files_and_pngs_are_byte_stable(tmp_path):
    res = _four_policy_result()
    path = report.write_report(res, tmp_path / 'a')
    report.write_report(res, tmp_path / 'b')
    assert path.read_text() == (tmp_path / 'b' / 'report.md').read_text()
    data = json.loads((tmp_path / 'a' / 'report.json').read_text())
    assert data['facts']['seconds'] == 123.4
    for name in data['figures'].values():
        assert (tmp_path / 'a' / name).read_bytes() == (tmp_path / 'b' / name).read_bytes()


def test_the_path_left_is_measured_along_the_goal_from_the_persons_last_position():
    from guide_eval.report import path_left_m, premature
    from guide_policy import goal_paths

    straight = goal_paths.user_test_paths()['straight']  # 4 m along +x
    assert path_left_m([[0.0, 0.0], [1.0, 0.3]], straight) == pytest.approx(3.0, abs=1e-6)
    assert path_left_m([[3.9, -0.2]], straight) == pytest.approx(0.1, abs=1e-6)
    assert path_left_m([[4.6, 0.0]], straight) == pytest.approx(0.0, abs=1e-9)
    curve = goal_paths.place(goal_paths.user_test_paths()['curve1'], np.array([2.0, 1.0, 0.7]))
    length = float(np.hypot(*np.diff(curve, axis=0).T).sum())
    halfway = curve[len(curve) // 2]
    assert path_left_m([halfway], curve) == pytest.approx(
        float(np.hypot(*np.diff(curve[len(curve) // 2:], axis=0).T).sum()), abs=1e-6)
    assert path_left_m([curve[0]], curve) == pytest.approx(length, abs=1e-6)
    early = {'stopped': True, 'human_xy': [[0.0, 0.0], [2.5, 0.0]], 'goal_xy': straight}
    assert premature(early)
    assert not premature({**early, 'human_xy': [[3.2, 0.0]]})  # 0.8 m left: on time
    assert not premature({**early, 'stopped': False}), 'a step cap is not a stop'


def test_every_report_counts_the_stops_made_far_from_the_end():
    from guide_eval.report import summary
    from guide_policy import goal_paths

    straight = goal_paths.user_test_paths()['straight'].tolist()
    base = {'policy': 'p', 'stopped': True, 'stop_reason': 'policy', 'goal_xy': straight,
            'time_s': 10.0, 'frechet_m': 0.2, 'sparc': -2.0, 'robot_speed_mps': [0.3] * 40,
            'steps': 40}
    eps = [{**base, 'human_xy': [[0.0, 0.0], [x, 0.0]]} for x in (1.0, 3.5, 3.9, 4.0)]
    s = summary(eps, ['p'])['p']
    assert s['premature_share'] == 0.25 and s['stopped_share'] == 1.0


def test_the_comfort_measures_are_summarised_and_tested_per_policy():
    from guide_eval.report import COMFORT, build_report, markdown

    eps = []
    for i, p in enumerate(PEOPLE):
        for pol, extra in (('a', 0.0), ('b', 2.0)):
            e = episode(p, pol)
            e.update(handle_at_wall=(pol == 'b' and i == 0), contacts=0,
                     contacts_after_stop=int(pol == 'b' and i < 2), closest_m=0.6,
                     closest_after_stop_m=0.5 - 0.01 * i, peak_force_n=6.0 + extra + 0.1 * i,
                     rms_force_n=2.5 + 0.1 * extra, force_rate_rms_nps=3.0 + extra * (i % 2))
            eps.append(e)
    report = build_report(result(eps, ['a', 'b']) | {'facts': result(eps, ['a', 'b'])['facts']
                                                      | {'post_stop_s': 2.0}})
    s = report['summary']
    assert s['b']['handle_at_wall_share'] == pytest.approx(1 / len(PEOPLE))
    assert s['b']['contact_share'] == pytest.approx(2 / len(PEOPLE))
    assert s['a']['contact_share'] == 0.0
    assert s['b']['peak_force_n']['mean'] - s['a']['peak_force_n']['mean'] == pytest.approx(2.0)
    rows = {r['metric']: r for r in report['comfort']}
    assert set(rows) == {m for m, _ in COMFORT}
    assert rows['peak_force_n']['mean_diff'] == pytest.approx(-2.0)
    text = markdown(report)
    assert '## Comfort as the person feels it' in text and '2 s after the stop' in text
    # Records from before the comfort measures give no comfort section, and no error.
    old = [{k: v for k, v in e.items() if k not in {m for m, _ in COMFORT} | {'handle_at_wall'}}
           for e in eps]
    old_report = build_report(result(old, ['a', 'b']))
    assert old_report['comfort'] == [] and 'Comfort' not in markdown(old_report)


def test_the_force_family_finds_a_lighter_pull_and_nothing_else():
    """G + F pulls 1 N less than G Only at the same path error: only that holds, Holm-corrected."""
    from guide_eval.report import FORCE, build_report, markdown

    rng = np.random.default_rng(3)
    eps = []
    for p in PEOPLE:
        f, rms = rng.normal(0.5, 0.1), rng.normal(3.0, 0.3)
        for pol, frechet, pull in (('baseline', f + 0.4, rms), ('g_only', f, rms),
                                   ('g_plus_f', f + rng.normal(0, 0.005), rms - 1.0)):
            e = episode(p, pol, frechet=frechet)
            e.update(handle_at_wall=False, contacts=0, contacts_after_stop=0, closest_m=0.6,
                     closest_after_stop_m=0.5, peak_force_n=2.5 * pull + rng.normal(0, 0.5),
                     rms_force_n=pull + rng.normal(0, 0.05),
                     force_rate_rms_nps=3.0 + rng.normal(0, 0.3))
            eps.append(e)
    rep = build_report(result(eps, ['baseline', 'g_only', 'g_plus_f']))
    rows = by_id(rep['force'])
    assert set(rows) == {f.id for f in FORCE}
    assert rows['rms_force_g_plus_f_below_g_only']['holds']
    assert rows['rms_force_g_plus_f_below_g_only']['mean_diff'] == pytest.approx(-1.0, abs=0.1)
    assert rows['peak_force_g_plus_f_below_g_only']['holds']
    assert not rows['force_rate_g_plus_f_below_g_only']['holds'], 'pure noise'
    assert rows['frechet_g_plus_f_same_as_g_only']['holds']
    assert rows['frechet_g_plus_f_below_baseline']['holds']
    ps = [rows[f.id]['p_t'] for f in FORCE]
    assert [rows[f.id]['p_holm'] for f in FORCE] == pytest.approx(statistics.holm(ps))
    assert '## What the force reward buys' in markdown(rep)
    # A run without G + F has no force family; nor do records without the comfort measures.
    assert build_report(result([e for e in eps if e['policy'] != 'g_plus_f'],
                               ['baseline', 'g_only']))['force'] == []
