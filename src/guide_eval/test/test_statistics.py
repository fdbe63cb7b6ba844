"""The user test's statistics against hand-worked examples and scipy's own tests."""

import math

import numpy as np
import pytest
from scipy import stats

from guide_eval.statistics import holm, paired, pearson, t_interval, tost, wilcoxon_tost

X = [1.0, 2.0, 3.0, 4.0, 5.0]
Y = [0.0] * 5


def test_a_paired_comparison_by_hand():
    # d = 1..5: mean 3, sd sqrt(2.5), se sqrt(0.5), t = 3 / sqrt(0.5) = 4.2426 on 4 df.
    r = paired(X, Y)
    assert (r.n, r.mean_x, r.mean_y, r.mean_diff) == (5, 3.0, 0.0, 3.0)
    assert r.t == pytest.approx(3 / math.sqrt(0.5))
    assert r.d_z == pytest.approx(3 / math.sqrt(2.5))
    half = 2.7764451051977987 * math.sqrt(0.5)  # t(0.975, 4)
    assert (r.ci_low, r.ci_high) == pytest.approx((3 - half, 3 + half))
    assert r.p_t == pytest.approx(0.013236, abs=1e-6)
    # Exact signed-rank: all five differences positive; two-sided p = 2 / 2^5.
    assert (r.w, r.p_w) == (0.0, pytest.approx(2 / 32))


def test_one_sided_alternatives_halve_or_complement_the_p():
    greater, less = paired(X, Y, 'greater'), paired(X, Y, 'less')
    assert greater.p_t == pytest.approx(paired(X, Y).p_t / 2)
    assert less.p_t == pytest.approx(1 - greater.p_t)
    assert greater.p_w == pytest.approx(1 / 32) and greater.w == 15.0


@pytest.mark.parametrize('alternative', ['two-sided', 'less', 'greater'])
def test_paired_agrees_with_scipy_on_random_samples(alternative):
    rng = np.random.default_rng(7)
    x, y = rng.normal(0.4, 0.2, 8), rng.normal(0.5, 0.2, 8)
    r = paired(x, y, alternative)
    ref = stats.ttest_rel(x, y, alternative=alternative)
    assert (r.t, r.p_t) == pytest.approx((ref.statistic, ref.pvalue))
    ci = stats.ttest_rel(x, y).confidence_interval(0.95)
    assert (r.ci_low, r.ci_high) == pytest.approx((ci.low, ci.high))
    assert r.p_w == pytest.approx(stats.wilcoxon(x - y, alternative=alternative).pvalue)


def test_degenerate_samples_give_nan_tests_not_errors():
    same = paired([1.0, 2.0], [1.0, 2.0])
    assert same.mean_diff == 0.0 and all(math.isnan(v) for v in (same.t, same.p_t, same.p_w))
    one = paired([1.0], [0.0])
    assert one.mean_diff == 1.0 and math.isnan(one.ci_low) and math.isnan(one.p_t)


@pytest.mark.parametrize('x, y, why', [([1.0, 2.0], [1.0], 'one length'),
                                       ([1.0, math.nan], [1.0, 2.0], 'finite'),
                                       ([[1.0]], [[1.0]], '1-D')])
def test_malformed_samples_are_refused(x, y, why):
    with pytest.raises(ValueError, match=why):
        paired(x, y)


def test_an_unknown_alternative_is_refused():
    with pytest.raises(ValueError, match='alternative'):
        paired(X, Y, 'smaller')


def test_holm_on_a_worked_example():
    # Sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1: 0.02, 0.03, 0.06, 0.04 -> monotone 0.06.
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.5, 0.9]) == [1.0, 1.0], 'capped at 1'
    assert holm([]) == []


def test_holm_counts_an_untestable_finding_in_the_family():
    # m stays 3: 0.01 x 3 and 0.04 x 2 (the NaN ranks as p = 1, last).
    adjusted = holm([0.01, math.nan, 0.04])
    assert adjusted[0] == pytest.approx(0.03) and math.isnan(adjusted[1])
    assert adjusted[2] == pytest.approx(0.08)


