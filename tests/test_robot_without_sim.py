"""The robot builds, imports and launches guidance and data collection with guide_sim absent.

colcon builds every package but guide_sim and those that depend on it (their package.xml
files say which) into a fresh build and install base, as a robot laptop would with
`colcon build --packages-up-to guide_bringup`. guide_msgs, whose CMake build alone takes well
over a minute here and which has nothing to do with the simulator, is the workspace's own
build, linked into that install base and skipped. Then, in a process that sees only that
install and the venv, every module of every robot-side package is imported; and the robot's
launch files, from that install, are resolved with sim:=none there, where guide_sim cannot be
found.
"""

import json
import os
import pathlib
import re
import subprocess
import sys

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
import pytest

from helpers import launch_stand_in

REPO = pathlib.Path(__file__).resolve().parents[1]
SRC = REPO / 'src'
VENV = pathlib.Path(sys.prefix)
SIMULATOR = 'guide_sim'
ROBOT_LAUNCHES = {'guide_bringup', 'guide_collect', 'guide_drivers', 'guide_hppn',
                  'guide_policy', 'guide_common', 'guide_msgs'}
"""What the robot's launch files start or import: all of it must build without guide_sim."""
PREBUILT = 'guide_msgs'

IMPORT_ALL = r"""
import importlib, importlib.util, json, os, pkgutil, sys
install, packages = sys.argv[1], sys.argv[2:]
failed = {}
for package in packages:
    top = importlib.import_module(package)
    names = [package] + [m.name for m in pkgutil.walk_packages(top.__path__, package + '.')]
    for name in names:
        try:
            module = importlib.import_module(name)
        except Exception as err:  # noqa: BLE001 - every failure is reported
            failed[name] = f'{type(err).__name__}: {err}'
            continue
        if not os.path.abspath(module.__file__).startswith(os.path.abspath(install)):
            failed[name] = f'imported from {module.__file__}, not the install'
print(json.dumps({'failed': failed, 'simulator': importlib.util.find_spec('guide_sim') is None,
                  'ament_prefix_path': os.environ['AMENT_PREFIX_PATH']}))
"""


def _depends():
    """Return {package: the guide_ packages its package.xml names} for every package in src."""
    found = {}
    for xml in SRC.glob('*/package.xml'):
        text = xml.read_text()
        name = re.search(r'<name>([\w-]+)</name>', text).group(1)
        found[name] = set(re.findall(r'<(?:\w+_)?depend>(guide_\w+)</', text))
    return found


def _needs_simulator(package, depends):
    return package == SIMULATOR or any(_needs_simulator(d, depends)
                                       for d in depends.get(package, ()))


def _clean_env():
    """Return an environment with the venv and nothing of the workspace's install."""
    keep = {k: v for k, v in os.environ.items()
            if k not in {'PYTHONPATH', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH',
                         'LD_LIBRARY_PATH', 'COLCON_PREFIX_PATH',
                         '_ROS_WHEELS_BOOTSTRAP_COMPLETE'}}  # the venv's .pth sets it again
    keep.update(AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV),
                PATH=os.pathsep.join([str(VENV / 'bin'), '/usr/bin', '/bin']))
    return keep


@pytest.fixture(scope='module')
def robot_install(tmp_path_factory):
    """Build the robot-side packages into a fresh install; import all of their modules there."""
    depends = _depends()
    robot = sorted(p for p in depends if not _needs_simulator(p, depends))
    assert ROBOT_LAUNCHES <= set(robot), ROBOT_LAUNCHES - set(robot)
    ignored = sorted(set(depends) - set(robot))
    root = tmp_path_factory.mktemp('robot')
    install = root / 'install'
    install.mkdir()
    (install / PREBUILT).symlink_to(REPO / 'install' / PREBUILT)
    env = _clean_env()
    build = subprocess.run(
        [str(VENV / 'bin' / 'colcon'), '--log-base', str(root / 'log'), 'build',
         '--base-paths', str(SRC), '--build-base', str(root / 'build'),
         '--install-base', str(install), '--packages-ignore', *ignored,
         '--packages-skip', PREBUILT,
         '--event-handlers', 'console_cohesion-', 'summary-', 'status-'],
        cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    built = {p.name for p in install.iterdir() if p.is_dir()}
    assert built == set(robot), built ^ set(robot)
    python = sorted(p for p in robot if (SRC / p / p / '__init__.py').exists())
    script = root / 'import_all.py'
    script.write_text(IMPORT_ALL)
    probe = subprocess.run(
        ['bash', '-c', f'source "{install}/setup.bash" && exec python "$@"', 'probe',
         str(script), str(install), *python, PREBUILT],
        cwd=root, env=env, capture_output=True, text=True, timeout=300)
    assert probe.returncode == 0, probe.stdout + probe.stderr
    report = json.loads(probe.stdout.strip().splitlines()[-1])
    return {'install': install, 'robot': robot, 'python': python, **report}


def test_the_robot_side_builds_and_imports_without_the_simulator(robot_install):
    assert SIMULATOR not in robot_install['robot']
    assert {'guide_collect', 'guide_drivers', 'guide_policy'} <= set(robot_install['python'])
    assert robot_install['simulator'], 'guide_sim importable from the robot install'
    assert not robot_install['failed'], robot_install['failed']


def test_the_robots_launch_files_run_with_sim_none_without_the_simulator(robot_install,
                                                                        monkeypatch):
    install = robot_install['install']
    monkeypatch.setenv('AMENT_PREFIX_PATH', robot_install['ament_prefix_path'])
    with pytest.raises(PackageNotFoundError):
        get_package_share_directory(SIMULATOR)
    launch_stand_in.install(monkeypatch)
    folder = install / 'guide_bringup' / 'share' / 'guide_bringup' / 'launch'
    files = sorted(folder.glob('*.launch.py'))
    assert {f.name for f in files} >= {'data_collection.launch.py', 'guidance.launch.py'}
    for path in files:
        description = launch_stand_in.load(path)
        values = dict(launch_stand_in.defaults(description), sim='none')
        nodes = launch_stand_in.resolve(description, values)
        assert 'stella_b2_driver' in {n.kwargs['executable'] for n in nodes}, path.name
        for node in nodes:
            pkg, exe = node.kwargs['package'], node.kwargs['executable']
            assert (install / pkg / 'lib' / pkg / exe).exists(), f'{pkg}/{exe} not installed'
            for params in node.kwargs.get('parameters', []):
                if isinstance(params, str):
                    assert pathlib.Path(params).is_relative_to(install), params
                    assert pathlib.Path(params).exists(), params
        with pytest.raises(PackageNotFoundError, match=SIMULATOR):  # only a simulated world
            launch_stand_in.resolve(description, dict(values, sim='participant'))
