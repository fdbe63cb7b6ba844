"""The adaptation experiment (#26): generic against personalised, on new people.

`make adaptation` (scripts/adaptation.py) after `make demo`, whose generic HPPN, VAE, G Only
guide and baseline it reads. Each new person (guide_sim.participant.NEW_KINDS: three of
eight in the training ranges, five outside them) of a draw walks

1. a calibration session of max(CURVE) random-guidance episodes of 15-30 s, and
   a second, held-out session of HOLDOUT_EPISODES (what the robot records with the
   data-collection launch; guide_sim.collect.collect_person);
2. adapt_hppn on the first K calibration episodes for every K of CURVE (the learning
   curve), and adapt_policy from the generic G Only on the K = K_DEFAULT model;
3. the HPPN's closed-loop position error at 1 / 2 / 5 / 10 s on the held-out session:
   the generic model's and each personalised one's;
4. the user test (guide_eval.user_test.run_participant, every path, TRIALS trial): the
   baseline and the generic G Only on the generic HPPN, the personalised G Only on the
   person's own (its episodes meet the same world noise: common random numbers).

People run in a process pool, one person a job, each in its own folder with a
person.json written last: a killed run redoes only the people without one. Two draws:
'development' (new_development, for trying the design) and 'confirmation'
(new_confirmation, the figures; nothing was tuned on it). The statistics (fixed here
before the first run): over the people outside the training ranges, one Holm family
(OUTSIDE); over those in them, the non-inferiority of the personalised guide (INSIDE).
"""

from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
import json
import math
import pathlib
import shutil
import time

import numpy as np

from guide_common.streams import Purpose
from guide_eval import report
from guide_eval.report import Finding

DRAWS = {'development': 'new_development', 'confirmation': 'new_confirmation'}
"""The draws of new people by name: their user_test population."""
PEOPLE = 16
"""People per draw: 6 in the training ranges, 10 outside (2 of each kind)."""
HOLDOUT_EPISODES = 5
"""Episodes of the held-out session that scores the HPPNs."""
CURVE = (1, 2, 5, 10)
"""Calibration episodes K of the learning curve; the calibration session is max(CURVE)."""
CALIBRATION_EPISODES = max(CURVE)
K_DEFAULT = 5
"""K of the personalised guide (#26: by default five episodes)."""
TRIALS = 1
"""Trials of every path per policy in the user test."""
CALIBRATION_SLOT = 100
HOLDOUT_SLOT = 101
"""The path slots of the two sessions' streams, beyond the user test's paths 1-7."""
POLICIES = ('baseline', 'g_only', 'g_only_personal')
FRECHET_NI_MARGIN_M = 0.05
"""The personalised guide's path error may exceed the generic one's by less than this."""
HPPN_TARGET_SHARE = 0.7
"""#26: the personalised HPPN's 5 s error at least 30 % below the generic one's."""
PREMATURE_TARGET = 0.05
"""#26: at most 5 % of the generic guide's episodes stopped with > 1 m left."""

OUTSIDE = (
    Finding('frechet_personal_below_generic', "The personalised guide's path error below the "
            "generic guide's", 'difference', 'frechet_m', 'g_only_personal', 'g_only',
            '(#26)', 'less'),
    Finding('frechet_generic_below_baseline', "The generic guide's path error below the "
            "baseline's", 'difference', 'frechet_m', 'g_only', 'baseline', '(#26)', 'less'),
    Finding('hppn_5s_personal_below_generic', "The personalised HPPN's 5 s closed-loop error "
            "below the generic one's", 'difference', 'hppn_5s_m', 'hppn_personal',
            'hppn_generic', '(#26)', 'less'),
)
"""People outside the training ranges: one family, Holm-corrected."""
INSIDE = (
    Finding('frechet_personal_noninferior', "The personalised guide's path error not worse "
            f"than the generic guide's by {FRECHET_NI_MARGIN_M} m or more", 'noninferiority',
            'frechet_m', 'g_only_personal', 'g_only', '(#26)', margin=FRECHET_NI_MARGIN_M),
)
"""People in the training ranges: personalising must not hurt (one-sided, margin stated)."""


