"""The user test's figures (the paper's Figs. 6, 9, 10 and 11), from the episode records.

Matplotlib's Agg backend at DPI; every policy of the run is drawn, its colour keyed by
its index in the run's policy list (matplotlib's C0, C1, ... cycle), so a fourth policy
gets a fourth colour rather than none. PNGs are written without a Software tag, so the
same episodes give the same bytes on the same matplotlib.
"""

import csv
import pathlib

import numpy as np

from guide_eval import report as rep
from guide_eval import statistics

DPI = 80
PNG_METADATA = {'Software': None}


def colour(policies, policy):
    """Return the policy's colour: the matplotlib cycle colour of its index in policies."""
    return f'C{list(policies).index(policy) % 10}'


def _plt():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, out, name):
    fig.tight_layout()
    fig.savefig(pathlib.Path(out) / name, dpi=DPI, metadata=PNG_METADATA)
    plt.close(fig)
    return name


def in_goal_frame(goal_xy, *paths_xy):
    """Return the goal and each path in the goal's own frame (start at 0, heading +x)."""
    goal_xy = np.asarray(goal_xy, dtype=np.float64)
    d = goal_xy[1] - goal_xy[0]
    theta = np.arctan2(d[1], d[0])
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, s], [-s, c]])
    return tuple((np.asarray(p, dtype=np.float64) - goal_xy[0]) @ rot.T
                 for p in (goal_xy, *paths_xy))


def metrics_boxplot(plt, out, episodes, policies):
    """Fig. 9: per metric, boxes over episodes; the mean over participants and its 95 % CI."""
    fig, axes = plt.subplots(1, len(rep.METRICS), figsize=(3.7 * len(rep.METRICS), 3.6))
    for ax, (metric, name) in zip(np.atleast_1d(axes), rep.METRICS):
        data = [[e[metric] for e in episodes if e['policy'] == p] or [np.nan] for p in policies]
        box = ax.boxplot(data, tick_labels=policies, patch_artist=True, showfliers=True)
        for patch, pol in zip(box['boxes'], policies):
            patch.set_facecolor(colour(policies, pol))
            patch.set_alpha(0.35)
        for i, pol in enumerate(policies, start=1):
            means = list(rep.participant_means(episodes, pol, metric).values())
            if not means:
                continue
            low, high = statistics.t_interval(means)
            mean = float(np.mean(means))
            ax.errorbar([i], [mean], yerr=[[mean - low], [high - mean]] if np.isfinite(low)
                        else None, fmt='D', color='k', capsize=4, markersize=5,
                        label='participant mean, 95 % CI' if i == 1 else None)
        ax.set_title(name)
        ax.tick_params(axis='x', labelrotation=20)
    np.atleast_1d(axes)[0].legend(fontsize=7)
    return _save(plt, fig, out, 'metrics_boxplot.png')


def _first_episode(episodes, participant, path, policy):
    found = [e for e in episodes if e['participant'] == participant and e['path'] == path
             and e['policy'] == policy]
    return min(found, key=lambda e: e['trial']) if found else None


def paths_figure(plt, out, episodes, policies, paths):
    """Fig. 10: goal, person and robot paths of one participant per policy, every path."""
    paths = rep.path_order(paths) or ['none']
    cols = min(4, len(paths))
    rows = -(-len(paths) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.4 * rows), squeeze=False)
    person = sorted({e['participant'] for e in episodes})[:1]
    for ax, path in zip(axes.flat, paths):
        goal_drawn = False
        for pol in policies:
            e = _first_episode(episodes, person[0], path, pol) if person else None
            if e is None:
                continue
            g, h, r = in_goal_frame(e['goal_xy'], e['human_xy'], e['robot_xy'])
            if not goal_drawn:
                ax.plot(*g.T, 'k:', lw=1.5, label='goal')
                goal_drawn = True
            ax.plot(*h.T, color=colour(policies, pol), lw=1.4, label=f'{pol} person')
            ax.plot(*r.T, color=colour(policies, pol), lw=1.0, ls='--', label=f'{pol} robot')
        ax.set_title(f'{person[0] if person else ""}, {path}', fontsize=9)
        ax.set_xlabel('x along the goal (m)')
        ax.set_ylabel('y, left (m)')
        ax.set_aspect('equal', adjustable='datalim')
    for ax in list(axes.flat)[len(paths):]:
        ax.axis('off')
    handles, labels = axes.flat[0].get_legend_handles_labels()
    spare = list(axes.flat)[len(paths):]
    (spare[0] if spare else axes.flat[0]).legend(handles, labels, fontsize=7, loc='center')
    return _save(plt, fig, out, 'human_paths.png')


