"""The linear policy: parameter layout, batched apply, and the one action mapping."""

import numpy as np
import pytest

from guide_common import paper
from guide_common.command import MAX_WHEEL_RADPS
from guide_policy import linear_policy as lp


def test_sizes_are_the_papers():
    assert lp.FEATURE_SIZE == 176 == paper.HIDDEN_SIZE + 2 * paper.GOAL_POINTS
    assert lp.ACTION_SIZE == 3
    assert lp.PARAMS == 531 == 3 * 176 + 3


def test_collection_range_is_inside_the_drivers_limit():
    assert 0 < paper.COLLECT_WHEEL_MIN_RADPS < paper.COLLECT_WHEEL_MAX_RADPS
    assert paper.COLLECT_WHEEL_MAX_RADPS <= MAX_WHEEL_RADPS


def test_flatten_round_trip_and_layout():
    rng = np.random.default_rng(0)
    params = rng.normal(size=(4, 531))
    w, b = lp.unflatten(params)
    assert w.shape == (4, 3, 176) and b.shape == (4, 3)
    assert np.array_equal(lp.flatten(w, b), params)
    assert np.array_equal(w[1, 0], params[1, :176])  # W row by row, then b
    assert np.array_equal(w[1, 2], params[1, 352:528])
    assert np.array_equal(b[1], params[1, 528:])
    w1, b1 = lp.unflatten(params[2])
    assert np.array_equal(lp.flatten(w1, b1), params[2])
    with pytest.raises(ValueError):
        lp.unflatten(np.zeros(530))
    with pytest.raises(ValueError):
        lp.flatten(np.zeros((3, 175)), np.zeros(3))


def test_features_layout():
    hidden = np.arange(144.0)
    goal = np.arange(32.0).reshape(16, 2) + 1000
    f = lp.features(hidden, goal)
    assert f.shape == (176,)
    assert np.array_equal(f[:144], hidden)
    assert f[144:148].tolist() == [1000.0, 1001.0, 1002.0, 1003.0]  # x0, y0, x1, y1
    batch = lp.features(np.zeros((2, 5, 144), np.float32), np.ones((2, 5, 16, 2), np.float32))
    assert batch.shape == (2, 5, 176) and batch.dtype == np.float32
    with pytest.raises(ValueError):
        lp.features(np.zeros(143), goal)


def test_apply_is_each_candidates_own_linear_layer():
    rng = np.random.default_rng(1)
    params = rng.normal(size=(32, 531))
    feature = rng.normal(size=(32, 16, 176))
    out = lp.apply(params, feature)
    assert out.shape == (32, 16, 3)
    for p in (0, 7, 31):
        w, b = lp.unflatten(params[p])
        assert out[p] == pytest.approx(feature[p] @ w.T + b, rel=1e-10)
    w_t, b = lp.stack(params)
    assert w_t.dtype == np.float32 and w_t.flags.c_contiguous and w_t.shape == (32, 176, 3)
    buf = np.empty((32, 16, 3), np.float32)
    got = lp.apply_stacked(w_t, b, feature.astype(np.float32), out=buf)
    assert got is buf
    assert got == pytest.approx(out, abs=1e-3)


def test_map_action_bounds_on_both_wheels():
    lo, hi = paper.COLLECT_WHEEL_MIN_RADPS, paper.COLLECT_WHEEL_MAX_RADPS
    big = 1e6
    raw = np.array([[big, -big, 0.0], [-big, big, 0.0], [0.0, 0.0, 0.0], [40.0, -40.0, 0.0]])
    for dtype in (np.float64, np.float32):
        wheels, stop = lp.map_action(raw.astype(dtype))
        assert wheels.shape == (4, 2) and stop.shape == (4,)
        assert wheels[0].tolist() == [hi, lo]
        assert wheels[1].tolist() == [lo, hi]
        assert wheels[2] == pytest.approx([3.75, 3.75])  # the middle of the range at 0
        assert wheels[3].tolist() == [hi, lo]
        assert np.all(wheels <= MAX_WHEEL_RADPS)
    rng = np.random.default_rng(2)
    wheels, stop = lp.map_action(rng.normal(scale=30.0, size=(10000, 3)))
    assert wheels.min() >= lo and wheels.max() <= hi
    assert stop.min() >= 0.0 and stop.max() <= 1.0
    # Monotone and smooth: a small raw change is a small wheel change.
    x = np.linspace(-3, 3, 61)
    w, _ = lp.map_action(np.stack([x, -x, x], axis=1))
    assert np.all(np.diff(w[:, 0]) > 0) and np.all(np.diff(w[:, 1]) < 0)
    assert w[:, 0] == pytest.approx(3.75 + 1.25 * np.tanh(x))


def test_stop_degree_and_threshold():
    _, stop = lp.map_action(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0],
                                      [0.0, 0.0, 1e4], [0.0, 0.0, -1e4]]))
    assert stop == pytest.approx([0.5, 1 / (1 + np.exp(-1.0)), 1 / (1 + np.exp(1.0)), 1.0, 0.0])
    assert lp.should_stop(np.array([0.5, np.nextafter(0.5, 1.0), 0.49, 1.0, 0.0])).tolist() == \
        [False, True, False, True, False]
    assert paper.STOP_THRESHOLD == 0.5
    # The zero policy sits exactly on the threshold and does not stop.
    assert not lp.should_stop(lp.map_action(np.zeros(3))[1])


def test_non_finite_raw_action_stops():
    raw = np.array([[np.nan, 0.0, -5.0], [0.0, np.inf, -5.0], [0.0, 0.0, np.nan], [1, 1, -5.0]])
    wheels, stop = lp.map_action(raw)
    assert stop.tolist()[:3] == [1.0, 1.0, 1.0]
    assert lp.should_stop(stop).tolist() == [True, True, True, False]
    assert np.all(np.isfinite(wheels))
    assert wheels[:3] == pytest.approx(np.full((3, 2), paper.COLLECT_WHEEL_MIN_RADPS))
