"""make reproduce: the demo's method over N data seeds x M CMA-ES seeds, on confirmation people.

Run r (0 .. N*M - 1) is data seed d = r // M with CMA-ES seed c = r % M. Per data seed the
dataset (collect --seed d), the VAE, the HPPN, the baseline and the classical guide (--seed d)
and the HPPN's evaluation are built once, under runs/reproduce/data{d}/ and
bags/reproduce/d{d}/, and shared by its CMA-ES seeds; data seed 0 reuses the demo's runs/demo
and bags/demo when their stamps match (same sizes, same code), else it is built under
runs/reproduce/data0/ (the demo's folder is never written). Per run: train_policy for G Only
and G + H with --seed c (run 0 reuses the demo's policies when their stamps match), then the
user test (the four policies) on a population drawn afresh from the confirmation stream
(--population confirmation --run r): only this command draws from it. Each run writes
runs/reproduce/d{d}_c{c}/ (manifest.json, report.json, hppn_eval.json, times.json, then the
marker `finished`); a folder without the marker is redone (its finished stages, by their
stamps, are kept), so a killed sweep resumes. The merge reads only those folders and writes
docs/results/reproduce.md and reproduce.json.

Sizes are the demo's (scripts/demo.py, DEMO_* variables included). Runs go one at a time by
default: the trainers and the user test already use both cores of a two-core machine.

    python scripts/reproduce.py                       # every run, then the merge
    python scripts/reproduce.py --index 4             # one run (a SLURM array task)
    python scripts/reproduce.py --merge               # the merge alone
"""

import argparse
import concurrent.futures
import functools
import json
import os
import pathlib
import shutil
import sys

import demo  # scripts/demo.py, beside this file: the demo's sizes, stages and paths

from guide_eval import reproduce as rp
from guide_eval import results_page

OUT = demo.ROOT / 'runs' / 'reproduce'
BAGS = demo.ROOT / 'bags' / 'reproduce'
RESULTS = demo.ROOT / 'docs' / 'results'
QUIET = ['--no-progress']
SHARED = ('collect', 'vae', 'hppn', 'evaluate', 'baseline', 'classical')

def _count(name, default):
    value = os.environ.get(name, str(default))
    try:
        return int(value)
    except ValueError:
        sys.exit(f'reproduce: error: {name} must be an integer, not {value!r}')


def parse(argv=None):
    p = argparse.ArgumentParser(
        prog='reproduce', formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="reproduce: the demo's method over data seeds x CMA-ES seeds, each run's "
        'user test on a fresh confirmation population; then the merge.',
        epilog='example: reproduce --data-seeds 3 --cma-seeds 3 (or REPRO_DATA_SEEDS=3 '
        'REPRO_CMA_SEEDS=3 make reproduce)')
    p.add_argument('--data-seeds', type=int, default=_count('REPRO_DATA_SEEDS', 3),
                   help='data seeds N (dataset, VAE, HPPN, baseline each; env REPRO_DATA_SEEDS)')
    p.add_argument('--cma-seeds', type=int, default=_count('REPRO_CMA_SEEDS', 3),
                   help='CMA-ES seeds M per data seed (env REPRO_CMA_SEEDS)')
    p.add_argument('--index', type=int, default=None,
                   help='do only run INDEX (0 .. N*M-1, e.g. $SLURM_ARRAY_TASK_ID), no merge')
    p.add_argument('--merge', action='store_true', help='only merge the finished runs')
    p.add_argument('--jobs', type=int, default=1,
                   help='runs at once (a process pool; each run already uses two cores)')
    p.add_argument('--out', type=pathlib.Path, default=OUT, help='folder of the run folders')
    p.add_argument('--results', type=pathlib.Path, default=RESULTS,
                   help='folder of reproduce.md and reproduce.json')
    a = p.parse_args(argv)
    for name in ('data_seeds', 'cma_seeds', 'jobs'):
        if getattr(a, name) < 1:
            p.error(f'--{name.replace("_", "-")} must be at least 1')
    if a.index is not None and not 0 <= a.index < a.data_seeds * a.cma_seeds:
        p.error(f'--index {a.index}: runs are 0 .. {a.data_seeds * a.cma_seeds - 1}')
    return a


