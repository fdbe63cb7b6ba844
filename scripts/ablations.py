"""make ablations: why G + H is not smoother here, cell by cell (guide_eval.ablations).

After `make demo` (its dataset, VAE and HPPN are reused; they are built here when not
current), each cell of guide_eval.ablations.CELLS trains its guides with CMA-ES seeds
0..4 and runs the reduced user test on the development population. Every (cell, seed) is
a folder runs/ablations/<cell>/c<seed>/ of cached stages and, once done, record.json; a
killed run resumes at its first unfinished stage, so the cells can be run over several
sittings (--cell, --seeds). The merge reads the records there are and writes
docs/results/ablations.md.

    python scripts/ablations.py                          # every cell, then the merge
    python scripts/ablations.py --cell sparc_100         # one cell (its reference first)
    python scripts/ablations.py --merge                  # the merge alone
"""

import argparse
import functools
import json
import os
import pathlib
import sys

import demo  # scripts/demo.py, beside this file: the demo's sizes, stages and paths

from guide_eval import ablations as ab
from guide_eval import results_page

OUT = demo.ROOT / 'runs' / 'ablations'
RESULTS = demo.ROOT / 'docs' / 'results'
QUIET = ['--no-progress']
RECORD = 'record.json'


def parse(argv=None):
    p = argparse.ArgumentParser(
        prog='ablations', formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description='ablations: the cells of guide_eval.ablations over CMA-ES seeds, each '
        'with a reduced user test on the development population; then the merge.')
    p.add_argument('--cell', action='append', choices=[c.name for c in ab.CELLS],
                   help='run only this cell (repeatable; default: every cell)')
    p.add_argument('--seeds', type=int, default=ab.CMA_SEEDS,
                   help='CMA-ES seeds 0..SEEDS-1 per cell')
    p.add_argument('--merge', action='store_true', help='only merge the finished records')
    p.add_argument('--out', type=pathlib.Path, default=OUT, help='folder of the cell folders')
    p.add_argument('--results', type=pathlib.Path, default=RESULTS,
                   help='folder of ablations.md and ablations.json')
    a = p.parse_args(argv)
    if not 1 <= a.seeds <= ab.CMA_SEEDS:
        p.error(f'--seeds must be 1 .. {ab.CMA_SEEDS}')
    return a


def _log(path, text):
    with open(path, 'a') as f:
        f.write(text.rstrip('\n') + '\n')


def shared(c, s, held_out, out, say):
    """Return (stages, data) of cell c's dataset, VAE and HPPN, built when not current.

    The demo's (runs/demo, bags/demo) for a cell on the demo's data; else the cell's own,
    collected over its wheel range, under out/<cell>/shared and bags/ablations/<cell>.
    """
    own = c.wheels is not None
    st = demo.Stages(out / c.name / 'shared' if own else demo.RUNS, say)
    data = demo.ROOT / 'bags' / 'ablations' / c.name if own else demo.BAGS / 'sim'
    demo.collect_stage(st, s, data, QUIET, wheels=c.wheels)
    demo.model_stages(st, s, data, held_out, QUIET)
    return st, data


def _generations(folder):
    log = folder / 'cma_log.csv'
    return len(log.read_text().splitlines()) - 1 if log.exists() else None


def train(st, s, c, reward, seed, data, models, held_out, folder):
    """CMA-ES for one reward of cell c with one seed into folder / reward; the policy.

    models: the folder of the VAE and the HPPN it trains on.
    """
    return demo.policy_stage(st, {**s, **c.sizes}, reward, data, models / 'vae.pt',
                             models / 'hppn.pt', held_out, QUIET, out=folder / reward,
                             seed=seed, extra=c.options.get(reward, ()))


