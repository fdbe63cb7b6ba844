"""The user test's report: the paper's findings, tables and figures, from the episode records.

Everything here is computed from episodes.json, so a test can recompute any number of the
report from it. The statistics are fixed before the results (guide_eval.statistics and
/work/shared/design/experiment.md): the unit is the participant (their mean of a metric
under one policy, paired with their mean under another, df = n - 1); the paper's findings
are one family, FAMILY, defined below as data with stable ids, each tested one-sided in
the paper's direction (paired t-test, Wilcoxon signed-rank beside it) or, where the paper
says "the same", by two one-sided tests against a margin stated here (FRECHET_MARGIN_M,
SPARC_MARGIN, TIME_MARGIN_SHARE); Holm's correction runs over the family and a finding
holds when its Holm-adjusted t-test p is below ALPHA (and the difference has the paper's
sign). Every pair of policies on every metric is tabulated too, uncorrected, as a
secondary table. The sim-to-real table runs each policy on the HPPN simulator from the
same starts (the first response and the person's start pose of each user-test episode)
along the same paths, beside what the participant model did.

report.md carries no wall-clock time or anything else of the machine: the same episodes
give the same text anywhere (the run's seconds go to timing.json, not here).
"""

from dataclasses import dataclass
from itertools import combinations
import json
import math
import pathlib

import numpy as np

from guide_common import paper
from guide_common.robot_description import FOOTPRINT_RADIUS_M
from guide_eval import statistics
from guide_policy.rewards import FORCE_WEIGHT

METRICS = (('time_s', 'completion time (s)'), ('frechet_m', 'Fréchet distance (m)'),
           ('sparc', 'SPARC'))
SLOWDOWN = ('slowdown_steps', 'steps slowing before the stop')
COMFORT = (('peak_force_n', 'peak pull (N)'), ('rms_force_n', 'RMS pull (N)'),
           ('force_rate_rms_nps', 'RMS rate of change of the pull (N/s)'),
           ('sparc_world', "SPARC at the world's 20 Hz"),
           ('closest_m', 'closest approach guided (m)'),
           ('closest_after_stop_m', 'closest approach after the stop (m)'),
           ('contacts', 'contacts (steps)'), ('contacts_after_stop', 'contacts after the stop '
                                                                    '(steps)'))
"""What the person feels (user_test.WorldSensors.comfort), beside SPARC in every report:
the hand's pull on the handle, and the person against the robot's body."""
PREMATURE_M = 1.0
"""An episode that ends with more of its goal path than this still ahead of the person, m,
stopped early: "stopped by the policy" counts it as a stop all the same."""
ALPHA = statistics.ALPHA
FOOTPRINT_TEXT = f"robot's {FOOTPRINT_RADIUS_M * 2:g} m disc"
FRECHET_MARGIN_M = 0.05
"""Equivalence margin of a Fréchet distance difference, m (stated before any run)."""
SPARC_MARGIN = 0.1
"""Equivalence margin of a SPARC difference (SPARC of these 4 m walks lies near -2.4)."""
TIME_MARGIN_SHARE = 0.10
"""Equivalence margin of a completion-time difference: this share of the baseline's mean."""
SLOWDOWN_SHARE = 0.9
"""The robot is slowing while its smoothed speed stays below this share of its cruise."""
SMOOTH_STEPS = 3
"""Width of the centred moving mean the robot's speed is smoothed with, steps."""
LAST_STEPS = 20
"""Steps before the stop that Fig. 11c shows."""


@dataclass(frozen=True)
class Finding:
    """One of the paper's findings as a test: metric of policy a against policy b.

    kind 'difference': one-sided paired tests of mean(a - b) in `alternative`'s direction
    ('less' or 'greater'). kind 'equivalence': TOST of a - b against +-margin, the margin
    absolute (`margin`) or a share of b's mean (`margin_share`). kind 'noninferiority':
    the one-sided paired test that mean(a - b) is below +margin (a is not worse than b by
    margin or more, lower being better); its row's ci90 is the interval whose upper end
    matches the test (below the margin when it holds), its t and d_z of (a - margin) - b.
    """

    id: str
    finding: str
    kind: str
    metric: str
    a: str
    b: str
    paper: str
    alternative: str = 'two-sided'
    margin: float | None = None
    margin_share: float | None = None


