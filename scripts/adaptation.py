"""make adaptation: generic against personalised guidance on new people (guide_eval.adaptation).

After `make demo` (its generic HPPN, VAE, G Only and baseline in runs/demo), each draw of new
people (development, then confirmation) runs person by person in a process pool; every
person is a folder runs/adaptation/<draw>/<id>/ that ends with person.json, so a killed
run redoes only the unfinished people. Then docs/results/adaptation.md and
adaptation.json.

    python scripts/adaptation.py                        # both draws, then the page
    python scripts/adaptation.py --draw development     # one draw (the page has only it)
"""

import argparse
import json
import pathlib
import sys
import time

import demo  # scripts/demo.py, beside this file: the paths

from guide_eval import adaptation as ad
from guide_eval import results_page
from guide_hppn import checkpoint

OUT = demo.ROOT / 'runs' / 'adaptation'
RESULTS = demo.ROOT / 'docs' / 'results'


def parse_draws(argv, prog, description, out, page, what='people'):
    """Parse the arguments of a command over draws of new people (this one, person_check)."""
    p = argparse.ArgumentParser(prog=prog, description=description,
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--draw', action='append', choices=list(ad.DRAWS),
                   help='run only this draw (repeatable; default: both)')
    p.add_argument('--people', type=int, default=ad.PEOPLE, help='people per draw')
    p.add_argument('--jobs', type=int, default=2, help='people at once (one core each)')
    p.add_argument('--models', type=pathlib.Path, default=demo.RUNS,
                   help="folder of the generic checkpoints (the demo's)")
    p.add_argument('--out', type=pathlib.Path, default=out, help=f'folder of the {what}')
    p.add_argument('--results', type=pathlib.Path, default=RESULTS,
                   help=f'folder of {page}.md and {page}.json')
    a = p.parse_args(argv)
    if a.people < 2 or a.jobs < 1:
        p.error('--people must be at least 2 and --jobs at least 1')
    return a


def write_page(a, page, title, times, shas, body, reports):
    """Write docs/results/<page>.md (header: the models, the people, the times) and its JSON."""
    extra = [('generic models (SHA-256)', ', '.join(f'{k} {v}' for k, v in shas.items())),
             ('people per draw', a.people)]
    header = results_page.header_block(demo.ROOT, times, extra)
    a.results.mkdir(parents=True, exist_ok=True)
    (a.results / f'{page}.md').write_text(results_page.page(title, header, body))
    (a.results / f'{page}.json').write_text(json.dumps(reports, indent=1, default=str))
    print(f'{page}: wrote {a.results / f"{page}.md"}')


def parse(argv=None):
    return parse_draws(argv, 'adaptation', 'adaptation: calibration, adapt_hppn, adapt_policy '
                       'and the user test for each new person of each draw; then '
                       'docs/results/adaptation.md.', OUT, 'adaptation')


def main(argv=None):
    a = parse(argv)
    try:
        models = ad.Models.in_folder(a.models)
    except FileNotFoundError as err:
        sys.exit(f'adaptation: {err}')
    # A person's folder is reused only by the same code too (its settings carry the digest
    # of every package a person's run imports): a changed controller redoes everyone.
    settings = {**ad.default_settings(),
                'code': demo.code_digest(demo.WORLD + ('guide_hppn', 'guide_policy',
                                                        'guide_eval'), skip=())}
    reports, times = {}, {}
    for draw in a.draw or list(ad.DRAWS):
        began = time.perf_counter()
        results = ad.run_draw(draw, models, a.out, a.people, a.jobs, settings)
        times[f'{draw} draw'] = {'seconds': time.perf_counter() - began}
        reports[draw] = ad.evaluate(results)
        reports[draw]['person_seconds'] = sorted(r['seconds'] for r in results)
    shas = {name: checkpoint.read(path)['sha256'][:12]
            for name, path in vars(models).items()}
    write_page(a, 'adaptation', 'guide adaptation: generic against personalised guidance on '
               'new people', times, shas, ad.markdown(reports), reports)

if __name__ == '__main__':
    main()
