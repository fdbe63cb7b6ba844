#!/usr/bin/env python3
"""Run mutmut over the guide's safety-critical and numerical cores, one module at a time.

Usage (from the workspace root, with scripts/env.sh sourced; `make mutation` does both):

    python scripts/mutation.py [MODULE ...] [--jobs N] [--config mutation.toml]

Each module of mutation.toml gets its own scratch folder, build/mutation/NAME/, holding
a link to the module's package (src/<pkg>/<pkg>), copies of its unit test files in ws/,
and a pyproject.toml with the [tool.mutmut] section for that module alone. mutmut copies
the whole package into mutants/ there, mutates only the one file, puts mutants/ first on
sys.path and runs the tests from mutants/: so `import guide_drivers...` in a test finds the
mutated package, not the colcon build tree's (build/<pkg>/<pkg>, symlinked to src/ by
--symlink-install, which stays later on PYTHONPATH for the other packages). The names that
mutmut derives from the file path (guide_drivers.stella_b2.protocol.x_frame__mutmut_1) are
then the names the tests import, and mutmut's own checks hold: the forced-fail run (every
trampoline raising) must fail the tests, and the trampolines must record test hits.

--survivors re-tests only the mutants that survived the last run of a module, with its test
files as they are now: the quick loop while adding tests.

Prints one row per module (killed, survived, equivalent, score) and one JSON line; exits 1
when a module scores below the threshold of mutation.toml, 2 when mutmut itself failed.
"""

import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tomllib

ROOT = pathlib.Path(__file__).resolve().parent.parent
SCRATCH = ROOT / 'build' / 'mutation'
KILLED_CODES = {1, 3, -24, 24, 152, 255, 36}
"""mutmut exit codes that count as killed: a failing test, pytest's internal error, a timeout."""
SKIPPED_CODES = {34, 37}


def load_config(path):
    config = tomllib.loads(pathlib.Path(path).read_text())
    modules = config.get('modules', {})
    equivalents = {}
    for entry in config.get('equivalent', []):
        for key in ('module', 'mutant', 'reason'):
            if not entry.get(key):
                raise SystemExit(f'{path}: an [[equivalent]] entry has no {key}: {entry}')
        if entry['module'] not in modules:
            raise SystemExit(f'{path}: equivalent of unknown module {entry["module"]!r}')
        equivalents.setdefault(entry['module'], {})[entry['mutant']] = entry['reason']
    return config, modules, equivalents


def package_of(path):
    """Return (the package folder src/<pkg>/<pkg>, the file's path from its parent)."""
    parts = pathlib.Path(path).parts
    if len(parts) < 4 or parts[0] != 'src' or parts[1] != parts[2]:
        raise SystemExit(f'{path}: expected src/<pkg>/<pkg>/...py')
    return ROOT.joinpath(*parts[:3]), pathlib.Path(*parts[2:])


def toml_list(values):
    return '[' + ', '.join(json.dumps(str(v)) for v in values) + ']'


def prepare(name, module):
    """Lay out build/mutation/NAME: the package link, the tests, the mutmut config.

    The tests keep their place under ws/<pkg>/test/ (mirroring src/<pkg>/test/), with the
    non-test modules beside them, and bags/sample is copied: a test that finds workspace
    files from its own path (parents[3] is the root) finds them in mutants/ too.
    """
    work = SCRATCH / name
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    package, relative = package_of(module['path'])
    (work / package.name).symlink_to(package, target_is_directory=True)
    tests = []
    for test in module['tests']:
        source = ROOT / test
        if not source.exists():
            raise SystemExit(f'{name}: no test file {test}')
        target = work / 'ws' / pathlib.Path(test).relative_to('src')
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, target)
        tests.append(str(target.relative_to(work)))
        for helper in source.parent.glob('*.py'):
            if not helper.name.startswith('test_') and not (target.parent / helper.name).exists():
                shutil.copy2(helper, target.parent / helper.name)
    shutil.copytree(ROOT / 'bags' / 'sample', work / 'bags' / 'sample')
    (work / 'pyproject.toml').write_text(
        '[tool.mutmut]\n'
        f'source_paths = {toml_list([package.name])}\n'
        f'only_mutate = {toml_list([relative])}\n'
        f'also_copy = {toml_list(["ws", "bags"])}\n'
        f'pytest_add_cli_args_test_selection = {toml_list(tests)}\n'
        'pytest_add_cli_args = ["-p", "no:cacheprovider"]\n'
        'use_git_change_detection = false\n'
        'track_dependencies = false\n'
        '\n[tool.pytest.ini_options]\n'
        'timeout = 300\n'
        'filterwarnings = ["ignore:module \'sre_:DeprecationWarning"]\n')
    return work, relative


def refresh_tests(work, module):
    """Copy the module's (edited) test files over those of the last run, for --survivors."""
    for test in module['tests']:
        relative = pathlib.Path('ws') / pathlib.Path(test).relative_to('src')
        for base in (work, work / 'mutants'):
            (base / relative).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / test, base / relative)


def not_killed(work, relative):
    codes = json.loads((work / 'mutants' / (str(relative) + '.meta')).read_text())
    return sorted(m for m, c in codes['exit_code_by_key'].items()
                  if c not in KILLED_CODES and c not in SKIPPED_CODES)