FAMILY = (
    Finding('frechet_g_only_below_baseline', "G Only's path error below the baseline's",
            'difference', 'frechet_m', 'g_only', 'baseline', 't = 9.931, p < 0.001', 'less'),
    Finding('frechet_g_plus_h_below_baseline', "G + H's path error below the baseline's",
            'difference', 'frechet_m', 'g_plus_h', 'baseline', 't = 8.478, p < 0.001', 'less'),
    Finding('frechet_g_only_same_as_g_plus_h',
            f'G Only and G + H path errors the same (within ±{FRECHET_MARGIN_M} m)',
            'equivalence', 'frechet_m', 'g_only', 'g_plus_h', 'not different, p = 0.216',
            margin=FRECHET_MARGIN_M),
    Finding('sparc_g_plus_h_above_g_only', 'G + H smoother than G Only (SPARC closer to 0)',
            'difference', 'sparc', 'g_plus_h', 'g_only', 't = 8.236, p < 0.001', 'greater'),
    Finding('sparc_g_plus_h_above_baseline', 'G + H smoother than the baseline (SPARC closer '
            'to 0)', 'difference', 'sparc', 'g_plus_h', 'baseline', 't = 12.975', 'greater'),
    Finding('sparc_g_only_same_as_baseline',
            f'G Only and the baseline equally smooth (SPARC within ±{SPARC_MARGIN})',
            'equivalence', 'sparc', 'g_only', 'baseline', 'not different, p = 0.066',
            margin=SPARC_MARGIN),
    Finding('time_g_only_same_as_baseline', f"G Only's completion time the baseline's (within "
            f'±{TIME_MARGIN_SHARE:.0%} of its mean)', 'equivalence', 'time_s', 'g_only',
            'baseline', 'similar completion times', margin_share=TIME_MARGIN_SHARE),
    Finding('time_g_plus_h_same_as_baseline', f"G + H's completion time the baseline's (within "
            f'±{TIME_MARGIN_SHARE:.0%} of its mean)', 'equivalence', 'time_s', 'g_plus_h',
            'baseline', 'similar completion times', margin_share=TIME_MARGIN_SHARE),
    Finding('slowdown_g_plus_h_earlier', 'G + H starts slowing earlier before the stop than '
            'G Only', 'difference', 'slowdown_steps', 'g_plus_h', 'g_only',
            '12-14 steps against 8-10', 'greater'),
    Finding('slowdown_g_plus_h_earlier_than_baseline', 'G + H starts slowing earlier before '
            'the stop than the baseline', 'difference', 'slowdown_steps', 'g_plus_h',
            'baseline', '12-14 steps against 8-10', 'greater'),
)
"""The paper's findings, one family under Holm's correction; ids are stable."""

LEARNING = (
    Finding('frechet_g_only_vs_classical', "G Only's path error against the classical "
            "guide's", 'difference', 'frechet_m', 'g_only', 'classical', '(not in the paper)'),
    Finding('frechet_g_plus_h_vs_classical', "G + H's path error against the classical "
            "guide's", 'difference', 'frechet_m', 'g_plus_h', 'classical', '(not in the paper)'),
    Finding('sparc_g_only_vs_classical', "G Only's smoothness (SPARC) against the classical "
            "guide's", 'difference', 'sparc', 'g_only', 'classical', '(not in the paper)'),
    Finding('sparc_g_plus_h_vs_classical', "G + H's smoothness (SPARC) against the classical "
            "guide's", 'difference', 'sparc', 'g_plus_h', 'classical', '(not in the paper)'),
)
"""What learning (the HPPN and CMA-ES) buys over the classical guide (guide_policy.classical):
a second family, its own Holm correction, two-sided (either way is a result), fixed before
any run had the classical guide in it."""

FORCE = (
    Finding('rms_force_g_plus_f_below_g_only', "G + F's RMS pull below G Only's",
            'difference', 'rms_force_n', 'g_plus_f', 'g_only', '(not in the paper)', 'less'),
    Finding('peak_force_g_plus_f_below_g_only', "G + F's peak pull below G Only's",
            'difference', 'peak_force_n', 'g_plus_f', 'g_only', '(not in the paper)', 'less'),
    Finding('force_rate_g_plus_f_below_g_only', "G + F's pull changes slower than G Only's "
            '(RMS rate)', 'difference', 'force_rate_rms_nps', 'g_plus_f', 'g_only',
            '(not in the paper)', 'less'),
    Finding('frechet_g_plus_f_same_as_g_only',
            f'G + F and G Only path errors the same (within ±{FRECHET_MARGIN_M} m)',
            'equivalence', 'frechet_m', 'g_plus_f', 'g_only', '(not in the paper)',
            margin=FRECHET_MARGIN_M),
    Finding('frechet_g_plus_f_below_baseline', "G + F's path error below the baseline's",
            'difference', 'frechet_m', 'g_plus_f', 'baseline', '(not in the paper)', 'less'),
)
"""What the force reward (G + F, the paper's future work; guide_policy.rewards) buys: a
third family, its own Holm correction, one-sided where a direction is claimed, fixed
before any run had G + F in it. The pull is measured in the world (the hand on the
handle at 20 Hz), not in the HPPN simulator G + F was trained on."""


