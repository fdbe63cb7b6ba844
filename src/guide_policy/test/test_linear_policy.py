"""The linear policy: parameter layout, batched apply, and the one action mapping.

The trainer runs the policy in float32 for 512 episodes at once and the robot in float64:
each function keeps the caller's float precision and widens integers, never truncates;
exp overflows without a warning, and the errors say what is expected.
"""

import warnings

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


def test_stack_gives_weights_and_biases_in_the_asked_dtype():
    rng = np.random.default_rng(16)
    w_t, b = lp.stack(rng.normal(size=(3, 531)))
    assert w_t.dtype == np.float32 and b.dtype == np.float32 and b.shape == (3, 1, 3)
    w_t, b = lp.stack(rng.normal(size=(3, 531)), dtype=np.float64)
    assert w_t.dtype == np.float64 and b.dtype == np.float64


def test_layout_errors_say_what_is_expected():
    with pytest.raises(ValueError, match='^a policy has 531 parameters, not 530$'):
        lp.unflatten(np.zeros(530))
    with pytest.raises(ValueError, match=r'^W must be \(\.\.\., 3, 176\) and b \(\.\.\., 3\)$'):
        lp.flatten(np.zeros((3, 176)), np.zeros(2))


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


def test_features_take_the_wider_of_the_two_dtypes():
    hidden, goal = np.zeros(144), np.zeros((16, 2))
    assert lp.features(hidden, goal.astype(np.float32)).dtype == np.float64
    assert lp.features(hidden.astype(np.float32), goal).dtype == np.float64
    assert lp.features(hidden.astype(np.float32), goal.astype(np.float32)).dtype == np.float32


@pytest.mark.parametrize('hidden, goal', [((143,), (16, 2)), ((144,), (15, 2)),
                                          ((144,), (16, 3))])
def test_feature_shape_errors_say_what_is_expected(hidden, goal):
    with pytest.raises(ValueError, match=r'^hidden must be \(\.\.\., 144\) and goal points '
                                         r'\(\.\.\., 16, 2\)$'):
        lp.features(np.zeros(hidden), np.zeros(goal))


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


def test_apply_keeps_float32_and_float64_and_widens_integers():
    rng = np.random.default_rng(16)
    params = rng.normal(size=(2, 531))
    f64 = rng.normal(size=(2, 4, 176))
    assert lp.apply(params, f64).dtype == np.float64
    out32 = lp.apply(params, f64.astype(np.float32))
    assert out32.dtype == np.float32
    assert out32 == pytest.approx(lp.apply(params, f64), abs=1e-3)
    ints = rng.integers(-3, 4, size=(2, 4, 176))
    got = lp.apply(params, ints)
    assert got.dtype.kind == 'f'
    assert got == pytest.approx(lp.apply(params, ints.astype(np.float64)), rel=1e-5, abs=1e-4)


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


@pytest.mark.parametrize('dtype, want', [(np.float32, np.float32), (np.float64, np.float64),
                                         (np.int64, np.float64), (np.float16, np.float32)])
def test_map_action_returns_the_float_dtype_of_its_input(dtype, want):
    raw = np.array([[0, 0, 0], [1, -1, 2]], dtype=dtype)
    wheels, stop = lp.map_action(raw)
    assert wheels.dtype == want and stop.dtype == want
    assert wheels[0].tolist() == [3.75, 3.75] and stop[0] == 0.5
    assert wheels[1] == pytest.approx(3.75 + 1.25 * np.tanh([1.0, -1.0]), rel=1e-3)


def test_map_action_in_float32_is_numpys_float32_to_two_ulps():
    rng = np.random.default_rng(16)
    raw = rng.normal(scale=2.0, size=(2000, 3)).astype(np.float32)
    wheels, stop = lp.map_action(raw)
    assert wheels.dtype == np.float32 and stop.dtype == np.float32
    # Compiled tanhf / expf against numpy's vectorised float32 ones: the last bits may differ.
    np.testing.assert_array_max_ulp(wheels, 3.75 + 1.25 * np.tanh(raw[:, :2]), maxulp=2)
    np.testing.assert_array_max_ulp(stop, 1.0 / (1.0 + np.exp(-raw[:, 2])), maxulp=2)