def lateral_figure(plt, out, policies, lateral):
    """Fig. 11a/b: the robot's lateral deviation against each participant's lateral bias."""
    fig, axes = plt.subplots(1, len(policies), figsize=(3.6 * len(policies), 3.6),
                             squeeze=False, sharey=True)
    for ax, pol in zip(axes[0], policies):
        s = lateral[pol]
        x, y = np.array(s['bias_m']), np.array(s['deviation_m'])
        ax.scatter(x, y, color=colour(policies, pol), label=pol)
        if np.isfinite(s['slope']):
            xs = np.array([x.min(), x.max()])
            ax.plot(xs, s['slope'] * xs + s['intercept'], color='k', lw=1,
                    label=f'least squares, slope {rep._num(s["slope"], 2)}')
            ax.legend(fontsize=7)
        ax.set_title(f'{pol}: r = {rep._num(s["r"], 2)}, {rep._p_is(s["p"])}', fontsize=9)
        ax.set_xlabel('person left of the robot (m)')
        ax.axhline(0, color='0.7', lw=0.5)
        ax.axvline(0, color='0.7', lw=0.5)
    axes[0][0].set_ylabel('robot left of the goal (m)')
    return _save(plt, fig, out, 'lateral_strategy.png')


def speed_figure(plt, out, episodes, policies):
    """Fig. 11c: mean robot and person speed over the last LAST_STEPS steps before the stop."""
    last = rep.LAST_STEPS
    fig, axes = plt.subplots(2, 1, figsize=(5, 5), sharex=True)
    for pol in policies:
        for ax, key in zip(axes, ('robot_speed_mps', 'human_speed_mps')):
            rows = [np.asarray(e[key])[-last:] for e in episodes
                    if e['policy'] == pol and e['stopped'] and len(e[key]) >= last]
            if rows:
                ax.plot(np.arange(-last, 0), np.mean(rows, axis=0), color=colour(policies, pol),
                        label=pol)
    axes[0].set_ylabel('robot speed (m/s)')
    axes[1].set_ylabel('person speed (m/s)')
    axes[1].set_xlabel('steps before the stop')
    axes[0].legend(fontsize=7)
    return _save(plt, fig, out, 'speed_before_stop.png')


def cma_figure(plt, out, policies, policy_paths):
    """Fig. 6: CMA-ES best and mean reward per generation, where a policy has a cma_log.csv."""
    logs = {p: pathlib.Path(policy_paths[p]).parent / 'cma_log.csv' for p in policy_paths}
    logs = {p: log for p, log in logs.items() if p != 'baseline' and log.exists()}
    if not logs:
        return None
    fig, ax = plt.subplots(figsize=(5, 3.2))
    for p, log in logs.items():
        with open(log) as f:
            rows = list(csv.DictReader(f))
        gen = [int(r['generation']) for r in rows]
        c = colour(policies, p) if p in policies else None
        ax.plot(gen, [float(r['best']) for r in rows], color=c, label=f'{p} best')
        ax.plot(gen, [float(r['mean']) for r in rows], '--', color=c, label=f'{p} mean')
    ax.set_xlabel('generation')
    ax.set_ylabel('reward')
    ax.legend(fontsize=7)
    return _save(plt, fig, out, 'cma_convergence.png')


def write_figures(out, episodes, policies, report, policy_paths):
    """Draw every figure into out; return {caption: file name} for report.md."""
    plt = _plt()
    paths = report['facts'].get('paths') or sorted({e['path'] for e in episodes})
    figs = {'metrics per policy, participant means with 95 % CI (Fig. 9)':
            metrics_boxplot(plt, out, episodes, policies),
            'goal, person and robot paths of one participant, every path (Fig. 10)':
            paths_figure(plt, out, episodes, policies, paths),
            "robot's lateral deviation against the person's lateral bias (Fig. 11a/b)":
            lateral_figure(plt, out, policies, report['lateral_strategy']),
            'speed over the last 20 steps (Fig. 11c)': speed_figure(plt, out, episodes,
                                                                   policies)}
    cma = cma_figure(plt, out, policies, policy_paths)
    if cma:
        figs['CMA-ES convergence (Fig. 6)'] = cma
    return figs
