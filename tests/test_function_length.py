"""No function in src/, bench/ or scripts/ is longer than one idea needs (issue 22).

About 60 lines is the guide; over MAX_LINES (decorators, docstring and body counted) a
function is refused by name, so a long one is split where it is written, not later.
"""

import ast
import pathlib

from helpers.procs import REPO

MAX_LINES = 80
ROOTS = ('src', 'bench', 'scripts')


def long_functions(root: pathlib.Path, max_lines=MAX_LINES):
    """Return 'path:line name (n lines)' of every function or method over max_lines."""
    found = []
    for path in sorted(root.rglob('*.py')):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
                lines = node.end_lineno - first + 1
                if lines > max_lines:
                    found.append(f'{path.relative_to(root.parent)}:{node.lineno} {node.name} '
                                 f'({lines} lines)')
    return found


def test_no_function_is_longer_than_80_lines():
    long = [f for name in ROOTS for f in long_functions(REPO / name)]
    assert not long, 'split these into functions that each hold one idea:\n' + '\n'.join(long)


def test_the_check_names_a_long_function(tmp_path):
    body = '\n'.join(f'    x{i} = {i}' for i in range(MAX_LINES))
    (tmp_path / 'pkg').mkdir()
    (tmp_path / 'pkg' / 'mod.py').write_text(f'@staticmethod\ndef long():\n{body}\n\n\n'
                                             'def short():\n    return 1\n')
    assert long_functions(tmp_path / 'pkg') == [f'pkg/mod.py:2 long ({MAX_LINES + 2} lines)']