def slowdown_steps(robot_speed, share=SLOWDOWN_SHARE, smooth=SMOOTH_STEPS):
    """How many steps before the stop the robot has been slowing: the paper's slow-down.

    robot_speed: the robot's speed per 250 ms step up to the stop (its last value is the
    last step the robot moved). Cruise: the median speed of the episode's middle half.
    The speed is smoothed by a centred moving mean over `smooth` steps (the window shrinks
    at the ends), so one noisy step neither starts nor ends a slow-down. The measure is
    the length of the final run of steps whose smoothed speed stays below share x cruise:
    0 for a robot that stops from cruise, 6 for one that slows over its last 6 steps.
    NaN for fewer than 4 steps.
    """
    v = np.asarray(robot_speed, dtype=np.float64)
    if len(v) < 4:
        return math.nan
    cruise = np.median(v[len(v) // 4:3 * len(v) // 4])
    half = smooth // 2
    kernel = np.ones(smooth)
    counts = np.convolve(np.ones(len(v)), kernel)[half:half + len(v)]
    smoothed = np.convolve(v, kernel)[half:half + len(v)] / counts
    above = np.flatnonzero(smoothed >= share * cruise)
    return float(len(v) - 1 - above[-1]) if len(above) else float(len(v))


def metric_value(episode, metric):
    """Return the episode's value of a metric (slowdown_steps: only if it ended by a stop).

    A comfort measure an older episode record lacks is NaN (left out of the means).
    """
    if metric == SLOWDOWN[0]:
        return slowdown_steps(episode['robot_speed_mps']) if episode['stopped'] else math.nan
    return float(episode.get(metric, math.nan))


def participant_means(episodes, policy, metric):
    """Return {participant: mean of metric over their episodes under policy} (NaNs left out)."""
    by = {}
    for e in episodes:
        if e['policy'] == policy:
            value = metric_value(e, metric)
            if math.isfinite(value):
                by.setdefault(e['participant'], []).append(value)
    return {p: float(np.mean(v)) for p, v in sorted(by.items())}


def paired_means(episodes, a, b, metric):
    """Return (participants, a's means, b's means) over the participants both policies have."""
    ma, mb = participant_means(episodes, a, metric), participant_means(episodes, b, metric)
    common = sorted(set(ma) & set(mb))
    return common, np.array([ma[p] for p in common]), np.array([mb[p] for p in common])


def _difference(x, y, alternative):
    r = statistics.paired(x, y, alternative)
    return {'n': r.n, 'mean_a': r.mean_x, 'mean_b': r.mean_y, 'mean_diff': r.mean_diff,
            'ci': [r.ci_low, r.ci_high], 'd_z': r.d_z, 't': r.t, 'p_t': r.p_t, 'w': r.w,
            'p_w': r.p_w, 'alternative': alternative}


def _equivalence(x, y, margin):
    row = _difference(x, y, 'two-sided')
    row['p_difference'] = row['p_t']
    if not (margin is not None and math.isfinite(margin) and margin > 0):
        return row | {'margin': margin, 'ci90': [math.nan, math.nan], 't': math.nan,
                      'p_t': math.nan, 'w': math.nan, 'p_w': math.nan}
    e = statistics.tost(x, y, margin)
    w, p_w = statistics.wilcoxon_tost(x, y, margin)
    t = e.t_lower if e.p_lower >= e.p_upper else e.t_upper
    return row | {'margin': margin, 'ci90': [e.ci90_low, e.ci90_high], 't': t, 'p_t': e.p,
                  'w': w, 'p_w': p_w, 'alternative': 'equivalence'}


def evaluate(spec, episodes):
    """One finding's numbers before the correction (holds and p_holm come with the family)."""
    common, x, y = paired_means(episodes, spec.a, spec.b, spec.metric)
    row = {'id': spec.id, 'finding': spec.finding, 'kind': spec.kind, 'metric': spec.metric,
           'a': spec.a, 'b': spec.b, 'paper': spec.paper, 'participants': common}
    if spec.kind == 'difference':
        return row | _difference(x, y, spec.alternative)
    if spec.kind == 'noninferiority':
        shifted = _difference(x - spec.margin, y, 'less')
        d = x - y
        if len(d) > 1 and np.all(d == d[0]):
            # Differences without spread (a policy identical to the other on every
            # participant): the t-test's limit, certain either way.
            shifted |= {'p_t': 0.0 if d[0] < spec.margin else 1.0, 'identical': True}
        plain = _difference(x, y, 'two-sided')
        ci90 = (list(statistics.t_interval(x - y, 0.90)) if len(x) > 1
                else [math.nan, math.nan])
        return row | shifted | {'mean_a': plain['mean_a'], 'mean_diff': plain['mean_diff'],
                                'ci': plain['ci'], 'ci90': ci90, 'margin': spec.margin,
                                'alternative': 'noninferiority'}
    margin = spec.margin
    if spec.margin_share is not None:
        margin = spec.margin_share * float(np.mean(y)) if len(y) else math.nan
    return row | _equivalence(x, y, margin) | ({'margin_share': spec.margin_share}
                                               if spec.margin_share is not None else {})


def _holds(row):
    if not row['p_holm'] < ALPHA:
        return False
    if row['kind'] in ('equivalence', 'noninferiority') or row['alternative'] == 'two-sided':
        return True
    return bool(row['mean_diff'] < 0 if row['alternative'] == 'less' else row['mean_diff'] > 0)


def evaluate_family(episodes, policies, family=FAMILY):
    """Every finding whose two policies the run has, Holm-corrected together."""
    rows = [evaluate(spec, episodes) for spec in family
            if spec.a in policies and spec.b in policies]
    for row, p_holm in zip(rows, statistics.holm([r['p_t'] for r in rows])):
        row['p_holm'] = p_holm
        row['holds'] = _holds(row)
    return rows


def pairwise(episodes, policies, metrics=None):
    """Every pair of policies on every metric, two-sided, NOT corrected (secondary)."""
    rows = []
    for metric in metrics or [m for m, _ in METRICS] + [SLOWDOWN[0]]:
        for a, b in combinations(policies, 2):
            _, x, y = paired_means(episodes, a, b, metric)
            rows.append({'metric': metric, 'a': a, 'b': b} | _difference(x, y, 'two-sided'))
    return rows


def has_comfort(record) -> bool:
    """Whether an episode record or a policy's summary carries the comfort measures."""
    return COMFORT[0][0] in record


def comfort_summary(eps):
    """Return each comfort measure's mean and sd, the wall and contact shares of episodes.

    {} when the records predate the comfort measures.
    """
    if not eps or not has_comfort(eps[0]):
        return {}
    return {'handle_at_wall_share': float(np.mean([e['handle_at_wall'] for e in eps])),
            'contact_share': float(np.mean([e['contacts'] + e['contacts_after_stop'] > 0
                                            for e in eps])),
            **{m: _mean_sd([metric_value(e, m) for e in eps]) for m, _ in COMFORT}}


def _mean_sd(values):
    """Mean and sd of the finite values (NaN: a measure an episode has not), NaN if none."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    return {'mean': float(v.mean()) if len(v) else math.nan,
            'std': float(v.std()) if len(v) else math.nan}


def summary(episodes, policies):
    """Per policy: episodes, stopped share, mean and sd over episodes of each metric."""
    out = {}
    for pol in policies:
        eps = [e for e in episodes if e['policy'] == pol]
        slow = [v for v in (metric_value(e, SLOWDOWN[0]) for e in eps) if math.isfinite(v)]
        out[pol] = {'episodes': len(eps), **comfort_summary(eps),
                    'stopped_share': float(np.mean([e['stopped'] for e in eps])),
                    'premature_share': float(np.mean([premature(e) for e in eps])),
                    'ended_by': {r: sum(e.get('stop_reason') == r for e in eps)
                                 for r in sorted({e.get('stop_reason', '') for e in eps})},
                    **{m: {'mean': float(np.nanmean([e[m] for e in eps])),
                           'std': float(np.nanstd([e[m] for e in eps]))} for m, _ in METRICS},
                    SLOWDOWN[0]: {'mean': float(np.mean(slow)) if slow else math.nan,
                                  'std': float(np.std(slow)) if slow else math.nan}}
    return out


def path_left_m(human_xy, goal_xy):
    """Return the goal path still ahead of the person at the episode's end, m.

    The goal's length less the arc length of its point nearest the person's last
    position (0 at or past the end).
    """
    goal = np.asarray(goal_xy, dtype=np.float64)
    last = np.asarray(human_xy, dtype=np.float64)[-1]
    seg = np.diff(goal, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    if not len(seg) or seg_len.sum() == 0:
        return 0.0
    along = np.clip(((last - goal[:-1]) * seg).sum(axis=1) / np.where(seg_len > 0, seg_len ** 2,
                                                                      1.0), 0.0, 1.0)
    nearest = goal[:-1] + along[:, None] * seg
    k = int(np.argmin(np.hypot(*(nearest - last).T)))
    return float(seg_len.sum() - (seg_len[:k].sum() + along[k] * seg_len[k]))


def premature(episode, left_m=PREMATURE_M):
    """Whether an episode ended by a stop with more than left_m of its goal still ahead."""
    return bool(episode['stopped']) and path_left_m(episode['human_xy'],
                                                    episode['goal_xy']) > left_m


def own_stop_share(policy_summary):
    """Share of a policy's episodes ended by its own stop output (not the goal's end or a cap)."""
    n = policy_summary['episodes']
    return policy_summary['ended_by'].get('policy', 0) / n if n else math.nan


def path_order(paths):
    """Order path names so that each one stands beside its mirror (NAME, NAME_mirror)."""
    paths = list(paths)
    out = []
    for p in paths:
        if p.endswith('_mirror') and p[:-len('_mirror')] in paths:
            continue
        out.append(p)
        if p + '_mirror' in paths:
            out.append(p + '_mirror')
    return out


def per_path(episodes, policies, paths):
    """{policy: {path: episodes, mean Fréchet, SPARC, time, stopped share}}, mirrors adjacent."""
    table = {}
    for pol in policies:
        table[pol] = {}
        for path in path_order(paths):
            eps = [e for e in episodes if e['policy'] == pol and e['path'] == path]
            if not eps:
                continue
            table[pol][path] = {'episodes': len(eps),
                                **{m: float(np.mean([e[m] for e in eps])) for m, _ in METRICS},
                                'stopped_share': float(np.mean([e['stopped'] for e in eps]))}
    return table


def signed_lateral(points_xy, line_xy):
    """Signed distance of each point from a polyline, m (+ left of its direction of travel).

    The nearest point of the polyline, its first and last segments extended as lines, so a
    point past either end is measured across the path, not to the end point.
    """
    p = np.asarray(points_xy, dtype=np.float64)[:, None, :]
    line = np.asarray(line_xy, dtype=np.float64)
    q0, seg = line[:-1][None], np.diff(line, axis=0)[None]
    length2 = np.sum(seg ** 2, axis=-1)
    t = np.sum((p - q0) * seg, axis=-1) / np.where(length2 > 0, length2, 1.0)
    lo, hi = np.zeros(seg.shape[1]), np.ones(seg.shape[1])
    lo[0], hi[-1] = -np.inf, np.inf
    rel = p - (q0 + np.clip(t, lo, hi)[..., None] * seg)
    dist = np.hypot(rel[..., 0], rel[..., 1])
    k = np.argmin(dist, axis=1)
    rows = np.arange(len(k))
    cross = seg[0, k, 0] * rel[rows, k, 1] - seg[0, k, 1] * rel[rows, k, 0]
    return np.sign(cross) * dist[rows, k]


def person_offset_from_robot(human_xy, robot_xy, min_step_m=0.01):
    """Return the person's mean lateral position in the robot's frame, m (+ left of it).

    The robot's heading over each step is the direction it moved (steps under min_step_m
    are left out); the person's position at the step's start is measured across it.
    """
    h, r = np.asarray(human_xy, dtype=np.float64), np.asarray(robot_xy, dtype=np.float64)
    step = np.diff(r, axis=0)
    norm = np.hypot(step[:, 0], step[:, 1])
    moved = norm > min_step_m
    if not np.any(moved):
        return math.nan
    u = step[moved] / norm[moved, None]
    rel = h[:-1][moved] - r[:-1][moved]
    return float(np.mean(u[:, 0] * rel[:, 1] - u[:, 1] * rel[:, 0]))


LATERAL_BIAS = ("the person's lateral offset from the robot at the episode's start, standing "
                "behind it (+ left of the robot; the true pose), mean over all their episodes")
LATERAL_DEVIATION = ("the robot's mean signed lateral deviation from the goal path (+ left "
                     "of the goal), over the participant's episodes under the policy")


def lateral_bias(episodes):
    """{participant: mean over their episodes of the lateral offset at the start, m}.

    Taken from the stance before the robot moves, apart from the guided paths that give
    the deviation it is plotted against (a robot swerve the person does not follow would
    otherwise enter both with opposite signs). person_offset_from_robot, the offset while
    walking, is reported beside it.
    """
    by = {}
    for e in episodes:
        value = float(e['start_relative_pose'][1])
        if math.isfinite(value):
            by.setdefault(e['participant'], []).append(value)
    return {p: float(np.mean(v)) for p, v in sorted(by.items())}


def lateral_strategy(episodes, policies):
    """Per policy: the robot's lateral deviation against each participant's lateral bias.

    Per participant x = lateral_bias, y = the robot's mean signed_lateral from the goal
    (Fig. 11a/b); the least-squares line y = slope x + intercept, Pearson's r and p. A guide
    that cancels the bias leads on the person's other side: a negative slope.
    """
    bias = lateral_bias(episodes)
    out = {}
    for pol in policies:
        by = {}
        for e in episodes:
            if e['policy'] == pol and e['participant'] in bias:
                dev = signed_lateral(e['robot_xy'], e['goal_xy'])
                by.setdefault(e['participant'], []).append(float(np.mean(dev)))
        people = sorted(by)
        x = np.array([bias[p] for p in people])
        y = np.array([np.mean(by[p]) for p in people])
        r, p_value = statistics.pearson(x, y)
        slope = intercept = math.nan
        if len(x) >= 2 and x.std() > 0:
            slope, intercept = (float(c) for c in np.polyfit(x, y, 1))
        out[pol] = {'n': len(people), 'r': r, 'p': p_value, 'slope': slope,
                    'intercept': intercept, 'participants': people, 'bias_m': x.tolist(),
                    'deviation_m': y.tolist()}
    return out


def _bias_against_traits(episodes, traits):
    bias = lateral_bias(episodes)
    trait = {t['participant_id']: t['lateral_offset_m'] for t in traits or []
             if 'participant_id' in t and 'lateral_offset_m' in t}
    people = sorted(set(bias) & set(trait))
    r, p = statistics.pearson([bias[q] for q in people], [trait[q] for q in people])
    walking = {}
    for e in episodes:
        value = person_offset_from_robot(e['human_xy'], e['robot_xy'])
        if math.isfinite(value):
            walking.setdefault(e['participant'], []).append(value)
    return {'measure': LATERAL_BIAS, 'deviation': LATERAL_DEVIATION, 'bias_m': bias,
            'walking_offset_m': {q: float(np.mean(v)) for q, v in sorted(walking.items())},
            'trait_lateral_offset_m': {q: trait[q] for q in people},
            'r_with_trait': r, 'p_with_trait': p}


def sim_to_real(episodes, policies, hppn, policy_paths):
    """Each policy on the HPPN simulator from the user test's own starts and paths.

    Under the controller's rules (StopAtEnd: the goal's end stops it), as the user test ran.
    """
    from guide_hppn import checkpoint
    from guide_hppn.hppn_numpy import NumpyHppn
    from guide_policy import goal_paths
    from guide_policy.controller import StopAtEnd
    from guide_policy.policy import load_policy
    from guide_policy.simulate import StartBank, run_guide

    hppn_ckpt = checkpoint.load_raw(hppn, 'hppn')
    model = NumpyHppn(hppn_ckpt)
    goals = goal_paths.user_test_paths()
    table = {}
    for pol in [p for p in policies if p in policy_paths]:
        eps = [e for e in episodes if e['policy'] == pol]
        bank = StartBank(np.array([e['start_response'] for e in eps]),
                         np.array([e['start_relative_pose'] for e in eps]),
                         [(e['participant'], e['path']) for e in eps])
        guide = StopAtEnd(load_policy(policy_paths[pol], hppn_ckpt))
        scores, _, _ = run_guide(model, bank, guide,
                                 np.stack([goals[e['path']] for e in eps]), np.arange(len(eps)))
        table[pol] = {
            'hppn': {'time_s': float(scores.time_s.mean()),
                     'frechet_m': float(scores.frechet_m.mean()),
                     'sparc': float(scores.sparc.mean()),
                     'stopped_share': float(scores.stopped.mean())},
            'participants': {m: float(np.mean([e[m] for e in eps]))
                             for m in ('time_s', 'frechet_m', 'sparc')} |
            {'stopped_share': float(np.mean([e['stopped'] for e in eps]))}}
    return table


def run_policies(result):
    """Return the run's policies in facts['policies'] order (colours key on this index)."""
    facts, episodes = result['facts'], result['episodes']
    named = list(facts.get('policies') or [])
    return named + sorted({e['policy'] for e in episodes} - set(named))


