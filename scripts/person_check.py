"""make person-check: the generic guides with and without the person check on new people.

After `make demo` (its HPPN, VAE, baseline, G Only and G + H in runs/demo), each draw of new
people (development, then confirmation) runs the user test with the controller's person
check and without it (guide_eval.person_check); then docs/results/person_check.md and
person_check.json.

    python scripts/person_check.py                       # both draws, then the page
    python scripts/person_check.py --draw development    # one draw (the page has only it)
"""

import sys
import time

import adaptation  # scripts/adaptation.py, beside this file: the arguments, the page
import demo  # scripts/demo.py: the paths

from guide_eval import person_check as pc
from guide_hppn import checkpoint

OUT = demo.ROOT / 'runs' / 'person_check'


def parse(argv=None):
    return adaptation.parse_draws(
        argv, 'person_check', 'person_check: the user test on new people with the person '
        'check and without it; then docs/results/person_check.md.', OUT, 'person_check',
        what='user tests')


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
    adaptation.write_page(a, 'person_check', 'guide person check: the generic guides with and '
                          'without it on new people', times, shas, pc.markdown(reports),
                          reports)

if __name__ == '__main__':
    main()
