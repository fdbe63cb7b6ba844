"""The results pages: a header for where and when, a body for what; the README quotes them."""

import json
import pathlib
import re

import pytest

from guide_eval import reproduce as rp
from guide_eval import results_page

ROOT = pathlib.Path(__file__).resolve().parent.parent
RESULTS = ROOT / 'docs' / 'results'
SIZES = {'participants': 12, 'episodes': 6, 'vae_steps': 1000, 'robot_epochs': 60,
         'human_epochs': 30, 'generations': 100, 'patience': 25, 'baseline_epochs': 40,
         'test_participants': 8, 'trials': 3, 'depth_step': 1, 'device': 'cpu'}


def test_every_line_the_readme_quotes_is_a_line_of_its_results_page():
    quoted = results_page.quoted((ROOT / 'README.md').read_text())
    # Headline findings come from the confirmation population (the reproduction), never
    # from the development one the demo runs on.
    assert set(quoted) == {'reproduce'}, f'the README quotes {sorted(quoted)}'
    for name, lines in quoted.items():
        page = RESULTS / f'{name}.md'
        assert page.exists(), f'the README quotes {page}, which is not there'
        _, body = results_page.split(page.read_text())
        body_lines = set(body.splitlines())
        if results_page.headlines(body):
            assert lines, f'the README quotes none of the headlines of {page.name}'
        for line in lines:
            assert line in body_lines, f'README line not in the body of {page.name}: {line!r}'


def test_commits_and_times_live_in_the_pages_headers_not_in_the_readme():
    readme = (ROOT / 'README.md').read_text()
    assert not re.search(r'\b[0-9a-f]{40}\b', readme), 'a full commit hash in the README'
    for page in RESULTS.glob('*.md'):
        _, body = results_page.split(page.read_text())
        assert not re.search(r'\b[0-9a-f]{40}\b', body), f'a commit in the body of {page.name}'


def test_a_page_splits_into_its_header_and_body_and_refuses_a_page_without_one():
    text = results_page.page('t', '- commit: abc\n- date: today', 'the body\n')
    assert results_page.split(text) == ('- commit: abc\n- date: today', 'the body')
    assert text.index(results_page.HEADER) < text.index(results_page.END) < \
        text.index('the body')
    with pytest.raises(ValueError):
        results_page.split('# t\n\nno header\n')


def _fake_runs(root):
    ev, ut = root / 'eval', root / 'user_test'
    ev.mkdir(parents=True)
    ut.mkdir()
    (ev / 'hppn_eval.md').write_text('HPPN on held-out participants P10, P11.\n')
    (ev / 'hppn_paths.png').write_bytes(b'png')
    (ut / 'report.md').write_text(
        '# User test on simulated participants\n\n8 participants; 504 episodes in 118 s.\n\n'
        "## The paper's findings, as measured here\n\n- holds: G Only below the baseline\n\n"
        '## Figures\n\n![paths](paths.png)\n')
    (ut / 'paths.png').write_bytes(b'png')
    return ev, ut


def test_the_demo_page_body_is_the_same_on_another_machine_at_another_time(tmp_path,
                                                                          monkeypatch):
    bodies = []
    for i, where in enumerate(('clone_a', 'other/clone_b')):
        ev, ut = _fake_runs(tmp_path / where / 'runs')
        monkeypatch.setattr(results_page, 'commit', lambda root, i=i: f'{i:040x}')
        monkeypatch.setattr(results_page, 'machine', lambda i=i: f'cpu {i}, 2 cores')
        times = {'vae': {'seconds': 150.0 + i, 'cached': False}}
        page = results_page.write_demo(tmp_path / where / 'results', ev, ut, SIZES,
                                       ['P10', 'P11'], times, tmp_path / where)
        header, body = results_page.split(page.read_text())
        assert f'{i:040x}' in header and f'cpu {i}' in header and f'{150 + i}' in header
        assert str(tmp_path) not in body and ' in 118 s' not in body
        assert '![paths](demo/user_test/paths.png)' in body
        assert (page.parent / 'demo' / 'user_test' / 'paths.png').exists()
        assert '## User test on simulated participants' in body
        bodies.append(body)
    assert bodies[0] == bodies[1]
    assert results_page.headlines(bodies[0]) == ['- holds: G Only below the baseline']


