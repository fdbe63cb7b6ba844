"""The guide demo: the whole method of the paper on simulated participants, stage by stage.

collect -> VAE -> HPPN -> evaluate -> CMA-ES (G Only, G + H) -> baseline -> user test
-> results page (docs/results/demo.md, written on every run; its header holds the commit,
machine, date and stage times). Each stage runs the installed executable a user would
(`ros2 run ...`), and is cached by its inputs, configuration and code: a stage whose key
(its own settings, the keys of the stages it reads, and a digest of the sources of the
packages it runs, STAGE_CODE) matches the stamp in its folder is skipped, so a rerun does
only what changed and what follows it. Sizes come from DEMO_* environment
variables; DEMO_SCALE=paper uses the paper's (11 training participants x 140 episodes,
VAE 200 epochs, HPPN 500 / 80 epochs, CMA-ES to convergence). The VAE and the HPPN stop
when their validation loss does (those sizes are caps; their last log line says what
ended them), and a stage killed mid-way resumes from its `<checkpoint>.partial` file.
"""

import hashlib
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
RUNS = ROOT / 'runs' / 'demo'
BAGS = ROOT / 'bags' / 'demo'

DEFAULT = {'participants': 12, 'episodes': 6, 'vae_steps': 1000, 'vae_eval_every': 25,
           'robot_epochs': 60, 'human_epochs': 30, 'generations': 100, 'patience': 25,
           'baseline_epochs': 120, 'test_participants': 8, 'trials': 3, 'depth_step': 1}
PAPER = {'participants': 13, 'episodes': 140, 'vae_steps': 200 * 2063, 'vae_eval_every': 0,
         'robot_epochs': 500, 'human_epochs': 80, 'generations': 400, 'patience': 40,
         'baseline_epochs': 200, 'test_participants': 8, 'trials': 3, 'depth_step': 1}
"""The VAE's budget is Adam steps (batch 64) at any data size: 1,000 is ~13 epochs of the
default's ~4.7K training frames, and the paper's 200 epochs of ~132K frames are 200 x 2,063.
With 12 epochs on 4x the frames the latent carried the person's position worse.
The VAE and the HPPN stop earlier when their validation loss (one training participant of
ten, drawn by train_vae / train_hppn) stops improving: these budgets are caps. The HPPN is
judged once an epoch; the VAE every vae_eval_every steps (0: once an epoch, the paper
scale's), so at the default's ~74 steps an epoch the trainers' patience of 10 evaluations
is 250 steps, not 10 of its ~13 epochs."""
ZERO_OK = ('patience', 'vae_eval_every')
"""Sizes that may be 0 (CMA-ES without patience; the VAE judged once an epoch)."""
PAPER_NOTE = ('DEMO_SCALE=paper: 11 training + 2 evaluation participants x 140 episodes '
              '(~170K depth frames, ~19 GB of bags), VAE 200 epochs, HPPN 500 / 80 epochs, '
              'CMA-ES until the mean reward stops improving (the paper: 219 and 163 '
              'generations). On two CPU cores this takes about a day, most of it the VAE '
              '(~20 min an epoch); set DEMO_DEVICE=cuda to train the VAE and the HPPN on a GPU.')


def sizes():
    scale = os.environ.get('DEMO_SCALE', 'default')
    if scale not in ('default', 'paper'):
        sys.exit(f'demo: error: DEMO_SCALE must be default or paper, not {scale!r}')
    base = dict(PAPER if scale == 'paper' else DEFAULT)
    for key in base:
        env = os.environ.get(f'DEMO_{key.upper()}')
        if env is not None:
            try:
                base[key] = int(env)
            except ValueError:
                sys.exit(f'demo: error: DEMO_{key.upper()} must be an integer, not {env!r}')
            if base[key] < (0 if key in ZERO_OK else 1):
                sys.exit(f'demo: error: DEMO_{key.upper()} must be at least '
                         f'{0 if key in ZERO_OK else 1}')
    if base['participants'] < 3:
        sys.exit('demo: error: DEMO_PARTICIPANTS must be at least 3 (two are held out)')
    base['device'] = os.environ.get('DEMO_DEVICE', 'cpu')
    return scale, base


