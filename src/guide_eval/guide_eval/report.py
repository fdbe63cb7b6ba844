"""The user test's report: the paper's tables and figures, from the per-episode records.

Everything here is computed from episodes.json, so a test can recompute any number of
the report from it. Paired t-tests (scipy.stats.ttest_rel) run over participants: each
participant's mean of a metric under one policy against the same participant's mean
under another, as the paper's. The sim-to-real table runs each policy on the HPPN
simulator from the same starts (the first response and the person's start pose of each
user-test episode) along the same paths, beside what the participant model did.
"""

from itertools import combinations
import json
import pathlib

import numpy as np

from guide_common import paper

METRICS = (('time_s', 'completion time (s)'), ('frechet_m', 'Fréchet distance (m)'),
           ('sparc', 'SPARC'))
ALPHA = 0.05
SLOWDOWN_SHARE = 0.9
"""The robot has started to slow once its speed stays below this share of its cruise."""
LAST_STEPS = 20


def participant_means(episodes, policy, metric):
    """Return {participant: mean of metric over their episodes under policy}."""
    by = {}
    for e in episodes:
        if e['policy'] == policy:
            by.setdefault(e['participant'], []).append(e[metric])
    return {p: float(np.mean(v)) for p, v in sorted(by.items())}


def t_tests(episodes, policies):
    """Paired t-tests over participants for every pair of policies on each metric."""
    from scipy.stats import ttest_rel

    rows = []
    for metric, _ in METRICS:
        for a, b in combinations(policies, 2):
            ma, mb = participant_means(episodes, a, metric), participant_means(episodes, b,
                                                                               metric)
            common = sorted(set(ma) & set(mb))
            x, y = np.array([ma[p] for p in common]), np.array([mb[p] for p in common])
            if len(common) >= 2 and np.any(x != y):
                res = ttest_rel(x, y)
                t, pval = float(res.statistic), float(res.pvalue)
            else:
                t, pval = float('nan'), float('nan')
            rows.append({'metric': metric, 'a': a, 'b': b, 'n': len(common),
                         'mean_a': float(x.mean()) if len(x) else float('nan'),
                         'mean_b': float(y.mean()) if len(y) else float('nan'),
                         't': t, 'p': pval})
    return rows


def summary(episodes, policies):
    out = {}
    for pol in policies:
        eps = [e for e in episodes if e['policy'] == pol]
        out[pol] = {'episodes': len(eps),
                    'stopped_share': float(np.mean([e['stopped'] for e in eps])),
                    **{m: {'mean': float(np.mean([e[m] for e in eps])),
                           'std': float(np.std([e[m] for e in eps]))} for m, _ in METRICS}}
    return out