@dataclass(frozen=True)
class Models:
    """The generic checkpoints the experiment starts from (the demo's)."""

    hppn: str
    vae: str
    g_only: str
    baseline: str

    @classmethod
    def in_folder(cls, folder):
        folder = pathlib.Path(folder)
        models = cls(str(folder / 'hppn.pt'), str(folder / 'vae.pt'),
                     str(folder / 'g_only' / 'policy.pt'), str(folder / 'baseline.pt'))
        missing = [p for p in asdict(models).values() if not pathlib.Path(p).is_file()]
        if missing:
            raise FileNotFoundError(f'not found: {", ".join(missing)}; run make demo first')
        return models

    def digests(self) -> dict:
        """Return {name: SHA-256 of the checkpoint's tensors}."""
        from guide_hppn import checkpoint

        return {name: checkpoint.read(path)['sha256'] for name, path in asdict(self).items()}


def session_stream(population: str, run: int, index: int, slot: int):
    """Return the stream(purpose, episode=None) of one of a new person's sessions."""
    from guide_eval.user_test import stream

    def of(purpose: Purpose, episode=None):
        return stream(population, run, index, purpose, slot, 0 if episode is None else
                      episode + 1)
    return of


def kind_of(index: int) -> str:
    from guide_sim.participant import NEW_KINDS

    return NEW_KINDS[index % len(NEW_KINDS)]


def _record_sessions(folder, traits, population, run, index, episodes, holdout):
    """Record the calibration and held-out sessions; return their folders (one bag each)."""
    from guide_sim.collect import collect_person

    bags = {}
    for name, slot, count in (('calibration', CALIBRATION_SLOT, episodes),
                              ('holdout', HOLDOUT_SLOT, holdout)):
        bag = folder / name / traits.participant_id
        collect_person(bag, traits, session_stream(population, run, index, slot), count)
        bags[name] = bag.parent
    return bags


def _hppn_errors(paths: dict, vae: str, holdout):
    """Return {name: closed-loop errors} of each HPPN on the held-out episodes.

    Every HPPN is checked against the one VAE, whose latents are encoded once.
    """
    from guide_hppn.checks import check_pair
    from guide_hppn.data import load_episodes
    from guide_hppn.evaluate import closed_loop_errors
    from guide_hppn.vae import encode_frames

    episodes, _ = load_episodes([str(holdout)])
    pairs = {name: check_pair(path, vae) for name, path in paths.items()}
    encoder = next(iter(pairs.values())).vae.model
    latents = [encode_frames(encoder, e.depth[:, None]) for e in episodes]
    return {name: closed_loop_errors(pair.hppn.model, episodes, latents)
            for name, pair in pairs.items()}


def run_person(args) -> dict:
    """One new person's sessions, adaptations, HPPN errors and user test (a worker's job)."""
    draw, index, models, out, settings = args
    from guide_eval.user_test import run_participant, test_traits
    from guide_hppn.adapt_hppn import AdaptHppnConfig, adapt_hppn
    from guide_policy import goal_paths
    from guide_policy.adapt_policy import AdaptPolicyConfig, adapt_policy

    began = time.perf_counter()
    population = DRAWS[draw]
    traits = test_traits(population, 0, index)
    folder = pathlib.Path(out) / draw / traits.participant_id
    done = folder / 'person.json'
    if done.is_file():
        saved = json.loads(done.read_text())
        if saved.get('settings') == settings:
            return saved
    if folder.exists():  # unfinished or of other settings: nothing of it is reused
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    bags = _record_sessions(folder, traits, population, 0, index, max(settings['curve']),
                            settings['holdout_episodes'])
    calibration = [str(bags['calibration'])]
    adapted, hppns = {}, {'generic': models.hppn}
    for k in settings['curve']:
        path = folder / f'hppn_k{k}.pt'
        adapted[k] = adapt_hppn(AdaptHppnConfig(models.hppn, models.vae, calibration, str(path),
                                                episodes=k, steps=settings['adapt_steps'],
                                                prior_weight=settings['prior_weight'],
                                                lr=settings['lr']))
        hppns[f'k{k}'] = str(path)
    personal_hppn = hppns[f'k{settings["k"]}']
    guide = adapt_policy(AdaptPolicyConfig(models.g_only, personal_hppn, models.vae,
                                           calibration, str(folder / 'guide'),
                                           generations=settings['generations'], jobs=1,
                                           show_progress=False))
    errors = _hppn_errors(hppns, models.vae, bags['holdout'])
    policies = {'baseline': models.baseline, 'g_only': models.g_only,
                'g_only_personal': str(folder / 'guide' / 'policy.pt')}
    paths = settings['paths'] or list(goal_paths.user_test_paths())
    episodes = run_participant((population, 0, index, models.hppn, models.vae, policies,
                                paths, settings['trials'], 'blocks',
                                {'g_only_personal': personal_hppn}))
    result = {'settings': settings, 'draw': draw, 'index': index,
              'person': traits.participant_id, 'kind': kind_of(index),
              'traits': traits.as_dict(), 'hppn_errors': errors,
              'adaptation': {str(k): {n: v for n, v in m.items() if n != 'seconds'}
                             for k, m in adapted.items()},
              'guide': {n: v for n, v in guide.items() if n != 'seconds'},
              'episodes': episodes, 'seconds': time.perf_counter() - began}
    done.write_text(json.dumps(result))
    return json.loads(done.read_text())  # as a rerun reads it back