BASE = ('guide_msgs', 'guide_common')
WORLD = BASE + ('guide_drivers', 'guide_collect', 'guide_sim')
LEARN = BASE + ('guide_hppn',)
STAGE_CODE = {'live': WORLD, 'collect': WORLD, 'read': WORLD + ('guide_hppn',),
              'vae': LEARN, 'hppn': LEARN, 'evaluate': LEARN,
              'g_only': LEARN + ('guide_policy',), 'g_plus_h': LEARN + ('guide_policy',),
              'g_plus_f': LEARN + ('guide_policy',),
              'baseline': LEARN + ('guide_policy',), 'classical': LEARN + ('guide_policy',),
              'user_test': WORLD + ('guide_hppn', 'guide_policy', 'guide_eval')}
"""The packages whose code each stage runs: a change to their sources reruns the stage."""
NOT_RUN = ('guide_eval/guide_eval/results_page.py', 'guide_eval/guide_eval/reproduce.py',
           'guide_eval/guide_eval/ablations.py', 'guide_eval/guide_eval/adaptation.py',
           'guide_hppn/guide_hppn/adapt_hppn.py', 'guide_policy/guide_policy/adapt_policy.py',
           'guide_eval/guide_eval/person_check.py', 'guide_eval/guide_eval/paper_scale.py')
"""Modules of those packages no stage runs (the pages, the reproduction's and the ablations'
bookkeeping run after the stages; the adaptation commands run after the demo): a change to
them reruns nothing."""


def code_digest(packages, root=ROOT, skip=NOT_RUN):
    """SHA-256 (16 hex) of the packages' sources: Python, YAML and interfaces, not tests.

    skip: paths under src/ left out.
    """
    h = hashlib.sha256()
    for package in packages:
        top = pathlib.Path(root) / 'src' / package
        for f in sorted(top.rglob('*')):
            rel = f.relative_to(top)
            if f.is_file() and f.suffix in ('.py', '.yaml', '.msg') and \
                    not {'test', '__pycache__'} & set(rel.parts) and \
                    f'{package}/{rel.as_posix()}' not in skip:
                h.update(str(rel).encode() + b'\0' + f.read_bytes())
    return h.hexdigest()[:16]


def _argument(value):
    """Return a command's argument: a path inside the work tree relative to it.

    The commands run there; the checkpoints name their inputs, so a relative path keeps
    them independent of where the clone is.
    """
    if isinstance(value, pathlib.Path) and value.is_absolute() and value.is_relative_to(ROOT):
        return str(value.relative_to(ROOT))
    return str(value)


def exe(package, name):
    return str(ROOT / 'install' / package / 'lib' / package / name)


def seeded(settings, seed):
    """Return a stage's settings with its seed (seed 0, the demo's, adds none: same key)."""
    return dict(settings) if not seed else {**settings, 'seed': seed}


def held_out_of(s):
    """Return the two participants held out of all training: the last two."""
    n = s['participants']
    return [f'P{n - 2:02d}', f'P{n - 1:02d}']


def _say(text):
    print(text, flush=True)


