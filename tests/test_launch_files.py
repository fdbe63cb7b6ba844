"""guide_bringup's launch files, imported with a stand-in for launch / launch_ros.

`launch` is not installable here: a small recorder takes the place of its
modules in sys.modules, each file's generate_launch_description() runs (an
included file's too, with the arguments it is handed), and every argument,
executable, parameter file and parameter name it uses is checked against the
install tree. On the robot, `ros2 launch` runs them.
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
FILES = ['data_collection.launch.py', 'guidance.launch.py', 'world.launch.py']
INCLUDING = ['data_collection.launch.py', 'guidance.launch.py']
WORLD_EXECUTABLES = {'stella_b2_driver', 'omega7_spring', 'xtion_depth', 'participant',
                     'virtual_human'}


class Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class DeclareLaunchArgument(Recorded):
    pass


class OpaqueFunction(Recorded):
    pass


class IncludeLaunchDescription(Recorded):
    pass


class PythonLaunchDescriptionSource(Recorded):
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
    actions.IncludeLaunchDescription = IncludeLaunchDescription
    launch.actions = actions
    sources = types.ModuleType('launch.launch_description_sources')
    sources.PythonLaunchDescriptionSource = PythonLaunchDescriptionSource
    launch.launch_description_sources = sources
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = Node
    launch_ros.actions = ros_actions
    for name, module in [('launch', launch), ('launch.actions', actions),
                         ('launch.launch_description_sources', sources),
                         ('launch_ros', launch_ros), ('launch_ros.actions', ros_actions)]:
        monkeypatch.setitem(sys.modules, name, module)


def load(name):
    path = LAUNCH / name
    spec = importlib.util.spec_from_file_location(path.name.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


class Context:
    def __init__(self, values):
        self.launch_configurations = values


def declared_defaults(entities):
    return {e.args[0]: e.kwargs['default_value'] for e in entities
            if isinstance(e, DeclareLaunchArgument)}


def resolve(entities, values):
    """Return the nodes that entities start, opaque functions run and includes expanded.

    An included file sees only its own defaults and the arguments it is handed, so a
    value it takes from the including file's configurations unasked fails here.
    """
    nodes = []
    for entity in entities:
        if isinstance(entity, Node):
            nodes.append(entity)
        elif isinstance(entity, OpaqueFunction):
            nodes += resolve(entity.kwargs['function'](Context(values)), values)
        elif isinstance(entity, IncludeLaunchDescription):
            included = load(entity.args[0].args[0]).args[0]
            handed = dict(entity.kwargs['launch_arguments'])
            assert set(handed) <= set(declared_defaults(included)), handed
            nodes += resolve(included, dict(declared_defaults(included), **handed))
    return nodes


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
        nodes = resolve(function(Context(values)), values)  # a KeyError: an undeclared argument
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


@pytest.mark.parametrize('name', INCLUDING)
def test_both_launch_files_include_the_one_world_with_their_own_arguments(stand_in, name):
    entities = load(name).args[0]
    defaults = declared_defaults(entities)
    function = next(e for e in entities if isinstance(e, OpaqueFunction)).kwargs['function']
    world = declared_defaults(load('world.launch.py').args[0])
    for sim in ['none', 'participant', 'hppn']:
        values = dict(defaults, sim=sim, seed='7', participant_index='3')
        started = function(Context(values))
        includes = [e for e in started if isinstance(e, IncludeLaunchDescription)]
        assert len(includes) == 1
        assert pathlib.Path(includes[0].args[0].args[0]) == LAUNCH / 'world.launch.py'
        handed = dict(includes[0].kwargs['launch_arguments'])
        # every argument of the world this file declares is handed on, with its value
        assert handed == {k: values[k] for k in world if k in defaults}
        assert not WORLD_EXECUTABLES & {e.kwargs['executable'] for e in started
                                        if isinstance(e, Node)}


def test_the_world_nodes_are_written_in_world_launch_only():
    sources = {p.name: p.read_text()
               for p in (REPO / 'src' / 'guide_bringup' / 'launch').glob('*.launch.py')}
    assert set(sources) == set(FILES)
    for exe in WORLD_EXECUTABLES:
        quoted = f"executable='{exe}'"
        assert [n for n, text in sources.items() if quoted in text] == ['world.launch.py'], exe
        assert sources['world.launch.py'].count(quoted) == 1, exe


DECLARE = re.compile(r"\bd\(\s*self,\s*'([a-z_0-9]+)',\s*[^,]+,\s*(['\"])", re.S)


@pytest.mark.parametrize('module, config, node', [
    ('src/guide_policy/guide_policy/policy_controller_node.py',
     'src/guide_policy/config/policy_controller.yaml', 'policy_controller'),
    ('src/guide_sim/guide_sim/virtual_human_node.py',
     'src/guide_bringup/config/virtual_human.yaml', 'virtual_human'),
])
def test_the_new_nodes_config_yaml_lists_every_declared_parameter(module, config, node):
    # Declarations with a list default are not matched by the pattern of test_config.
    source = (REPO / module).read_text()
    names = {n for n, _ in DECLARE.findall(source)}
    names |= set(re.findall(r"\bd\(\s*self,\s*'([a-z_0-9]+)',\s*\[", source))
    assert names == config_keys(REPO / config, node)