def run_draw(draw: str, models: Models, out, people: int = PEOPLE, jobs: int = 2,
             settings=None, progress=print) -> list:
    """Return every person's result of a draw (the finished ones read back).

    The generic models' SHA-256 join the settings: a person done with other models is redone.
    """
    settings = {**(settings or default_settings()), 'models': models.digests()}
    jobs_args = [(draw, i, models, str(out), settings) for i in range(people)]
    results = []
    if jobs <= 1:
        for a in jobs_args:
            results.append(run_person(a))
            progress(f'adaptation {draw}: {results[-1]["person"]} ({results[-1]["kind"]}) '
                     f'done in {results[-1]["seconds"]:.0f} s')
        return results
    with ProcessPoolExecutor(jobs) as pool:
        for r in pool.map(run_person, jobs_args):
            progress(f'adaptation {draw}: {r["person"]} ({r["kind"]}) done in '
                     f'{r["seconds"]:.0f} s')
            results.append(r)
    return results


def default_settings(**changes) -> dict:
    """Return the experiment's settings (a person's result is redone when they differ).

    curve: the K of the learning curve (its largest is the calibration session's length);
    paths: the user test's paths (None: all seven); adapt_steps, generations: adapt_hppn's
    and adapt_policy's budgets.
    """
    from guide_hppn.adapt_hppn import PRIOR_WEIGHT, STEPS, AdaptHppnConfig
    from guide_policy.adapt_policy import GENERATIONS

    settings = {'curve': list(CURVE), 'k': K_DEFAULT, 'trials': TRIALS, 'paths': None,
                'holdout_episodes': HOLDOUT_EPISODES, 'adapt_steps': STEPS,
                'prior_weight': PRIOR_WEIGHT, 'lr': AdaptHppnConfig('', '', [], '').lr,
                'generations': GENERATIONS}
    unknown = set(changes) - set(settings)
    if unknown:
        raise ValueError(f'unknown settings {sorted(unknown)}')
    settings.update(changes)
    if settings['k'] not in settings['curve']:
        raise ValueError(f'k {settings["k"]} is not on the curve {settings["curve"]}')
    return settings


def _records(results):
    """Return the user-test episodes with `premature`, and the HPPN errors as records."""
    episodes, hppn = [], []
    for r in results:
        for e in r['episodes']:
            episodes.append({**e, 'premature': float(report.premature(e))})
        k = f'k{r["settings"]["k"]}'
        for name, policy in (('generic', 'hppn_generic'), (k, 'hppn_personal')):
            value = r['hppn_errors'][name].get('5s')
            hppn.append({'participant': r['person'], 'policy': policy,
                         'hppn_5s_m': math.nan if value is None else value})
    return episodes, hppn


def _mean(values):
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.mean(values)) if values else math.nan


def evaluate(results) -> dict:
    """Return the draw's report: the criteria, both families, the curve, per-kind tables."""
    episodes, hppn = _records(results)
    outside = {r['person'] for r in results if r['kind'] != 'in_range'}
    inside = {r['person'] for r in results if r['kind'] == 'in_range'}

    def of(records, people):
        return [x for x in records if x['participant'] in people]
    names = set(POLICIES) | {'hppn_generic', 'hppn_personal'}
    out_family = report.evaluate_family(of(episodes, outside) + of(hppn, outside), names,
                                        OUTSIDE)
    in_family = report.evaluate_family(of(episodes, inside), names, INSIDE)
    return {'people': len(results), 'outside': sorted(outside), 'inside': sorted(inside),
            'outside_family': out_family, 'inside_family': in_family,
            'criteria': _criteria(episodes, hppn, outside, out_family, in_family),
            'curve': _curve(results), 'kinds': _kinds(results),
            'secondary': {'outside': _secondary(of(episodes, outside)),
                          'inside': _secondary(of(episodes, inside))}}