class Stages:
    """Stages sharing one folder of stamps and logs (runs); times[name]: seconds, cached."""

    def __init__(self, runs=RUNS, say=_say):
        self.runs = pathlib.Path(runs)
        self.say = say
        self.keys = {}
        self.times = {}
        self.began = time.perf_counter()
        self.count = 0

    def key(self, name, settings, inputs):
        blob = json.dumps({'settings': settings, 'inputs': [self.keys[i] for i in inputs],
                           'code': code_digest(STAGE_CODE[name])}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def _cached(self, name, key, outputs):
        stamp = self.runs / 'stamps' / f'{name}.key'
        if not (stamp.exists() and stamp.read_text() == key and all(p.exists() for p in outputs)):
            return False
        seconds = stamp.with_suffix('.seconds')
        self.times[name] = {'seconds': float(seconds.read_text()) if seconds.exists() else None,
                            'cached': True}
        self.keys[name] = key
        return True

    def run(self, name, title, settings, inputs, commands, outputs):
        """Run a stage unless its key matches its stamp; return its key."""
        self.count += 1
        key = self.key(name, settings, inputs)
        elapsed = time.perf_counter() - self.began
        if self._cached(name, key, outputs):
            self.say(f'== {self.count}. {title}: cached ({key}) [{elapsed:.0f} s]')
            return key
        self.say(f'== {self.count}. {title} [{elapsed:.0f} s]')
        stamp = self.runs / 'stamps' / f'{name}.key'
        stamp.unlink(missing_ok=True)
        (self.runs / 'logs').mkdir(parents=True, exist_ok=True)
        started = time.perf_counter()
        for cmd in commands:
            if callable(cmd):
                cmd()
                continue
            log = self.runs / 'logs' / f'{name}.log'
            with open(log, 'a') as f:
                cmd = [_argument(x) for x in cmd]
                f.write('$ ' + ' '.join(cmd) + '\n')
                f.flush()
                code = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT,
                                       cwd=ROOT)
            tail = log.read_text().splitlines()
            if code != 0:
                self.say('\n'.join(tail[-30:]))
                sys.exit(f'demo: stage {name} failed (exit {code}); log {log}')
            last = [line for line in tail if line.strip()][-1:]
            for line in last:
                self.say('   ' + line[:300])
        seconds = time.perf_counter() - started
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.with_suffix('.seconds').write_text(f'{seconds:.1f}')
        stamp.write_text(key)
        self.say(f'   done in {seconds:.0f} s')
        self.times[name] = {'seconds': round(seconds, 1), 'cached': False}
        self.keys[name] = key
        return key


def main():
    scale, s = sizes()
    RUNS.mkdir(parents=True, exist_ok=True)
    held_out = held_out_of(s)
    _announce(scale, s, held_out)
    progress = [] if sys.stderr.isatty() else ['--no-progress']
    st = Stages()
    data = _data_stages(st, s, progress)
    vae, hppn = model_stages(st, s, data, held_out, progress)
    policies = {reward: policy_stage(st, s, reward, data, vae, hppn, held_out, progress)
                for reward in REWARDS}
    policies['baseline'] = baseline_stage(st, s, data, vae, hppn, held_out, progress)
    policies['classical'] = classical_stage(st, s, data, vae, hppn, held_out, progress)
    ut = _user_test_stage(st, s, vae, hppn, policies, progress)
    page = write_results(st, s, held_out, ut)
    print(f'demo: done in {time.perf_counter() - st.began:.0f} s; results page '
          f'{page.relative_to(ROOT)}')


REWARDS = ('g_only', 'g_plus_h', 'g_plus_f')


def write_results(st, s, held_out, ut, results=ROOT / 'docs' / 'results'):
    """Write docs/results/demo.md (header: commit, machine, date, stage times; then body)."""
    from guide_eval import results_page

    stops = (results_page.training_stops(RUNS / 'vae.pt', RUNS / 'hppn.pt') + '\n\n'
             + results_page.baseline_line(RUNS / 'baseline.pt'))
    return results_page.write_demo(results, eval_dir=RUNS / 'eval', user_test_dir=ut,
                                   sizes=s, held_out=held_out, times=st.times, root=ROOT,
                                   stops=stops)