def test_holm_refuses_values_that_are_not_p_values():
    with pytest.raises(ValueError):
        holm([0.1, 1.2])


def test_tost_is_two_one_sided_t_tests_against_the_margins():
    rng = np.random.default_rng(3)
    x = rng.normal(1.00, 0.03, 10)
    y = x + rng.normal(0.01, 0.02, 10)
    r = tost(x, y, 0.05)
    d = x - y
    low = stats.ttest_1samp(d, -0.05, alternative='greater').pvalue
    high = stats.ttest_1samp(d, 0.05, alternative='less').pvalue
    assert (r.p_lower, r.p_upper, r.p) == pytest.approx((low, high, max(low, high)))
    assert r.p < 0.05 and -0.05 < r.ci90_low < r.ci90_high < 0.05, \
        'equivalent exactly when the 90 % interval lies inside the margins'


def test_tost_does_not_call_a_real_difference_the_same():
    r = tost([1.0, 1.1, 1.2, 1.15], [0.8, 0.85, 0.9, 0.95], 0.05)
    assert r.p > 0.5 and r.ci90_low > 0.05


def test_tost_refuses_a_margin_that_is_not_positive():
    for margin in (0.0, -0.1, math.inf, math.nan):
        with pytest.raises(ValueError, match='margin'):
            tost(X, Y, margin)


def test_the_t_interval_widens_with_confidence():
    low90, high90 = t_interval([1.0, 2.0, 4.0], 0.90)
    low95, high95 = t_interval([1.0, 2.0, 4.0])
    assert low95 < low90 < high90 < high95


def test_tost_reports_the_t_of_each_side():
    d = np.array([0.01, 0.02, -0.01, 0.0, 0.015])
    r = tost(d, np.zeros(5), 0.05)
    se = d.std(ddof=1) / math.sqrt(5)
    assert (r.t_lower, r.t_upper) == pytest.approx(((d.mean() + 0.05) / se,
                                                    (d.mean() - 0.05) / se))


def test_the_wilcoxon_tost_is_two_one_sided_signed_rank_tests():
    rng = np.random.default_rng(4)
    d = rng.normal(0.01, 0.02, 8)
    w, p = wilcoxon_tost(d, np.zeros(8), 0.05)
    low = stats.wilcoxon(d + 0.05, alternative='greater')
    high = stats.wilcoxon(d - 0.05, alternative='less')
    binding = low if low.pvalue >= high.pvalue else high
    assert (w, p) == pytest.approx((binding.statistic, binding.pvalue))
    # All eight shifted differences on the right side: exact p = 1 / 2^8 on each side.
    assert p == pytest.approx(1 / 256)
    _, shifted = wilcoxon_tost(d + 0.1, np.zeros(8), 0.05)
    assert shifted > 0.5


def test_pearson_is_scipys_and_nan_when_undefined():
    x = [0.1, -0.2, 0.05, 0.3, -0.1]
    y = [-0.04, 0.11, 0.0, -0.16, 0.04]
    ref = stats.pearsonr(x, y)
    assert pearson(x, y) == pytest.approx((ref.statistic, ref.pvalue))
    assert pearson(x, y)[0] < -0.95
    assert all(math.isnan(v) for v in pearson([1.0, 2.0], [2.0, 1.0]))
    assert all(math.isnan(v) for v in pearson([1.0, 1.0, 1.0], [2.0, 1.0, 0.0]))


def test_holm_against_a_textbook_example():
    # Holm (1979) style: m = 5; sorted 0.001, 0.012, 0.014, 0.04, 0.6 times 5, 4, 3, 2, 1
    # = 0.005, 0.048, 0.042 -> 0.048 (monotone), 0.08, 0.6: three rejections at 5 %.
    adjusted = holm([0.04, 0.001, 0.6, 0.014, 0.012])
    assert adjusted == pytest.approx([0.08, 0.005, 0.6, 0.048, 0.048])
    assert sum(p < 0.05 for p in adjusted) == 3
