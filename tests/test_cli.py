"""Every command a user runs: arguments checked before any work, one-line errors, help (issue 15).

`--help` of every command of the workspace (every console_scripts entry point but the ROS
nodes, which take --ros-args) runs the installed executable as a subprocess, as a user
would: it must describe each option with its default and end with an example. Each bad
input must end in exit status 2 with a single `NAME: error: ...` line naming the problem,
no traceback, and nothing written. The bad inputs run the entry point's function (what the
installed script calls) in this process with the script's sys.argv: a subprocess each cost
~2 s of importing torch, 60 % of this file's time under make test; the help tests already
run every script. One refusal per command still goes through the installed script
(test_a_refusal_through_the_installed_script_is_the_same_one_line).
Reading a dataset decodes only the participants asked for, and shows a progress bar over
the bags on a terminal only.
"""

import contextlib
import importlib
import io
import os
import pathlib
import re
import shutil
import subprocess
import sys
import time

import pytest

from helpers.procs import REPO, executable

NODES = {'stella_b2_driver', 'omega7_spring', 'xtion_depth', 'sim_b2_controller', 'hppn_node',
         'policy_controller', 'participant', 'random_guidance', 'bag_recorder',
         'virtual_human', 'guidance_view'}
"""Entry points that are ROS nodes (parameters via --ros-args, not argparse options)."""


def entry_points(targets=False):
    """Return {command: package} of every console_scripts entry point in src/*/setup.py.

    targets: {command: 'module:function'} instead.
    """
    found = {}
    for setup in sorted(REPO.glob('src/*/setup.py')):
        for name, target in re.findall(r"'(\w+)\s*=\s*([\w.]+:\w+)'", setup.read_text()):
            found[name] = target if targets else setup.parent.name
    return found


COMMANDS = {name: pkg for name, pkg in entry_points().items() if name not in NODES}
TARGETS = entry_points(targets=True)


def run(package, name, args, timeout=120):
    began = time.monotonic()
    out = subprocess.run([str(executable(package, name)), *map(str, args)],
                         capture_output=True, text=True, timeout=timeout)
    return out, time.monotonic() - began


def run_in_process(name, args):
    """Call name's entry point as its script does (sys.argv set); return a CompletedProcess.

    The exit status is the SystemExit's code (0 when it returns); an exception other
    than SystemExit propagates, failing the test with its traceback.
    """
    module, function = TARGETS[name].split(':')
    main = getattr(importlib.import_module(module), function)
    argv = [name, *map(str, args)]
    stdout, stderr = io.StringIO(), io.StringIO()
    saved = sys.argv
    sys.argv = argv
    try:
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            try:
                code = main()
            except SystemExit as exit_:
                code = exit_.code
    finally:
        sys.argv = saved
    code = 0 if code is None else code if isinstance(code, int) else 1
    return subprocess.CompletedProcess(argv, code, stdout.getvalue(), stderr.getvalue())


def assert_refused(package, name, args, *words, through_script=False):
    """Run name with args; assert exit 2 with one error line holding every word.

    In this process (run_in_process), or through the installed script with through_script.
    That the refusal comes before any work shows in the one error line being all it says
    on stderr, and in the tests that check no output was written.
    """
    out = run(package, name, args)[0] if through_script else run_in_process(name, args)
    text = out.stdout + out.stderr
    assert out.returncode == 2, text
    assert 'Traceback' not in text, text
    errors = [line for line in text.splitlines() if 'error:' in line]
    assert len(errors) == 1, text
    assert errors[0].startswith(f'{name}: error: '), text
    assert out.stderr.strip().splitlines()[-1] == errors[0], text
    for word in words:
        assert word in errors[0], errors[0]
    return errors[0]


# --- --help of every command ------------------------------------------------------------