def _log(path, text):
    with open(path, 'a') as f:
        f.write(text.rstrip('\n') + '\n')


class _Probe(demo.Stages):
    """Stages that run nothing: which of the demo's stages are built and current."""

    def run(self, name, title, settings, inputs, commands, outputs):
        key = self.key(name, settings, inputs)
        if not self._cached(name, key, outputs):
            self.keys[name] = key
            self.stale = getattr(self, 'stale', set()) | {name}
        return key


def demo_current(s, held_out):
    """Return the demo's stages (of SHARED and the two policies) that are built and current."""
    probe = _Probe(demo.RUNS, say=lambda text: None)
    data = demo.collect_stage(probe, s, demo.BAGS / 'sim', QUIET)
    vae, hppn = demo.model_stages(probe, s, data, held_out, QUIET)
    demo.baseline_stage(probe, s, data, vae, hppn, held_out, QUIET)
    demo.classical_stage(probe, s, data, vae, hppn, held_out, QUIET)
    for reward in demo.REWARDS:
        demo.policy_stage(probe, s, reward, data, vae, hppn, held_out, QUIET)
    return set(probe.keys) - getattr(probe, 'stale', set())


def shared_stages(d, s, held_out, out, say):
    """Build (or find) data seed d's dataset, VAE, HPPN, evaluation, baseline, classical guide."""
    if d == 0 and set(SHARED) <= demo_current(s, held_out):
        runs, bags = demo.RUNS, demo.BAGS
    else:
        runs, bags = out / f'data{d}', BAGS / f'd{d}'
    st = demo.Stages(runs, say)
    data = demo.collect_stage(st, s, bags / 'sim', QUIET, seed=d)
    vae, hppn = demo.model_stages(st, s, data, held_out, QUIET, seed=d)
    demo.baseline_stage(st, s, data, vae, hppn, held_out, QUIET, seed=d)
    demo.classical_stage(st, s, data, vae, hppn, held_out, QUIET, seed=d)
    return st, data


def user_test_population(draw):
    """Return user_test's options for a draw of the confirmation population."""
    return ('--population', rp.POPULATION, '--run', str(draw))


def run_code():
    """Digests of the code a run's own stages run: a change redoes a finished run."""
    return {stage: demo.code_digest(demo.STAGE_CODE[stage])
            for stage in (*demo.REWARDS, 'user_test')}