def build_report(result, hppn=None, vae=None, policy_paths=None):
    """Return the report's dict (no figures) from the user test's result."""
    episodes, facts = result['episodes'], result['facts']
    policies = run_policies(result)
    paths = facts.get('paths') or sorted({e['path'] for e in episodes})
    summ = summary(episodes, policies)
    report = {'facts': facts, 'policies': policies, 'summary': summ,
              'findings': evaluate_family(episodes, policies),
              'learning': evaluate_family(episodes, policies, LEARNING),
              'force': evaluate_family(episodes, policies, FORCE)
              if episodes and has_comfort(episodes[0]) else [],
              'pairwise_uncorrected': pairwise(episodes, policies),
              'comfort': pairwise(episodes, policies, [m for m, _ in COMFORT])
              if episodes and has_comfort(episodes[0]) else [],
              'per_path': per_path(episodes, policies, paths),
              'slowdown_steps': {p: summ[p][SLOWDOWN[0]]['mean'] for p in policies},
              'lateral_bias': _bias_against_traits(episodes, facts.get('traits')),
              'lateral_strategy': lateral_strategy(episodes, policies)}
    if hppn is not None and policy_paths:
        report['sim_to_real'] = sim_to_real(episodes, policies, hppn, policy_paths)
    if vae is not None:
        from guide_eval.user_test import latent_agreement

        report['depth_resolution'] = latent_agreement(
            vae, facts.get('population', 'development'), facts.get('run', 0))
    return report


