"""Point the ROS 2 wheels' exported CMake files at this virtual environment.

The wheels on PyPI were built in a manylinux container; their exported
targets name that container's Python include directories, and CMake's
generate step fails on paths that do not exist. Rewriting the two prefixes
to this interpreter's include directory and numpy's is enough.
"""

import pathlib
import sys
import sysconfig

import numpy

BUILD_HOST_PYTHON_INCLUDE = '/opt/python/cp311-cp311/include/python3.11'
BUILD_HOST_NUMPY_INCLUDE = (
    '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include')


def fix(venv: pathlib.Path) -> int:
    """Rewrite every *.cmake under venv/share; return how many changed."""
    replacements = {
        BUILD_HOST_NUMPY_INCLUDE: numpy.get_include(),
        BUILD_HOST_PYTHON_INCLUDE: sysconfig.get_paths()['include'],
    }
    changed = 0
    for path in (venv / 'share').rglob('*.cmake'):
        text = path.read_text()
        new = text
        for old, replacement in replacements.items():
            new = new.replace(old, replacement)
        if new != text:
            path.write_text(new)
            changed += 1
    return changed


if __name__ == '__main__':
    print(f'[setup] rewrote {fix(pathlib.Path(sys.argv[1]))} CMake files')
