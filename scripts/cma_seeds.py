"""CMA-ES over several seeds on the demo's HPPN: which user-test findings hold for each seed.

Run after `make demo` (it reads runs/demo/{hppn,vae,baseline}.pt and bags/demo/sim):

    source scripts/env.sh && python scripts/cma_seeds.py 1 2 3

For each seed, train_policy trains G Only and G + H with the demo's settings (its
generations, patience and held-out participants; `--seed` draws the goals, the starts and
CMA-ES's samples), then user_test runs them and the demo's baseline on the demo's test
population. Seed 0 is the demo's own run, read from runs/demo. The table goes to stdout
and runs/cma_seeds/summary.md; finished seeds are reused (delete their folder to rerun).
About 4.5 minutes a seed on two cores.
"""

import json
import subprocess
import sys

import demo  # scripts/demo.py, beside this file: the demo's settings and paths, one definition

OUT = demo.ROOT / 'runs' / 'cma_seeds'
SHORT = {"g_only path error below the baseline's": 'G Only < baseline (Fréchet)',
         "g_plus_h path error below the baseline's": 'G + H < baseline (Fréchet)',
         'G Only and G + H path errors not different': 'G Only = G + H (Fréchet)',
         'G + H smoother (SPARC closer to 0) than g_only': 'G + H smoother than G Only',
         'G + H smoother (SPARC closer to 0) than baseline': 'G + H smoother than baseline',
         'completion times similar (within 20 % of their mean)': 'times similar',
         'G + H starts slowing earlier before stopping than the others': 'G + H slows earlier'}


def exe(package, name):
    return str(demo.ROOT / 'install' / package / 'lib' / package / name)


def run_seed(seed, s, held_out):
    """Train both rewards and run the user test for one seed; return its report.json path."""
    runs, out = demo.RUNS, OUT / f'seed{seed}'
    report = out / 'user_test' / 'report.json'
    if report.exists():
        return report
    policies = {}
    for reward in ('g_only', 'g_plus_h'):
        policies[reward] = out / reward / 'policy.pt'
        subprocess.run([exe('guide_policy', 'train_policy'), '--reward', reward, '--data',
                        str(demo.BAGS / 'sim'), '--hppn', str(runs / 'hppn.pt'), '--vae',
                        str(runs / 'vae.pt'), '--held-out', *held_out, '--generations',
                        str(s['generations']), '--patience', str(s['patience']), '--seed',
                        str(seed), '--out', str(out / reward), '--no-progress'], check=True)
    subprocess.run([exe('guide_sim', 'user_test'), '--hppn', str(runs / 'hppn.pt'), '--vae',
                    str(runs / 'vae.pt'), '--policy', f'baseline={runs / "baseline.pt"}',
                    *[f'{k}={v}' for k, v in policies.items()], '--participants',
                    str(s['test_participants']), '--trials', str(s['trials']), '--jobs', '2',
                    '--out', str(out / 'user_test'), '--no-progress'], check=True)
    return report


def _test(finding):
    """Return ' (t = ..., p = ...)' of a finding tested by a t-test, else ''."""
    if 'p' not in finding:
        return ''
    p = 'p < 0.001' if finding['p'] < 0.001 else f'p = {finding["p"]:.3f}'
    return f' (t = {finding["t"]:.2f}, {p})'


def row(seed, report):
    d = json.loads(report.read_text())
    su = d['summary']
    cells = [f'{su[k]["frechet_m"]["mean"]:.3f}' for k in ('baseline', 'g_only', 'g_plus_h')]
    cells += [('holds' if f['holds'] else '**no**') + _test(f) for f in d['findings']]
    return f'| {seed} | ' + ' | '.join(cells) + ' |', [f['finding'] for f in d['findings']]


def main():
    seeds = [int(a) for a in sys.argv[1:]] or [1, 2, 3]
    _, s = demo.sizes()
    n = s['participants']
    held_out = [f'P{n - 2:02d}', f'P{n - 1:02d}']
    demo_report = demo.RUNS / 'user_test' / 'report.json'
    if not demo_report.exists():
        sys.exit('cma_seeds: error: run `make demo` first (no runs/demo/user_test)')
    OUT.mkdir(parents=True, exist_ok=True)
    lines, names = [], None
    for seed in [0] + [x for x in seeds if x != 0]:
        report = demo_report if seed == 0 else run_seed(seed, s, held_out)
        line, names = row(seed, report)
        lines.append(line)
    head = ['CMA-ES seed', 'Fréchet baseline (m)', 'G Only (m)', 'G + H (m)',
            *[SHORT.get(x, x) for x in names]]
    table = '\n'.join(['| ' + ' | '.join(head) + ' |', '|' + ' --- |' * len(head), *lines])
    text = (f'User-test findings per CMA-ES seed (seed 0: the demo; {s["test_participants"]} '
            f'test participants x 7 paths x {s["trials"]} trials each; paired t-tests over '
            'participants, p < 0.05 counts; the paper\'s direction is t < 0 for "<" and t > 0 '
            f'for "smoother")\n\n{table}\n')
    (OUT / 'summary.md').write_text(text)
    print(text)


if __name__ == '__main__':
    main()
