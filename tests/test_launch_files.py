"""The launch files, imported with a stand-in for launch / launch_ros.

`launch` is not installable here: helpers.launch_stand_in takes the place of its modules in
sys.modules, each file's generate_launch_description() runs, the simulated world that
guide_bringup's files include from guide_sim (sim:=participant|hppn) is resolved too, and
every argument, executable, parameter file and parameter name they use is checked against
the install tree. On the robot, `ros2 launch` runs them.
"""

import pathlib

import pytest
import yaml

from helpers import launch_stand_in

REPO = pathlib.Path(__file__).resolve().parents[1]
INSTALL = REPO / 'install'
LAUNCH = INSTALL / 'guide_bringup' / 'share' / 'guide_bringup' / 'launch'
FILES = ['data_collection.launch.py', 'guidance.launch.py', 'world.launch.py']
INCLUDING = ['data_collection.launch.py', 'guidance.launch.py']
WORLD_EXECUTABLES = {'stella_b2_driver': 'world.launch.py', 'omega7_spring': 'world.launch.py',
                     'xtion_depth': 'world.launch.py', 'participant': 'sim_world.launch.py',
                     'virtual_human': 'sim_world.launch.py'}
"""Each executable of the world, and the one launch file that starts it."""
SIM_WORLD = INSTALL / 'guide_sim' / 'share' / 'guide_sim' / 'launch' / 'sim_world.launch.py'


@pytest.fixture
def stand_in(monkeypatch):
    launch_stand_in.install(monkeypatch)


def config_keys(path, node):
    return set(yaml.safe_load(pathlib.Path(path).read_text())[node]['ros__parameters'])


@pytest.mark.parametrize('name', FILES)
def test_each_launch_file_declares_described_arguments_and_existing_nodes(stand_in, name):
    description = launch_stand_in.load(LAUNCH / name)
    for declared in (launch_stand_in.declared(description),
                     launch_stand_in.declared(launch_stand_in.load(SIM_WORLD))):
        assert declared and all(e.kwargs.get('description') for e in declared)
    defaults = launch_stand_in.defaults(description)
    choices = next(e.kwargs['choices'] for e in launch_stand_in.declared(description)
                   if e.args[0] == 'sim')
    assert set(choices) == {'none', 'participant', 'hppn'}
    for sim in choices:
        values = dict(defaults, sim=sim)
        if 'goal' in values:
            values['goal'] = 'straight'
        nodes = launch_stand_in.resolve(description, values)  # KeyError: undeclared argument
        executables = {n.kwargs['executable'] for n in nodes}
        assert ('virtual_human' in executables) == (sim == 'hppn')
        assert ('participant' in executables) == (sim == 'participant')
        assert ('stella_b2_driver' in executables) == (sim != 'hppn')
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
def test_both_launch_files_include_the_one_world_and_hand_it_their_world_arguments(stand_in,
                                                                                   name):
    description = launch_stand_in.load(LAUNCH / name)
    values = dict(launch_stand_in.defaults(description), sim='participant', seed='7',
                  participant_index='3')
    function = next(e for e in description.args[0]
                    if isinstance(e, launch_stand_in.OpaqueFunction)).kwargs['function']
    includes = [a for a in function(launch_stand_in.Context(values))
                if isinstance(a, launch_stand_in.IncludeLaunchDescription)]
    assert len(includes) == 1
    assert includes[0].args[0].args[0] == str(LAUNCH / 'world.launch.py')
    given = dict(includes[0].kwargs['launch_arguments'])
    world = launch_stand_in.defaults(launch_stand_in.load(LAUNCH / 'world.launch.py'))
    assert given == {k: values[k] for k in world if k in values}


def test_each_world_executable_is_started_from_one_launch_file():
    sources = {p.name: p.read_text() for p in
               [*(REPO / 'src' / 'guide_bringup' / 'launch').glob('*.launch.py'),
                REPO / 'src' / 'guide_sim' / 'launch' / 'sim_world.launch.py']}
    for executable, owner in WORLD_EXECUTABLES.items():
        starting = [n for n, text in sources.items() if f"executable='{executable}'" in text]
        assert starting == [owner], (executable, starting)
