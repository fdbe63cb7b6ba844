"""Project DEMO_SCALE=paper on this machine from rates measured in one run (#24 item 4).

Each stage's command runs at two small sizes on a slice dataset (two participants of the
demo's population, --jobs 2 for the collection as the demo runs it), timed from start to
exit; guide_eval.paper_scale fits the lines and projects them to the paper's sizes (the
demo's PAPER), the trainings at their caps. Writes docs/results/paper.md and paper.json
(--out). A few minutes on two cores; nothing is kept in --work after it unless --keep.
The user test's sizes do not change with the scale: it runs the demo's models
(runs/demo, needed: make demo first) at one participant, then counts the paper's.
"""

import argparse
import datetime
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import demo  # noqa: E402

from guide_eval import paper_scale as ps  # noqa: E402
from guide_eval import results_page  # noqa: E402

ROOT = demo.ROOT
SMALL, LARGE = 3, 18
"""Episodes per participant of the two slices (two participants each)."""
GROWN = {'robot': 401, 'human': 81, 'closed_loop': 51}
"""Epochs each HPPN stage grows to from one, each ~10 s more on eighteen episodes: the
start-up's noise is ~1.5 s (on nine episodes, 40 more robot epochs were lost in it)."""
BASELINE_EPOCHS = (1, 301)
"""The baseline's epochs of the two runs (20 more took 0.2 s on eighteen episodes)."""
GENERATIONS = (2, 22)
"""CMA-ES generations of the two runs (2 and 6 gave 0.45 s a generation, 4x the demo's)."""


def _timed(cmd, log) -> float:
    cmd = [str(x) for x in cmd]
    with open(log, 'a') as f:
        f.write('$ ' + ' '.join(cmd) + '\n')
        f.flush()
        began = time.perf_counter()
        code = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=ROOT)
        seconds = time.perf_counter() - began
    if code:
        sys.exit(f'paper_scale: {cmd[0]} failed (exit {code}); log {log}')
    print(f'  {pathlib.Path(cmd[0]).name} {" ".join(cmd[1:])[:110]}: {seconds:.1f} s',
          flush=True)
    return seconds


def _bytes(folder) -> int:
    return sum(f.stat().st_size for f in pathlib.Path(folder).rglob('*') if f.is_file())


QUIET, HELD = ['--no-progress'], ['--held-out', 'P01']
"""No progress bars; P01 held out of every training (it is evaluate_hppn's participant)."""


def measure(work: pathlib.Path, models: pathlib.Path, log) -> dict:
    """Time every stage's command at two sizes; return {name: Rate} and the slice's facts."""
    rates, facts = {}, {}
    data = {n: work / f'bags_{n}' for n in (SMALL, LARGE)}
    _measure_data(work, data, log, rates, facts)
    _measure_hppn(work, data, log, rates)
    _measure_guides(work, data, log, rates)
    _measure_user_test(work, models, log, rates, facts)
    return rates, facts


def _measure_data(work, data, log, rates, facts):
    """Time collect, reading the bags back and train_vae (its steps, its loading)."""
    exe = demo.exe
    print('collect (two participants, --jobs 2, as the demo):')
    t = [_timed([exe('guide_sim', 'collect'), data[n], '--participants', 2, '--episodes', n,
                 '--depth-step', 1, '--jobs', 2, *QUIET], log) for n in (SMALL, LARGE)]
    rates['collect'] = ps.Rate.fit('episode of a job', (SMALL, LARGE), t)
    facts['bag_bytes_per_episode'] = _bytes(data[LARGE]) / (2 * LARGE)
    print('reading the bags back:')
    t = [_timed([sys.executable, ROOT / 'scripts' / 'demo_report.py', data[n]], log)
         for n in (SMALL, LARGE)]
    rates['read'] = ps.Rate.fit('episode', (2 * SMALL, 2 * LARGE), t)
    print('train_vae (P00; steps, then the loading of more episodes):')
    vae_cmd = [exe('guide_hppn', 'train_vae'), '--validation-share', 0, '--patience', 0,
               '--no-resume', *HELD, *QUIET]
    t_small = _timed(vae_cmd + ['--data', data[SMALL], '--out', work / 'v_small.pt',
                                '--steps', 10], log)
    t = [_timed(vae_cmd + ['--data', data[LARGE], '--out', work / 'vae.pt', '--steps', n],
                log) for n in (10, 60)]
    rates['vae_step'] = ps.Rate.fit('Adam step (batch 64)', (10, 60), t)
    rates['vae_load'] = ps.Rate.fit('training episode loaded', (SMALL, LARGE),
                                    (t_small, t[0]))