def test_every_entry_point_is_a_command_or_a_listed_node():
    points = entry_points()
    assert NODES <= set(points), NODES - set(points)
    assert {'collect', 'live_session', 'user_test', 'train_policy', 'train_baseline',
            'train_vae', 'train_hppn', 'evaluate_hppn', 'send_goal'} <= set(COMMANDS)


def parse_help(text):
    """Return (usage, description, [(invocation, help)], last paragraph) of argparse help."""
    paragraphs = re.split(r'\n\s*\n', text.strip())
    usage = paragraphs[0]
    assert usage.startswith('usage:'), text
    description = '' if paragraphs[1].splitlines()[0].endswith(':') else paragraphs[1]
    entries = []
    for para in paragraphs[1:]:
        lines = para.splitlines()
        if not re.match(r'^\S.*:$', lines[0]):  # not a section ('options:', ...)
            continue
        for line in lines[1:]:
            if re.match(r'^  \S', line):
                invocation, _, help_text = line.strip().partition('  ')
                entries.append([invocation.strip(), help_text.strip()])
            elif entries and re.match(r'^\s{3,}\S', line):
                entries[-1][1] = (entries[-1][1] + ' ' + line.strip()).strip()
    return usage, description, entries, paragraphs[-1]


def required_options(usage):
    """Return the options the usage line shows outside brackets (required ones)."""
    text = usage
    while True:
        stripped = re.sub(r'\[[^\[\]]*\]', '', text)
        if stripped == text:
            break
        text = stripped
    return set(re.findall(r'(?<![\w-])(--[\w-]+)', text))


@pytest.mark.parametrize('name', sorted(COMMANDS))
def test_help_describes_every_option_with_its_default_and_ends_with_an_example(name):
    out, _ = run(COMMANDS[name], name, ['--help'])
    assert out.returncode == 0, out.stderr
    usage, description, entries, last = parse_help(out.stdout)
    assert description.strip(), f'{name} --help has no description'
    required = required_options(usage)
    bare, no_default = [], []
    for invocation, help_text in entries:
        flags = [f.split()[0] for f in invocation.split(', ')]
        if '--help' in flags:
            continue
        if not help_text:
            bare.append(invocation)
        elif flags[0].startswith('-') and not set(flags) & required and \
                not re.search(r'\(default[: ]', help_text):
            no_default.append(invocation)
    assert not bare, f'{name}: options without help: {bare}'
    assert not no_default, f'{name}: options without their default: {no_default}'
    assert last.lower().startswith('example') and name in last, \
        f'{name} --help does not end with an example command line: {last!r}'


# --- collect and live_session ------------------------------------------------------------

@pytest.mark.parametrize('args, words', [
    (['--participants', '0'], ['--participants must be at least 1']),
    (['--episodes', '-3'], ['--episodes must be at least 1', '-3']),
    (['--jobs', '0'], ['--jobs must be at least 1']),
    (['--first-participant', '-1'], ['--first-participant must be 0 or more']),
    (['--depth-step', '4'], ['--depth-step 4', '1 (640 x 480 px)', '8 (80 x 60 px)']),
    (['--wheel-min-radps', '0'], ['--wheel-min-radps', 'needs 0 < min < max <= 5 rad/s',
                                  'not 0..5']),
    (['--wheel-max-radps', '6'], ['needs 0 < min < max <= 5 rad/s, not 2.5..6']),
    (['--wheel-min-radps', '4', '--wheel-max-radps', '3'], ['not 4..3']),
])
def test_collect_refuses_bad_counts_and_writes_nothing(tmp_path, args, words):
    out = tmp_path / 'new'
    assert_refused('guide_sim', 'collect', [out, *args], *words)
    assert not out.exists()


def test_collect_refuses_a_file_or_a_folder_with_these_participants(tmp_path):
    (tmp_path / 'file').write_text('')
    assert_refused('guide_sim', 'collect', [tmp_path / 'file'], 'is a file')
    (tmp_path / 'data' / 'P01').mkdir(parents=True)
    assert_refused('guide_sim', 'collect', [tmp_path / 'data', '--participants', '2'],
                   'already holds P01', '--first-participant')
    assert_refused('guide_sim', 'collect', [tmp_path / 'file' / 'sub'], 'cannot create')


