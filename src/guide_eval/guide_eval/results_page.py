"""The results pages, docs/results/*.md: a header block (where and when), then the body (what).

Every page is

    # title
    <!-- header -->
    commit, machine, date, per-stage times: whatever differs between two runs of one commit
    <!-- /header -->
    body: only what the runs measured (no seconds, no machine-specific paths)

so two fresh clones of one commit that measure the same write the same body, and a test can
compare bodies. The README quotes headline lines of a page between `<!-- results:NAME -->`
and `<!-- /results -->`; each quoted line must be a line of docs/results/NAME.md
(tests/test_results_pages.py). `python -m guide_eval.results_page quote README.md` refreshes
those blocks from the pages.
"""

import datetime
import os
import pathlib
import platform
import re
import shutil
import subprocess
import sys

HEADER = '<!-- header -->'
END = '<!-- /header -->'
QUOTE = re.compile(r'^<!-- results:(\w+) -->\n(.*?)^<!-- /results -->', re.M | re.S)
HEADLINE = re.compile(r'^- (?:\w+: )?(holds|does not hold)(: | in \d+ of \d+ runs: ).*$', re.M)
"""A headline line: one finding of the user test ('- id: holds: ...', report.markdown) or
of the reproduction ('- holds in k of N runs: ...')."""


def commit(root):
    """Return the commit of the work tree at root (git rev-parse HEAD; '+ changes' if dirty).

    The results pages and figures being written (docs/results) do not count as changes.
    """
    def git(*args):
        return subprocess.run(['git', *args], cwd=root, capture_output=True, text=True)
    head = git('rev-parse', 'HEAD')
    if head.returncode != 0:
        return 'unknown (not a git work tree)'
    dirty = git('status', '--porcelain', '--untracked-files=no', '--', '.',
                ':(exclude)docs/results').stdout.strip()
    return head.stdout.strip() + (' + uncommitted changes' if dirty else '')


def machine():
    """Return the CPU model and the number of cores, e.g. 'Intel Xeon ..., 2 cores'."""
    model = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                model = line.split(':', 1)[1].strip()
                break
    except OSError:
        pass
    return f'{model}, {os.cpu_count()} cores'


def stage_times_table(times):
    """Return a Markdown table of {stage: {'seconds': s, 'cached': bool}}."""
    lines = ['| stage | seconds | |', '| --- | --- | --- |']
    for name, t in times.items():
        seconds = '?' if t.get('seconds') is None else f'{t["seconds"]:.0f}'
        note = 'cached (the time of the run that built it)' if t.get('cached') else ''
        lines.append(f'| {name} | {seconds} | {note} |')
    return '\n'.join(lines)


def header_block(root, times, extra=()):
    """Return the header's lines: commit, machine, date, extra (label, value), stage times."""
    now = datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%d %H:%M UTC')
    lines = [f'- commit: {commit(root)}', f'- machine: {machine()}', f'- date: {now}']
    lines += [f'- {label}: {value}' for label, value in extra]
    return '\n'.join(lines) + '\n\nStage times:\n\n' + stage_times_table(times)


def page(title, header, body):
    """Return a results page: the title, the header between its markers, the body."""
    return f'# {title}\n\n{HEADER}\n{header.strip()}\n{END}\n\n{body.strip()}\n'


def split(text):
    """Return (header, body) of a results page; ValueError if its markers are missing."""
    if text.count(HEADER) != 1 or text.count(END) != 1 or text.index(HEADER) > text.index(END):
        raise ValueError('a results page has one header block, between '
                         f'{HEADER} and {END}')
    before, rest = text.split(HEADER)
    header, body = rest.split(END)
    return header.strip(), body.strip()


def demote(markdown):
    """Return markdown with every heading one level down (# -> ##)."""
    return re.sub(r'^(#+) ', r'#\1 ', markdown, flags=re.M)


def relink(markdown, prefix):
    """Return markdown whose relative image and file links point under prefix."""
    return re.sub(r'\]\((?!https?:|/|#)([^)]+)\)', lambda m: f']({prefix}/{m.group(1)})',
                  markdown)


def without_seconds(markdown):
    """Return markdown without wall-clock phrases (' in 123 s', ' (12.3 s)') from a body."""
    return re.sub(r' in \d+(\.\d+)? s\b', '', markdown)