def _measure_hppn(work, data, log, rates):
    """Time train_hppn: each stage grown from one epoch to GROWN, and its loading.

    The unit is P00's episodes (P01 is held out).
    """
    print('train_hppn (P00; one stage at a time grown from one epoch to GROWN):')

    def hppn_run(robot, human, closed, n=LARGE, out=work / 'hppn.pt'):
        return _timed([demo.exe('guide_hppn', 'train_hppn'), '--data', data[n], '--vae',
                       work / 'vae.pt', '--out', out, '--robot-epochs', robot,
                       '--human-epochs', human, '--closed-loop-epochs', closed,
                       '--validation-share', 0, '--patience', 0, '--no-resume', *HELD,
                       *QUIET], log)
    base = hppn_run(1, 1, 1, n=SMALL, out=work / 'h_small.pt')
    one = hppn_run(1, 1, 1)
    grown = {}
    for k, name in enumerate(('robot', 'human', 'closed_loop')):
        epochs = [1, 1, 1]
        epochs[k] = GROWN[name]
        grown[name] = hppn_run(*epochs)
    # One epoch of each again, last: the checkpoint the next stages read, and a second
    # timing of the base, whose quicker run the growth is measured from (their spread
    # here was 1.5 s, as much as 80 robot epochs).
    one = min(one, hppn_run(1, 1, 1))
    for name, seconds in grown.items():
        rates[f'hppn_{name}'] = ps.Rate.fit(
            f'{name.replace("_", "-")} epoch of a training episode',
            (LARGE, GROWN[name] * LARGE), (one, seconds))
    rates['hppn_load'] = ps.Rate.fit('training episode loaded', (SMALL, LARGE), (base, one))


def _measure_guides(work, data, log, rates):
    """Time evaluate_hppn, train_policy, train_baseline and fit_classical on the slices."""
    exe, hppn, vae = demo.exe, work / 'hppn.pt', work / 'vae.pt'
    print('evaluate_hppn (held-out P01):')
    t = [_timed([exe('guide_hppn', 'evaluate_hppn'), '--data', data[n], '--hppn',
                 hppn if n == LARGE else work / 'h_small.pt', '--vae', vae,
                 '--participants', 'P01',
                 '--out', work / f'eval_{n}'], log) for n in (SMALL, LARGE)]
    rates['evaluate'] = ps.Rate.fit('held-out episode', (SMALL, LARGE), t)
    print('train_policy (generations):')
    t = [_timed([exe('guide_policy', 'train_policy'), '--data', data[LARGE], '--hppn', hppn,
                 '--vae', vae, '--out', work / f'g_only_{n}', '--generations', n,
                 '--patience', 0, '--no-resume', *HELD, *QUIET], log) for n in GENERATIONS]
    rates['cma_generation'] = ps.Rate.fit('generation (512 episodes)', GENERATIONS, t)
    print('train_baseline (epochs):')
    t = [_timed([exe('guide_policy', 'train_baseline'), '--data', data[LARGE], '--hppn', hppn,
                 '--vae', vae, '--out', work / f'baseline_{n}.pt', '--epochs', n,
                 '--validation-share', 0, '--patience', 0, '--no-resume', *HELD, *QUIET],
                log) for n in BASELINE_EPOCHS]
    rates['baseline_epoch'] = ps.Rate.fit(
        'epoch of a training episode', tuple(e * LARGE for e in BASELINE_EPOCHS), t)
    print('fit_classical (episodes):')
    t = [_timed([exe('guide_policy', 'fit_classical'), '--data', data[n], '--hppn',
                 hppn if n == LARGE else work / 'h_small.pt', '--vae', vae, '--out',
                 work / f'classical_{n}.pt', *HELD], log) for n in (SMALL, LARGE)]
    rates['classical'] = ps.Rate.fit('training episode', (SMALL, LARGE), t)


