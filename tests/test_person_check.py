"""make person-check's experiment: its episodes, its statistics, its page."""

import numpy as np
import pytest

from guide_eval import person_check as pc
from guide_eval import report
from guide_eval.user_test import run_participant


def test_the_user_test_records_the_check_and_leaves_it_out_when_off(tiny_models,
                                                                    tiny_policies):
    def run(check):
        return run_participant(('new_development', 0, 1, str(tiny_models['hppn']),
                                str(tiny_models['vae']),
                                {'g_only': str(tiny_policies['g_only']['path'])}, ['straight'],
                                1, 'blocks', {}, check))
    on, off = run(True)[0], run(False)[0]
    checked = on['person_check']
    assert checked['judged_steps'] >= 1 and checked['verdict'] in ('trusted', 'disagrees',
                                                                   'not_seen')
    assert 0 <= checked['untrusted_steps'] <= checked['judged_steps']
    assert off['person_check'] == {}
    # The same person, path and world noise: the episode starts the same either way.
    assert on['start_relative_pose'] == off['start_relative_pose']


def _finding(margin=0.05):
    return report.Finding('ni', 'a not worse than b', 'noninferiority', 'frechet_m', 'a', 'b',
                          '', margin=margin)


def _records(a, b):
    return [{'participant': f'P{i}', 'policy': p, 'frechet_m': v}
            for i in range(len(a)) for p, v in (('a', a[i]), ('b', b[i]))]


def test_a_policy_identical_to_the_other_everywhere_is_non_inferior():
    y = np.linspace(0.3, 0.6, 6)
    row = report.evaluate_family(_records(y, y), {'a', 'b'}, (_finding(),))[0]
    assert row['holds'] and row['p_t'] == 0.0 and row['identical']
    shifted = report.evaluate_family(_records(y + 0.06, y), {'a', 'b'}, (_finding(),))[0]
    assert not shifted['holds'] and shifted['p_t'] == 1.0


def _episode(pid, policy, frechet, stopped_left_m):
    """Return an episode along a straight 4 m goal, stopped stopped_left_m short of its end."""
    walked = 4.0 - stopped_left_m
    human = [[x, 0.0] for x in np.linspace(0.0, walked, 20)]
    goal = [[x, 0.0] for x in np.linspace(0.0, 4.0, 41)]
    return {'participant': pid, 'policy': policy, 'frechet_m': frechet, 'stopped': True,
            'human_xy': human, 'goal_xy': goal, 'time_s': 12.0}


def test_the_evaluation_splits_the_people_by_kind_and_names_the_unchecked_runs():
    from guide_sim.participant import NEW_KINDS

    ids = [f'ND{i:02d}' for i in range(8)]
    rng = np.random.default_rng(3)

    def run(check):
        episodes = []
        for i, pid in enumerate(ids):
            outside = NEW_KINDS[i] != 'in_range'
            for policy, base in (('baseline', 0.9), ('g_only', 0.5), ('g_plus_h', 0.5)):
                worse = 0.2 if outside and not check and policy != 'baseline' else 0.0
                left = 1.5 if outside and not check and policy == 'g_only' else 0.2
                episodes.append(_episode(pid, policy, base + worse + rng.normal(0, 0.01),
                                         left))
        return {'facts': {'participants': ids}, 'episodes': episodes, 'seconds': 1.0}

    rep = pc.evaluate({'check': run(True), 'none': run(False)})
    assert rep['outside'] == [pid for i, pid in enumerate(ids) if NEW_KINDS[i] != 'in_range']
    rows = {r['id']: r for r in rep['outside_family']}
    assert rows['frechet_m_g_only_below_g_only_nocheck']['holds']
    assert rows['premature_g_only_below_g_only_nocheck']['mean_b'] == pytest.approx(1.0)
    assert {r['id']: r['holds'] for r in rep['inside_family']} == {
        'frechet_g_only_check_noninferior': True, 'frechet_g_plus_h_check_noninferior': True}
    premature = {c['check']: c['met'] for c in rep['criteria'] if 'premature' in c['check']}
    assert all(premature.values()) and len(premature) == 2
    assert rep['kinds']['far_side']['g_only_nocheck']['premature'] == 1.0
    text = pc.markdown({'development': rep})
    assert '## The development draw: 8 new people (5 outside' in text
    assert '| far_side | g_only_nocheck | 1 |' in text


def test_the_command_without_the_demo_s_models_says_what_to_run(tmp_path):
    import pathlib
    import subprocess
    import sys

    script = pathlib.Path(__file__).resolve().parent.parent / 'scripts' / 'person_check.py'
    done = subprocess.run([sys.executable, str(script), '--draw', 'development', '--models',
                           str(tmp_path), '--out', str(tmp_path / 'out'), '--results',
                           str(tmp_path / 'results')], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode != 0 and 'run make demo first' in done.stderr, done.stderr
    assert not (tmp_path / 'results').exists()
