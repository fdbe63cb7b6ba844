"""The demo's stage keys follow the code a stage runs, not only its settings."""

import importlib.util
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]


def demo_module():
    spec = importlib.util.spec_from_file_location('demo', ROOT / 'scripts' / 'demo.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_source_change_changes_the_key_of_the_stages_that_run_it(tmp_path):
    demo = demo_module()
    pkg = tmp_path / 'src' / 'guide_hppn'
    (pkg / 'guide_hppn').mkdir(parents=True)
    (pkg / 'test').mkdir()
    (pkg / 'guide_hppn' / 'hppn.py').write_text('HIDDEN = 64\n')
    (pkg / 'test' / 'test_hppn.py').write_text('def test(): pass\n')
    (tmp_path / 'src' / 'guide_sim').mkdir()
    before = demo.code_digest(['guide_hppn'], tmp_path)
    (pkg / 'test' / 'test_hppn.py').write_text('def test(): assert True\n')
    assert demo.code_digest(['guide_hppn'], tmp_path) == before, 'tests are not stage code'
    (pkg / 'guide_hppn' / 'hppn.py').write_text('HIDDEN = 32\n')
    assert demo.code_digest(['guide_hppn'], tmp_path) != before
    assert demo.code_digest(['guide_sim'], tmp_path) == demo.code_digest([], tmp_path)
    skip = ('guide_hppn/guide_hppn/pages.py',)
    (pkg / 'guide_hppn' / 'pages.py').write_text('TITLE = 1\n')
    before, skipped = demo.code_digest(['guide_hppn'], tmp_path), \
        demo.code_digest(['guide_hppn'], tmp_path, skip=skip)
    (pkg / 'guide_hppn' / 'pages.py').write_text('TITLE = 2\n')
    assert demo.code_digest(['guide_hppn'], tmp_path, skip=skip) == skipped
    assert demo.code_digest(['guide_hppn'], tmp_path) != before, 'only skipped modules skip'


def test_the_pages_and_the_bookkeeping_rerun_no_stage():
    demo = demo_module()
    for path in demo.NOT_RUN:
        assert (ROOT / 'src' / path).is_file(), path


def test_every_stage_names_the_packages_it_runs():
    demo = demo_module()
    packages = {p.name for p in (ROOT / 'src').iterdir() if (p / 'package.xml').exists()}
    for stage, code in demo.STAGE_CODE.items():
        assert set(code) <= packages, stage
    assert {'guide_policy', 'guide_eval'} <= set(demo.STAGE_CODE['user_test'])
    assert 'guide_policy' not in demo.STAGE_CODE['hppn']


def test_seed_0_keeps_the_demos_keys_and_a_stage_remembers_its_time(tmp_path):
    demo = demo_module()
    assert demo.seeded({'steps': 5}, 0) == {'steps': 5}, 'seed 0 is the demo: same key'
    assert demo.seeded({'steps': 5}, 2) == {'steps': 5, 'seed': 2}
    lines = []
    out = tmp_path / 'vae.pt'
    first = demo.Stages(tmp_path / 'runs', say=lines.append)
    key = first.run('vae', 'vae', {'steps': 5}, [], [lambda: out.write_text('w')], [out])
    assert first.times['vae']['cached'] is False
    again = demo.Stages(tmp_path / 'runs', say=lines.append)
    assert again.run('vae', 'vae', {'steps': 5}, [], [lambda: 1 / 0], [out]) == key
    assert again.times['vae'] == {'seconds': first.times['vae']['seconds'], 'cached': True}
    assert (tmp_path / 'runs' / 'stamps' / 'vae.seconds').exists()
    assert demo.held_out_of({'participants': 12}) == ['P10', 'P11']


def test_the_training_stages_are_keyed_on_their_stopping_rule():
    demo = demo_module()
    seen = {}

    class Probe(demo.Stages):
        def run(self, name, title, settings, inputs, commands, outputs):
            seen[name] = (settings, [str(x) for x in commands[-1]])
            return name

    s = dict(demo.DEFAULT, device='cpu')
    demo.model_stages(Probe(), s, demo.BAGS / 'sim', ['P10', 'P11'], [])
    vae, hppn = seen['vae'], seen['hppn']
    assert vae[0]['stop'] == hppn[0]['stop'] == 'patience'
    assert vae[0]['eval_every'] == s['vae_eval_every'] > 0
    assert vae[1][vae[1].index('--eval-every') + 1] == str(s['vae_eval_every'])
    assert demo.PAPER['vae_eval_every'] == 0, 'the paper scale judges the VAE once an epoch'