def copy_figures(src, dst):
    """Copy src's PNG figures into dst (emptied first); return their names."""
    shutil.rmtree(dst, ignore_errors=True)
    dst.mkdir(parents=True)
    names = sorted(p.name for p in pathlib.Path(src).glob('*.png'))
    for name in names:
        shutil.copyfile(pathlib.Path(src) / name, dst / name)
    return names


def training_stops(vae_path, hppn_path) -> str:
    """Say what ended the VAE's and the HPPN's trainings and what they validated on."""
    from guide_hppn import checkpoint
    from guide_hppn.train_hppn import describe_stops
    from guide_hppn.training import describe_stop

    vae = checkpoint.load_raw(vae_path, 'vae')
    hppn = checkpoint.load_raw(hppn_path, 'hppn')
    validation = sorted(hppn.get('data', {}).get('validation') or [])
    on = f' (validation participants {", ".join(validation)})' if validation else ''
    return (f'What ended the trainings{on}: the VAE {describe_stop(vae["metrics"]["stop"])}; '
            f'the HPPN {describe_stops(hppn["metrics"]["stop"])}.')


def baseline_line(baseline_path) -> str:
    """Say, from its checkpoint's metrics, whether the supervised baseline learnt to generalise.

    Its held-out wheel RMSE beside holding the last action and beside a linear regression
    on the same inputs, how much of the action's change the linear model's inputs explain
    on new people, where its own stop falls, and what ended its training.
    """
    import numpy as np

    from guide_common import paper
    from guide_hppn import checkpoint
    from guide_hppn.training import describe_stop
    from guide_policy.train_baseline import STOP_TOLERANCE_STEPS

    ckpt = checkpoint.load_raw(baseline_path, 'policy')
    m = ckpt['metrics']
    if 'held_out_rmse_radps' not in m:
        return 'The supervised baseline: no held-out participant scored it.'
    own, hold, lin = (m[f'held_out_{k}rmse_radps'] for k in ('', 'hold_', 'linear_'))
    held = sorted(ckpt.get('data', {}).get('held_out') or [])
    beats = [name for name, v in (('holding the last action', hold),
                                  ('the linear regression', lin)) if own < v]
    misses = [name for name, v in (('holding the last action', hold),
                                   ('the linear regression', lin)) if own >= v]
    verdict = ('it is below both' if not misses else
               f'it is below {" and ".join(beats)} but not {" or ".join(misses)}' if beats
               else 'it is below neither')
    explained = 1.0 - (lin / hold) ** 2 if hold > 0 else float('nan')
    why = ''
    if misses:
        why = (' What its inputs carry: the data collection holds a random wheel pair for '
               f'{paper.COLLECT_HOLD_MIN_STEPS}-{paper.COLLECT_HOLD_MAX_STEPS} steps, then '
               'draws another, so the next action is the current one or a fresh draw; '
               + (f'a linear model of the current action, the response and the later '
                  f'movement explains {100 * explained:.0f} % of its change on new people'
                  if explained > 0 else 'a linear model of the same inputs does no better '
                  'than holding the action on new people'))
        why += ('; the LSTM memory adds nothing there that carries over to them (train RMSE '
                f'{m["train_rmse_radps"]:.3f}, held out {own:.3f}).'
                if 'the linear regression' in misses else '.')
    offsets = m.get('held_out_stop_offset_steps') or []
    stop = (f' Replayed on the held-out recordings, its own stop output would have ended '
            f'{100 * m["held_out_stop_within_share"]:.0f} % of them within '
            f'{STOP_TOLERANCE_STEPS} steps of where the recording ended (median '
            f'{float(np.median(offsets)):+g} steps).' if offsets else '')
    return (f'The supervised baseline on held-out {", ".join(held) or "participants"}: wheel '
            f'RMSE {own:.3f} rad/s against {hold:.3f} holding the last action and {lin:.3f} '
            f'for a linear regression on the same inputs; {verdict}.{why}{stop} Its training '
            f'ended by the {describe_stop(m["stop"])}.')


