"""Every node parameter has a description and a line in its config YAML, which passes.

Each config YAML, and each node's defaults, pass the node's start-up validation
(guide_common.params, with the node's cross-checks).
"""

import importlib
import pathlib

import pytest
import yaml

from guide_common import params

REPO = pathlib.Path(__file__).resolve().parents[1]
NODES = {
    ('guide_drivers', 'stella_b2_node'): 'stella_b2_driver',
    ('guide_drivers', 'omega7_node'): 'omega7_spring',
    ('guide_drivers', 'xtion_node'): 'xtion_depth',
    ('guide_sim', 'participant_node'): 'participant',
    ('guide_sim', 'virtual_human_node'): 'virtual_human',
    ('guide_collect', 'random_guidance_node'): 'random_guidance',
    ('guide_collect', 'bag_recorder_node'): 'bag_recorder',
    ('guide_hppn', 'hppn_node'): 'hppn_node',
    ('guide_policy', 'policy_controller_node'): 'policy_controller',
    ('guide_policy', 'guidance_view_node'): 'guidance_view',
}


def node_module(package, module):
    return importlib.import_module(f'{package}.{module}')


def config_yaml(package, node):
    path = REPO / 'src' / package / 'config' / f'{node}.yaml'
    return path, yaml.safe_load(path.read_text())[node]['ros__parameters']


def test_every_node_module_is_listed():
    found = {(p.parts[-3], p.stem) for p in REPO.glob('src/*/*/*_node.py')}
    assert found == set(NODES)


@pytest.mark.parametrize('package, module', sorted(NODES))
def test_config_yaml_lists_every_declared_parameter(package, module):
    node = NODES[(package, module)]
    path, values = config_yaml(package, node)
    parameters = node_module(package, module).PARAMETERS
    names = [p.name for p in parameters]
    assert names and len(names) == len(set(names)), f'{module}: parameters missing or twice'
    assert set(names) == set(values), (sorted(set(names) - set(values)),
                                       sorted(set(values) - set(names)))
    assert all(p.description and isinstance(p.rule, params.Rule) for p in parameters)
    for line in path.read_text().splitlines():
        if ':' in line and not line.strip().startswith('#') and line.startswith('    '):
            assert '#' in line, f'{path.name}: no description on {line.strip()!r}'


@pytest.mark.parametrize('package, module', sorted(NODES))
def test_config_yaml_and_defaults_pass_the_nodes_validation(package, module, tmp_path,
                                                            monkeypatch):
    """The YAML's checkpoints are the robot's (runs/...): made here, empty, to be found."""
    node = NODES[(package, module)]
    _, values = config_yaml(package, node)
    mod = node_module(package, module)
    monkeypatch.chdir(tmp_path)
    for p in mod.PARAMETERS:
        if isinstance(p.rule, params.ExistingFile):
            for path in {values[p.name], p.default}:
                pathlib.Path(path).parent.mkdir(parents=True, exist_ok=True)
                pathlib.Path(path).write_bytes(b'')
    cross = getattr(mod, 'CROSS_CHECKS', ())
    params.check(node, mod.PARAMETERS, values, cross)
    params.check(node, mod.PARAMETERS, {}, cross)


def test_a_node_starts_from_its_installed_params_file(launcher):
    params = REPO / 'install' / 'guide_drivers' / 'share' / 'guide_drivers' / 'config' / \
        'stella_b2_driver.yaml'
    proc = launcher.run_node('guide_drivers', 'stella_b2_driver',
                             args=['--ros-args', '--params-file', str(params), '-p',
                                   'backend:=sim'])
    proc.wait_line('connected to the B2')
