"""numba's njit as the workspace uses it: cached on disk, GIL released, never fatal.

The simulator's per-step loops (guide_policy's goal_paths and linear_policy, and
guide_sim's depth_blocks) are compiled. The
first use in a process loads them from the on-disk cache (a few ms; compiling
them afresh takes a few seconds once per install); a process with nowhere
writable for the cache compiles them itself instead of failing at import.
The kernels take every constant as an argument, since numba freezes globals
into the cached code. They are wrapped by assignment, not decorated, so that
mutmut, which leaves decorated functions alone, mutates them too;
`make mutation` runs with NUMBA_DISABLE_JIT=1, where they are plain Python.
"""

import numba


def compiled(fn):
    """Return fn compiled by numba (nopython, nogil), cached on disk where it can be."""
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(nogil=True)(fn)