def demo_body(hppn_eval_md, user_test_md, sizes, held_out, figures='demo', stops=''):
    """Return the demo page's body from the HPPN evaluation and the user test's report.md."""
    intro = (f'{sizes["participants"] - 2} training participants x {sizes["episodes"]} '
             f'episodes (caps: VAE {sizes["vae_steps"]} steps, HPPN {sizes["robot_epochs"]} / '
             f'{sizes["human_epochs"]} epochs; CMA-ES up to {sizes["generations"]} '
             f'generations, patience {sizes["patience"]}); the HPPN is evaluated on '
             f'{" and ".join(held_out)}, never seen in training; the user test runs on '
             f'{sizes["test_participants"]} more participants of the development population '
             f'x {sizes["trials"]} trials. One run: which findings hold moves between runs, '
             'see reproduce.md for many.' + (f'\n\n{stops}' if stops else ''))
    hppn = relink(hppn_eval_md.strip(), f'{figures}/eval')
    user = demote(relink(without_seconds(user_test_md.strip()), f'{figures}/user_test'))
    return (f'{intro}\n\n## The HPPN on held-out participants\n\n{hppn}\n\n'
            f'![HPPN paths]({figures}/eval/hppn_paths.png)\n\n{user}\n')


def write_demo(results, eval_dir, user_test_dir, sizes, held_out, times, root, stops=''):
    """Write results/demo.md and its figures (results/demo/eval, results/demo/user_test)."""
    results = pathlib.Path(results)
    figures = results / 'demo'
    copy_figures(eval_dir, figures / 'eval')
    copy_figures(user_test_dir, figures / 'user_test')
    body = demo_body((pathlib.Path(eval_dir) / 'hppn_eval.md').read_text(),
                     (pathlib.Path(user_test_dir) / 'report.md').read_text(), sizes, held_out,
                     stops=stops)
    header = header_block(root, times, [('sizes', ', '.join(f'{k} {v}' for k, v in
                                                             sizes.items()))])
    path = results / 'demo.md'
    path.write_text(page('guide demo: the whole method once, on simulated participants',
                         header, body))
    return path


def _number(x, digits=3):
    return '–' if x is None else f'{x:.{digits}f}'.replace('-', '−')


def _interval(ci):
    return 'n/a (one data seed)' if ci is None else f'[{_number(ci[0])}, {_number(ci[1])}]'


def reproduce_findings(merged, family='findings'):
    """Return a family's lines and table of a merged reproduction (reproduce.merge)."""
    lines = []
    table = ['| finding | kind | holds | pooled a − b (95 % CI over data seeds) | per data seed '
             '| margin |', '| --- |' + ' --- |' * 5]
    for f in merged.get(family) or []:
        lines.append(f'- holds in {f["holds"]} of {f["runs"]} runs: {f["finding"]}')
        per_seed = ', '.join(_number(v) for v in f['per_data_seed'].values())
        table.append(f'| {f["id"]} | {f["kind"] or ""} | {f["holds"]} of {f["runs"]} | '
                     f'{_number(f["mean_diff"])} {_interval(f["ci"])} | {per_seed} | '
                     f'{"" if f.get("margin") is None else f["margin"]} |')
    return lines, table


_NAMES = {'g_only': 'G Only', 'g_plus_h': 'G + H', 'g_plus_f': 'G + F',
          'baseline': 'the baseline', 'classical': 'the classical guide'}


def reproduce_learning(merged):
    """Return the lines of what learning bought over the classical guide, over the runs."""
    from guide_eval.report import LOWER_IS_BETTER

    lines = []
    for f in merged.get('learning') or []:
        what = {'frechet_m': 'path error', 'sparc': 'smoothness (SPARC)'}[f['metric']]
        unit = ' m' if f['metric'] == 'frechet_m' else ''
        pooled = ''
        if f['mean_diff'] is not None:
            better = (f['mean_diff'] < 0) == LOWER_IS_BETTER[f['metric']]
            pooled = (f'; pooled {_NAMES.get(f["a"], f["a"])} − classical '
                      f'{_number(f["mean_diff"])}{unit} {_interval(f["ci"])}, learning '
                      f'{"better" if better else "worse"} on average')
        lines.append(f'- holds in {f["holds"]} of {f["runs"]} runs: {f["finding"]}, a '
                     f'difference shown (two-sided, Holm within its family): learning '
                     f'improves the {what} in {f["better"]} of them and worsens it in '
                     f'{f["worse"]}{pooled}')
    return lines


