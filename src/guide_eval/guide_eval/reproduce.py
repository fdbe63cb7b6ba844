"""The reproduction's bookkeeping: run index -> seeds, run folders that resume, the merge.

`make reproduce` (scripts/reproduce.py) runs N data seeds x M CMA-ES seeds. Run r is data
seed r // M with CMA-ES seed r % M, and its user test draws the confirmation population's
draw population_run(d, c), which depends on the seeds alone (not on M), so every run meets
people of its own and a wider sweep keeps the runs it had. Each run writes one folder,
d{d}_c{c}/, holding manifest.json (its seeds, settings and code digests) and, once
everything in it is written, the marker `finished` (the manifest's digest): a folder
without it, or whose manifest is not the one asked for, is redone. The merge reads only
finished folders.

Pooling: runs that share a data seed share its dataset, VAE, HPPN and baseline, so they are
not independent. Per finding, the paired differences (a - b, each run's mean over its
participants) are averaged over the CMA-ES seeds of each data seed first; the pooled
estimate is the mean of those data-seed means with a t-interval over data seeds (df = number
of data seeds - 1): CMA-ES seeds nested within data seeds.
"""

import contextlib
import hashlib
import json
import math
import pathlib
import shutil

from scipy import stats

MARKER = 'finished'
MANIFEST = 'manifest.json'
POPULATION = 'confirmation'


def seeds_of(index, cma_seeds):
    """Return (data seed, CMA-ES seed) of run index, M = cma_seeds per data seed."""
    if index < 0 or cma_seeds < 1:
        raise ValueError(f'run index {index} and {cma_seeds} CMA-ES seeds: need >= 0 and >= 1')
    return index // cma_seeds, index % cma_seeds


def run_index(data_seed, cma_seed, cma_seeds):
    """Return the run index of (data seed, CMA-ES seed): also its confirmation draw."""
    if not 0 <= cma_seed < cma_seeds:
        raise ValueError(f'CMA-ES seed {cma_seed} outside 0..{cma_seeds - 1}')
    return data_seed * cma_seeds + cma_seed


MAX_CMA_SEEDS = 1000
"""CMA-ES seeds per data seed the confirmation draws leave room for."""


def population_run(data_seed, cma_seed):
    """Return the confirmation population's draw (user_test --run) of (data seed, CMA-ES seed)."""
    if not (data_seed >= 0 and 0 <= cma_seed < MAX_CMA_SEEDS):
        raise ValueError(f'seeds ({data_seed}, {cma_seed}) outside 0.. and 0..{MAX_CMA_SEEDS - 1}')
    return data_seed * MAX_CMA_SEEDS + cma_seed


def folder_name(data_seed, cma_seed):
    return f'd{data_seed}_c{cma_seed}'


def _digest(manifest):
    return hashlib.sha256(json.dumps(manifest, sort_keys=True).encode()).hexdigest()[:16]


def state(folder, manifest):
    """Return 'finished', 'partial' (started, not finished) or 'new' for a run folder."""
    folder = pathlib.Path(folder)
    if not folder.exists():
        return 'new'
    marker, found = folder / MARKER, folder / MANIFEST
    if marker.exists() and found.exists() and marker.read_text().strip() == _digest(manifest) \
            and json.loads(found.read_text()) == manifest:
        return 'finished'
    return 'partial'


def start(folder, manifest):
    """Make folder ready to (re)do its run: return its state before.

    A finished folder is left alone. Another run's folder (another manifest) is emptied; a
    half-finished one of this run keeps its files, whose stage stamps say what is still good.
    """
    folder = pathlib.Path(folder)
    before = state(folder, manifest)
    if before == 'finished':
        return before
    found = folder / MANIFEST
    if found.exists() and json.loads(found.read_text()) != manifest:
        shutil.rmtree(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / MARKER).unlink(missing_ok=True)
    found.write_text(json.dumps(manifest, indent=1, sort_keys=True))
    return before