@pytest.mark.parametrize('args, words', [
    (['--episodes', '0'], ['--episodes must be at least 1']),
    (['--participant', '-1'], ['--participant must be 0 or more']),
    (['--episode-min-s', '0'], ['--episode-min-s must be at least 0.5 s']),
    (['--episode-max-s', '100'], ['--episode-max-s', '60 s']),
    (['--episode-min-s', '20', '--episode-max-s', '10'], ['--episode-max-s']),
    (['--rest-s', '-1'], ['--rest-s must be 0 s or more']),
    (['--ready-timeout-s', '0'], ['--ready-timeout-s must be positive']),
])
def test_live_session_refuses_bad_arguments_before_starting_a_node(tmp_path, args, words):
    out = tmp_path / 'live' / 'P00'
    assert_refused('guide_sim', 'live_session', [out, *args], *words)
    assert not (tmp_path / 'live').exists()


def test_live_session_refuses_an_existing_bag_folder(tmp_path):
    (tmp_path / 'P00').mkdir()
    assert_refused('guide_sim', 'live_session', [tmp_path / 'P00'], 'already exists')


# --- checkpoints that are not what they should be -----------------------------------------

def _altered_copy(src, dst, **data):
    """Copy a checkpoint with other (valid, re-hashed) weights: a model of another run."""
    import torch

    from guide_hppn import checkpoint

    ckpt = torch.load(src, map_location='cpu', weights_only=True)
    name = next(k for k, v in ckpt['state_dict'].items() if v.is_floating_point()
                and 'norm' not in k)
    ckpt['state_dict'][name] = ckpt['state_dict'][name] * 0.5
    ckpt['sha256'] = checkpoint.tensors_digest(ckpt['state_dict'])
    ckpt['data'].update(data)
    torch.save(ckpt, dst)
    return dst


@pytest.fixture(scope='module')
def others(tiny_models, tmp_path_factory):
    """Make a VAE the tiny HPPN was not trained with, and an HPPN the policies were not."""
    out = tmp_path_factory.mktemp('other_models')
    return {'vae': _altered_copy(tiny_models['vae'], out / 'vae.pt'),
            'hppn': _altered_copy(tiny_models['hppn'], out / 'hppn.pt')}


# --- train_policy and train_baseline -------------------------------------------------------

def _trainer_args(tiny_models, out, extra):
    args = {'--data': [tiny_models['data']], '--hppn': [tiny_models['hppn']],
            '--vae': [tiny_models['vae']], '--out': [out]}
    for k, v in extra.items():
        args[k] = v if isinstance(v, list) else [v]
    return [x for k, v in args.items() for x in (k, *v)]


TRAINER_CASES = [
    ({'--data': '{tmp}/nonexistent'}, ['--data', 'nonexistent does not exist']),
    ({'--data': '{tmp}'}, ['no rosbag2 bags under']),
    ({'--hppn': '{vae}'}, ['--hppn', "a 'vae' checkpoint, expected 'hppn'"]),
    ({'--vae': '{hppn}'}, ['--vae', "a 'hppn' checkpoint, expected 'vae'"]),
    ({'--hppn': '{tmp}/missing.pt'}, ['--hppn', 'missing.pt does not exist']),
    ({'--vae': '{other_vae}'}, ['trained on the latents of another VAE']),
    ({'--held-out': ['P99', 'P01']}, ['--held-out P99:', 'P00, P01, P02']),
    ({'--held-out': ['P00', 'P01', 'P02']}, ['leaves no participant to train on']),
]


