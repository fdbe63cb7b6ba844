"""The person check judged (#26 item 1): the generic guides with it and without it, on new people.

`make person-check` (scripts/person_check.py) after `make demo`, whose generic HPPN, VAE
and guides it reads. For each draw of new people (guide_eval.adaptation.DRAWS: the same
people as the adaptation experiment, guide_sim.participant.NEW_KINDS, five kinds of
eight outside the training ranges) the user test runs twice on the same streams (common
random numbers): with the controller's person check (guide_policy.person_trust, the
default) and without it (its policies named `<policy>_nocheck`). The statistics, fixed
before the first run: over the people outside the training ranges one Holm family
(OUTSIDE: the check lowers path error and premature stops; the checked guides beat the
baseline); over those in them the checked guides' non-inferiority (INSIDE, margin
FRECHET_NI_MARGIN_M). 'development' is for trying the design; 'confirmation' gives the
figures, and nothing was tuned on it.
"""

import pathlib

from guide_eval import report
from guide_eval.adaptation import (
    DRAWS,
    FRECHET_NI_MARGIN_M,
    PEOPLE,
    PREMATURE_TARGET,
    _family_lines,
    _mean,
    criteria_lines,
    kind_lines,
    kind_of,
)
from guide_eval.report import Finding

POLICIES = ('baseline', 'g_only', 'g_plus_h')
TRIALS = 1
"""Trials of every path per policy."""
NOCHECK = '_nocheck'


def _finding(metric, policy, against, alternative='less'):
    text = {'frechet_m': 'path error', 'premature': 'premature stops'}[metric]
    name = {'g_only': 'G Only', 'g_plus_h': 'G + H', 'baseline': 'the baseline'}
    if against == policy + NOCHECK:
        what = f"{name[policy]}'s {text} with the check below without it"
    else:
        what = f"{name[policy]}'s {text} (checked) below {name[against]}'s (checked)"
    return Finding(f'{metric}_{policy}_below_{against}', what, 'difference', metric, policy,
                   against, '(#26)', alternative)


OUTSIDE = tuple(_finding(m, p, p + NOCHECK) for m in ('frechet_m', 'premature')
                for p in ('g_only', 'g_plus_h')) + (
    _finding('frechet_m', 'g_only', 'baseline'), _finding('frechet_m', 'g_plus_h', 'baseline'))
"""People outside the training ranges: one family, Holm-corrected."""
INSIDE = tuple(
    Finding(f'frechet_{p}_check_noninferior', f"{n}'s path error with the check not worse than "
            f'without it by {FRECHET_NI_MARGIN_M} m or more', 'noninferiority', 'frechet_m', p,
            p + NOCHECK, '(#26)', margin=FRECHET_NI_MARGIN_M)
    for p, n in (('g_only', 'G Only'), ('g_plus_h', 'G + H')))
"""People in the training ranges: the check must not hurt (one-sided, margin stated)."""


def run_draw(draw, models: pathlib.Path, out: pathlib.Path, people=PEOPLE, jobs=2,
             show_progress=True) -> dict:
    """Run one draw's user test with and without the check; return {'check'|'none': result}."""
    from guide_eval.user_test import run_user_test

    policies = {'baseline': models / 'baseline.pt', 'g_only': models / 'g_only' / 'policy.pt',
                'g_plus_h': models / 'g_plus_h' / 'policy.pt'}
    missing = [str(p) for p in (models / 'hppn.pt', models / 'vae.pt', *policies.values())
               if not p.is_file()]
    if missing:
        raise FileNotFoundError(f'not found: {", ".join(missing)}; run make demo first')
    return {name: run_user_test(models / 'hppn.pt', models / 'vae.pt', policies,
                                out / draw / name, people, TRIALS,
                                population=DRAWS[draw], jobs=jobs,
                                show_progress=show_progress, person_check=check)
            for name, check in (('check', True), ('none', False))}


def _episodes(results) -> list:
    """Both runs' episodes in one list, the unchecked ones' policies renamed, with `premature`."""
    out = []
    for name, result in results.items():
        for e in result['episodes']:
            policy = e['policy'] + ('' if name == 'check' else NOCHECK)
            out.append({**e, 'policy': policy, 'premature': float(report.premature(e))})
    return out