def slowdown_steps(robot_speed):
    """Count the steps before the stop since the robot's speed last fell below 90 % of cruise.

    Cruise: the median speed of the episode's middle half.
    """
    v = np.asarray(robot_speed)
    if len(v) < 4:
        return float('nan')
    cruise = np.median(v[len(v) // 4:3 * len(v) // 4])
    above = np.flatnonzero(v >= SLOWDOWN_SHARE * cruise)
    return float(len(v) - 1 - above[-1]) if len(above) else float(len(v))


def sim_to_real(episodes, policies, hppn, policy_paths):
    """Each policy on the HPPN simulator from the user test's own starts and paths."""
    from guide_hppn import checkpoint
    from guide_hppn.hppn_numpy import NumpyHppn
    from guide_policy import goal_paths
    from guide_policy.policy import load_policy
    from guide_policy.simulate import StartBank, run_guide

    hppn_ckpt = checkpoint.load_raw(hppn, 'hppn')
    model = NumpyHppn(hppn_ckpt)
    goals = goal_paths.user_test_paths()
    table = {}
    for pol in policies:
        eps = [e for e in episodes if e['policy'] == pol]
        bank = StartBank(np.array([e['start_response'] for e in eps]),
                         np.array([e['start_relative_pose'] for e in eps]),
                         [(e['participant'], e['path']) for e in eps])
        guide = load_policy(policy_paths[pol], hppn_ckpt)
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


def findings(tests, summ, slow, policies):
    """Check the paper's findings as measured here: holds or not, with the numbers."""
    def row(metric, a, b):
        for r in tests:
            if r['metric'] == metric and {r['a'], r['b']} == {a, b}:
                return r if r['a'] == a else {**r, 'a': a, 'b': b, 'mean_a': r['mean_b'],
                                              'mean_b': r['mean_a'], 't': -r['t']}
        return None

    out = []
    if not {'baseline', 'g_only', 'g_plus_h'} <= set(policies):
        return out
    for trained in ('g_only', 'g_plus_h'):
        r = row('frechet_m', trained, 'baseline')
        out.append({'finding': f"{trained} path error below the baseline's",
                    'holds': bool(r['mean_a'] < r['mean_b'] and r['p'] < ALPHA), **r})
    r = row('frechet_m', 'g_only', 'g_plus_h')
    out.append({'finding': 'G Only and G + H path errors not different',
                'holds': bool(not r['p'] < ALPHA), **r})
    for other in ('g_only', 'baseline'):
        r = row('sparc', 'g_plus_h', other)
        out.append({'finding': f'G + H smoother (SPARC closer to 0) than {other}',
                    'holds': bool(r['mean_a'] > r['mean_b'] and r['p'] < ALPHA), **r})
    times = [summ[p]['time_s']['mean'] for p in ('baseline', 'g_only', 'g_plus_h')]
    spread = (max(times) - min(times)) / np.mean(times)
    out.append({'finding': 'completion times similar (within 20 % of their mean)',
                'holds': bool(spread <= 0.2), 'relative_spread': float(spread),
                'means_s': dict(zip(('baseline', 'g_only', 'g_plus_h'), times))})
    out.append({'finding': 'G + H starts slowing earlier before stopping than the others',
                'holds': bool(slow['g_plus_h'] > max(slow['g_only'], slow['baseline'])),
                'slowdown_steps': slow})
    return out


def write_report(result, out_dir, hppn=None, vae=None, policy_paths=None):
    """Write report.md, report.json and the figures into out_dir; return the report's path."""
    out = pathlib.Path(out_dir)
    episodes, facts = result['episodes'], result['facts']
    policies = [p for p in ('baseline', 'g_only', 'g_plus_h') if p in facts['policies']] + \
        [p for p in facts['policies'] if p not in ('baseline', 'g_only', 'g_plus_h')]
    summ = summary(episodes, policies)
    tests = t_tests(episodes, policies)
    slow = {p: float(np.nanmean([slowdown_steps(e['robot_speed_mps']) for e in episodes
                                 if e['policy'] == p and e['stopped']] or [np.nan]))
            for p in policies}
    report = {'facts': facts, 'summary': summ, 't_tests': tests, 'slowdown_steps': slow,
              'findings': findings(tests, summ, slow, policies)}
    if hppn is not None and policy_paths:
        report['sim_to_real'] = sim_to_real(episodes, policies, hppn, policy_paths)
    if vae is not None:
        from guide_eval.user_test import latent_agreement

        report['depth_resolution'] = latent_agreement(vae)
    figures = _figures(out, episodes, policies, policy_paths or {})
    report['figures'] = figures
    (out / 'report.json').write_text(json.dumps(report, indent=1))
    (out / 'report.md').write_text(markdown(report))
    return out / 'report.md'


def markdown(report):
    f = report['facts']
    lines = ['# User test on simulated participants', '',
             f'{len(f["participants"])} held-out participants ({", ".join(f["participants"])}; '
             f'drawn from their own seed stream, in no training data), {len(f["paths"])} goal '
             f'paths, {f["trials"]} trials per policy and path, seeded random order; '
             f'{sum(s["episodes"] for s in report["summary"].values())} episodes in '
             f'{f["seconds"]:.0f} s. Depth rendered at {_pixels(f["depth_step"])}.', '',
             '## Per policy (mean ± sd over episodes)', '',
             '| policy | episodes | stopped by the policy | ' +
             ' | '.join(name for _, name in METRICS) + ' |', '| --- |' + ' --- |' * 5]
    for pol, s in report['summary'].items():
        lines.append(f'| {pol} | {s["episodes"]} | {s["stopped_share"]:.0%} | ' + ' | '.join(
            f'{s[m]["mean"]:.3f} ± {s[m]["std"]:.3f}' for m, _ in METRICS) + ' |')
    lines += ['', '## Paired t-tests over participants', '',
              '| metric | a | b | mean a | mean b | t | p |', '| --- |' + ' --- |' * 6]
    for r in report['t_tests']:
        lines.append(f'| {r["metric"]} | {r["a"]} | {r["b"]} | {r["mean_a"]:.3f} | '
                     f'{r["mean_b"]:.3f} | {r["t"]:.3f} | {r["p"]:.4f} |')
    if report.get('findings'):
        lines += ['', "## The paper's findings, as measured here", '']
        for fnd in report['findings']:
            lines.append(f'- {"holds" if fnd["holds"] else "does not hold"}: {fnd["finding"]}'
                         + _finding_numbers(fnd))
    if 'sim_to_real' in report:
        lines += ['', '## Sim-to-real: the same starts and paths on the HPPN simulator and on '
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
    if 'depth_resolution' in report:
        d = report['depth_resolution']
        steps = d['steps']
        coarser = '; '.join(f'{_pixels(int(k))}: {v["relative_difference"]:.1%}'
                            for k, v in steps.items() if k != '1')
        lines += ['', f'Depth resolution, on {d["frames"]} scenes: how far the latents of a '
                  "coarser rendering are from those of a full one, as a share of the latents' "
                  f'spread across scenes: {coarser}; a second full rendering with fresh sensor '
                  f'noise: {steps["1"]["relative_difference"]:.1%}. The user test renders '
                  f'{_pixels(d["step_used"])}.']
    lines += ['', '## Figures', ''] + [f'![{name}]({path})'
                                       for name, path in report['figures'].items()]
    return '\n'.join(lines) + '\n'


def _pixels(step):
    """How a render step reads: 'every pixel (640 x 480)', 'every 8th pixel (80 x 60)'."""
    size = f'{paper.DEPTH_WIDTH_PX // step} x {paper.DEPTH_HEIGHT_PX // step}'
    if step == 1:
        return f'every pixel ({size})'
    return f'every {step}{"nd" if step == 2 else "th"} pixel ({size})'


def _finding_numbers(fnd):
    if 't' in fnd:
        return (f' ({fnd["metric"]}: {fnd["a"]} {fnd["mean_a"]:.3f} vs {fnd["b"]} '
                f'{fnd["mean_b"]:.3f}, t = {fnd["t"]:.3f}, p = {fnd["p"]:.4f})')
    if 'relative_spread' in fnd:
        return ' (' + ', '.join(f'{k} {v:.1f} s' for k, v in fnd['means_s'].items()) + \
            f'; spread {fnd["relative_spread"]:.0%})'
    return ' (steps before the stop: ' + ', '.join(
        f'{k} {v:.1f}' for k, v in fnd['slowdown_steps'].items()) + ')'


def _in_goal_frame(goal_xy, path_xy):
    """Return the goal and a path in the goal's own frame (start at 0, heading +x)."""
    d = goal_xy[1] - goal_xy[0]
    theta = np.arctan2(d[1], d[0])
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, s], [-s, c]])
    return (goal_xy - goal_xy[0]) @ rot.T, (path_xy - goal_xy[0]) @ rot.T