def _fill(extra, tmp_path, tiny_models, others):
    names = {'tmp': tmp_path, 'vae': tiny_models['vae'], 'hppn': tiny_models['hppn'],
             'other_vae': others['vae']}
    return {k: [x.format(**names) for x in v] if isinstance(v, list) else v.format(**names)
            for k, v in extra.items()}


@pytest.mark.parametrize('extra, words', TRAINER_CASES + [
    ({'--generations': '0'}, ['--generations must be at least 1']),
    ({'--population': '1'}, ['--population must be at least 2']),
    ({'--paths': '-2'}, ['--paths must be at least 1']),
    ({'--sigma': '0'}, ['--sigma must be positive']),
    ({'--patience': '-1'}, ['--patience must be 0']),
    ({'--reward': 'fast'}, ["invalid choice: 'fast'"]),
    ({'--comfort-weight': '100'}, ['--comfort-weight needs a comfort reward', 'not g_only']),
    ({'--reward': 'g_plus_h', '--comfort-weight': '-1'},
     ['--comfort-weight must be a finite weight of 0 or more']),
    ({'--reward': 'g_plus_h', '--comfort-weight': 'nan'},
     ['--comfort-weight must be a finite weight of 0 or more']),
    ({'--wheel-min-radps': '0'}, ['--wheel-min-radps / --wheel-max-radps', 'not 0..5']),
    ({'--wheel-max-radps': '7.5'}, ['0 < min < max <= 5 rad/s, not 2.5..7.5']),
])
def test_train_policy_refuses_bad_arguments_in_one_line(tiny_models, others, tmp_path,
                                                        extra, words):
    out = tmp_path / 'out'
    args = _trainer_args(tiny_models, out, _fill(extra, tmp_path, tiny_models, others))
    assert_refused('guide_policy', 'train_policy', args, *words)
    assert not out.exists()


def test_train_policy_refuses_to_resume_another_run(tiny_models, tiny_policies, tmp_path):
    out = tmp_path / 'out'
    out.mkdir()
    shutil.copy(tiny_policies['g_only']['dir'] / 'cma_state.pt', out / 'cma_state.pt')
    args = _trainer_args(tiny_models, out, {'--reward': 'g_plus_h'})
    assert_refused('guide_policy', 'train_policy', args, 'of another run', '--no-resume')
    assert sorted(p.name for p in out.iterdir()) == ['cma_state.pt']


@pytest.mark.parametrize('extra, words', TRAINER_CASES + [
    ({'--epochs': '0'}, ['--epochs must be at least 1']),
    ({'--batch': '0'}, ['--batch must be at least 1']),
    ({'--window': '-1'}, ['--window must be at least 1']),
    ({'--stride': '0'}, ['--stride must be at least 1']),
    ({'--lead': '-1'}, ['--lead must be 0 or more']),
    ({'--lr': '0'}, ['--lr must be positive']),
    ({'--out': '{tmp}'}, ['is a folder']),
])
def test_train_baseline_refuses_bad_arguments_in_one_line(tiny_models, others, tmp_path,
                                                          extra, words):
    out = tmp_path / 'out' / 'baseline.pt'
    args = _trainer_args(tiny_models, out, _fill(extra, tmp_path, tiny_models, others))
    assert_refused('guide_policy', 'train_baseline', args, *words)
    assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('extra, words', TRAINER_CASES + [
    ({'--paths': '0'}, ['--paths must be at least 1']),
    ({'--every': '0'}, ['--every must be at least 1']),
    ({'--out': '{tmp}'}, ['is a folder']),
])
def test_fit_classical_refuses_bad_arguments_in_one_line(tiny_models, others, tmp_path,
                                                         extra, words):
    out = tmp_path / 'out' / 'classical.pt'
    args = _trainer_args(tiny_models, out, _fill(extra, tmp_path, tiny_models, others))
    assert_refused('guide_policy', 'fit_classical', args, *words)
    assert not (tmp_path / 'out').exists()


# --- user_test ------------------------------------------------------------------------------