def _criteria(episodes, hppn, outside, out_family, in_family):
    """Return the issue's checks, each as measured: the value, its target, whether met."""
    generic = [e for e in episodes if e['participant'] in outside and e['policy'] == 'g_only']
    share = _mean([e['premature'] for e in generic])
    ratio = (_mean([x['hppn_5s_m'] for x in hppn if x['participant'] in outside
                    and x['policy'] == 'hppn_personal'])
             / _mean([x['hppn_5s_m'] for x in hppn if x['participant'] in outside
                      and x['policy'] == 'hppn_generic']))
    rows = {r['id']: r for r in out_family + in_family}

    def holds(i):
        return bool(rows[i]['holds']) if i in rows else False
    return [
        {'check': "outside the ranges: the generic guide's premature stops", 'value': share,
         'target': f'<= {PREMATURE_TARGET:.0%}', 'met': bool(share <= PREMATURE_TARGET)},
        {'check': "outside: the generic guide's path error below the baseline's (Holm)",
         'value': rows.get('frechet_generic_below_baseline', {}).get('p_holm'),
         'target': 'holds', 'met': holds('frechet_generic_below_baseline')},
        {'check': 'outside: personalised / generic HPPN 5 s closed-loop error', 'value': ratio,
         'target': f'<= {HPPN_TARGET_SHARE}', 'met': bool(ratio <= HPPN_TARGET_SHARE)},
        {'check': "outside: the personalised guide's path error below the generic's (Holm)",
         'value': rows.get('frechet_personal_below_generic', {}).get('p_holm'),
         'target': 'holds', 'met': holds('frechet_personal_below_generic')},
        {'check': f'in the ranges: personalised non-inferior to generic (Fréchet '
                  f'+{FRECHET_NI_MARGIN_M} m)',
         'value': rows.get('frechet_personal_noninferior', {}).get('p_holm'),
         'target': 'holds', 'met': holds('frechet_personal_noninferior')},
    ]


def _curve(results):
    """Mean closed-loop error per horizon for K = 0 (generic) and each K, inside and outside."""
    curve = {}
    for group, wanted in (('outside', lambda k: k != 'in_range'),
                          ('inside', lambda k: k == 'in_range')):
        people = [r for r in results if wanted(r['kind'])]
        if not people:
            continue
        names = ['generic'] + [f'k{k}' for k in people[0]['settings']['curve']]
        curve[group] = {n: {h: _mean([r['hppn_errors'][n].get(h) for r in people])
                            for h in ('1s', '2s', '5s', '10s')} for n in names}
    return curve


def _kinds(results):
    """Per kind of person and policy: path error, premature stops, SPARC, time."""
    table = {}
    for r in results:
        for e in r['episodes']:
            row = table.setdefault(r['kind'], {}).setdefault(e['policy'], [])
            row.append(e)
    return {kind: {policy: {'episodes': len(eps),
                            'frechet_m': _mean([e['frechet_m'] for e in eps]),
                            'premature': _mean([float(report.premature(e)) for e in eps]),
                            'sparc': _mean([e['sparc'] for e in eps]),
                            'time_s': _mean([e['time_s'] for e in eps])}
                   for policy, eps in sorted(by.items())}
            for kind, by in sorted(table.items())}


def _secondary(episodes):
    """Personalised against generic guide on each measure, paired, two-sided, uncorrected."""
    return report.pairwise(episodes, ['g_only_personal', 'g_only'],
                           ['frechet_m', 'sparc', 'premature', 'time_s'])


def _fmt(value, digits=3):
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return 'n/a'
    return f'{value:.{digits}f}'


def _family_lines(rows, ci='ci', label='95 % CI'):
    lines = [f'| finding | n | mean a | mean b | a - b [{label}] | p (Holm) | holds |',
             '| --- | --- | --- | --- | --- | --- | --- |']
    for r in rows:
        lines.append(f'| {r["finding"]} | {r["n"]} | {_fmt(r["mean_a"])} | '
                     f'{_fmt(r["mean_b"])} | {_fmt(r["mean_diff"])} [{_fmt(r[ci][0])}, '
                     f'{_fmt(r[ci][1])}] | {_fmt(r["p_holm"])} | '
                     f'{"yes" if r["holds"] else "no"} |')
    return lines


def criteria_lines(criteria):
    """Return the rows of a draw's table of checks: each value as measured, its target."""
    lines = ['| check | value | target | met |', '| --- | --- | --- | --- |']
    for c in criteria:
        value = c['value']
        shown = f'{value:.1%}' if 'premature' in c['check'] else _fmt(value)
        label = 'p (Holm) ' if 'Holm' in c['check'] or 'non-inferior' in c['check'] else ''
        lines.append(f'| {c["check"]} | {label}{shown} | {c["target"]} | '
                     f'{"yes" if c["met"] else "no"} |')
    return lines