def finish(folder, manifest):
    """Mark folder's run finished (its outputs must all be written first)."""
    (pathlib.Path(folder) / MARKER).write_text(_digest(manifest) + '\n')


@contextlib.contextmanager
def locked(path):
    """Hold an exclusive lock on path (one builder of a data seed's shared stages)."""
    import fcntl

    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w') as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def read_runs(root, data_seeds, cma_seeds, expect=None):
    """Return (finished runs, missing folder names) of the grid under root.

    expect: manifest entries every run must have (the sweep's sizes, held-out people, code
    digests); a finished run of other settings or other code counts as missing.

    A run: {'data_seed', 'cma_seed', 'manifest', 'report', 'hppn_eval', 'times'} from the
    folder's manifest.json, report.json (the user test's), hppn_eval.json (its data seed's
    HPPN evaluation) and times.json ({'commit', 'machine', 'stages': {name: {'seconds',
    'cached'}}}, shared stages named 'data.NAME').
    """
    runs, missing = [], []
    for d in range(data_seeds):
        for c in range(cma_seeds):
            folder = pathlib.Path(root) / folder_name(d, c)
            found = folder / MANIFEST
            manifest = json.loads(found.read_text()) if found.exists() else None
            if manifest is None or state(folder, manifest) != 'finished' or any(
                    manifest.get(k) != v for k, v in (expect or {}).items()):
                missing.append(folder.name)
                continue
            runs.append({'data_seed': d, 'cma_seed': c, 'manifest': manifest,
                         **{k: json.loads((folder / f'{k}.json').read_text())
                            for k in ('report', 'hppn_eval', 'times')}})
    return runs, missing


def t_interval(values, level=0.95):
    """Return (mean, [lo, hi]) of values with a t-interval (None with fewer than two)."""
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, None
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = stats.t.ppf(0.5 + level / 2, n - 1) * sd / math.sqrt(n)
    return mean, [mean - half, mean + half]


def pool_finding(rows):
    """Pool one finding over runs: rows of (data seed, CMA-ES seed, finding dict)."""
    first = rows[0][2]
    out = {k: first.get(k) for k in ('id', 'finding', 'kind', 'metric', 'a', 'b', 'margin',
                                     'margin_share')}
    out['runs'] = len(rows)
    out['holds'] = sum(bool(f['holds']) for _, _, f in rows)
    by_seed = {}
    for d, _, f in rows:
        if f.get('mean_diff') is not None and math.isfinite(float(f['mean_diff'])):
            by_seed.setdefault(d, []).append(float(f['mean_diff']))
    out['per_data_seed'] = {str(d): sum(v) / len(v) for d, v in sorted(by_seed.items())}
    out['data_seeds'] = len(by_seed)
    out['mean_diff'], out['ci'] = (t_interval(list(out['per_data_seed'].values()))
                                   if by_seed else (None, None))
    return out


def pool(runs, family='findings'):
    """Return the pooled findings of runs (report.json's family each), in first-seen order.

    family 'learning' (two-sided: what learning buys over the classical guide) also counts
    the runs where the difference shown goes each way: 'better' and 'worse' for learning.
    """
    rows = {}
    for run in runs:
        for f in run['report'].get(family) or []:
            f = {**f, 'id': f.get('id') or f['finding']}  # a report.json without ids: wording
            rows.setdefault(f['id'], []).append((run['data_seed'], run['cma_seed'], f))
    pooled = [pool_finding(r) for r in rows.values()]
    if family == 'learning':
        from guide_eval.report import LOWER_IS_BETTER

        for out, r in zip(pooled, rows.values()):
            lower = LOWER_IS_BETTER[out['metric']]
            shown = [f for _, _, f in r if f['holds']]
            out['better'] = sum((f['mean_diff'] < 0) == lower for f in shown)
            out['worse'] = len(shown) - out['better']
    return pooled