def evaluate(results) -> dict:
    """Return the draw's report: the checks of #26, both families, per-kind tables."""
    episodes = _episodes(results)
    ids = results['check']['facts']['participants']
    kinds = {pid: kind_of(i) for i, pid in enumerate(ids)}
    outside = {p for p, k in kinds.items() if k != 'in_range'}
    inside = set(ids) - outside
    names = set(POLICIES) | {p + NOCHECK for p in POLICIES}

    def of(people):
        return [e for e in episodes if e['participant'] in people]
    out_family = report.evaluate_family(of(outside), names, OUTSIDE)
    in_family = report.evaluate_family(of(inside), names, INSIDE)
    rows = {r['id']: r for r in out_family + in_family}
    criteria = []
    for p in ('g_only', 'g_plus_h'):
        share = _mean([e['premature'] for e in of(outside) if e['policy'] == p])
        row = rows.get(f'frechet_m_{p}_below_baseline', {})
        criteria += [
            {'check': f"outside: {p}'s premature stops, checked", 'value': share,
             'target': f'<= {PREMATURE_TARGET:.0%}', 'met': bool(share <= PREMATURE_TARGET)},
            {'check': f"outside: {p}'s path error below the baseline's (Holm)",
             'value': row.get('p_holm'), 'target': 'holds', 'met': bool(row.get('holds'))}]
    table = {}
    for e in episodes:
        table.setdefault(kinds[e['participant']], {}).setdefault(e['policy'], []).append(e)
    by_kind = {kind: {policy: {'episodes': len(eps),
                               'frechet_m': _mean([e['frechet_m'] for e in eps]),
                               'premature': _mean([e['premature'] for e in eps]),
                               'time_s': _mean([e['time_s'] for e in eps])}
                      for policy, eps in sorted(by.items())}
               for kind, by in sorted(table.items())}
    return {'people': len(ids), 'outside': sorted(outside), 'inside': sorted(inside),
            'outside_family': out_family, 'inside_family': in_family, 'criteria': criteria,
            'kinds': by_kind,
            'seconds': {n: r['seconds'] for n, r in results.items()}}


def draw_markdown(name: str, rep: dict) -> str:
    """Return one draw's section of docs/results/person_check.md."""
    lines = [f'## The {name} draw: {rep["people"]} new people ({len(rep["outside"])} outside '
             f'the training ranges, {len(rep["inside"])} in them)', '',
             '### The checks of #26, as measured (the generic guides, the check on)', '',
             *criteria_lines(rep['criteria']), '',
             '### Outside the training ranges (one family, Holm)', '',
             *_family_lines(rep['outside_family']), '',
             '### In the training ranges (non-inferiority, one-sided against the margin)', '',
             *_family_lines(rep['inside_family'], 'ci90', '90 % CI'), '',
             '### Per kind of person and guide (`_nocheck`: the check off)', '',
             *kind_lines(rep['kinds'], sparc=False)]
    return '\n'.join(lines)


def markdown(reports: dict) -> str:
    """Return the page's body: the design in brief, then the confirmation and development draws."""
    from guide_policy.person_trust import TrustConfig

    t = TrustConfig()
    intro = [
        "The controller's person check on new people (#26 item 1). Every control step the "
        "controller compares the HPPN's person with the depth camera's (guide_policy."
        'person_trust). Whatever the verdict it refuses a stop with more than '
        f"{t.stop_left_m:g} m of the goal ahead by measurement (the further of the camera's "
        f"person and the robot's progress less {t.lead_m:g} m), unless the robot is at the "
        "goal's end; while it refuses, or the estimate is not trusted (the camera sees the "
        f'person more than {t.agree_m:g} m from it, or not at all), the robot guides slower '
        f"(mean wheel speed at most {t.slow_mean_radps:g} rad/s), on the camera's person "
        'where it disagrees. The user test runs every path '
        f'{TRIALS}x per policy twice on the same streams: the check on, and off (`_nocheck`). '
        'The people are those of docs/results/adaptation.md (docs/participants.md, "New '
        'people"). The statistics were fixed before the first run (guide_eval.person_check: '
        'OUTSIDE, INSIDE); the confirmation draw is the headline, the development draw is '
        'where the design was tried (its first version refused stops only while the estimate '
        "was not trusted and ended an episode where the robot's own progress reached the goal's "
        'end, which cut the paths about 1 m short; see the session notes).', '']
    order = [d for d in ('confirmation', 'development') if d in reports]
    return '\n'.join(intro) + '\n' + '\n\n'.join(draw_markdown(d, reports[d]) for d in order)
