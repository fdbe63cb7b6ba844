"""The wheel-command contract is defined once, in guide_common.command, and its users call it.

A copy of a limit drifts (the reader once refused at 5 rad/s what the driver clamps), so
nothing outside guide_common may define a wheel limit: no MAX_WHEEL / REJECT_WHEEL
constant, no max_wheel_radps / reject_wheel_radps default, parameter or YAML key, and
no 5.0 / 10.0 rad/s literal bound to a wheel name.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
CONTRACT_PACKAGE = SRC / 'guide_common'
LIMIT_NAMES = ('max_wheel_radps', 'reject_wheel_radps')
LIMIT_CONSTANTS = ('MAX_WHEEL', 'REJECT_WHEEL')
CALLERS = {
    'src/guide_drivers/guide_drivers/stella_b2/safety.py': 'judge_command',
    'src/guide_common/guide_common/dataset.py': 'judge_command',
    'src/guide_hppn/guide_hppn/live.py': 'judge_command',
    'src/guide_sim/guide_sim/virtual_human_node.py': 'executed_action',
}
"""Who executes, simulates or reads back a command, and the contract function it calls."""


def product_files(pattern):
    """Files of the packages outside guide_common, their tests left out."""
    for path in sorted(SRC.rglob(pattern)):
        if CONTRACT_PACKAGE in path.parents or 'test' in path.relative_to(SRC).parts[1:2]:
            continue
        yield path


def _is_wheel_figure(node) -> bool:
    return isinstance(node, ast.Constant) and node.value in (5.0, 10.0) \
        and not isinstance(node.value, bool)


def violations_in(path: pathlib.Path) -> list[str]:
    """Every place in one Python file that defines a wheel limit of its own."""
    tree = ast.parse(path.read_text(), str(path))
    out = []

    def at(node, what):
        where = path.relative_to(ROOT) if ROOT in path.parents else path
        out.append(f'{where}:{node.lineno}: {what}')

    for node in ast.walk(tree):
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                name = getattr(target, 'id', getattr(target, 'attr', ''))
                if any(c in name.upper() for c in LIMIT_CONSTANTS):
                    at(node, f'defines {name}')
                elif 'wheel' in name.lower() and node.value is not None \
                        and any(_is_wheel_figure(n) for n in ast.walk(node.value)):
                    at(node, f'binds a wheel figure to {name}')
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            args = node.args.args + node.args.kwonlyargs
            defaults = [None] * (len(node.args.args) - len(node.args.defaults)) \
                + list(node.args.defaults) + list(node.args.kw_defaults)
            for arg, default in zip(args, defaults):
                if arg.arg in LIMIT_NAMES and default is not None:
                    at(node, f'{node.name}() defaults {arg.arg}')
        elif isinstance(node, ast.keyword) and node.arg in LIMIT_NAMES:
            at(node.value, f'passes {node.arg}=')
        elif isinstance(node, ast.Constant) and node.value in LIMIT_NAMES:
            at(node, f'names the parameter {node.value!r}')
    return out


def test_no_package_but_guide_common_defines_a_wheel_limit():
    found = [v for path in product_files('*.py') for v in violations_in(path)]
    for path in product_files('*.yaml'):
        for number, line in enumerate(path.read_text().splitlines(), 1):
            key = line.split('#')[0].strip().split(':')[0]
            if key in LIMIT_NAMES:
                found.append(f'{path.relative_to(ROOT)}:{number}: YAML key {key}')
    assert found == [], 'wheel limits outside guide_common.command:\n' + '\n'.join(found)


@pytest.mark.parametrize('source, line', [
    ('MAX_WHEEL_RADPS = 5.0', 'defines MAX_WHEEL_RADPS'),
    ('self.top_wheel_speed = 2 * 5.0', 'binds a wheel figure to top_wheel_speed'),
    ('def f(left, max_wheel_radps=3.0):\n    pass', 'f() defaults max_wheel_radps'),
    ("x = d(self, 'max_wheel_radps', 4.0, 'help')", "names the parameter 'max_wheel_radps'"),
    ('gate = Gate(reject_wheel_radps=12.0)', 'passes reject_wheel_radps='),
])
def test_the_scan_finds_each_kind_of_copy(tmp_path, source, line):
    path = tmp_path / 'planted.py'
    path.write_text(source + '\n')
    assert [v.split(': ', 1)[1] for v in violations_in(path)] == [line]


@pytest.mark.parametrize('relative, function', sorted(CALLERS.items()))
def test_each_user_of_a_command_calls_the_contract(relative, function):
    tree = ast.parse((ROOT / relative).read_text())
    imported = {alias.name for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                and node.module == 'guide_common.command' for alias in node.names}
    called = {node.func.id for node in ast.walk(tree)
              if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}
    assert function in imported & called, f'{relative} does not call command.{function}'