def _measure_user_test(work, models, log, rates, facts):
    """Time the user test with the demo's models: one participant, then three, one job."""
    print("user_test (the demo's models; one participant, then three):")
    names = [k for k in demo.USER_TEST_POLICIES if (models / _policy_file(k)).is_file()]
    ut = [demo.exe('guide_eval', 'user_test'), '--hppn', models / 'hppn.pt', '--vae',
          models / 'vae.pt', '--policy', *[f'{k}={models / _policy_file(k)}' for k in names],
          '--trials', 1, '--jobs', 1, *QUIET]
    t = [_timed(ut + ['--participants', n, '--out', work / f'user_test_{n}'], log)
         for n in (1, 3)]
    per = 7 * len(names)
    rates['user_test'] = ps.Rate.fit('episode of a job', (per, 3 * per), t)
    facts['user_test_policies'] = len(names)


def _policy_file(name):
    return {'baseline': 'baseline.pt', 'classical': 'classical.pt'}.get(name,
                                                                         f'{name}/policy.pt')


def stages(rates, n):
    """Return the demo's stages at the paper's sizes n (paper_sizes), cost from rates."""
    r = rates
    rounds = ps.collect_rounds(n['participants'])
    fitted = n['fitted_episodes']
    return [
        ps.Stage('collect', f'{n["participants"]} participants x {n["episodes"]} episodes, '
                 f'two jobs ({rounds} rounds)', ((r['collect'], rounds * n['episodes']),)),
        ps.Stage('read', f'{n["all_episodes"]} episodes read back',
                 ((r['read'], n['all_episodes']),)),
        ps.Stage('vae', f'{n["vae_steps"]:,} Adam steps (200 epochs) on '
                 f'{n["training_episodes"]} episodes', (
                     (r['vae_step'], n['vae_steps']),
                     (r['vae_load'], n['training_episodes'])), capped=True),
        ps.Stage('hppn', f'{n["robot_epochs"]} / {n["human_epochs"]} / '
                 f'{n["closed_loop_epochs"]} epochs on {fitted} episodes', (
                     (r['hppn_robot'], n['robot_epochs'] * fitted),
                     (r['hppn_human'], n['human_epochs'] * fitted),
                     (r['hppn_closed_loop'], n['closed_loop_epochs'] * fitted),
                     (r['hppn_load'], n['training_episodes'])), capped=True),
        ps.Stage('evaluate', f'{n["held_out_episodes"]} held-out episodes',
                 ((r['evaluate'], n['held_out_episodes']),)),
        ps.Stage('cma_es', f'{n["rewards"]} rewards x {n["generations"]} generations',
                 ((r['cma_generation'], n['rewards'] * n['generations']),), capped=True),
        ps.Stage('baseline', f'{n["baseline_epochs"]} epochs on {fitted} episodes',
                 ((r['baseline_epoch'], n['baseline_epochs'] * fitted),), capped=True),
        ps.Stage('classical', f'{n["training_episodes"]} training episodes',
                 ((r['classical'], n['training_episodes']),)),
        ps.Stage('user_test', f"{n['user_test_episodes']} episodes (the demo's size), two "
                 'jobs', ((r['user_test'], n['user_test_episodes'] / 2),)),
    ]


