"""The user test's statistics, fixed in code before any result is seen.

The unit of analysis is the participant: each one's mean of a metric under one policy
is paired with the same participant's mean under another (df = n - 1). A comparison
reports its effect first (the mean paired difference, its 95 % t-interval, d_z) and its
tests second (the paired t-test and the Wilcoxon signed-rank test). The paper's findings
form one family, corrected together by Holm's step-down procedure. Sameness is never
read from a large p: it is tested by two one-sided tests (TOST) against a margin stated
before the run.
"""

from dataclasses import asdict, dataclass
import math

import numpy as np
from scipy import stats

CONFIDENCE = 0.95
ALPHA = 0.05
ALTERNATIVES = ('two-sided', 'less', 'greater')


@dataclass(frozen=True)
class Paired:
    """One paired comparison of x against y (differences d = x - y) over n participants."""

    n: int
    mean_x: float
    mean_y: float
    mean_diff: float
    ci_low: float
    ci_high: float
    """Two-sided 95 % t-interval of the mean difference."""
    d_z: float
    """Mean difference over the standard deviation of the differences (ddof 1)."""
    t: float
    p_t: float
    """Paired t-test's p for the alternative asked (mean difference <, > or != 0)."""
    w: float
    p_w: float
    """Wilcoxon signed-rank test's p for the same alternative (exact for small n, no ties)."""
    alternative: str

    def as_dict(self) -> dict:
        return asdict(self)


def _pairs(x, y) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f'paired samples must be two 1-D arrays of one length, not '
                         f'{x.shape} and {y.shape}')
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError('paired samples must be finite')
    return x, y


def t_interval(d, confidence=CONFIDENCE) -> tuple[float, float]:
    """Two-sided t-interval of the mean of d (NaN for fewer than two values)."""
    d = np.asarray(d, dtype=np.float64)
    if len(d) < 2:
        return math.nan, math.nan
    half = stats.t.ppf(0.5 + confidence / 2, len(d) - 1) * d.std(ddof=1) / math.sqrt(len(d))
    return float(d.mean() - half), float(d.mean() + half)


def _wilcoxon(d, alternative) -> tuple[float, float]:
    if len(d) < 2 or not np.any(d != 0):
        return math.nan, math.nan
    res = stats.wilcoxon(d, alternative=alternative)
    return float(res.statistic), float(res.pvalue)


def paired(x, y, alternative='two-sided') -> Paired:
    """Compare x with y, paired by position (participant); see the module docstring.

    alternative: 'less' tests mean(x - y) < 0, 'greater' > 0, 'two-sided' != 0. With
    fewer than two pairs, or differences with no spread, the tests are NaN.
    """
    if alternative not in ALTERNATIVES:
        raise ValueError(f'alternative must be one of {ALTERNATIVES}, not {alternative!r}')
    x, y = _pairs(x, y)
    d = x - y
    n = len(d)
    mean = float(d.mean()) if n else math.nan
    sd = float(d.std(ddof=1)) if n >= 2 else math.nan
    if n >= 2 and sd > 0:
        t = mean / (sd / math.sqrt(n))
        tail = {'two-sided': 2 * stats.t.sf(abs(t), n - 1), 'less': stats.t.cdf(t, n - 1),
                'greater': stats.t.sf(t, n - 1)}[alternative]
        d_z, p_t = mean / sd, float(tail)
    else:
        t = d_z = p_t = math.nan
    w, p_w = _wilcoxon(d, alternative)
    low, high = t_interval(d)
    return Paired(n=n, mean_x=float(x.mean()) if n else math.nan,
                  mean_y=float(y.mean()) if n else math.nan, mean_diff=mean, ci_low=low,
                  ci_high=high, d_z=float(d_z), t=float(t), p_t=p_t, w=w, p_w=p_w,
                  alternative=alternative)


@dataclass(frozen=True)
class Equivalence:
    """TOST of x against y: whether the mean difference lies inside (-margin, +margin)."""

    n: int
    mean_diff: float
    margin: float
    ci90_low: float
    ci90_high: float
    """The 90 % t-interval: inside the margins exactly when TOST rejects at 5 %."""
    p_lower: float
    """p of H0 mean difference <= -margin."""
    p_upper: float
    """p of H0 mean difference >= +margin."""
    p: float
    """max(p_lower, p_upper): the TOST's p."""
    t_lower: float = math.nan
    """t of the test against -margin: (mean + margin) / se."""
    t_upper: float = math.nan
    """t of the test against +margin: (mean - margin) / se."""

    def as_dict(self) -> dict:
        return asdict(self)


def tost(x, y, margin) -> Equivalence:
    """Two one-sided paired t-tests of x - y against -margin and +margin (margin > 0)."""
    if not (math.isfinite(margin) and margin > 0):
        raise ValueError(f'margin must be finite and > 0, not {margin}')
    x, y = _pairs(x, y)
    d = x - y
    n = len(d)
    if n < 2 or not d.std(ddof=1) > 0:
        nan = math.nan
        return Equivalence(n, float(d.mean()) if n else nan, margin, nan, nan, nan, nan, nan)
    se = d.std(ddof=1) / math.sqrt(n)
    p_lower = float(stats.t.sf((d.mean() + margin) / se, n - 1))
    p_upper = float(stats.t.cdf((d.mean() - margin) / se, n - 1))
    low, high = t_interval(d, 1 - 2 * ALPHA)
    return Equivalence(n, float(d.mean()), float(margin), low, high, p_lower, p_upper,
                       max(p_lower, p_upper), float((d.mean() + margin) / se),
                       float((d.mean() - margin) / se))


def wilcoxon_tost(x, y, margin) -> tuple[float, float]:
    """TOST by two one-sided Wilcoxon signed-rank tests of x - y against -margin and +margin.

    Return (W, p) of the binding side (the larger p); NaN where a side has no non-zero
    shifted difference or fewer than two pairs. A check on tost() without its normality.
    """
    if not (math.isfinite(margin) and margin > 0):
        raise ValueError(f'margin must be finite and > 0, not {margin}')
    x, y = _pairs(x, y)
    d = x - y
    lower = _wilcoxon(d + margin, 'greater')
    upper = _wilcoxon(d - margin, 'less')
    if math.isnan(lower[1]) or math.isnan(upper[1]):
        return math.nan, math.nan
    return lower if lower[1] >= upper[1] else upper


def pearson(x, y) -> tuple[float, float]:
    """Return Pearson's r and two-sided p (scipy.stats.pearsonr); NaN: < 3 pairs, no spread."""
    x, y = _pairs(x, y)
    if len(x) < 3 or not (x.std() > 0 and y.std() > 0):
        return math.nan, math.nan
    res = stats.pearsonr(x, y)
    return float(res.statistic), float(res.pvalue)


def holm(p_values) -> list[float]:
    """Holm's step-down adjusted p-values, in the order given (a NaN p stays NaN).

    The k-th smallest of m p-values is multiplied by m - k + 1; the running maximum keeps
    the adjusted values in the order of the raw ones; nothing exceeds 1. A finding that
    could not be tested (NaN) still counts in m, as a p of 1: the family was fixed before
    the results, so a missing test must not loosen the others' correction.
    """
    p = np.asarray(p_values, dtype=np.float64)
    out = np.full(p.shape, math.nan)
    valid = np.flatnonzero(~np.isnan(p))
    if np.any((p[valid] < 0) | (p[valid] > 1)):
        raise ValueError(f'p-values must lie in [0, 1], not {p_values}')
    order = valid[np.argsort(p[valid], kind='stable')]
    m = len(p)
    running = 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p[i]))
        out[i] = running
    return out.tolist()