def test_the_reproduction_page_reports_k_of_n_and_the_nested_interval(tmp_path, monkeypatch):
    runs = []
    for d, c, x in [(0, 0, 1.0), (0, 1, 3.0), (1, 0, 4.0), (1, 1, 6.0)]:
        runs.append({'data_seed': d, 'cma_seed': c, 'manifest': {'run': d * 2 + c,
                                                                 'sizes': SIZES},
                     'report': {'findings': [{'id': 'f', 'finding': 'G Only below baseline',
                                              'kind': 'difference', 'mean_diff': x,
                                              'holds': x > 2}]},
                     'hppn_eval': {'table': {'hppn_closed_loop': {'1s': {'position_m': 0.05}}}},
                     'times': {'commit': 'c0ffee', 'machine': 'cpu',
                               'stages': {'g_only': {'seconds': 12.0}}}})
    merged = rp.merge(runs, 2, 2)
    page = results_page.write_reproduce(tmp_path, merged, ROOT)
    header, body = results_page.split(page.read_text())
    assert '- holds in 3 of 4 runs: G Only below baseline' in body
    assert 'c0ffee' in header and 'c0ffee' not in body and '12' in header
    assert 'nested within data seeds' in body
    assert json.loads((tmp_path / 'reproduce.json').read_text())['findings'][0]['holds'] == 3


def test_requote_replaces_a_readme_block_with_the_pages_headlines():
    page = results_page.page('t', 'h', '- holds: one\ntext\n- does not hold: two\n')
    readme = 'intro\n<!-- results:demo -->\n- holds: old\n<!-- /results -->\nend\n'
    new = results_page.requote(readme, {'demo': page})
    assert new == ('intro\n<!-- results:demo -->\n- holds: one\n- does not hold: two\n'
                   '<!-- /results -->\nend\n')
    assert results_page.quoted(new) == {'demo': ['- holds: one', '- does not hold: two']}


def test_the_user_tests_own_finding_lines_are_headlines():
    from guide_eval.report import _findings_section

    finding = {'id': 'frechet_g_only_below_baseline', 'holds': True, 'finding': 'G Only below',
               'metric': 'frechet_m', 'a': 'g_only', 'b': 'baseline', 'mean_a': 0.3,
               'mean_b': 0.9, 'mean_diff': -0.6, 'ci': [-0.7, -0.5], 'd_z': -3.0, 'n': 8,
               't': -9.0, 'p_t': 1e-5, 'w': 0.0, 'p_w': 0.004, 'p_holm': 1e-4, 'paper': '',
               'kind': 'difference'}
    lines = _findings_section({'findings': [finding, {**finding, 'holds': False}]})
    found = results_page.headlines('\n'.join(lines))
    assert len(found) == 2
    assert found[0].startswith('- frechet_g_only_below_baseline: holds: G Only below')
    assert found[1].startswith('- frechet_g_only_below_baseline: does not hold: ')


def test_the_demo_page_says_what_ended_each_training(tiny_models):
    from guide_hppn.training import STOP_REASONS

    text = results_page.training_stops(tiny_models['vae'], tiny_models['hppn'])
    assert text.startswith('What ended the trainings: the VAE ')
    for stage in ('robot', 'human'):
        assert f'{stage} ' in text.split('the HPPN ', 1)[1]
    assert any(reason in text for reason in STOP_REASONS)