def kind_lines(kinds, sparc=True):
    """Return the table of path error, premature stops (SPARC) and time per kind and guide."""
    extra = ' SPARC |' if sparc else ''
    lines = [f'| kind | guide | episodes | Fréchet (m) | stopped > 1 m early |{extra} time (s) |',
             '| --- ' * (6 + sparc) + '|']
    for kind, by in kinds.items():
        for policy, m in by.items():
            cells = [kind, policy, str(m['episodes']), _fmt(m['frechet_m']),
                     f'{m["premature"]:.0%}', *([_fmt(m['sparc'])] if sparc else []),
                     _fmt(m['time_s'], 1)]
            lines.append('| ' + ' | '.join(cells) + ' |')
    return lines


def draw_markdown(name: str, rep: dict) -> str:
    """Return one draw's section: the checks, both families, the learning curve, the kinds."""
    lines = [f'## The {name} draw: {rep["people"]} new people ({len(rep["outside"])} outside '
             f'the training ranges, {len(rep["inside"])} in them)', '',
             '### The checks of #26, as measured', '', *criteria_lines(rep['criteria'])]
    lines += ['', '### Outside the training ranges (one family, Holm)', '',
              *_family_lines(rep['outside_family']), '',
              '### In the training ranges (non-inferiority, one-sided: p tests a - b against '
              "the margin; the 90 % CI's upper end is below the margin when it holds)", '',
              *_family_lines(rep['inside_family'], 'ci90', '90 % CI'), '',
              '### Learning curve: HPPN closed-loop position error (m) on the held-out session',
              '', '| people | model | 1 s | 2 s | 5 s | 10 s |',
              '| --- | --- | --- | --- | --- | --- |']
    for group, by in rep['curve'].items():
        for model, hs in by.items():
            label = 'generic' if model == 'generic' else f'personalised, K = {model[1:]}'
            lines.append(f'| {group} | {label} | ' + ' | '.join(_fmt(hs[h]) for h in
                                                              ('1s', '2s', '5s', '10s')) + ' |')
    lines += ['', '### Per kind of person and guide', '', *kind_lines(rep['kinds'])]
    lines += ['', '### Personalised against generic guide (paired, two-sided, uncorrected)', '',
              '| people | measure | n | personalised | generic | difference [95 % CI] | p |',
              '| --- | --- | --- | --- | --- | --- | --- |']
    for group, rows in rep['secondary'].items():
        for r in rows:
            lines.append(f'| {group} | {r["metric"]} | {r["n"]} | {_fmt(r["mean_a"])} | '
                         f'{_fmt(r["mean_b"])} | {_fmt(r["mean_diff"])} [{_fmt(r["ci"][0])}, '
                         f'{_fmt(r["ci"][1])}] | {_fmt(r["p_t"])} |')
    return '\n'.join(lines)


def markdown(reports: dict) -> str:
    """Return the page's body: the design in brief, then the confirmation and development draws."""
    from guide_hppn.adapt_hppn import PRIOR_WEIGHT, STEPS
    from guide_policy.adapt_policy import GENERATIONS

    intro = [
        'Generic against personalised guidance on new people (#26). Each person walks a '
        f'calibration session of {CALIBRATION_EPISODES} random-guidance episodes (15-30 s) and '
        f'a held-out session of {HOLDOUT_EPISODES}; adapt_hppn ({STEPS} Adam steps, prior '
        f'weight {PRIOR_WEIGHT:g}) personalises the generic HPPN on the first K episodes for K '
        f'= {", ".join(map(str, CURVE))}; adapt_policy ({GENERATIONS} CMA-ES generations from '
        f'the generic G Only) personalises the guide on the K = {K_DEFAULT} HPPN; the user '
        f'test runs every path {TRIALS}x with the baseline, the generic G Only and the '
        'personalised G Only. The kinds of people and their ranges are in '
        'docs/participants.md ("New people"). The statistics were fixed before the first run '
        '(guide_eval.adaptation: OUTSIDE, INSIDE); the confirmation draw is the headline, the '
        'development draw is where the design was tried.', '']
    order = [d for d in ('confirmation', 'development') if d in reports]
    return '\n'.join(intro) + '\n' + '\n\n'.join(draw_markdown(d, reports[d]) for d in order)