def run_mutmut(work, jobs, names=()):
    mutmut = pathlib.Path(sys.executable).with_name('mutmut')
    command = ['nice', '-n', '19', str(mutmut), 'run', '--max-children', str(jobs), *names]
    # The compiled kernels run as plain Python, so that mutmut's mutants of them take effect.
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1', NUMBA_DISABLE_JIT='1')
    with open(work / 'mutmut.log', 'w') as log:
        done = subprocess.run(command, cwd=work, stdout=log, stderr=subprocess.STDOUT, env=env)
    return done.returncode


def describe(work, relative, names):
    """Return {mutant name: 'function: original -> mutated'} from mutmut's diffs."""
    here = os.getcwd()
    os.chdir(work)
    try:
        from mutmut.configuration import reset_config
        reset_config()
        from mutmut.mutation.diff_apply import get_diff_for_mutant
        out = {}
        for mutant in names:
            diff = get_diff_for_mutant(mutant, path=relative).splitlines()[2:]
            removed = ' / '.join(line[1:].strip() for line in diff
                                 if line.startswith('-') and line[1:].strip())
            added = ' / '.join(line[1:].strip() for line in diff
                               if line.startswith('+') and line[1:].strip())
            function = mutant.rpartition('.')[2].partition('__mutmut_')[0]
            function = function[2:] if function.startswith('x_') else \
                function.strip('xǁ').replace('ǁ', '.')
            out[mutant] = f'{function}: {removed} -> {added}'
        return out
    finally:
        os.chdir(here)


def score(name, work, relative, equivalents):
    meta = work / 'mutants' / (str(relative) + '.meta')
    codes = json.loads(meta.read_text())['exit_code_by_key']
    not_killed = [m for m, c in codes.items()
                  if c not in KILLED_CODES and c not in SKIPPED_CODES]
    descriptions = describe(work, relative, sorted(not_killed))
    listed = equivalents.get(name, {})
    equivalent = [m for m in not_killed if descriptions[m] in listed]
    survived = [m for m in not_killed if descriptions[m] not in listed]
    matched = {descriptions[m] for m in equivalent}
    stale = sorted(set(listed) - matched)
    killed = sum(1 for c in codes.values() if c in KILLED_CODES)
    counted = killed + len(survived)
    result = {
        'module': name, 'mutants': len(codes), 'killed': killed, 'survived': len(survived),
        'equivalent': len(equivalent), 'skipped': sum(c in SKIPPED_CODES for c in codes.values()),
        'score': round(killed / counted, 4) if counted else 1.0,
    }
    return result, [(m, codes[m], descriptions[m]) for m in sorted(survived)], stale


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('modules', nargs='*', help='modules of mutation.toml (default: all)')
    parser.add_argument('--config', default=str(ROOT / 'mutation.toml'))
    parser.add_argument('--jobs', type=int, default=2, help='mutants tested at once')
    parser.add_argument('--rescore', action='store_true',
                        help='score the last run again (after editing the equivalents)')
    parser.add_argument('--survivors', action='store_true',
                        help='test only the survivors of the last run again, with the tests as '
                             'they are now (after adding tests; a full run is the reference)')
    args = parser.parse_args()
    config, modules, equivalents = load_config(args.config)
    threshold = float(config.get('threshold', 0.9))
    names = args.modules or list(modules)
    unknown = [n for n in names if n not in modules]
    if unknown:
        raise SystemExit(f'unknown module(s) {", ".join(unknown)}; known: {", ".join(modules)}')
    results, failed = [], []
    for name in names:
        print(f'[mutation] {name}: {modules[name]["path"]}', flush=True)
        if args.rescore or args.survivors:
            work, code = SCRATCH / name, 0
            relative = package_of(modules[name]['path'])[1]
            if args.survivors:
                refresh_tests(work, modules[name])
                names = not_killed(work, relative)
                code = run_mutmut(work, args.jobs, names) if names else 0
        else:
            work, relative = prepare(name, modules[name])
            code = run_mutmut(work, args.jobs)
        meta = work / 'mutants' / (str(relative) + '.meta')
        if code != 0 or not meta.exists():
            print(f'[mutation] {name}: mutmut failed (exit {code}); last lines of '
                  f'{work / "mutmut.log"}:')
            print(''.join((work / 'mutmut.log').read_text().splitlines(True)[-30:]))
            failed.append(name)
            continue
        result, survivors, stale = score(name, work, relative, equivalents)
        results.append(result)
        lines = [f'    survived ({exit_code}) {mutant}\n        {description}'
                 for mutant, exit_code, description in survivors]
        (work / 'survivors.txt').write_text(''.join(line + '\n' for line in lines))
        if lines:
            print('\n'.join(lines))
        for description in stale:
            print(f'    stale equivalent (no such survivor): {description}')
    print()
    print(f'{"module":<16} {"mutants":>7} {"killed":>6} {"survived":>8} {"equiv.":>6} '
          f'{"score":>6}')
    for r in results:
        print(f'{r["module"]:<16} {r["mutants"]:>7} {r["killed"]:>6} {r["survived"]:>8} '
              f'{r["equivalent"]:>6} {100 * r["score"]:>5.1f}%')
    below = [r['module'] for r in results if r['score'] < threshold]
    print(json.dumps({'mutation': {r['module']: r['score'] for r in results},
                      'threshold': threshold, 'below': below, 'failed': failed}))
    if failed:
        return 2
    return 1 if below else 0


if __name__ == '__main__':
    sys.exit(main())