def run_cell_seed(c, seed, s, out, say):
    """Do (cell c, seed) unless its record exists; return its record."""
    folder = out / c.name / f'c{seed}'
    record = folder / RECORD
    if record.exists():
        return json.loads(record.read_text())
    held_out = demo.held_out_of(s)
    base, data = shared(c, s, held_out, out, say)
    reused = {'g_only', 'g_plus_h'} - set(c.trains)
    ref = run_cell_seed(ab.cell('reference'), seed, s, out, say) if reused else None
    st = demo.Stages(folder, say)
    st.keys.update(base.keys)
    policies = {r: train(st, s, c, r, seed, data, base.runs, held_out, folder)
                for r in c.trains}
    reduced = {**s, **ab.USER_TEST}
    ut = demo.user_test_stage(st, reduced, base.runs / 'vae.pt', base.runs / 'hppn.pt',
                              policies, QUIET, folder / 'user_test')
    episodes = json.loads((ut / 'episodes.json').read_text())['episodes']
    generations = {r: _generations(folder / r) for r in c.trains}
    if ref is not None:  # the reference's G Only: the same episodes (common random numbers)
        ref_folder = out / 'reference' / f'c{seed}'
        episodes += [e for e in json.loads((ref_folder / 'user_test' / 'episodes.json')
                                           .read_text())['episodes']
                     if e['policy'] not in c.trains]
        generations |= {r: g for r, g in ref['generations'].items() if r not in c.trains}
    out_record = {'cell': c.name, 'seed': seed, **ab.run_summary(episodes, generations),
                  'times': st.times, 'commit': results_page.commit(demo.ROOT)}
    record.write_text(json.dumps(out_record, indent=1))
    say(f'{c.name} seed {seed}: ' + ', '.join(
        f'{f["id"]} {"holds" if f["holds"] else "no"}' for f in out_record['findings']))
    return out_record


def merge(a):
    cells, times = {}, {}
    for c in ab.CELLS:
        for path in sorted((a.out / c.name).glob(f'c*/{RECORD}')):
            r = json.loads(path.read_text())
            if r['seed'] < ab.CMA_SEEDS:
                cells.setdefault(c.name, []).append(r)
                for name, t in r['times'].items():
                    if not t.get('cached') and t.get('seconds') is not None:
                        key = f'{c.name}.{name}'
                        times.setdefault(key, {'seconds': 0.0, 'cached': False})
                        times[key]['seconds'] += t['seconds']
    if not cells:
        sys.exit(f'ablations: error: no finished record under {a.out}')
    body = ab.body(cells)
    header = results_page.header_block(demo.ROOT, times, [
        ('records', f'{sum(map(len, cells.values()))} of {len(ab.CELLS) * ab.CMA_SEEDS}'),
        ('records run at commits', ', '.join(sorted({r.get('commit', '?')[:12]
                                                       for rs in cells.values() for r in rs}))),
        ('stage times', 'summed over the seeds of each cell')])
    a.results.mkdir(parents=True, exist_ok=True)
    page = a.results / 'ablations.md'
    page.write_text(results_page.page('Ablations: why G + H is not smoother here', header,
                                      body))
    (a.results / 'ablations.json').write_text(json.dumps(
        {c: [{k: r[k] for k in ('seed', 'findings', 'means', 'generations')} for r in rs]
         for c, rs in cells.items()}, indent=1))
    print(f'ablations: {sum(map(len, cells.values()))} records merged; results page {page}')


def main(argv=None):
    a = parse(argv)
    _, s = demo.sizes()
    os.environ.setdefault('ROS_DOMAIN_ID', '43')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    a.out.mkdir(parents=True, exist_ok=True)
    if not a.merge:
        log = a.out / 'ablations.log'
        say = functools.partial(_log, log)
        names = a.cell or [c.name for c in ab.CELLS]
        print(f'ablations: cells {" ".join(names)} x {a.seeds} seeds; stage lines in {log}',
              flush=True)
        for name in names:
            for seed in range(a.seeds):
                r = run_cell_seed(ab.cell(name), seed, s, a.out, say)
                print(f'ablations: {name} seed {seed}: ' + ', '.join(
                    f'{f["id"]} {"holds" if f["holds"] else "no"}' for f in r['findings']),
                      flush=True)
    merge(a)


if __name__ == '__main__':
    main()
