"""Every node parameter has a description and a line in its package's config YAML."""

import pathlib
import re

import pytest
import yaml

REPO = pathlib.Path(__file__).resolve().parents[1]
NODES = {
    ('guide_drivers', 'stella_b2_node.py'): 'stella_b2_driver',
    ('guide_drivers', 'omega7_node.py'): 'omega7_spring',
    ('guide_drivers', 'xtion_node.py'): 'xtion_depth',
    ('guide_sim', 'participant_node.py'): 'participant',
    ('guide_collect', 'random_guidance_node.py'): 'random_guidance',
    ('guide_collect', 'bag_recorder_node.py'): 'bag_recorder',
    ('guide_hppn', 'hppn_node.py'): 'hppn_node',
}
DECLARE = re.compile(r"\bd\(\s*self,\s*'([a-z_0-9]+)',\s*[^,]+,\s*(['\"])", re.S)


def declared(package, module):
    source = (REPO / 'src' / package / package / module).read_text()
    return {name for name, _ in DECLARE.findall(source)}


@pytest.mark.parametrize('package, module', sorted(NODES))
def test_config_yaml_lists_every_declared_parameter(package, module):
    node = NODES[(package, module)]
    path = REPO / 'src' / package / 'config' / f'{node}.yaml'
    params = yaml.safe_load(path.read_text())[node]['ros__parameters']
    names = declared(package, module)
    assert names, f'no parameters found in {module}'
    assert names == set(params), (sorted(names - set(params)), sorted(set(params) - names))
    for line in path.read_text().splitlines():
        if ':' in line and not line.strip().startswith('#') and line.startswith('    '):
            assert '#' in line, f'{path.name}: no description on {line.strip()!r}'


def test_a_node_starts_from_its_installed_params_file(launcher):
    params = REPO / 'install' / 'guide_drivers' / 'share' / 'guide_drivers' / 'config' / \
        'stella_b2_driver.yaml'
    proc = launcher.run_node('guide_drivers', 'stella_b2_driver',
                             args=['--ros-args', '--params-file', str(params), '-p',
                                   'backend:=sim'])
    proc.wait_line('connected to the B2')