def write_report(result, out_dir, hppn=None, vae=None, policy_paths=None):
    """Write report.md, report.json and the figures into out_dir; return the report's path."""
    from guide_eval.figures import write_figures

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = build_report(result, hppn, vae, policy_paths)
    report['figures'] = write_figures(out, result['episodes'], report['policies'], report,
                                      policy_paths or {})
    (out / 'report.json').write_text(json.dumps(report, indent=1))
    (out / 'report.md').write_text(markdown(report))
    return out / 'report.md'


def _num(value, digits=3):
    return 'n/a' if value is None or not math.isfinite(value) else f'{value:.{digits}f}'


def _p(value):
    if value is None or not math.isfinite(value):
        return 'n/a'
    return '< 0.001' if value < 0.001 else f'{value:.3f}'


def _p_is(value):
    """'p < 0.001' or 'p = 0.123' (or 'p n/a') for a sentence."""
    text = _p(value)
    return f'p {text}' if text.startswith('<') else f'p = {text}'


def _header(report):
    f = report['facts']
    n = sum(s['episodes'] for s in report['summary'].values())
    lines = ['# User test on simulated participants', '',
             f'{len(f["participants"])} held-out participants ({", ".join(f["participants"])}; '
             f'drawn from their own seed stream, in no training data), {len(f["paths"])} goal '
             f'paths, {f["trials"]} trials per policy and path, seeded random order; {n} '
             f'episodes. {_depth_text(f)}', '',
             '## Per policy (mean ± sd over episodes)', '',
             "| policy | episodes | stopped (policy or goal's end) | by its own stop | "
             f'stopped with > {PREMATURE_M:g} m left | ' +
             ' | '.join(name for _, name in (*METRICS, SLOWDOWN)) + ' |', '| --- |' + ' --- |' * 8]
    for pol, s in report['summary'].items():
        lines.append(f'| {pol} | {s["episodes"]} | {s["stopped_share"]:.0%} | '
                     f'{own_stop_share(s):.0%} | {s["premature_share"]:.0%} | ' + ' | '.join(
            f'{_num(s[m]["mean"])} ± {_num(s[m]["std"])}' for m, _ in (*METRICS, SLOWDOWN))
            + ' |')
    return lines


