"""The packages' import graph: layers go one way, and every package.xml names what it imports.

guide_common and guide_msgs are the bottom; guide_drivers, guide_collect (the robot's
data-collection protocol) and guide_hppn stand on them; guide_policy on guide_hppn;
guide_sim (the simulated world: people, collection, the virtual human) on the drivers,
the collection protocol and the HPPN, never on the policies it is meant to test;
guide_bringup (launch files) on anything the robot runs; guide_eval (the paper's
experiment: the user test, its statistics, the reproduction) on top, imported by
nothing. The robot-side packages (ROBOT) never need guide_sim: the robot builds, imports
and launches guidance and data collection without it (tests/test_robot_without_sim.py
builds it so).
Read from the source with ast, so a new upward import fails here before it can grow a cycle.
"""

import ast
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parent.parent
SRC = ROOT / 'src'
ALLOWED = {
    'guide_msgs': set(),
    'guide_common': {'guide_msgs'},
    'guide_drivers': {'guide_common', 'guide_msgs'},
    'guide_collect': {'guide_common', 'guide_msgs'},
    'guide_hppn': {'guide_common', 'guide_msgs'},
    'guide_policy': {'guide_hppn', 'guide_common', 'guide_msgs'},
    'guide_sim': {'guide_drivers', 'guide_collect', 'guide_hppn', 'guide_common', 'guide_msgs'},
    'guide_bringup': {'guide_drivers', 'guide_collect', 'guide_hppn', 'guide_policy',
                      'guide_common', 'guide_msgs'},
    'guide_eval': {'guide_sim', 'guide_drivers', 'guide_collect', 'guide_hppn', 'guide_policy',
                   'guide_common', 'guide_msgs'},
}
ROBOT = {'guide_msgs', 'guide_common', 'guide_drivers', 'guide_collect', 'guide_hppn',
         'guide_policy', 'guide_bringup'}
"""What the robot laptop builds and runs; none of it may need the simulated world."""
ROSDEP = {'numpy': 'python3-numpy', 'cv2': 'python3-opencv', 'torch': 'python3-torch',
          'yaml': 'python3-yaml', 'tqdm': 'python3-tqdm', 'matplotlib': 'python3-matplotlib',
          'scipy': 'python3-scipy', 'serial': 'python3-serial', 'rclpy': 'rclpy',
          'diagnostic_msgs': 'diagnostic_msgs', 'geometry_msgs': 'geometry_msgs',
          'nav_msgs': 'nav_msgs', 'sensor_msgs': 'sensor_msgs', 'std_msgs': 'std_msgs',
          'rcl_interfaces': 'rcl_interfaces', 'ament_index_python': 'ament_index_python'}
NO_ROSDEP_KEY = {'rosbags', 'cma', 'numba', 'mcap'}
"""PyPI packages installed from PyPI, not by rosdep: package.xml names them in a comment."""


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name.split('.')[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module.split('.')[0]


def _package_imports(package):
    root = SRC / package / package
    found = {}
    for path in root.rglob('*.py') if root.exists() else []:
        for name in _imports(path):
            found.setdefault(name, set()).add(path.relative_to(SRC))
    return found


def test_every_package_is_known():
    packages = {p.name for p in SRC.iterdir() if (p / 'package.xml').exists()}
    assert packages == set(ALLOWED), packages ^ set(ALLOWED)


def test_imports_go_one_way_down():
    bad = []
    for package, allowed in ALLOWED.items():
        for name, where in _package_imports(package).items():
            if name.startswith('guide_') and name != package and name not in allowed:
                bad.append(f'{package} imports {name} in {sorted(map(str, where))}')
    assert not bad, '\n'.join(bad)


def test_the_layers_have_no_cycle():
    seen, order = set(), []

    def visit(p, stack):
        assert p not in stack, f'cycle: {" -> ".join(stack + [p])}'
        if p in seen:
            return
        for q in ALLOWED[p]:
            visit(q, stack + [p])
        seen.add(p)
        order.append(p)
    for p in ALLOWED:
        visit(p, [])
    assert order.index('guide_common') < order.index('guide_hppn') < order.index('guide_policy')


def test_every_package_xml_declares_what_it_imports():
    bad = []
    for package in ALLOWED:
        xml = (SRC / package / 'package.xml').read_text()
        declared = set(re.findall(r'<(?:exec_)?depend>([\w-]+)</', xml))
        comments = ' '.join(re.findall(r'<!--(.*?)-->', xml, re.S))
        for name in _package_imports(package):
            if name.startswith('guide_') and name != package and name not in declared:
                bad.append(f'{package}/package.xml does not declare {name}')
            elif name in ROSDEP and ROSDEP[name] not in declared:
                bad.append(f'{package}/package.xml does not declare {ROSDEP[name]} ({name})')
            elif name in NO_ROSDEP_KEY and name not in comments:
                bad.append(f'{package}/package.xml does not say how to install {name}')
    assert not bad, '\n'.join(bad)


def _declared(package):
    xml = (SRC / package / 'package.xml').read_text()
    return set(re.findall(r'<(?:\w+_)?depend>([\w-]+)</', xml))


def test_the_robot_side_needs_nothing_above_it():
    bad = []
    for package in sorted(ROBOT):
        if ALLOWED[package] - ROBOT:
            bad.append(f'{package} may import {sorted(ALLOWED[package] - ROBOT)}')
        above = {d for d in _declared(package) if d.startswith('guide_')} - ROBOT
        if above:
            bad.append(f'{package}/package.xml depends on {sorted(above)}')
    assert not bad, '\n'.join(bad)
