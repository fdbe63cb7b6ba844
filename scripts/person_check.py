"""make person-check: the generic guides with and without the person check on new people.

After `make demo` (its HPPN, VAE, baseline, G Only and G + H in runs/demo), each draw of new
people (development, then confirmation) runs the user test with the controller's person
check and without it (guide_eval.person_check); then docs/results/person_check.md and
person_check.json.

    python scripts/person_check.py                       # both draws, then the page
    python scripts/person_check.py --draw development    # one draw (the page has only it)
"""

import argparse
import json
import pathlib
import sys
import time

import demo  # scripts/demo.py, beside this file: the paths

from guide_eval import person_check as pc
from guide_eval import results_page
from guide_hppn import checkpoint

OUT = demo.ROOT / 'runs' / 'person_check'
RESULTS = demo.ROOT / 'docs' / 'results'


def parse(argv=None):
    p = argparse.ArgumentParser(
        prog='person_check', formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description='person_check: the user test on new people with the person check and '
        'without it; then docs/results/person_check.md.')
    p.add_argument('--draw', action='append', choices=list(pc.DRAWS),
                   help='run only this draw (repeatable; default: both)')
    p.add_argument('--people', type=int, default=pc.PEOPLE, help='people per draw')
    p.add_argument('--jobs', type=int, default=2, help='people at once (one core each)')
    p.add_argument('--models', type=pathlib.Path, default=demo.RUNS,
                   help="folder of the generic checkpoints (the demo's)")
    p.add_argument('--out', type=pathlib.Path, default=OUT, help='folder of the user tests')
    p.add_argument('--results', type=pathlib.Path, default=RESULTS,
                   help='folder of person_check.md and person_check.json')
    a = p.parse_args(argv)
    if a.people < 2 or a.jobs < 1:
        p.error('--people must be at least 2 and --jobs at least 1')
    return a


def main(argv=None):
    a = parse(argv)
    reports, times = {}, {}
    for draw in a.draw or list(pc.DRAWS):
        began = time.perf_counter()
        try:
            results = pc.run_draw(draw, a.models, a.out, a.people, a.jobs)
        except FileNotFoundError as err:
            sys.exit(f'person_check: {err}')
        times[f'{draw} draw'] = {'seconds': time.perf_counter() - began}
        reports[draw] = pc.evaluate(results)
    shas = {name: checkpoint.read(path)['sha256'][:12] for name, path in (
        ('hppn', a.models / 'hppn.pt'), ('g_only', a.models / 'g_only' / 'policy.pt'),
        ('g_plus_h', a.models / 'g_plus_h' / 'policy.pt'), ('baseline', a.models / 'baseline.pt'))}
    extra = [('generic models (SHA-256)', ', '.join(f'{k} {v}' for k, v in shas.items())),
             ('people per draw', a.people)]
    header = results_page.header_block(demo.ROOT, times, extra)
    a.results.mkdir(parents=True, exist_ok=True)
    (a.results / 'person_check.md').write_text(results_page.page(
        'guide person check: the generic guides with and without it on new people', header,
        pc.markdown(reports)))
    (a.results / 'person_check.json').write_text(json.dumps(reports, indent=1, default=str))
    print(f'person_check: wrote {a.results / "person_check.md"}')


if __name__ == '__main__':
    main()