def _announce(scale, s, held_out):
    n = s['participants']
    print(f'demo ({scale} scale): {n} simulated participants x {s["episodes"]} episodes '
          f'(held out of all training: {" ".join(held_out)}), VAE up to {s["vae_steps"]} '
          f'steps, HPPN up to {s["robot_epochs"]} / {s["human_epochs"]} epochs (each stops '
          'when its validation loss does), CMA-ES up to '
          f'{s["generations"]} generations, user test on {s["test_participants"]} new '
          f'participants x 63 episodes.')
    if scale == 'paper':
        print(PAPER_NOTE)
    else:
        print('About 20 minutes on two cores. With DEMO_SCALE=paper: '
              + PAPER_NOTE.split(': ', 1)[1].split('. ')[0] + '; about a day on two cores.')


def fresh(path):
    """Return a stage command that removes path (a stage that rewrites it from scratch)."""
    def clear():
        shutil.rmtree(path, ignore_errors=True)
    return clear


def _data_stages(st, s, progress):
    """Run the live session, collect the offline dataset, read both back; return the dataset."""
    live = BAGS / 'live'
    st.run('live', 'live session over DDS (drivers, participant, recorder, random guidance; '
           'one episode)', {'episodes': 1}, [],
           [fresh(live), [exe('guide_sim', 'live_session'), live / 'P00', '--episodes', 1]],
           [live / 'P00'])
    data = collect_stage(st, s, BAGS / 'sim', progress)
    st.run('read', 'reading the bags back', {}, ['live', 'collect'],
           [[sys.executable, ROOT / 'scripts' / 'demo_report.py', live, data]], [])
    return data


def collect_stage(st, s, data, progress, seed=0, wheels=None):
    """Collect the offline dataset into data (population and guidance seeded by seed).

    wheels: (lo, hi) rad/s of the random guidance (None: the paper's, the demo's key).
    """
    n = s['participants']
    extra = [] if wheels is None else ['--wheel-min-radps', f'{wheels[0]:g}',
                                       '--wheel-max-radps', f'{wheels[1]:g}']
    st.run('collect', f'offline dataset: {n} participants x {s["episodes"]} episodes',
           seeded({k: s[k] for k in ('participants', 'episodes', 'depth_step')}, seed)
           | ({} if wheels is None else {'wheels': extra[1::2]}), [],
           [fresh(data), [exe('guide_sim', 'collect'), data, '--participants', n, '--episodes',
                          s['episodes'], '--depth-step', s['depth_step'], '--jobs', 2,
                          '--seed', seed, *extra, *progress]], [data])
    return data


def model_stages(st, s, data, held_out, progress, seed=0):
    """Train the VAE and the HPPN into st.runs, evaluate the HPPN; return their checkpoints.

    Both stop on their validation patience with these sizes as caps (the 'stop' in their
    keys), and a killed one resumes from its .partial file when the stage reruns.
    """
    runs = st.runs
    vae, hppn = runs / 'vae.pt', runs / 'hppn.pt'
    st.run('vae', 'training the depth VAE', seeded({
        'steps': s['vae_steps'], 'eval_every': s['vae_eval_every'], 'stop': 'patience',
        'held': held_out, 'device': s['device']}, seed), ['collect'],
           [[exe('guide_hppn', 'train_vae'), '--data', data, '--out', vae, '--steps',
             s['vae_steps'], '--eval-every', s['vae_eval_every'], '--held-out', *held_out,
             '--device', s['device'], '--seed', seed, *progress]], [vae])
    st.run('hppn', 'training the HPPN', seeded({'robot': s['robot_epochs'],
                                                'human': s['human_epochs'], 'stop': 'patience',
                                                'held': held_out, 'device': s['device']}, seed),
           ['collect', 'vae'],
           [[exe('guide_hppn', 'train_hppn'), '--data', data, '--vae', vae, '--out', hppn,
             '--robot-epochs', s['robot_epochs'], '--human-epochs', s['human_epochs'],
             '--held-out', *held_out, '--device', s['device'], '--seed', seed, *progress]],
           [hppn])
    st.run('evaluate', f'evaluating the HPPN on {" and ".join(held_out)}', {},
           ['collect', 'vae', 'hppn'],
           [[exe('guide_hppn', 'evaluate_hppn'), '--data', data, '--hppn', hppn, '--vae', vae,
             '--participants', *held_out, '--out', runs / 'eval']],
           [runs / 'eval' / 'hppn_eval.md'])
    return vae, hppn