@pytest.mark.parametrize('change, words', [
    ({'--policy': ['fast={g_only}']}, ["'fast': policy names are baseline, g_only, g_plus_h"]),
    ({'--policy': ['g_only']}, ['expected NAME=CHECKPOINT']),
    ({'--policy': ['g_only={tmp}/missing.pt']}, ['--policy g_only', 'does not exist']),
    ({'--policy': ['g_only={vae}']}, ['--policy g_only', "a 'vae' checkpoint, expected "
                                      "'policy'"]),
    ({'--policy': ['g_only={g_only}', 'g_only={g_plus_h}']}, ['g_only given more than once']),
    ({'--hppn': '{vae}'}, ['--hppn', "a 'vae' checkpoint, expected 'hppn'"]),
    ({'--hppn': '{tmp}/missing.pt'}, ['--hppn', 'does not exist']),
    ({'--vae': '{other_vae}'}, ['trained on the latents of another VAE']),
    ({'--hppn': '{other_hppn}'}, ['--policy', 'trained with another HPPN']),
    ({'--participants': '0'}, ['--participants must be at least 1']),
    ({'--trials': '-1'}, ['--trials must be at least 1']),
    ({'--jobs': '0'}, ['--jobs must be at least 1']),
    ({'--paths': ['nowhere']}, ["unknown path 'nowhere'", 'straight']),
    ({'--run': '-1'}, ['--run must be 0 or more']),
    ({'--population': 'training'}, ["--population: invalid choice: 'training'"]),
])
def test_user_test_refuses_bad_arguments_in_one_line(tiny_models, tiny_policies, others,
                                                     tmp_path, change, words):
    names = {'tmp': tmp_path, 'vae': tiny_models['vae'], 'hppn': tiny_models['hppn'],
             'other_vae': others['vae'], 'other_hppn': others['hppn'],
             'g_only': tiny_policies['g_only']['path'],
             'g_plus_h': tiny_policies['g_plus_h']['path']}
    out = tmp_path / 'out'
    args = {'--hppn': ['{hppn}'], '--vae': ['{vae}'], '--out': [str(out)],
            '--policy': ['g_only={g_only}', 'g_plus_h={g_plus_h}']}
    for k, v in change.items():
        args[k] = v if isinstance(v, list) else [v]
    argv = [x for k, v in args.items() for x in (k, *(s.format(**names) for s in v))]
    assert_refused('guide_eval', 'user_test', argv, *words)
    assert not out.exists()


# --- the dataset reader decodes only what was asked -----------------------------------------

class _Counting:
    """Wrap a function of guide_common.dataset, recording its first argument of each call."""

    def __init__(self, monkeypatch, module, name, key=lambda *a: a[0]):
        self.calls = []
        real = getattr(module, name)

        def wrapper(*args, **kwargs):
            self.calls.append(key(*args))
            return real(*args, **kwargs)
        monkeypatch.setattr(module, name, wrapper)


def test_other_participants_bags_are_not_opened_and_their_depth_not_decoded(tiny_dataset,
                                                                           monkeypatch):
    from guide_common import dataset

    everyone = list(dataset.read_dataset(tiny_dataset, depth_transform=False))
    opened = _Counting(monkeypatch, dataset, 'Reader')
    decoded = _Counting(monkeypatch, dataset, '_decode_depth')
    report = dataset.Report()
    kept = list(dataset.read_dataset(tiny_dataset, participants={'P01'}, report=report))
    assert {e.participant_id for e in kept} == {'P01'}
    assert [e.episode_id for e in kept] == [e.episode_id for e in everyone
                                            if e.participant_id == 'P01']
    assert [pathlib.Path(p).name for p in opened.calls] == ['P01']
    assert len(decoded.calls) == sum(e.steps + 1 for e in kept)
    assert report.episodes == len(kept)