def _findings_section(report, key='findings', title="## The paper's findings (one family, "
                                                         'Holm-corrected)', intro=None):
    intro = intro or ('Effect first: the mean over participants of the paired difference '
                      "a − b and its 95 % t-interval, d_z; then the tests in the paper's "
                      'direction (equivalence: two one-sided tests against the margin), the '
                      "Wilcoxon signed-rank test beside the t-test, and the t-test's p after "
                      "Holm's correction over the family. "
                      f'Slow-down: {SLOWDOWN[1]} (report.slowdown_steps).')
    lines = ['', title, '', intro, '',
             '| id | a − b | 95 % CI | d_z | n | margin | t | p (t) | W | p (W) | p Holm | '
             'holds | paper |', '| --- |' + ' --- |' * 12]
    for r in report[key]:
        margin = f'±{_num(r["margin"])}' if r['kind'] == 'equivalence' else ''
        lines.append(f'| {r["id"]} | {_num(r["mean_diff"])} | [{_num(r["ci"][0])}, '
                     f'{_num(r["ci"][1])}] | {_num(r["d_z"], 2)} | {r["n"]} | {margin} | '
                     f'{_num(r["t"], 2)} | {_p(r["p_t"])} | {_num(r["w"], 1)} | '
                     f'{_p(r["p_w"])} | {_p(r["p_holm"])} | {"yes" if r["holds"] else "no"} | '
                     f'{r["paper"]} |')
    lines.append('')
    for r in report[key]:
        line = (f'- {r["id"]}: {"holds" if r["holds"] else "does not hold"}: {r["finding"]} '
                f'({r["metric"]}: {r["a"]} {_num(r["mean_a"])} vs {r["b"]} {_num(r["mean_b"])}')
        if r['kind'] == 'equivalence':
            line += (f'; 90 % CI [{_num(r["ci90"][0])}, {_num(r["ci90"][1])}] against '
                     f'±{_num(r["margin"])}; the paired t-test for a difference: '
                     f'{_p_is(r["p_difference"])}, uncorrected')
        lines.append(line + ')')
    return lines