def _figures(out, episodes, policies, policy_paths):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figs = {}
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for ax, (metric, name) in zip(axes, METRICS):
        ax.boxplot([[e[metric] for e in episodes if e['policy'] == p] for p in policies],
                   tick_labels=policies)
        ax.set_title(name)
    fig.tight_layout()
    fig.savefig(out / 'metrics_boxplot.png', dpi=80)
    plt.close(fig)
    figs['metrics per policy (Fig. 9)'] = 'metrics_boxplot.png'

    paths = sorted({e['path'] for e in episodes})[:4]
    first = episodes[0]['participant'] if episodes else None
    fig, axes = plt.subplots(1, max(1, len(paths)), figsize=(3.6 * max(1, len(paths)), 3.6),
                             squeeze=False)
    for ax, path in zip(axes[0], paths):
        shown = False
        for pol, colour in zip(policies, ('tab:gray', 'tab:blue', 'tab:red')):
            for e in episodes:
                if e['participant'] == first and e['path'] == path and e['policy'] == pol:
                    g, h = _in_goal_frame(np.array(e['goal_xy']), np.array(e['human_xy']))
                    if not shown:
                        ax.plot(*g.T, 'k:', label='goal')
                        shown = True
                    ax.plot(*h.T, color=colour, label=pol)
                    break
        ax.set_title(f'{first}, {path}')
        ax.axis('equal')
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / 'human_paths.png', dpi=80)
    plt.close(fig)
    figs['person paths under each policy (Fig. 10)'] = 'human_paths.png'

    fig, axes = plt.subplots(2, 1, figsize=(5, 5), sharex=True)
    for pol in policies:
        for ax, key in zip(axes, ('robot_speed_mps', 'human_speed_mps')):
            rows = [np.asarray(e[key])[-LAST_STEPS:] for e in episodes
                    if e['policy'] == pol and e['stopped'] and len(e[key]) >= LAST_STEPS]
            if rows:
                ax.plot(np.arange(-LAST_STEPS, 0), np.mean(rows, axis=0), label=pol)
    axes[0].set_ylabel('robot speed (m/s)')
    axes[1].set_ylabel('person speed (m/s)')
    axes[1].set_xlabel('steps before the stop')
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / 'speed_before_stop.png', dpi=80)
    plt.close(fig)
    figs['speed over the last 20 steps (Fig. 11c)'] = 'speed_before_stop.png'

    logs = {p: pathlib.Path(policy_paths[p]).parent / 'cma_log.csv' for p in policy_paths
            if p != 'baseline' and (pathlib.Path(policy_paths[p]).parent / 'cma_log.csv').exists()}
    if logs:
        import csv

        fig, ax = plt.subplots(figsize=(5, 3.2))
        for p, log in logs.items():
            rows = list(csv.DictReader(open(log)))
            gen = [int(r['generation']) for r in rows]
            ax.plot(gen, [float(r['best']) for r in rows], label=f'{p} best')
            ax.plot(gen, [float(r['mean']) for r in rows], '--', label=f'{p} mean')
        ax.set_xlabel('generation')
        ax.set_ylabel('reward')
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / 'cma_convergence.png', dpi=80)
        plt.close(fig)
        figs['CMA-ES convergence (Fig. 6)'] = 'cma_convergence.png'
    return figs