def _merge(bags, out):
    """Write the sessions of bags one after another into one bag (a mixed live recording)."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    from guide_common import bag_layout

    store = bag_layout.typestore()
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    conns = {topic: writer.add_connection(topic, msgtype, typestore=store)
             for topic, msgtype in bag_layout.TOPICS.items()}
    end = None
    for bag in bags:
        with Reader(bag) as reader:
            offset = 0 if end is None else end + 10 ** 9 - reader.start_time
            for conn, t_ns, raw in reader.messages():
                writer.write(conns[conn.topic], t_ns + offset, raw)
                end = t_ns + offset
    writer.close()
    return out


def _depth_messages(bag):
    from rosbags.rosbag2 import Reader

    from guide_common import bag_layout as layout

    with Reader(bag) as reader:
        return sum(c.msgcount for c in reader.connections if c.topic == layout.DEPTH)


def test_a_mixed_bag_passes_over_other_participants_before_decoding(tiny_dataset, tmp_path,
                                                                     monkeypatch):
    import numpy as np

    from guide_common import bag_layout as layout
    from guide_common import dataset

    mixed = _merge([tiny_dataset / 'P00', tiny_dataset / 'P01'], tmp_path / 'session')
    assert dataset.collected_participant(mixed) is None
    assert dataset.bag_participants(mixed) == {'P00', 'P01'}
    assert list(dataset.dataset_participants(tmp_path)) == ['P00', 'P01']
    wanted = [e for e in dataset.read_dataset(mixed) if e.participant_id == 'P01']
    topics = _Counting(monkeypatch, dataset, '_decode', key=lambda store, topic, *a: topic)
    decoded = _Counting(monkeypatch, dataset, '_decode_depth')
    report = dataset.Report()
    kept = list(dataset.read_dataset(mixed, participants={'P01'}, report=report))
    assert len(kept) == len(wanted) > 0 and report.episodes == len(kept)
    for a, b in zip(kept, wanted):
        assert (a.participant_id, a.episode_id) == (b.participant_id, b.episode_id)
        for name in ('action', 'relative_pose', 'force', 'depth', 'human_pose', 'time_s'):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert len(decoded.calls) == sum(e.steps + 1 for e in kept)
    # Not one of P00's depth messages was even deserialised.
    assert topics.calls.count(layout.DEPTH) == _depth_messages(tiny_dataset / 'P01') \
        < _depth_messages(mixed)


def test_dataset_participants_reads_a_collected_dataset_without_opening_a_bag(tiny_dataset,
                                                                              monkeypatch):
    from guide_common import dataset

    opened = _Counting(monkeypatch, dataset, 'Reader')
    assert dataset.dataset_participants(tiny_dataset) == {
        pid: [tiny_dataset / pid] for pid in ('P00', 'P01', 'P02')}
    assert opened.calls == []


_READ = ('from guide_common.dataset import read_dataset; '
         'print(len(list(read_dataset(sys.argv[1], depth_transform=False))))')


def test_a_progress_bar_over_the_bags_on_a_terminal_only(tiny_dataset):
    import fcntl
    import pty
    import struct
    import termios

    command = [sys.executable, '-c', 'import sys; ' + _READ, str(tiny_dataset)]
    piped = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert piped.returncode == 0 and piped.stderr == '', piped.stderr
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack('HHHH', 24, 100, 0, 0))
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    shown = b''
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:  # EIO: the process closed its end
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    assert proc.wait(120) == 0
    assert b'3/3' in shown and b'bag' in shown, shown


# --- train_vae, train_hppn, evaluate_hppn -------------------------------------------------

def test_the_hppn_trainers_refuse_bad_data_and_counts(tiny_models, tmp_path):
    data, vae = tiny_models['data'], tiny_models['vae']
    assert_refused('guide_hppn', 'train_hppn', ['--data', tmp_path / 'none', '--vae', vae,
                                                '--out', tmp_path / 'h.pt'], 'does not exist')
    assert_refused('guide_hppn', 'train_hppn', ['--data', data, '--vae', tiny_models['hppn'],
                                                '--out', tmp_path / 'h.pt'],
                   "a 'hppn' checkpoint, expected 'vae'")
    assert_refused('guide_hppn', 'train_hppn', ['--data', data, '--vae', vae, '--out',
                                                tmp_path / 'h.pt', '--robot-epochs', '0'],
                   '--robot-epochs must be at least 1')
    assert_refused('guide_hppn', 'train_vae', ['--data', data, '--out', tmp_path / 'v.pt',
                                               '--held-out', 'P99'], 'P99', 'P00')
    assert_refused('guide_hppn', 'train_vae', ['--data', data, '--out', tmp_path / 'v.pt',
                                               '--epochs', '-1'], '--epochs must be at least 1')
    assert_refused('guide_hppn', 'train_vae', ['--data', data, '--out', tmp_path / 'v.pt',
                                               '--validation-share', '1'],
                   '--validation-share must be 0 or more and below 1')
    assert_refused('guide_hppn', 'train_hppn', ['--data', data, '--vae', vae, '--out',
                                                tmp_path / 'h.pt', '--held-out', 'P02',
                                                '--validation', 'P02'],
                   '--validation P02: held out')


def test_evaluate_hppn_refuses_a_vae_for_an_hppn_and_unknown_participants(tiny_models,
                                                                           tmp_path):
    data, vae, hppn = tiny_models['data'], tiny_models['vae'], tiny_models['hppn']
    assert_refused('guide_hppn', 'evaluate_hppn', ['--data', data, '--hppn', vae, '--vae', vae,
                                                   '--participants', 'P02', '--out', tmp_path],
                   "a 'vae' checkpoint, expected 'hppn'")
    assert_refused('guide_hppn', 'evaluate_hppn', ['--data', data, '--hppn', hppn, '--vae',
                                                   vae, '--participants', 'P99', '--out',
                                                   tmp_path], 'P99', 'P00, P01, P02')
    assert_refused('guide_hppn', 'evaluate_hppn', ['--data', data, '--hppn', hppn, '--vae',
                                                   vae, '--participants', 'P00', '--out',
                                                   tmp_path], 'trained on them')


# --- the installed scripts refuse as their functions do -------------------------------------

THROUGH_SCRIPT = {
    'collect': ('guide_sim', lambda d, m: [d / 'new', '--participants', '0']),
    'live_session': ('guide_sim', lambda d, m: [d / 'live' / 'P00', '--episodes', '0']),
    'train_vae': ('guide_hppn', lambda d, m: ['--data', m['data'], '--out', d / 'v.pt',
                                              '--held-out', 'P99']),
    'train_hppn': ('guide_hppn', lambda d, m: ['--data', m['data'], '--vae', m['hppn'],
                                               '--out', d / 'h.pt']),
    'train_policy': ('guide_policy', lambda d, m: _trainer_args(m, d / 'out',
                                                                {'--population': '1'})),
    'user_test': ('guide_eval', lambda d, m: ['--hppn', m['vae'], '--vae', m['vae'], '--out',
                                              d / 'out', '--policy', f'g_only={m["hppn"]}']),
}
"""A bad input for each command whose refusals above run in-process (a subprocess each:
~2 s); the others' scripts are run by the help test."""


@pytest.mark.parametrize('name', sorted(THROUGH_SCRIPT))
def test_a_refusal_through_the_installed_script_is_the_same_one_line(name, tiny_models,
                                                                      tmp_path):
    package, make_args = THROUGH_SCRIPT[name]
    args = make_args(tmp_path, tiny_models)
    script = assert_refused(package, name, args, through_script=True)
    assert assert_refused(package, name, args) == script
    assert not any(p.name in ('new', 'live', 'out', 'v.pt', 'h.pt') for p in tmp_path.iterdir())