LOWER_IS_BETTER = {'frechet_m': True, 'sparc': False, 'time_s': True}
"""Which way each metric improves (SPARC: closer to 0 is smoother)."""


def learning_line(r):
    """One sentence of what learning bought on a LEARNING finding, whichever way it went."""
    better = (r['mean_diff'] < 0) == LOWER_IS_BETTER[r['metric']]
    what = {'frechet_m': 'path error', 'sparc': 'smoothness (SPARC)'}[r['metric']]
    name = {'g_only': 'G Only', 'g_plus_h': 'G + H', 'g_plus_f': 'G + F'}.get(r['a'], r['a'])
    if r['holds']:
        verdict = f'learning {"improves" if better else "worsens"} the {what}'
    else:
        verdict = f'no difference in {what} shown'
    return (f'- {r["id"]}: {verdict}: {name} − classical = {_num(r["mean_diff"])} (95 % CI '
            f'[{_num(r["ci"][0])}, {_num(r["ci"][1])}], n {r["n"]}; {name} '
            f'{_num(r["mean_a"])}, classical {_num(r["mean_b"])}), Holm {_p_is(r["p_holm"])}')


def _learning_section(report):
    lines = ['', '## What learning buys over the classical guide (own family, Holm-corrected, '
             'two-sided)', '',
             'The classical guide learns nothing: pure pursuit on odometry, the person from the '
             "depth image (guide_policy.classical). Effect first, as above; a finding 'shows' "
             "a difference when its Holm-adjusted t-test p is below "
             f'{ALPHA}, whichever way it goes.', '',
             '| id | a − b | 95 % CI | d_z | n | t | p (t) | W | p (W) | p Holm |',
             '| --- |' + ' --- |' * 9]
    for r in report['learning']:
        lines.append(f'| {r["id"]} | {_num(r["mean_diff"])} | [{_num(r["ci"][0])}, '
                     f'{_num(r["ci"][1])}] | {_num(r["d_z"], 2)} | {r["n"]} | '
                     f'{_num(r["t"], 2)} | {_p(r["p_t"])} | {_num(r["w"], 1)} | '
                     f'{_p(r["p_w"])} | {_p(r["p_holm"])} |')
    return lines + [''] + [learning_line(r) for r in report['learning']]


def _comfort_section(report):
    rows = [(pol, s) for pol, s in report['summary'].items() if has_comfort(s)]
    lines = ['', '## Comfort as the person feels it (mean ± sd over episodes)', '',
             "The hand's pull on the handle at the world's 20 Hz, the handle at its "
             "workspace's wall, and the person against the robot's body (closest approach "
             "of the two centres; contacts: control steps with the torso touching the "
             f'{FOOTPRINT_TEXT}), while guided and over the '
             f'{report["facts"].get("post_stop_s", math.nan):g} s after the stop.',
             '', '| policy | handle at its wall | with a contact | ' + ' | '.join(
                 name for _, name in COMFORT) + ' |', '| --- |' + ' --- |' * (2 + len(COMFORT))]
    for pol, s in rows:
        lines.append(f'| {pol} | {s["handle_at_wall_share"]:.0%} | {s["contact_share"]:.0%} | '
                     + ' | '.join(f'{_num(s[m]["mean"], 2)} ± {_num(s[m]["std"], 2)}'
                                  for m, _ in COMFORT) + ' |')
    return lines + ['', 'Paired t-tests over participants (two-sided, uncorrected):', ''] + \
        _paired_table(report['comfort'], 'measure')


def _paired_table(rows, first='metric'):
    """Return the table of pairwise rows (pairwise()): one line per metric and pair."""
    lines = [f'| {first} | a | b | n | a − b | 95 % CI | d_z | t | p (t) | p (W) |',
             '| --- |' + ' --- |' * 9]
    for r in rows:
        lines.append(f'| {r["metric"]} | {r["a"]} | {r["b"]} | {r["n"]} | '
                     f'{_num(r["mean_diff"])} | [{_num(r["ci"][0])}, {_num(r["ci"][1])}] | '
                     f'{_num(r["d_z"], 2)} | {_num(r["t"], 2)} | {_p(r["p_t"])} | '
                     f'{_p(r["p_w"])} |')
    return lines


def _pairwise_section(report):
    return ['', '## Paired t-tests over participants, all pairs (two-sided, uncorrected; '
            'secondary)', ''] + _paired_table(report['pairwise_uncorrected'])


