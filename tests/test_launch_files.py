"""guide_bringup's launch files, imported with a stand-in for launch / launch_ros.

`launch` is not installable here: a small recorder takes the place of its
modules in sys.modules, each file's generate_launch_description() runs, and
every argument, executable, parameter file and parameter name it uses is
checked against the install tree. On the robot, `ros2 launch` runs them.
"""

import importlib.util
import pathlib
import re
import sys
import types

import pytest
import yaml

REPO = pathlib.Path(__file__).resolve().parents[1]
INSTALL = REPO / 'install'
LAUNCH = INSTALL / 'guide_bringup' / 'share' / 'guide_bringup' / 'launch'
FILES = ['data_collection.launch.py', 'guidance.launch.py']


class Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class DeclareLaunchArgument(Recorded):
    pass


class OpaqueFunction(Recorded):
    pass


class Node(Recorded):
    pass


class LaunchDescription(Recorded):
    pass


@pytest.fixture
def stand_in(monkeypatch):
    launch = types.ModuleType('launch')
    launch.LaunchDescription = LaunchDescription
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument = DeclareLaunchArgument
    actions.OpaqueFunction = OpaqueFunction
    launch.actions = actions
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = Node
    launch_ros.actions = ros_actions
    for name, module in [('launch', launch), ('launch.actions', actions),
                         ('launch_ros', launch_ros), ('launch_ros.actions', ros_actions)]:
        monkeypatch.setitem(sys.modules, name, module)


def load(name):
    spec = importlib.util.spec_from_file_location(name.replace('.', '_'), LAUNCH / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


class Context:
    def __init__(self, values):
        self.launch_configurations = values


def config_keys(path, node):
    return set(yaml.safe_load(pathlib.Path(path).read_text())[node]['ros__parameters'])


@pytest.mark.parametrize('name', FILES)
def test_each_launch_file_declares_described_arguments_and_existing_nodes(stand_in, name):
    description = load(name)
    entities = description.args[0]
    declared = [e for e in entities if isinstance(e, DeclareLaunchArgument)]
    assert declared and all(e.kwargs.get('description') for e in declared)
    defaults = {e.args[0]: e.kwargs['default_value'] for e in declared}
    choices = next(e.kwargs['choices'] for e in declared if e.args[0] == 'sim')
    assert set(choices) == {'none', 'participant', 'hppn'}
    function = next(e for e in entities if isinstance(e, OpaqueFunction)).kwargs['function']
    for sim in choices:
        values = dict(defaults, sim=sim)
        if 'goal' in values:
            values['goal'] = 'straight'
        nodes = function(Context(values))  # a KeyError: an undeclared argument
        executables = {n.kwargs['executable'] for n in nodes}
        assert ('virtual_human' in executables) == (sim == 'hppn')
        assert ('participant' in executables) == (sim == 'participant')
        for node in nodes:
            pkg, exe = node.kwargs['package'], node.kwargs['executable']
            assert (INSTALL / pkg / 'lib' / pkg / exe).exists(), f'{pkg}/{exe} not installed'
            files = [p for p in node.kwargs.get('parameters', []) if isinstance(p, str)]
            overrides = [p for p in node.kwargs.get('parameters', []) if isinstance(p, dict)]
            if node.kwargs.get('parameters'):
                assert files, f'{exe}: no params file'
            for path in files:
                assert pathlib.Path(path).exists() and str(INSTALL) in path, path
                known = config_keys(path, node.kwargs['name'])
                for params in overrides:
                    assert set(params) <= known, (exe, set(params) - known)


DECLARE = re.compile(r"\bd\(\s*self,\s*'([a-z_0-9]+)',\s*[^,]+,\s*(['\"])", re.S)


@pytest.mark.parametrize('module, config, node', [
    ('src/guide_policy/guide_policy/policy_controller_node.py',
     'src/guide_policy/config/policy_controller.yaml', 'policy_controller'),
    ('src/guide_sim/guide_sim/virtual_human_node.py',
     'src/guide_sim/config/virtual_human.yaml', 'virtual_human'),
])
def test_the_new_nodes_config_yaml_lists_every_declared_parameter(module, config, node):
    # Declarations with a list default are not matched by the pattern of test_config.
    source = (REPO / module).read_text()
    names = {n for n, _ in DECLARE.findall(source)}
    names |= set(re.findall(r"\bd\(\s*self,\s*'([a-z_0-9]+)',\s*\[", source))
    assert names == config_keys(REPO / config, node)