def test_map_action_wants_three_raw_values():
    with pytest.raises(ValueError, match='3 values'):
        lp.map_action(np.zeros((4, 2)))


def test_map_action_keeps_any_leading_shape():
    wheels, stop = lp.map_action(np.zeros(3))
    assert wheels.shape == (2,) and stop.shape == ()
    raw = np.random.default_rng(18).normal(size=(2, 4, 3))
    wheels, stop = lp.map_action(raw)
    assert wheels.shape == (2, 4, 2) and stop.shape == (2, 4)
    flat_wheels, flat_stop = lp.map_action(raw.reshape(-1, 3))
    np.testing.assert_array_equal(wheels.reshape(-1, 2), flat_wheels)
    np.testing.assert_array_equal(stop.reshape(-1), flat_stop)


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


def test_act_rows_is_features_apply_and_map_action_with_each_rows_weights():
    rng = np.random.default_rng(17)
    params = rng.normal(scale=0.1, size=(5, 531))
    w_t, b = lp.stack(params)
    candidate = np.array([0, 0, 3, 1, 4, 4, 2])
    hidden = rng.normal(size=(7, 144)).astype(np.float32)
    goal = rng.normal(size=(7, 16, 2)).astype(np.float32)
    goal[5, 3, 0] = np.nan
    wheels, stop = lp.act_rows(w_t, b, candidate, hidden, goal)
    assert wheels.dtype == np.float32 and stop.dtype == np.float32
    raw = np.stack([lp.apply(params[c][None], lp.features(hidden[e], goal[e])[None, None])[0, 0]
                    for e, c in enumerate(candidate)])
    want_wheels, want_stop = lp.map_action(raw)
    np.testing.assert_allclose(wheels, want_wheels, atol=1e-5)
    np.testing.assert_allclose(stop, want_stop, atol=1e-5)
    # A non-finite feature stops that row only.
    assert stop[5] == 1.0 and np.all(stop[[0, 1, 2, 3, 4, 6]] < 1.0)
    with pytest.raises(ValueError, match='hidden must be'):
        lp.act_rows(w_t, b, candidate, hidden[:, :100], goal)


def test_map_action_does_not_warn_when_exp_overflows():
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        _, stop = lp.map_action(np.array([[0.0, 0.0, -1e4], [0.0, 0.0, -800.0]]))
    assert stop.tolist() == [0.0, 0.0]


def test_act_rows_refuses_rows_its_compiled_loop_would_read_past():
    w_t, b = lp.stack(np.zeros((2, 531)))
    hidden, goal = np.zeros((3, 144), np.float32), np.zeros((3, 16, 2), np.float32)
    with pytest.raises(IndexError, match='0..1'):
        lp.act_rows(w_t, b, [0, 2, 1], hidden, goal)
    with pytest.raises(IndexError, match='0..1'):
        lp.act_rows(w_t, b, [0, -1, 1], hidden, goal)
    with pytest.raises(ValueError, match='E = 2'):
        lp.act_rows(w_t, b, [0, 1], hidden, goal)
    with pytest.raises(ValueError, match='stack'):
        lp.act_rows(w_t[:, :100], b, [0, 1, 1], hidden, goal)
    wheels, stop = lp.act_rows(w_t, b, np.zeros(0, np.int64), hidden[:0], goal[:0])
    assert wheels.shape == (0, 2) and stop.shape == (0,)
    wheels, stop = lp.act_rows(w_t, b, [1, 0, 1], hidden, goal)
    assert wheels.tolist() == [[3.75, 3.75]] * 3 and stop.tolist() == [0.5] * 3