def pool_policies(runs):
    """Return per policy its means over runs of the run means, and per path its Fréchet.

    {'summary': {policy: {metric: mean, 'stopped_share', 'own_stop_share',
                          'premature_share' and the comfort measures (where the reports
                          have them), 'runs'}},
     'per_path': {policy: {path: mean Fréchet, m}}}; a policy counts the runs that had it.
    """
    from guide_eval.report import COMFORT, METRICS, has_comfort, own_stop_share

    summary, per_path = {}, {}
    for run in runs:
        for pol, s in run['report'].get('summary', {}).items():
            row = summary.setdefault(pol, {})
            for m, _ in METRICS:
                row.setdefault(m, []).append(s[m]['mean'])
            row.setdefault('stopped_share', []).append(s['stopped_share'])
            row.setdefault('own_stop_share', []).append(own_stop_share(s))
            if 'premature_share' in s:
                row.setdefault('premature_share', []).append(s['premature_share'])
            if has_comfort(s):
                for key in ('handle_at_wall_share', 'contact_share'):
                    row.setdefault(key, []).append(s[key])
                for m, _ in COMFORT:
                    row.setdefault(m, []).append(s[m]['mean'])
        for pol, paths in run['report'].get('per_path', {}).items():
            for path, v in paths.items():
                per_path.setdefault(pol, {}).setdefault(path, []).append(v['frechet_m'])

    def mean(v):
        return sum(v) / len(v)
    return {'summary': {p: {'runs': len(r['stopped_share']), **{k: mean(v) for k, v in r.items()}}
                        for p, r in summary.items()},
            'per_path': {p: {path: mean(v) for path, v in paths.items()}
                         for p, paths in per_path.items()}}


def hppn_spread(runs, method='hppn_closed_loop'):
    """Return {horizon: {mean, sd, min, max, per_data_seed}} of the HPPN's position error."""
    per_seed = {}
    for run in runs:
        per_seed.setdefault(run['data_seed'], run['hppn_eval']['table'][method])
    out = {}
    for h in next(iter(per_seed.values()), {}):
        values = {str(d): t[h]['position_m'] for d, t in sorted(per_seed.items()) if h in t}
        v = list(values.values())
        mean = sum(v) / len(v)
        sd = math.sqrt(sum((x - mean) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else None
        out[h] = {'mean': mean, 'sd': sd, 'min': min(v), 'max': max(v), 'per_data_seed': values}
    return out


def stage_times(runs):
    """Return {stage: {'seconds': mean, 'total', 'count'}} over runs (shared stages once)."""
    seen, sums = set(), {}
    for run in runs:
        for name, t in run['times']['stages'].items():
            shared = name.startswith('data.')
            key = (run['data_seed'], name) if shared else (run['data_seed'], run['cma_seed'], name)
            if key in seen or t.get('seconds') is None:
                continue
            seen.add(key)
            sums.setdefault(name, []).append(t['seconds'])
    return {k: {'seconds': sum(v) / len(v), 'total': sum(v), 'count': len(v)}
            for k, v in sums.items()}


def merge(runs, data_seeds, cma_seeds, missing=()):
    """Return the reproduction's result (what reproduce.json holds) from finished runs."""
    return {'data_seeds': data_seeds, 'cma_seeds': cma_seeds, 'runs': len(runs),
            'missing': list(missing), 'population': POPULATION,
            'settings': runs[0]['manifest'].get('sizes') if runs else None,
            'findings': pool(runs), 'learning': pool(runs, 'learning'),
            'force': pool(runs, 'force'),
            **pool_policies(runs), 'hppn_closed_loop_m': hppn_spread(runs),
            'per_run': [{'data_seed': r['data_seed'], 'cma_seed': r['cma_seed'],
                         'run': r['manifest'].get('run'),
                         'holds': {f.get('id') or f['finding']: bool(f['holds'])
                                   for f in r['report'].get('findings', [])}}
                        for r in runs],
            'commits': sorted({r['times'].get('commit', '?') for r in runs}),
            'machines': sorted({r['times'].get('machine', '?') for r in runs}),
            'stage_seconds': stage_times(runs)}