def reproduce_policies(merged):
    """Return the per-policy table and the per-path Fréchet table over the runs."""
    from guide_eval.report import METRICS, PREMATURE_M, path_order

    summary = merged.get('summary') or {}
    table = ["| policy | runs | stopped (policy or goal's end) | by its own stop | "
             f'stopped with > {PREMATURE_M:g} m left | '
             + ' | '.join(name for _, name in METRICS) + ' |', '| --- |' + ' --- |' * (
                 4 + len(METRICS))]
    for pol, r in summary.items():
        early = f'{r["premature_share"]:.0%}' if 'premature_share' in r else '–'
        table.append(f'| {pol} | {r["runs"]} | {r["stopped_share"]:.0%} | '
                     f'{r["own_stop_share"]:.0%} | {early} | '
                     + ' | '.join(_number(r[m]) for m, _ in METRICS) + ' |')
    per_path = merged.get('per_path') or {}
    policies = list(per_path)
    paths = path_order(sorted({p for v in per_path.values() for p in v}))
    paths_table = ['| path | ' + ' | '.join(policies) + ' |',
                   '| --- |' + ' --- |' * len(policies)]
    for path in paths:
        paths_table.append(f'| {path} | ' + ' | '.join(
            _number(per_path[pol][path]) if path in per_path[pol] else '' for pol in policies)
            + ' |')
    return table, paths_table


def reproduce_comfort(merged):
    """Return the per-policy comfort table over the runs ([] when the runs predate it)."""
    from guide_eval.report import COMFORT, has_comfort

    rows = [(pol, r) for pol, r in (merged.get('summary') or {}).items() if has_comfort(r)]
    if not rows:
        return []
    table = ['| policy | runs | handle at its wall | with a contact | '
             + ' | '.join(name for _, name in COMFORT) + ' |',
             '| --- |' + ' --- |' * (3 + len(COMFORT))]
    for pol, r in rows:
        table.append(f'| {pol} | {r["runs"]} | {r["handle_at_wall_share"]:.0%} | '
                     f'{r["contact_share"]:.0%} | '
                     + ' | '.join(_number(r[m]) for m, _ in COMFORT) + ' |')
    return table


def reproduce_hppn(merged):
    """Return the table of the HPPN's closed-loop error over data seeds."""
    table = ['| horizon | mean (m) | sd (m) | min–max (m) | per data seed (m) |',
             '| --- |' + ' --- |' * 4]
    for h, r in merged['hppn_closed_loop_m'].items():
        table.append(f'| {h} | {_number(r["mean"])} | {_number(r["sd"])} | '
                     f'{_number(r["min"])}–{_number(r["max"])} | '
                     + ', '.join(_number(v) for v in r['per_data_seed'].values()) + ' |')
    return table


