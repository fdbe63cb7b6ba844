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


ROBOT_NODES = {'stella_b2_driver', 'omega7_spring', 'xtion_depth', 'bag_recorder',
               'random_guidance', 'hppn_node', 'policy_controller', 'send_goal'}
"""Every node guide_bringup's files start with sim:=none (send_goal with a goal)."""


def _robot_nodes(name, **values):
    description = launch_stand_in.load(LAUNCH / name)
    values = dict(launch_stand_in.defaults(description), **values)
    if 'goal' in values:
        values['goal'] = 'straight'
    return launch_stand_in.resolve(description, values)


@pytest.mark.parametrize('name', FILES)
@pytest.mark.parametrize('sim', ['none', 'participant', 'hppn'])
def test_every_node_runs_in_the_middleware_environment(stand_in, name, sim):
    """LOCALHOST discovery, the installed Fast DDS profile, no DDS security by default."""
    nodes = _robot_nodes(name, sim=sim)
    assert nodes
    for node in nodes:
        env = node.environment
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST', node.kwargs['name']
        assert env['ROS_STATIC_PEERS'] == '' and env['ROS_SECURITY_ENABLE'] == 'false'
        assert env['RMW_IMPLEMENTATION'] == 'rmw_fastrtps_cpp'
        profile = pathlib.Path(env['FASTRTPS_DEFAULT_PROFILES_FILE'])
        assert profile.is_file() and str(INSTALL) in str(profile)
        assert '<segment_size>16777216</segment_size>' in profile.read_text()
        assert not node.kwargs.get('ros_arguments')


@pytest.mark.parametrize('name', FILES)
def test_subnet_discovery_and_static_peers_reach_every_node(stand_in, name):
    nodes = _robot_nodes(name, discovery_range='SUBNET', static_peers='192.168.1.20, mocap.lab')
    for node in nodes:
        assert node.environment['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
        assert node.environment['ROS_STATIC_PEERS'] == '192.168.1.20;mocap.lab'


def test_a_keystore_enforces_security_and_puts_each_node_in_its_enclave(stand_in, tmp_path):
    from guide_bringup import keystore

    started = {}
    for name in INCLUDING:
        for node in _robot_nodes(name, sim='none', keystore=str(tmp_path)):
            started[node.kwargs['name']] = node
            assert node.environment['ROS_SECURITY_ENABLE'] == 'true'
            assert node.environment['ROS_SECURITY_STRATEGY'] == 'Enforce'
            assert node.environment['ROS_SECURITY_KEYSTORE'] == str(tmp_path)
            assert node.kwargs['ros_arguments'] == ['--enclave',
                                                    f'/guide/{node.kwargs["name"]}']
    assert set(started) == ROBOT_NODES
    assert ROBOT_NODES <= set(keystore.PUBLISHES)   # make_keystore writes each one's enclave


@pytest.mark.parametrize('sim', ['participant', 'hppn'])
def test_a_keystore_is_refused_with_a_simulated_world(stand_in, tmp_path, sim):
    with pytest.raises(ValueError, match='sim:=none'):
        _robot_nodes('world.launch.py', sim=sim, keystore=str(tmp_path))