def page(stage_list, facts, n, commit, seconds) -> str:
    s = ps.summary(stage_list)
    bags_gb = facts['bag_bytes_per_episode'] * n['all_episodes'] / 1e9
    vae = next(st for st in stage_list if st.name == 'vae')
    steps_in_goal = max(s['left_for_capped_s'] - vae.terms[1][0].at(vae.terms[1][1]), 0) / \
        vae.terms[0][0].per_unit_s if vae.terms[0][0].per_unit_s else float('inf')
    lines = [
        '# DEMO_SCALE=paper on this machine: a projection from measured rates', '',
        '<!-- header -->', f'- commit: {commit}',
        f'- machine: {results_page.machine()}',
        f'- date: {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC',
        f'- measured in {seconds:.0f} s by `make paper-estimate` (scripts/paper_scale.py)',
        '<!-- /header -->', '',
        "Not a run of DEMO_SCALE=paper: each stage's command timed at two small sizes on two "
        "participants of the demo's population, the line through them projected to the "
        f'paper\'s sizes ({n["participants"]} participants x {n["episodes"]} episodes, the '
        "trainings at the paper's epochs). The trainings' figures are their caps: the VAE "
        'and the HPPN stop on their validation patience and CMA-ES on its mean reward, and '
        'where they would stop at this size only the run can tell. Validation passes are '
        "not in the trainings' rates (the training runs here set none aside).", '',
        *ps.table(stage_list), '',
        f'**Projected total at the caps: {ps.fmt_s(s["total_s"])}** against #24\'s goal of '
        f'{ps.fmt_s(s["goal_s"])} ({"within" if s["within_goal"] else "not within"} it). '
        f'The largest stage is {s["largest"]} ({ps.fmt_s(s["largest_s"])}). The stages without '
        f'a cap take {ps.fmt_s(s["uncapped_s"])}; within the goal that leaves the VAE '
        f"{steps_in_goal:,.0f} Adam steps ({steps_in_goal / 2063:.1f} of the paper's "
        'epochs) if the other trainings took nothing.', '',
        f'Bags: {facts["bag_bytes_per_episode"] / 1e6:.1f} MB an episode, '
        f'{bags_gb:.1f} GB for the {n["all_episodes"]} episodes.', '',
        'A run at this scale on two cores is therefore not made here; `DEMO_DEVICE=cuda` '
        'trains the VAE and the HPPN on a GPU where one is lent (none was to this task).',
    ]
    return '\n'.join(lines) + '\n'


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--models', default=str(demo.RUNS), help="the demo's checkpoints")
    p.add_argument('--out', default=str(ROOT / 'docs' / 'results' / 'paper.md'),
                   help='page to write (and its .json beside it)')
    p.add_argument('--work', default=None, help='scratch folder (default: a temporary one)')
    p.add_argument('--keep', action='store_true', help='keep --work afterwards')
    a = p.parse_args(argv)
    models = pathlib.Path(a.models)
    if not (models / 'hppn.pt').is_file():
        sys.exit(f'paper_scale: error: {models} has no hppn.pt: run make demo first')
    work = pathlib.Path(a.work or tempfile.mkdtemp(prefix='paper_scale_'))
    work.mkdir(parents=True, exist_ok=True)
    began = time.perf_counter()
    try:
        rates, facts = measure(work, models, work / 'commands.log')
    except SystemExit:
        print(f'paper_scale: the commands\' output is in {work / "commands.log"}')
        raise
    seconds = time.perf_counter() - began
    n = ps.paper_sizes(demo.PAPER)
    stage_list = stages(rates, n)
    commit = results_page.commit(ROOT)
    out = pathlib.Path(a.out)
    out.write_text(page(stage_list, facts, n, commit, seconds))
    figures = {'rates': {k: vars(v) for k, v in rates.items()}, 'facts': facts, 'sizes': n,
               'stages': {st.name: st.seconds() for st in stage_list},
               **ps.summary(stage_list)}
    out.with_suffix('.json').write_text(json.dumps(figures, indent=1, default=list) + '\n')
    if not a.keep and a.work is None:
        shutil.rmtree(work, ignore_errors=True)
    print(out.read_text())
    print(json.dumps({'total_s': figures['total_s'], 'within_goal': figures['within_goal'],
                      'stages': figures['stages']}))


if __name__ == '__main__':
    main()