def test_map_action_and_act_rows_compute_in_float32_not_float64_rounded():
    rng = np.random.default_rng(19)
    raw = rng.normal(scale=2.0, size=(4000, 3)).astype(np.float32)
    wheels, stop = lp.map_action(raw)
    w64, s64 = lp.map_action(raw.astype(np.float64))
    # Within two ulps of the float64 result, and not simply that result rounded.
    np.testing.assert_array_max_ulp(wheels, w64.astype(np.float32), maxulp=2)
    assert not (np.array_equal(wheels, w64.astype(np.float32))
                and np.array_equal(stop, s64.astype(np.float32)))
    # float16 is taken as float32: the same as giving float32 in.
    half = raw.astype(np.float16)
    for got, want in zip(lp.map_action(half), lp.map_action(half.astype(np.float32))):
        np.testing.assert_array_equal(got, want)
    # act_rows casts its features to the weights' float32: float64 features give the same.
    w_t, b = lp.stack(rng.normal(scale=0.1, size=(3, 531)))
    candidate = np.array([2, 0, 1, 1] * 50, dtype=np.int32)
    hidden, goal = rng.normal(size=(200, 144)), rng.normal(size=(200, 16, 2))
    got = lp.act_rows(w_t, b, candidate, hidden, goal)
    want = lp.act_rows(w_t, b, candidate.astype(np.int64), hidden.astype(np.float32),
                       goal.astype(np.float32))
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
    with pytest.raises(ValueError, match=r'^w_t and b must be stack\(\) of the candidates$'):
        lp.act_rows(w_t, b[:2], candidate, hidden, goal)


def test_a_float32_stop_degree_never_overflows_on_either_path():
    w_t, b = lp.stack(np.zeros((1, 531)))
    b[0, 0, 2] = -100.0  # exp(100) is beyond float32 (though not float64)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        _, stop = lp.map_action(np.array([[0, 0, -100.0], [0, 0, -1e4]], np.float32))
        _, rows = lp.act_rows(w_t, b, [0], np.zeros((1, 144), np.float32),
                              np.zeros((1, 16, 2), np.float32))
    assert stop.tolist() == [0.0, 0.0] and rows.tolist() == [0.0]


def test_a_wider_wheel_range_maps_into_itself_and_the_default_is_the_papers():
    raw = np.array([[-30.0, 30.0, 0.0], [0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    wide, _ = lp.map_action(raw, (1.0, 5.0))
    np.testing.assert_allclose(wide[0], [1.0, 5.0])
    np.testing.assert_allclose(wide[1], [3.0, 3.0])          # the middle of 1..5
    np.testing.assert_allclose(wide[2], [1.0, 1.0])          # broken: its slowest, and a stop
    paper_range, _ = lp.map_action(raw)
    np.testing.assert_array_equal(paper_range, lp.map_action(raw, lp.WHEEL_RANGE)[0])
    np.testing.assert_allclose(paper_range[1], [3.75, 3.75])
    w_t, b = lp.stack(np.zeros((1, lp.PARAMS)))
    b[0, 0, :2] = -30.0
    wheels, _ = lp.act_rows(w_t, b, np.zeros(1, np.int64), np.zeros((1, paper.HIDDEN_SIZE)),
                            np.zeros((1, paper.GOAL_POINTS, 2)), (1.0, 5.0))
    np.testing.assert_allclose(wheels, [[1.0, 1.0]])


@pytest.mark.parametrize('lo, hi', [(0.0, 5.0), (3.0, 2.0), (2.5, 5.5), (np.nan, 5.0)])
def test_a_wheel_range_outside_the_driver_or_upside_down_is_refused(lo, hi):
    with pytest.raises(ValueError, match='a wheel range needs 0 < min < max <= 5 rad/s'):
        lp.wheel_range(lo, hi)
    assert lp.wheel_range() == (2.5, 5.0)