def run_one(index, cma_seeds, s, out, log):
    """Do run index (or skip it, finished); return (its folder, 'done' or 'skipped')."""
    say = functools.partial(_log, log)
    d, c = rp.seeds_of(index, cma_seeds)
    held_out = demo.held_out_of(s)
    with rp.locked(out / f'data{d}.lock'):
        shared, data = shared_stages(d, s, held_out, out, say)
    folder = out / rp.folder_name(d, c)
    population = user_test_population(rp.population_run(d, c))
    manifest = {'run': index, 'data_seed': d, 'cma_seed': c, 'population': rp.POPULATION,
                'user_test_options': list(population), 'sizes': s, 'held_out': held_out,
                'code': run_code(),
                'shared': {k: shared.keys[k] for k in SHARED},
                'shared_folder': os.path.relpath(shared.runs, demo.ROOT)}
    if rp.start(folder, manifest) == 'finished':
        say(f'run {index} ({folder.name}): finished before, skipped')
        return folder, 'skipped'
    say(f'run {index} ({folder.name}): data seed {d}, CMA-ES seed {c}')
    st = demo.Stages(folder, say)
    st.keys.update(shared.keys)
    vae, hppn = shared.runs / 'vae.pt', shared.runs / 'hppn.pt'
    reuse = demo_current(s, held_out) if (d, c) == (0, 0) and shared.runs == demo.RUNS else ()
    policies = {'baseline': shared.runs / 'baseline.pt',
                'classical': shared.runs / 'classical.pt'}
    for reward in demo.REWARDS:
        if reward in reuse:
            policies[reward] = demo.policy_stage(shared, s, reward, data, vae, hppn, held_out,
                                                 QUIET)
            st.keys[reward], st.times[reward] = shared.keys[reward], shared.times[reward]
        else:
            policies[reward] = demo.policy_stage(st, s, reward, data, vae, hppn, held_out,
                                                 QUIET, out=folder / reward, seed=c)
    ut = demo.user_test_stage(st, s, vae, hppn, policies, QUIET, folder / 'user_test',
                              population)
    shutil.copyfile(ut / 'report.json', folder / 'report.json')
    shutil.copyfile(shared.runs / 'eval' / 'hppn_eval.json', folder / 'hppn_eval.json')
    stages = {f'data.{k}': v for k, v in shared.times.items()} | st.times
    (folder / 'times.json').write_text(json.dumps(
        {'commit': results_page.commit(demo.ROOT), 'machine': results_page.machine(),
         'stages': stages}, indent=1))
    rp.finish(folder, manifest)
    return folder, 'done'


def _run_checked(*args):
    try:
        return run_one(*args)
    except SystemExit as e:  # a failed stage: its message, not a broken pool
        raise RuntimeError(str(e)) from None


def run_all(indices, a, s, log):
    """Do the runs (a.jobs at once), a progress bar on a terminal, else one line per run."""
    bar = None
    if sys.stderr.isatty():
        from tqdm import tqdm
        bar = tqdm(total=len(indices), unit='run', desc='reproduce', file=sys.stderr)
    show = bar.write if bar else functools.partial(print, flush=True)

    def finished(index, folder, how):
        show(f'reproduce: run {index} ({folder.name}) {how}; log {log}')
        if bar:
            bar.update()
    if a.jobs == 1:
        for index in indices:
            finished(index, *run_one(index, a.cma_seeds, s, a.out, log))
    else:
        with concurrent.futures.ProcessPoolExecutor(a.jobs) as pool:
            jobs = {pool.submit(_run_checked, i, a.cma_seeds, s, a.out, log): i
                    for i in indices}
            for job in concurrent.futures.as_completed(jobs):
                finished(jobs[job], *job.result())
    if bar:
        bar.close()


def merge(a):
    _, s = demo.sizes()
    expect = {'sizes': s, 'held_out': demo.held_out_of(s), 'code': run_code()}
    runs, missing = rp.read_runs(a.out, a.data_seeds, a.cma_seeds, expect)
    if not runs:
        sys.exit(f'reproduce: error: no finished run under {a.out}')
    page = results_page.write_reproduce(a.results, rp.merge(runs, a.data_seeds, a.cma_seeds,
                                                            missing), demo.ROOT)
    print(f'reproduce: {len(runs)} of {a.data_seeds * a.cma_seeds} runs merged'
          + (f' ({len(missing)} not finished: {" ".join(missing)})' if missing else '')
          + f'; results page {page}')


def main(argv=None):
    a = parse(argv)
    _, s = demo.sizes()
    os.environ.setdefault('ROS_DOMAIN_ID', '42')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    a.out.mkdir(parents=True, exist_ok=True)
    if not a.merge:
        indices = [a.index] if a.index is not None else list(range(a.data_seeds * a.cma_seeds))
        log = a.out / 'reproduce.log'
        print(f'reproduce: {len(indices)} run(s) of {a.data_seeds} data seeds x {a.cma_seeds} '
              f'CMA-ES seeds, {a.jobs} at a time; stage lines in {log}', flush=True)
        run_all(indices, a, s, log)
    if a.index is None:
        merge(a)


if __name__ == '__main__':
    main()