def reproduce_body(merged):
    """Return the reproduction page's body (no times, no commits: those are the header's)."""
    from guide_eval.reproduce import MAX_CMA_SEEDS
    from guide_policy.rewards import FORCE_WEIGHT

    s = merged['settings'] or {}
    d, m = merged['data_seeds'], merged['cma_seeds']
    lines, findings = reproduce_findings(merged)
    learning = reproduce_learning(merged)
    force_lines, force_table = reproduce_findings(merged, 'force')
    policies, paths = reproduce_policies(merged)
    comfort = reproduce_comfort(merged)
    ids = [f['id'] for f in merged['findings']]
    runs = ['| run | data seed | CMA-ES seed | ' + ' | '.join(ids) + ' |',
            '| --- |' + ' --- |' * (2 + len(ids))]
    for r in merged['per_run']:
        runs.append(f'| {r["run"]} | {r["data_seed"]} | {r["cma_seed"]} | ' + ' | '.join(
            {True: 'holds', False: 'no'}.get(r['holds'].get(i), '–') for i in ids) + ' |')
    missing = (f'\n\nNot finished, left out: {", ".join(merged["missing"])}.'
               if merged['missing'] else '')
    return '\n'.join([
        f'{merged["runs"]} of {d * m} runs ({d} data seeds x {m} CMA-ES seeds), at the '
        "demo's sizes ("
        + ', '.join(f'{k} {v}' for k, v in s.items()) + '). Each data seed has its own '
        'dataset, VAE, HPPN, baseline and classical guide, shared by its CMA-ES seeds; each run '
        'trains G Only, G + H and G + F (where the run has it) with its CMA-ES seed and '
        'runs the user test on a population drawn afresh '
        f'from the confirmation stream (draw {MAX_CMA_SEEDS} x data seed + CMA-ES seed, so '
        "a run's people do not depend on how many runs there are), which only this command "
        'touches.' + missing, '',
        "## The paper's findings over the runs", '', *lines, '',
        'Pooled paired difference a − b (the per-run mean over participants): CMA-ES seeds '
        'are nested within data seeds, whose runs share an HPPN, so the runs of a data seed '
        'are averaged first and the 95 % t-interval is over data seeds (df = data seeds − 1).',
        '', *findings, '',
        *(['## What learning buys over the classical guide over the runs', '',
           'The classical guide learns nothing (pure pursuit on odometry, the person from the '
           'depth image; fitted per data seed on its training bags and the HPPN simulator). '
           'A second family, two-sided: a run "holds" when it shows a difference either '
           'way.', '', *learning, ''] if learning else []),
        *(['## What the force reward buys over the runs', '',
           f'G + F (not in the paper: G Only minus {FORCE_WEIGHT:g} x the RMS handle force '
           'the HPPN predicts) against G Only and the baseline, its own family, Holm-corrected '
           "within each run; the pull measured at the person's hand.", '', *force_lines, '',
           *force_table, ''] if force_lines else []),
        '## Per policy over the runs', '',
        "Means over the runs of each run's mean over its episodes.", '', *policies, '',
        *(['### Comfort as the person feels it (means over the runs)', '',
           "The hand's pull on the handle, the handle at its workspace's wall, the person "
           "against the robot's body while guided and after the stop (guide_eval.report."
           "COMFORT; each run's paired tests are in its report).", '', *comfort, '']
          if comfort else []),
        '### Fréchet distance per path (m; mean over the runs; each path beside its mirror)',
        '', *paths, '',
        "## The HPPN's closed-loop error over data seeds", '',
        'Mean error of the predicted person position on the held-out participants, the HPPN '
        'run as the simulator (hppn_closed_loop of evaluate_hppn).', '',
        *reproduce_hppn(merged), '', '## Per run', '', *runs])


def write_reproduce(results, merged, root):
    """Write results/reproduce.md and results/reproduce.json; return the page's path."""
    import json

    results = pathlib.Path(results)
    results.mkdir(parents=True, exist_ok=True)
    times = {k: {'seconds': v['seconds'], 'cached': False}
             for k, v in merged['stage_seconds'].items()}
    header = header_block(root, times, [
        ('commits of the runs', ', '.join(merged['commits'])),
        ('machines of the runs', '; '.join(merged['machines']))])
    header += ('\n\nStage times are means over the runs that built the stage (data.*: once '
               'per data seed).')
    (results / 'reproduce.json').write_text(json.dumps(merged, indent=1, sort_keys=True) + '\n')
    path = results / 'reproduce.md'
    path.write_text(page('guide reproduction: the findings over data and CMA-ES seeds',
                         header, reproduce_body(merged)))
    return path


def quoted(readme_text):
    """Return {page name: [quoted lines]} of the README's results blocks."""
    return {name: [line for line in block.splitlines() if line.strip()]
            for name, block in QUOTE.findall(readme_text)}


def headlines(body):
    """Return the headline lines of a page's body: its findings, one line each."""
    return [m.group(0) for m in HEADLINE.finditer(body)]


def requote(readme_text, pages):
    """Return the README with each results block replaced by its page's headline lines."""
    def block(m):
        lines = headlines(split(pages[m.group(1)])[1]) if m.group(1) in pages else []
        return f'<!-- results:{m.group(1)} -->\n' + ''.join(f'{x}\n' for x in lines) + \
            '<!-- /results -->'
    return QUOTE.sub(block, readme_text)


def main(argv=None):
    """Refresh README.md's quoted headlines: python -m guide_eval.results_page quote README.md."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2 or argv[0] != 'quote':
        sys.exit('usage: python -m guide_eval.results_page quote README.md')
    readme = pathlib.Path(argv[1])
    results = readme.parent / 'docs' / 'results'
    pages = {p.stem: p.read_text() for p in results.glob('*.md')}
    readme.write_text(requote(readme.read_text(), pages))


if __name__ == '__main__':
    main()