def _per_path_section(report):
    table, policies = report['per_path'], report['policies']
    paths = path_order(report['facts'].get('paths') or [])
    paths = [p for p in paths if any(p in table[pol] for pol in policies)]
    lines = ['', '## Per path (mean over episodes; each path beside its mirror)']
    for key, name, fmt in (('frechet_m', 'Fréchet distance (m)', _num),
                           ('sparc', 'SPARC', _num), ('time_s', 'completion time (s)',
                                                      lambda v: _num(v, 2)),
                           ('stopped_share', "stopped (policy or goal's end)",
                            lambda v: f'{v:.0%}')):
        lines += ['', f'{name}:', '', '| path | ' + ' | '.join(policies) + ' |',
                  '| --- |' + ' --- |' * len(policies)]
        for path in paths:
            cells = [fmt(table[pol][path][key]) if path in table[pol] else '' for pol in policies]
            lines.append(f'| {path} | ' + ' | '.join(cells) + ' |')
    return lines


def _lateral_section(report):
    bias = report['lateral_bias']
    lines = ['', '## Lateral strategy (Fig. 11a/b)', '',
             f'x: {bias["measure"]}; y: {bias["deviation"]}. Least-squares line and Pearson r '
             'over participants. Slope 0: the robot ignores the bias; slope -1: it runs on the '
             "person's other side by as much as they are off, so they walk on the goal. The "
             "measured bias against the participants' lateral_offset_m trait: r = "
             f'{_num(bias["r_with_trait"], 2)}, {_p_is(bias["p_with_trait"])}.', '',
             '| policy | n | slope | intercept (m) | r | p |', '| --- |' + ' --- |' * 5]
    for pol, s in report['lateral_strategy'].items():
        lines.append(f'| {pol} | {s["n"]} | {_num(s["slope"])} | {_num(s["intercept"])} | '
                     f'{_num(s["r"], 2)} | {_p(s["p"])} |')
    return lines


def _sim_to_real_section(report):
    lines = ['', '## Sim-to-real: the same starts and paths on the HPPN simulator and on '
             'the participant model', '',
             '| policy | Fréchet HPPN (m) | Fréchet participants (m) | time HPPN (s) | '
             'time participants (s) | SPARC HPPN | SPARC participants | stopped HPPN | '
             'stopped participants |', '| --- |' + ' --- |' * 8]
    for pol, r in report['sim_to_real'].items():
        h, q = r['hppn'], r['participants']
        lines.append(f'| {pol} | {h["frechet_m"]:.3f} | {q["frechet_m"]:.3f} | '
                     f'{h["time_s"]:.2f} | {q["time_s"]:.2f} | {h["sparc"]:.3f} | '
                     f'{q["sparc"]:.3f} | {h["stopped_share"]:.0%} | '
                     f'{q["stopped_share"]:.0%} |')
    return lines


def _depth_section(report):
    d = report['depth_resolution']
    steps = d['steps']
    coarser = '; '.join(f'{_pixels(int(k))}: {v["relative_difference"]:.1%}'
                        for k, v in steps.items() if k != '1')
    lines = ['', f'Depth resolution, on {d["frames"]} scenes: how far the latents of a '
             "coarser rendering are from those of a full one, as a share of the latents' "
             f'spread across scenes: {coarser}; a second full rendering with fresh sensor '
             f'noise: {steps["1"]["relative_difference"]:.2%}.']
    if 'blocks' in d:
        b = d['blocks']
        lines[-1] += (f' The block means drawn directly (what the user test senses by '
                      f'default): {b["relative_difference"]:.2%}, {b["to_noise_floor"]:.2f}x '
                      f'the second full rendering ({"within" if d["blocks_hold"] else "beyond"}'
                      f' the {d["blocks_bound"]}x it may be).')
    return lines


def markdown(report):
    """report.md's text: nothing in it depends on the machine or the wall clock."""
    lines = _header(report)
    if report.get('findings'):
        lines += _findings_section(report)
    if report.get('learning'):
        lines += _learning_section(report)
    if report.get('comfort'):
        lines += _comfort_section(report)
    if report.get('force'):
        lines += _findings_section(
            report, 'force', '## What the force reward buys (G + F; own family, '
            'Holm-corrected)', f'G + F = G Only − {FORCE_WEIGHT:g} × the RMS of the handle '
            'force the HPPN predicts (guide_policy.rewards; not in the paper, its future '
            'work). Its findings were stated before any run had it; the pull is the '
            "world's, measured at the hand, as in the comfort table. Columns as in the first "
            'family.')
    lines += _per_path_section(report) + _lateral_section(report) + _pairwise_section(report)
    if 'sim_to_real' in report:
        lines += _sim_to_real_section(report)
    if 'depth_resolution' in report:
        lines += _depth_section(report)
    lines += ['', '## Figures', ''] + [f'![{name}]({path})'
                                       for name, path in report.get('figures', {}).items()]
    return '\n'.join(lines) + '\n'


def _depth_text(facts):
    if facts.get('depth', 'image') == 'blocks':
        return ("Depth sensed as the VAE's 80 x 60 block means of the 640 x 480 image, drawn "
                'from the sensor model (guide_sim.depth_blocks).')
    return f'Depth rendered at {_pixels(facts["depth_step"])}.'


def _pixels(step):
    """How a render step reads: 'every pixel (640 x 480)', 'every 8th pixel (80 x 60)'."""
    size = f'{paper.DEPTH_WIDTH_PX // step} x {paper.DEPTH_HEIGHT_PX // step}'
    if step == 1:
        return f'every pixel ({size})'
    return f'every {step}{"nd" if step == 2 else "th"} pixel ({size})'