def test_the_reproduction_page_says_what_learning_buys_and_lists_every_policy_per_path(
        tmp_path):
    """The classical guide's family, the per-policy table and the per-path table, mirrors."""
    summary = {'episodes': 4, 'stopped_share': 1.0, 'ended_by': {'policy': 3, 'goal_end': 1},
               'premature_share': 0.25,
               **{m: {'mean': 0.5, 'std': 0.0} for m in ('frechet_m', 'sparc', 'time_s')}}
    runs = []
    for d, x in [(0, 0.3), (1, 0.2)]:
        learning = {'id': 'frechet_g_only_vs_classical', 'finding': "G Only's path error "
                    "against the classical guide's", 'kind': 'difference', 'metric':
                    'frechet_m', 'a': 'g_only', 'b': 'classical', 'mean_diff': x,
                    'holds': True}
        runs.append({'data_seed': d, 'cma_seed': 0, 'manifest': {'run': d, 'sizes': SIZES},
                     'report': {'findings': [], 'learning': [learning],
                                'summary': {'g_only': summary, 'classical': summary},
                                'per_path': {p: {'curve1_mirror': {'frechet_m': 0.4},
                                                 'curve1': {'frechet_m': 0.2}}
                                             for p in ('g_only', 'classical')}},
                     'hppn_eval': {'table': {'hppn_closed_loop': {'1s': {'position_m': 0.05}}}},
                     'times': {'commit': 'c0ffee', 'machine': 'cpu', 'stages': {}}})
    page = results_page.write_reproduce(tmp_path, rp.merge(runs, 2, 1), ROOT)
    _, body = results_page.split(page.read_text())
    line = ("- holds in 2 of 2 runs: G Only's path error against the classical guide's, a "
            'difference shown (two-sided, Holm within its family): learning improves the path '
            'error in 0 of them and worsens it in 2; pooled G Only − classical 0.250 m')
    assert line in body
    assert any(h.startswith(line) for h in results_page.headlines(body))
    assert '| g_only | 2 | 100% | 75% | 25% |' in body
    assert '| classical | 2 | 100% | 75% | 25% |' in body
    rows = [r for r in body.splitlines() if r.startswith('| curve1')]
    assert rows == ['| curve1 | 0.200 | 0.200 |', '| curve1_mirror | 0.400 | 0.400 |']


@pytest.mark.parametrize('own, verdict, why', [
    (0.25, 'it is below both.', False),
    (0.27, 'it is below holding the last action but not the linear regression.', True),
    (0.30, 'it is below neither.', True),
    (0.285, 'it is below the linear regression but not holding the last action.', True)])
def test_the_demo_page_says_whether_the_baseline_beat_holding_and_the_linear_model(
        tmp_path, own, verdict, why):
    """Generated from the checkpoint's metrics, whichever way it came out."""
    import torch

    from guide_hppn import checkpoint
    from guide_policy.baseline import Baseline, BaselineConfig

    lin = 0.29 if own == 0.285 else 0.26
    metrics = {'held_out_rmse_radps': own, 'held_out_hold_rmse_radps': 0.28,
               'held_out_linear_rmse_radps': lin, 'train_rmse_radps': 0.2,
               'held_out_stop_offset_steps': [-1, 0, 0, 3], 'held_out_stop_within_share': 0.75,
               'stop': {'reason': 'patience', 'step': 40, 'epoch': 40, 'cap_steps': 120,
                        'patience': 25, 'best_step': 15, 'best_validation_loss': 0.3}}
    torch.manual_seed(0)
    path = tmp_path / 'baseline.pt'
    checkpoint.save(path, 'policy', Baseline(BaselineConfig()), {'model': {}}, metrics,
                    {'held_out': ['P10', 'P11']})
    line = results_page.baseline_line(path)
    assert line.startswith(f'The supervised baseline on held-out P10, P11: wheel RMSE {own:.3f} '
                           f'rad/s against 0.280 holding the last action and {lin:.3f} for a '
                           'linear regression on the same inputs; ' + verdict)
    assert ('What its inputs carry' in line) == why
    assert ('the LSTM memory adds nothing' in line) == (why and own >= lin)
    if why and lin < 0.28:
        assert 'explains 14 % of its change on new people' in line  # 1 - (0.26 / 0.28)^2
    elif why:
        assert 'does no better than holding the action on new people.' in line
    assert 'would have ended 75 % of them within 2 steps' in line
    assert '(median +0 steps)' in line and 'ended by the patience at epoch 40' in line
