"""The paper-scale projection's arithmetic (guide_eval.paper_scale, #24 item 4).

scripts/paper_scale.py times real commands (minutes: `make paper-estimate`); here, the
line fit, the projection of a stage, the sizes it reads from the demo's PAPER, and the
page's verdict against the 2.5-hour goal.
"""

import pathlib
import sys

import pytest

from guide_eval import paper_scale as ps

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent.parent / 'scripts'))
import demo  # noqa: E402
import paper_scale as script  # noqa: E402


def test_the_fit_goes_through_both_points_and_a_falling_time_is_noise():
    rate = ps.Rate.fit('step', (10, 60), (11.0, 16.0))
    assert rate.per_unit_s == pytest.approx(0.1)
    assert rate.intercept_s == pytest.approx(10.0)
    assert rate.at(1000) == pytest.approx(110.0)
    flat = ps.Rate.fit('epoch', (1, 41), (10.1, 10.0))
    assert flat.per_unit_s == 0.0 and flat.intercept_s == pytest.approx(10.1)
    with pytest.raises(ValueError, match='must grow'):
        ps.Rate.fit('step', (5, 5), (1.0, 2.0))


def test_a_stage_counts_its_fixed_cost_once_and_every_part_in_full():
    steps = ps.Rate.fit('step', (10, 60), (11.0, 16.0))      # 0.1 s a step, 10 s fixed
    loads = ps.Rate.fit('episode', (3, 9), (7.0, 12.4))      # 0.9 s an episode, 4.3 s fixed
    stage = ps.Stage('vae', '', ((steps, 1000), (loads, 100)), capped=True)
    assert stage.seconds() == pytest.approx(10.0 + 100.0 + 90.0)


def test_the_paper_sizes_are_the_demo_s_paper_counts():
    n = ps.paper_sizes(demo.PAPER)
    assert n['all_episodes'] == 13 * 140
    assert n['training_episodes'] == 11 * 140
    assert n['fitted_episodes'] == 10 * 140      # one training participant judges patience
    assert n['held_out_episodes'] == 2 * 140
    assert n['vae_steps'] == 200 * 2063
    assert n['user_test_episodes'] == 8 * 3 * 7 * 5
    assert ps.collect_rounds(13) == 7 and ps.collect_rounds(12) == 6


def _rates(vae_step_s):
    one = ps.Rate('unit', 1e-4, 5.0, (1, 2), (5.0001, 5.0002))
    rates = dict.fromkeys(('collect', 'read', 'vae_load', 'hppn_robot', 'hppn_human',
                           'hppn_closed_loop', 'hppn_load', 'evaluate', 'cma_generation',
                           'baseline_epoch', 'classical', 'user_test'), one)
    rates['vae_step'] = ps.Rate('Adam step', vae_step_s, 5.0, (1, 2), (5.0, 5.0))
    return rates


def test_the_page_says_whether_the_projection_is_within_the_goal():
    n = ps.paper_sizes(demo.PAPER)
    facts = {'bag_bytes_per_episode': 8.5e6}
    slow = script.stages(_rates(0.1), n)
    page = script.page(slow, facts, n, 'abc', 60.0)
    assert ps.summary(slow)['largest'] == 'vae'
    assert 'not within it' in page and '15.5 GB' in page
    fast = script.stages(_rates(1e-5), n)
    assert ps.summary(fast)['within_goal']
    assert '(within it)' in script.page(fast, facts, n, 'abc', 60.0)
    assert ps.summary(slow)['total_s'] - ps.summary(fast)['total_s'] == \
        pytest.approx(412600 * (0.1 - 1e-5))
