"""The paper's linear policy: action = W . feature + b, and its one action mapping.

feature (176) = the HPPN's 144 LSTM hidden values (in guide_hppn's order) then
the immediate goal path's 16 points (x0, y0, x1, y1, ..., m, in the predicted
human frame); raw action (3) = left wheel, right wheel, stop. The CMA-ES vector
(531) is W (3 x 176) row by row, then b (3).

map_action() is the only way a raw action becomes a command, in training and on
the robot (act_rows, the simulator's fused step, maps through the same compiled
function _map_into): each wheel speed mid + half x tanh(raw) over the range the HPPN was
trained on (COLLECT_WHEEL_MIN_RADPS..COLLECT_WHEEL_MAX_RADPS, 2.5-5 rad/s at the
wheel; the simulator is not to be trusted outside it, and its top is the
driver's limit), and the stop degree the logistic sigmoid of raw, in [0, 1].
A policy trained on an HPPN of data collected over another range (the ablations'
wider one) maps into that range instead: wheel_range (lo, hi) rad/s, which its
checkpoint carries (WHEEL_RANGE by default).
The episode stops when the degree exceeds STOP_THRESHOLD (0.5), i.e. raw > 0 (to
rounding: a zero policy never stops).
"""

import functools

import numpy as np

from guide_common import paper
from guide_common.command import check_wheel_range
from guide_common.compiled import compiled

FEATURE_SIZE = paper.FEATURE_SIZE
ACTION_SIZE = paper.POLICY_ACTION_SIZE
PARAMS = paper.POLICY_PARAMS
WHEEL_RANGE = (paper.COLLECT_WHEEL_MIN_RADPS, paper.COLLECT_WHEEL_MAX_RADPS)
"""The paper's collection range, rad/s: what a policy maps into unless trained on another."""
WHEEL_MID_RADPS = 0.5 * (paper.COLLECT_WHEEL_MIN_RADPS + paper.COLLECT_WHEEL_MAX_RADPS)
WHEEL_HALF_RADPS = 0.5 * (paper.COLLECT_WHEEL_MAX_RADPS - paper.COLLECT_WHEEL_MIN_RADPS)


def wheel_range(lo=None, hi=None):
    """Return a checked (lo, hi) wheel range, rad/s (command.check_wheel_range).

    None: the paper's bound. Raises ValueError on a range the base would not execute.
    """
    return check_wheel_range(WHEEL_RANGE[0] if lo is None else lo,
                             WHEEL_RANGE[1] if hi is None else hi)


def unflatten(params):
    """Return W (..., 3, 176) and b (..., 3) of CMA-ES vectors (..., 531)."""
    params = np.asarray(params)
    if params.shape[-1] != PARAMS:
        raise ValueError(f'a policy has {PARAMS} parameters, not {params.shape[-1]}')
    n = ACTION_SIZE * FEATURE_SIZE
    w = params[..., :n].reshape(params.shape[:-1] + (ACTION_SIZE, FEATURE_SIZE))
    return w, params[..., n:]


def flatten(w, b):
    """Return the CMA-ES vectors (..., 531) of W (..., 3, 176) and b (..., 3)."""
    w, b = np.asarray(w), np.asarray(b)
    if w.shape[-2:] != (ACTION_SIZE, FEATURE_SIZE) or b.shape[-1] != ACTION_SIZE:
        raise ValueError('W must be (..., 3, 176) and b (..., 3)')
    return np.concatenate([w.reshape(w.shape[:-2] + (-1,)), b], axis=-1)


def features(hidden, goal_points, out=None):
    """Return the features (..., 176) of hidden values (..., 144) and goal points (..., 16, 2)."""
    hidden, goal_points = np.asarray(hidden), np.asarray(goal_points)
    if hidden.shape[-1] != paper.HIDDEN_SIZE or goal_points.shape[-2:] != (paper.GOAL_POINTS, 2):
        raise ValueError('hidden must be (..., 144) and goal points (..., 16, 2)')
    if out is None:
        dtype = np.result_type(hidden.dtype, goal_points.dtype)
        out = np.empty(hidden.shape[:-1] + (FEATURE_SIZE,), dtype)
    out[..., :paper.HIDDEN_SIZE] = hidden
    out[..., paper.HIDDEN_SIZE:] = goal_points.reshape(goal_points.shape[:-2] + (-1,))
    return out


def stack(params, dtype=np.float32):
    """Return (W^T (P, 176, 3), b (P, 1, 3)) of candidates (P, 531), contiguous, for apply_stacked.

    Done once a generation, so every step's matmul reads pre-transposed weights.
    """
    w, b = unflatten(np.atleast_2d(params))
    return (np.ascontiguousarray(np.swapaxes(w, -1, -2), dtype=dtype),
            np.ascontiguousarray(b[:, None, :], dtype=dtype))


def apply_stacked(w_t, b, feature, out=None):
    """Return the raw actions (P, E, 3) of P candidates on their E episodes' features (P, E, 176).

    One batched matmul for all candidates: every candidate's own W on its own episodes.
    """
    out = np.matmul(feature, w_t, out=out)
    out += b
    return out


def apply(params, feature):
    """Return the raw actions (P, E, 3) of candidates params (P, 531) on features (P, E, 176)."""
    feature = np.asarray(feature)
    w_t, b = stack(params, dtype=np.result_type(feature.dtype, np.float32))
    return apply_stacked(w_t, b, feature)