def policy_stage(st, s, reward, data, vae, hppn, held_out, progress, out=None, seed=0,
                 extra=()):
    """CMA-ES with one reward into out (default st.runs / reward); return the policy.

    extra: more train_policy options (the ablations'; none: the demo's key).
    """
    out = out or st.runs / reward
    st.run(reward, f'CMA-ES with the {reward} reward on the HPPN simulator',
           seeded({'generations': s['generations'], 'patience': s['patience'],
                   'held': held_out}, seed) | ({'extra': list(extra)} if extra else {}),
           ['collect', 'vae', 'hppn'],
           [fresh(out), [exe('guide_policy', 'train_policy'), '--reward', reward, '--data',
                         data, '--hppn', hppn, '--vae', vae, '--held-out', *held_out,
                         '--generations', s['generations'], '--patience', s['patience'],
                         '--seed', seed, *extra, '--out', out, *progress]],
           [out / 'policy.pt'])
    return out / 'policy.pt'


def baseline_stage(st, s, data, vae, hppn, held_out, progress, seed=0):
    """Train the supervised baseline into st.runs; return its checkpoint."""
    baseline = st.runs / 'baseline.pt'
    st.run('baseline', 'training the supervised baseline on the bags',
           seeded({'epochs': s['baseline_epochs'], 'held': held_out}, seed),
           ['collect', 'vae', 'hppn'],
           [[exe('guide_policy', 'train_baseline'), '--data', data, '--vae', vae, '--hppn',
             hppn, '--out', baseline, '--epochs', s['baseline_epochs'], '--held-out',
             *held_out, '--seed', seed, *progress]], [baseline])
    return baseline


def classical_stage(st, s, data, vae, hppn, held_out, progress, seed=0):
    """Fit the classical guide (no learning) into st.runs; return its checkpoint."""
    out = st.runs / 'classical.pt'
    st.run('classical', 'fitting the classical guide (bags and a grid on the HPPN simulator)',
           seeded({'held': held_out}, seed), ['collect', 'vae', 'hppn'],
           [[exe('guide_policy', 'fit_classical'), '--data', data, '--vae', vae, '--hppn',
             hppn, '--out', out, '--held-out', *held_out, '--seed', seed]], [out])
    return out


USER_TEST_POLICIES = ('baseline', 'g_only', 'g_plus_h', 'g_plus_f', 'classical')
"""The user test's policies, in this order where a run has them."""


def user_test_stage(st, s, vae, hppn, policies, progress, out, population=()):
    """Run the user test into out (population: extra options, e.g. --population); return out."""
    names = [k for k in USER_TEST_POLICIES if k in policies]
    st.run('user_test', f'user test: {s["test_participants"]} new participants x 7 paths x '
           f'{len(names)} policies x {s["trials"]} trials',
           {'participants': s['test_participants'], 'trials': s['trials'],
            **({'population': list(map(str, population))} if population else {}),
            **({'policies': names} if 'classical' in names else {})},
           ['vae', 'hppn', *names],
           [fresh(out), [exe('guide_eval', 'user_test'), '--hppn', hppn, '--vae', vae,
                         '--policy', *[f'{k}={policies[k]}' for k in names],
                         '--participants', s['test_participants'], '--trials', s['trials'],
                         *population, '--jobs', 2, '--out', out, *progress]],
           [out / 'report.md'])
    return out


def _user_test_stage(st, s, vae, hppn, policies, progress):
    return user_test_stage(st, s, vae, hppn, policies, progress, RUNS / 'user_test')


if __name__ == '__main__':
    main()