def _map_into(raw_l, raw_r, raw_stop, mid, half, lo, hi, one, cap, wheels, stop, e):
    """Write row e of map_action's outputs: the mapping's one definition (constants in dtype)."""
    if np.isfinite(raw_l) and np.isfinite(raw_r) and np.isfinite(raw_stop):
        wheels[e, 0] = min(max(mid + half * np.tanh(raw_l), lo), hi)
        wheels[e, 1] = min(max(mid + half * np.tanh(raw_r), lo), hi)
        # Past cap exp(-x) would overflow to inf, whose 1 / (1 + inf) is the 0 given here
        # (without the overflow, which plain Python, NUMBA_DISABLE_JIT, would warn of).
        z = -raw_stop
        stop[e] = one / (one + np.exp(z)) if z < cap else one - one
    else:
        wheels[e, 0] = lo
        wheels[e, 1] = lo
        stop[e] = one


def _map_rows(raw, mid, half, lo, hi, one, cap, wheels, stop):
    for e in range(raw.shape[0]):
        _map_into(raw[e, 0], raw[e, 1], raw[e, 2], mid, half, lo, hi, one, cap, wheels,
                  stop, e)


def _act_rows(w_t, b, candidate, hidden, goal, mid, half, lo, hi, one, cap, wheels, stop):
    n_hidden = hidden.shape[1]
    for e in range(hidden.shape[0]):
        c = candidate[e]
        r0, r1, r2 = b[c, 0, 0], b[c, 0, 1], b[c, 0, 2]
        for i in range(n_hidden):
            v = hidden[e, i]
            r0 += v * w_t[c, i, 0]
            r1 += v * w_t[c, i, 1]
            r2 += v * w_t[c, i, 2]
        for j in range(goal.shape[1]):
            v = goal[e, j]
            r0 += v * w_t[c, n_hidden + j, 0]
            r1 += v * w_t[c, n_hidden + j, 1]
            r2 += v * w_t[c, n_hidden + j, 2]
        _map_into(r0, r1, r2, mid, half, lo, hi, one, cap, wheels, stop, e)


_map_into, _map_rows, _act_rows = (compiled(f) for f in (_map_into, _map_rows, _act_rows))


@functools.cache
def _mapping(dtype, wheels=WHEEL_RANGE):
    """Return the mapping's constants as scalars of dtype, so float32 stays float32.

    wheels: the (lo, hi) range, rad/s. Cached: every simulator step asks for them.
    """
    t = np.dtype(dtype).type
    lo, hi = wheels
    return (t(0.5 * (lo + hi)), t(0.5 * (hi - lo)), t(lo), t(hi), t(1.0),
            t(0.99 * np.log(np.finfo(np.dtype(dtype)).max)))


def map_action(raw, wheels=WHEEL_RANGE):
    """Return wheel speeds (..., 2), rad/s (left, right), and stop degrees (...) of raw (..., 3).

    Wheels: mid + half x tanh(raw) of the range wheels (default the collection range,
    2.5-5 rad/s), clipped to it for rounding; never outside it. Stop degree:
    1 / (1 + exp(-raw)). A non-finite raw action maps to the slowest wheel
    speeds and stop degree 1: a broken policy stops. Computed in raw's float
    dtype (at least float32), one compiled loop over the rows.
    """
    raw = np.asarray(raw)
    if raw.shape[-1:] != (ACTION_SIZE,):
        raise ValueError(f'a raw action has {ACTION_SIZE} values, not shape {raw.shape}')
    dtype = np.result_type(raw.dtype, np.float32)
    flat = np.ascontiguousarray(raw, dtype=dtype).reshape(-1, ACTION_SIZE)
    out = np.empty((len(flat), 2), dtype)
    stop = np.empty(len(flat), dtype)
    _map_rows(flat, *_mapping(dtype, tuple(wheels)), out, stop)
    return out.reshape(raw.shape[:-1] + (2,)), stop.reshape(raw.shape[:-1])


def act_rows(w_t, b, candidate, hidden, goal_points, wheels=WHEEL_RANGE):
    """Return wheels (E, 2) rad/s and stop degrees (E,) of E rows, each by its own candidate.

    w_t, b: stack() of P candidates; candidate (E,): whose row; hidden (E, 144) and
    goal_points (E, 16, 2): the features. The same as features(), apply() with row e's
    weights and map_action(), fused into one compiled loop (the CMA-ES simulator's
    step: no copy of each row's weights, no feature array); float32 in, float32 out.
    wheels: the (lo, hi) range, rad/s, as map_action's.
    """
    hidden = np.ascontiguousarray(hidden, dtype=w_t.dtype)
    goal = np.ascontiguousarray(goal_points, dtype=w_t.dtype)
    candidate = np.asarray(candidate, dtype=np.int64)
    e = len(candidate)
    # The compiled loop does not check bounds: every shape and index is checked here.
    if hidden.shape != (e, paper.HIDDEN_SIZE) or goal.shape != (e, paper.GOAL_POINTS, 2):
        raise ValueError(f'hidden must be (E, 144) and goal points (E, 16, 2) for the E = {e} '
                         f'candidate rows, not {hidden.shape} and {goal.shape}')
    if w_t.shape[1:] != (FEATURE_SIZE, ACTION_SIZE) or b.shape != (len(w_t), 1, ACTION_SIZE):
        raise ValueError('w_t and b must be stack() of the candidates')
    if np.any(candidate.view(np.uint64) >= len(w_t)):  # a negative one is huge unsigned
        raise IndexError(f'candidates must be in 0..{len(w_t) - 1}')
    out = np.empty((e, 2), w_t.dtype)
    stop = np.empty(e, w_t.dtype)
    _act_rows(w_t, b, candidate, hidden, goal.reshape(e, 2 * paper.GOAL_POINTS),
              *_mapping(w_t.dtype, tuple(wheels)), out, stop)
    return out, stop


def should_stop(stop_degree):
    """Return whether each stop degree ends the episode: strictly over STOP_THRESHOLD."""
    return np.asarray(stop_degree) > paper.STOP_THRESHOLD
