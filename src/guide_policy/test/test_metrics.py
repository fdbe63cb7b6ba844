"""Fréchet distance and SPARC against values computed by hand.

And what the values leave open: the CMA-ES reward runs these in float32 on (512, M, 2)
batches, the user test in float64 on single paths, so each function keeps the caller's
precision exactly, batches over its leading axis, keeps (only) the corners asked for, and
names what is wrong with its input.
"""

import warnings

import numpy as np
import pytest

from guide_policy.goal_paths import user_test_paths
from guide_policy.metrics import (
    FRECHET_CORNER_RAD,
    _discrete_frechet_sq,
    arc_length,
    frechet_distance,
    frechet_distance_batch,
    path_speed,
    resample,
    rms_magnitude_batch,
    spectral_arc_length,
    spectral_arc_length_batch,
    turning_rad,
)


def straight(length_m=4.0, n=401):
    x = np.linspace(0.0, length_m, n)
    return np.stack([x, np.zeros_like(x)], axis=1)


def arc(radius_m, n, angle_rad=np.pi / 2):
    th = np.linspace(0.0, angle_rad, n)
    return np.stack([radius_m * np.sin(th), radius_m * (1 - np.cos(th))], axis=1)


def brute_discrete_frechet(a, b):
    d = np.linalg.norm(a[:, None] - b[None], axis=-1)
    table = np.full(d.shape, np.inf)
    for i in range(len(a)):
        for j in range(len(b)):
            prev = 0.0 if i == j == 0 else min(
                table[i - 1, j] if i else np.inf, table[i, j - 1] if j else np.inf,
                table[i - 1, j - 1] if i and j else np.inf)
            table[i, j] = max(prev, d[i, j])
    return table[-1, -1]


L_PATH = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])


TENT = np.array([[0.0, 0.0], [0.5, 0.5], [1.0, 0.0]])


def brute_frechet_sq(a, b):
    """Discrete Fréchet distance, squared, with the squares taken as the DP takes them."""
    dx = a[:, None, 0] - b[None, :, 0]
    dy = a[:, None, 1] - b[None, :, 1]
    d = dx * dx + dy * dy
    table = np.full(d.shape, np.inf, d.dtype)
    for i in range(len(a)):
        for j in range(len(b)):
            prev = d.dtype.type(0) if i == j == 0 else min(
                table[i - 1, j] if i else np.inf, table[i, j - 1] if j else np.inf,
                table[i - 1, j - 1] if i and j else np.inf)
            table[i, j] = max(prev, d[i, j])
    return table[-1, -1]


# --- the Fréchet distance -------------------------------------------------------------
def test_identical_paths_are_zero():
    for path in (straight(), user_test_paths()['curve3']):
        assert frechet_distance(path, path) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('d', [0.05, 0.3, 1.0])
def test_constant_lateral_offset_is_the_offset(d):
    goal = straight()
    assert frechet_distance(goal, goal + [0.0, d]) == pytest.approx(d, abs=1e-9)
    # Concentric arcs: matched angle by angle, d apart everywhere, the ends included. Their
    # samples lie at equal arc lengths, so at slightly different angles: about delta^2 / 8d.
    inner, outer = arc(2.0, 200), arc(2.0 + d, 700) - [0.0, d]
    assert frechet_distance(inner, outer) == pytest.approx(d, abs=1e-4)


def test_hand_computed_values():
    seg = [[0.0, 0.0], [1.0, 0.0]]
    # A tent of apex height 0.5 over the segment: the apex meets the segment's middle.
    assert frechet_distance(seg, [[0, 0], [0.5, 0.5], [1, 0]]) == pytest.approx(0.5, abs=1e-9)
    # Walking it backwards: the starts must meet (not the Hausdorff distance, 0).
    assert frechet_distance(seg, seg[::-1]) == pytest.approx(1.0, abs=1e-9)
    # A person who stopped half way along a 4 m straight goal: the ends are 2 m apart.
    assert frechet_distance(straight(), straight(2.0, 9)) == pytest.approx(2.0, abs=1e-9)
    # A person who never moved: the whole goal must be matched to one point.
    assert frechet_distance(seg, [[0.0, 0.0]] * 5) == pytest.approx(1.0, abs=1e-9)
    # An L against its diagonal shortcut: the corner meets the shortcut's middle, which is
    # no sample (the diagonal's grid misses it by < delta / 2): about delta^2 / 8d too.
    assert frechet_distance([[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1]]) == pytest.approx(
        np.sqrt(0.5), abs=1e-4)


def test_sampling_density_does_not_matter():
    goal = user_test_paths()['curve2']
    s = np.linspace(0, 1, 4000)
    walked = goal[np.minimum((s * 200).astype(int), 200)] + np.stack(
        [0.02 * np.sin(9 * s), 0.15 * np.sin(3 * s) + 0.05], axis=1)
    ref = frechet_distance(goal, walked)
    assert ref > 0.1
    for n_goal, n_path in [(201, 41), (41, 101), (151, 4000), (101, 17)]:
        g = goal[np.round(np.linspace(0, 200, n_goal)).astype(int)]
        p = walked[np.round(np.linspace(0, 3999, n_path)).astype(int)]
        # Re-sampling a polyline changes its shape by chord sag only; the distance does not move.
        dense = frechet_distance(goal, p)
        assert frechet_distance(g, p) == pytest.approx(dense, abs=1e-3)
    # Subdividing the edges of a polyline leaves it exactly the same polyline.
    p = walked[::100]
    fine = np.concatenate([np.linspace(a, b, 7, endpoint=False) for a, b in zip(p[:-1], p[1:])]
                          + [p[-1:]])
    assert frechet_distance(goal, fine) == pytest.approx(frechet_distance(goal, p), abs=1e-6)


def test_dp_is_the_discrete_frechet_distance():
    rng = np.random.default_rng(0)
    for n, m in [(1, 1), (1, 6), (6, 1), (7, 3), (3, 9), (10, 10), (4, 23), (23, 4)]:
        a, b = rng.normal(size=(4, n, 2)), rng.normal(size=(4, m, 2))
        want = [brute_discrete_frechet(a[k], b[k]) for k in range(4)]
        assert np.sqrt(_discrete_frechet_sq(a, b)) == pytest.approx(want, abs=1e-12)
        # One sequence shared by the whole batch.
        want = [brute_discrete_frechet(a[0], b[k]) for k in range(4)]
        assert np.sqrt(_discrete_frechet_sq(a[:1], b)) == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize('dtype', [np.float32, np.float64])
def test_the_dp_is_exact_in_the_inputs_precision(dtype):
    rng = np.random.default_rng(16)
    a = rng.normal(size=(40, 5, 2)).astype(dtype)
    b = rng.normal(size=(40, 7, 2)).astype(dtype)
    got = _discrete_frechet_sq(a, b)
    assert got.dtype == dtype
    np.testing.assert_array_equal(got, [brute_frechet_sq(a[k], b[k]) for k in range(40)])
    np.testing.assert_array_equal(_discrete_frechet_sq(b, a), got)


def test_the_dp_widens_mixed_precision():
    rng = np.random.default_rng(16)
    a32 = rng.normal(size=(2, 4, 2)).astype(np.float32)
    b64 = rng.normal(size=(2, 6, 2))
    assert _discrete_frechet_sq(a32, b64).dtype == np.float64
    assert _discrete_frechet_sq(b64, a32).dtype == np.float64


def test_frechet_distance_computes_in_float64_whatever_the_input():
    rng = np.random.default_rng(16)
    goal = (0.05 * rng.normal(size=(30, 2))).astype(np.float32)
    path = (0.05 * rng.normal(size=(25, 2))).astype(np.float32)
    assert frechet_distance(goal, path) == frechet_distance(goal.astype(np.float64),
                                                            path.astype(np.float64))


@pytest.mark.parametrize('goal, path', [
    (np.zeros((4, 3)), np.zeros((4, 2))), (np.zeros((4, 2)), np.zeros((4, 3))),
    (np.zeros(4), np.zeros((4, 2))), (np.zeros((4, 2)), np.zeros(4)),
    (np.zeros((1, 4, 2)), np.zeros((4, 2)))])
def test_frechet_distance_names_its_input_shape(goal, path):
    with pytest.raises(ValueError, match=r'^polylines must be \(N, 2\)$'):
        frechet_distance(goal, path)


def test_batch_matches_scalar_and_ignores_padding():
    rng = np.random.default_rng(1)
    goal = user_test_paths()['curve1']
    paths = np.zeros((5, 101, 2))
    lengths = np.array([101, 60, 30, 2, 1])
    want = []
    for k, n in enumerate(lengths):
        t = np.linspace(0, 1, n)[:, None]
        p = goal[np.round(np.linspace(0, 200 * (n / 101), n)).astype(int)] \
            + 0.1 * rng.normal(size=(1, 2)) + 0.05 * np.sin(6 * t)
        paths[k, :n] = p
        paths[k, n:] = rng.normal(size=(101 - n, 2)) * 50  # garbage after the episode ended
        want.append(frechet_distance(goal, p))
    got = frechet_distance_batch(goal, paths, lengths)
    # The 5 cm batch form against the 5 mm scalar one: within its 2 delta bound, far closer here.
    assert got == pytest.approx(want, abs=0.01)
    per_episode = frechet_distance_batch(np.repeat(goal[None], 5, axis=0), paths, lengths)
    assert per_episode == pytest.approx(got, abs=1e-12)
    fine = frechet_distance_batch(goal, paths, lengths, spacing_m=0.005,
                                  corner_rad=FRECHET_CORNER_RAD)
    assert fine == pytest.approx(want, abs=1e-9)
    # A generation's goals given once each, and named per episode.
    goals = np.stack([goal, goal[::-1]])
    index = np.array([0, 1, 0, 0, 1])
    by_index = frechet_distance_batch(goals, paths, lengths, goal_index=index)
    assert by_index == pytest.approx(frechet_distance_batch(goals[index], paths, lengths),
                                     abs=1e-12)
    assert by_index[[0, 2, 3]] == pytest.approx(got[[0, 2, 3]], abs=1e-12)
    with pytest.raises(ValueError):
        frechet_distance_batch(goals, paths, lengths)  # 2 goals for 5 paths, no index
    f32 = frechet_distance_batch(goal.astype(np.float32), paths.astype(np.float32), lengths)
    assert f32.dtype == np.float32
    assert f32 == pytest.approx(got, abs=1e-4)


def test_frechet_distance_batch_names_its_input_shapes():
    goal, paths = np.zeros((5, 2)), np.zeros((2, 5, 2))
    for bad in (np.zeros((2, 5, 3)), np.zeros((5, 2)), np.zeros((1, 2, 5, 2))):
        with pytest.raises(ValueError, match=r'^paths must be \(B, M, 2\)$'):
            frechet_distance_batch(goal, bad)
    for bad in (np.zeros((1, 5, 3)), np.zeros(5), np.zeros((1, 1, 5, 2)), np.zeros((5, 3))):
        with pytest.raises(ValueError, match=r'^goals must be \(N, 2\) or \(G, N, 2\)$'):
            frechet_distance_batch(bad, paths)
    with pytest.raises(ValueError, match='^one goal, one per path, or goal_index$'):
        frechet_distance_batch(np.zeros((3, 5, 2)), paths)


def test_frechet_distance_batch_dtypes_follow_the_widest_input():
    rng = np.random.default_rng(16)
    goal, paths = rng.normal(size=(6, 2)), rng.normal(size=(2, 5, 2))
    f32, f64 = np.float32, np.float64
    assert frechet_distance_batch(goal.astype(f32), paths.astype(f32)).dtype == f32
    assert frechet_distance_batch(goal, paths.astype(f32)).dtype == f64
    assert frechet_distance_batch(goal.astype(f32), paths).dtype == f64
    assert frechet_distance_batch(goal.astype(f32), np.zeros((0, 5, 2), f32)).dtype == f32
    assert frechet_distance_batch(goal, np.zeros((0, 5, 2), f32)).dtype == f64


def test_batch_keeps_corners_when_asked():
    seg = np.array([[0.0, 0.0], [1.0, 0.0]])
    tent = np.array([[[0.0, 0.0], [0.5, 0.5], [1.0, 0.0]]])
    # The 5 cm grid misses the apex by 7 mm of arc (0.70 m vs 0.707 m): the nearest sample,
    # 0.70 / sqrt(2) high, meets the segment's sample at x = 0.5; the kept corner is the apex.
    grid = frechet_distance_batch(seg, tent)[0]
    h = 0.70 * np.sqrt(0.5)
    assert grid == pytest.approx(np.hypot(0.5 - h, h), abs=1e-7)
    kept = frechet_distance_batch(seg, tent, corner_rad=FRECHET_CORNER_RAD)[0]
    assert kept == pytest.approx(0.5, abs=1e-7)


def test_frechet_distance_batch_keeps_the_goals_corners_too():
    h = 0.70 * np.sqrt(0.5)
    seg = np.array([[[0.0, 0.0], [1.0, 0.0]]])
    grid = frechet_distance_batch(TENT, seg)[0]
    assert grid == pytest.approx(np.hypot(0.5 - h, h), abs=1e-7)
    assert frechet_distance_batch(TENT, seg, corner_rad=0.2)[0] == pytest.approx(0.5, abs=1e-7)


def test_frechet_degenerate_inputs():
    with pytest.raises(ValueError):
        frechet_distance(np.zeros((0, 2)), straight())
    with pytest.raises(ValueError):
        frechet_distance(straight(), np.zeros((3, 3)))
    with pytest.raises(ValueError):
        frechet_distance_batch(straight(), np.zeros((2, 5, 2)), lengths=[5, 0])
    assert frechet_distance_batch(straight(), np.zeros((0, 5, 2))).shape == (0,)
    # Repeated points (a person standing still for a while) are zero-length segments.
    p = np.repeat(straight(4.0, 5), 3, axis=0)
    assert frechet_distance(straight(), p) == pytest.approx(0.0, abs=1e-9)


# --- paths: arc length, resampling, turning ---------------------------------------------
def test_arc_length_batches_over_leading_axes_in_the_inputs_precision():
    rng = np.random.default_rng(16)
    paths = rng.normal(size=(3, 4, 6, 2))
    got = arc_length(paths)
    assert got.shape == (3, 4, 6)
    for i in range(3):
        for j in range(4):
            steps = np.hypot(*np.diff(paths[i, j], axis=0).T)
            assert got[i, j] == pytest.approx(np.concatenate([[0.0], np.cumsum(steps)]))
    assert arc_length(paths.astype(np.float32)).dtype == np.float32
    assert arc_length(np.array([[0, 0], [3, 4]])).tolist() == [0.0, 5.0]
    assert path_speed(paths, 0.5) == pytest.approx(np.diff(got, axis=-1) / 0.5)


def test_resample_spacing_and_end():
    out = resample(straight(1.0, 3)[None], 0.3)[0]
    assert out[:, 0] == pytest.approx([0.0, 0.3, 0.6, 0.9, 1.0])
    two = resample(np.stack([straight(1.0, 3), straight(0.5, 3)]), 0.3)
    assert two[1, :, 0] == pytest.approx([0.0, 0.3, 0.5, 0.5, 0.5])


def test_resample_keeps_an_exact_right_angle_only_below_its_turn():
    assert turning_rad(L_PATH[None])[0, 1] == np.pi / 2
    grid = resample(L_PATH[None], 0.3)
    np.testing.assert_array_equal(resample(L_PATH[None], 0.3, corner_rad=np.pi / 2), grid)
    kept = resample(L_PATH[None], 0.3, corner_rad=np.pi / 2 - 1e-9)[0]
    assert kept.shape == (grid.shape[1] + 1, 2)
    assert kept[4].tolist() == [1.0, 0.0] and kept[3] == pytest.approx([0.9, 0.0])


def test_resample_keeps_each_corner_once_at_its_place():
    got = resample(TENT[None], 0.5, corner_rad=0.2)[0]
    a, b = 0.5 * np.sqrt(0.5), (1.0 - np.sqrt(0.5)) * np.sqrt(0.5)
    # Grid at s = 0, 0.5, 1.0 and the end (sqrt 2), and the apex at s = 0.707 between.
    want = [[0.0, 0.0], [a, a], [0.5, 0.5], [0.5 + b, 0.5 - b], [1.0, 0.0]]
    np.testing.assert_allclose(got, want, atol=1e-12)
    two = resample(np.stack([TENT, TENT[::-1]]), 0.5, corner_rad=0.2)
    assert two.shape == (2, len(want), 2)


def test_resample_keeps_no_straight_vertex_and_nothing_past_a_paths_end():
    straight = np.column_stack([np.linspace(0, 1, 11), np.zeros(11)])
    np.testing.assert_array_equal(resample(straight[None], 0.3, corner_rad=0.2),
                                  resample(straight[None], 0.3))
    padded = np.vstack([straight[:6], [[5.0, 5.0], [-3.0, 2.0], [7.0, -1.0]]])[None]
    got = resample(padded, 0.2, lengths=[6], corner_rad=0.2)
    np.testing.assert_array_equal(got, resample(straight[None, :6], 0.2, corner_rad=0.2))


def test_resample_ends_exactly_at_the_paths_end():
    path = np.array([[[0.0, 0.0], [1.0 + 1e-8, 0.0]]])
    out = resample(path, 0.25)[0]
    assert out[-1].tolist() == [1.0 + 1e-8, 0.0]
    assert out[:5, 0].tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]


@pytest.mark.parametrize('m', [1, 4])
def test_resample_keeps_float32(m):
    rng = np.random.default_rng(16)
    path = rng.normal(size=(2, m, 2)).astype(np.float32)
    assert resample(path, 0.1).dtype == np.float32
    assert resample(path, 0.1, corner_rad=0.2).dtype == np.float32


def test_resample_takes_whole_lengths_given_as_floats():
    rng = np.random.default_rng(16)
    path = rng.normal(size=(2, 5, 2))
    np.testing.assert_array_equal(resample(path, 0.1, lengths=np.array([5.0, 3.0])),
                                  resample(path, 0.1, lengths=[5, 3]))


@pytest.mark.parametrize('lengths', [[0, 3], [3, 6], [-1, 2]])
def test_resample_names_bad_lengths(lengths):
    with pytest.raises(ValueError, match='^every path needs at least one and at most M valid '
                                         'points$'):
        resample(np.zeros((2, 5, 2)), 0.1, lengths=lengths)


def test_turning_rad_of_corners_reversals_and_still_segments():
    paths = np.array([
        [[0, 0], [1, 0], [1, 1], [0, 1], [0, 1]],         # two left turns, then standing
        [[0, 0], [1, 0], [0, 0], [0, 0], [0, -1]],        # a reversal, standing, a step
        [[0, 0], [1, 1], [2, 0], [3, 1], [4, 0]],         # a zigzag
    ], dtype=float)
    got = turning_rad(paths)
    assert got.shape == (3, 5)
    np.testing.assert_allclose(got[0], [0, np.pi / 2, np.pi / 2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(got[1], [0, np.pi, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(got[2], [0, np.pi / 2, np.pi / 2, np.pi / 2, 0], atol=1e-12)
    assert turning_rad(paths.astype(np.float32)).dtype == np.float32
    seam = turning_rad(np.array([[[0.0, 0.0], [-1.0, 1.0], [-2.0, 0.0]]]))[0]
    np.testing.assert_allclose(seam, [0, np.pi / 2, 0], atol=1e-12)   # heading 3pi/4 to -3pi/4
    small = turning_rad(np.array([[[0, 0], [1, 0], [2, 0.1], [3, 0.1]]]))[0]
    np.testing.assert_allclose(small, [0, np.arctan(0.1), np.arctan(0.1), 0], atol=1e-12)


# --- SPARC -----------------------------------------------------------------------------
def min_jerk_speed(fs, duration_s=10.0):
    tau = np.arange(0.0, duration_s + 1e-9, 1.0 / fs) / duration_s
    return 30.0 * tau ** 2 * (1 - tau) ** 2, tau * duration_s


def reference_sparc(speed, fs, padlevel=4, fc=10.0, amp_th=0.05):
    """Balasubramanian et al.'s published code, cut-off clipped to Nyquist."""
    nfft = int(pow(2, np.ceil(np.log2(len(speed))) + padlevel))
    f = np.arange(0, fs, fs / nfft)
    mf = abs(np.fft.fft(speed, nfft))
    mf = mf / max(mf)
    sel = (f <= min(fc, fs / 2)).nonzero()[0]
    f_sel, mf_sel = f[sel], mf[sel]
    inx = (mf_sel >= amp_th).nonzero()[0]
    f_sel, mf_sel = f_sel[inx[0]:inx[-1] + 1], mf_sel[inx[0]:inx[-1] + 1]
    return -sum(np.sqrt((np.diff(f_sel) / (f_sel[-1] - f_sel[0])) ** 2 + np.diff(mf_sel) ** 2))


@pytest.mark.parametrize('fs', [4.0, 100.0])
def test_min_jerk_sparc(fs):
    speed, _ = min_jerk_speed(fs)
    assert spectral_arc_length(speed, fs) == pytest.approx(-1.40, abs=0.01)
    # Scale of the profile does not matter (normalised by DC).
    assert spectral_arc_length(3.7 * speed, fs) == pytest.approx(
        spectral_arc_length(speed, fs), abs=1e-12)


@pytest.mark.parametrize('fs', [4.0, 100.0])
def test_oscillation_scores_lower(fs):
    speed, t = min_jerk_speed(fs)
    smooth = spectral_arc_length(speed, fs)
    rippled = [spectral_arc_length(speed + a * np.sin(2 * np.pi * 0.7 * t), fs)
               for a in (0.3, 0.6)]
    assert rippled[0] < smooth - 0.3
    assert rippled[1] < rippled[0]


def test_sparc_matches_reference_code():
    rng = np.random.default_rng(2)
    for fs, n in [(4.0, 41), (4.0, 100), (100.0, 300), (10.0, 17)]:
        speed = np.abs(np.cumsum(rng.normal(size=n))) + 0.5
        assert spectral_arc_length(speed, fs) == pytest.approx(reference_sparc(speed, fs),
                                                               abs=1e-9)


def test_sparc_cuts_off_at_fc_when_fast_content_is_above_it():
    t = np.arange(300) / 100.0
    speed = 1.0 + 0.5 * np.sin(2 * np.pi * 20.0 * t) + 0.3 * np.sin(2 * np.pi * 0.8 * t)
    got = spectral_arc_length(speed, 100.0)
    assert got == pytest.approx(reference_sparc(speed, 100.0), abs=1e-9)
    assert got != pytest.approx(reference_sparc(speed, 100.0, fc=50.0), abs=1e-3)


def test_sparc_passes_its_parameters_on():
    t = np.arange(60) / 4.0
    speed = 1.0 + 0.4 * np.sin(2 * np.pi * 0.3 * t) + 0.3 * np.sin(2 * np.pi * 1.5 * t)
    for kwargs in ({'amp_threshold': 0.2}, {'pad_level': 2}, {'fc_hz': 1.0}):
        ref = {'amp_th': kwargs.get('amp_threshold', 0.05), 'padlevel': kwargs.get('pad_level', 4),
               'fc': kwargs.get('fc_hz', 10.0)}
        assert spectral_arc_length(speed, 4.0, **kwargs) == pytest.approx(
            reference_sparc(speed, 4.0, **ref), abs=1e-9)
        assert spectral_arc_length(speed, 4.0, **kwargs) != pytest.approx(
            spectral_arc_length(speed, 4.0), abs=1e-6)


def test_sparc_hand_values_and_degenerate_inputs():
    # One sample: a flat spectrum of 1 over the normalised axis, a straight line of length 1.
    assert spectral_arc_length([0.4], 4.0) == pytest.approx(-1.0)
    assert spectral_arc_length([], 4.0) == 0.0
    # A stopped person: no movement, defined as 0 (nothing unsmooth happened).
    assert spectral_arc_length(np.zeros(40), 4.0) == 0.0
    with pytest.raises(ValueError):
        spectral_arc_length([0.1, np.nan], 4.0)
    with pytest.raises(ValueError):
        spectral_arc_length(np.zeros((2, 3)), 4.0)


def test_sparc_keeps_a_magnitude_exactly_at_the_threshold():
    rng = np.random.default_rng(16)
    speed = np.abs(np.cumsum(rng.normal(size=50))) + 0.5
    mag = np.abs(np.fft.rfft(speed, n=1024))
    mag /= mag[:1]
    f = np.arange(513) * (4.0 / 1024)
    inside = mag[f <= 2.0]
    threshold = float(np.sort(inside)[-40])
    last = np.flatnonzero(inside >= threshold)[-1]
    assert spectral_arc_length(speed, 4.0, amp_threshold=threshold) == pytest.approx(
        reference_sparc(speed, 4.0, amp_th=threshold), abs=1e-12)
    assert spectral_arc_length(speed, 4.0, amp_threshold=threshold) != pytest.approx(
        spectral_arc_length(speed, 4.0, amp_threshold=float(inside[last]) * (1 + 1e-12)),
        abs=1e-9)


def test_a_spectrum_with_only_dc_above_the_threshold_scores_zero_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        assert spectral_arc_length(np.full(16, 0.5), 4.0, amp_threshold=0.9999) == 0.0


def test_the_stillness_threshold_scales_with_the_number_of_samples():
    assert spectral_arc_length(np.full(100, 1e-10), 4.0) == 0.0
    assert spectral_arc_length([1.5e-9], 4.0) == pytest.approx(-1.0)
    assert spectral_arc_length([0.5e-9], 4.0) == 0.0
    assert spectral_arc_length(np.full(100, 2e-9), 4.0) < 0.0


def test_sparc_input_errors_say_what_is_wrong():
    with pytest.raises(ValueError, match=r'^speed must be \(T,\)$'):
        spectral_arc_length(np.ones((2, 3)), 4.0)
    with pytest.raises(ValueError, match=r'^speeds must be \(B, T\)$'):
        spectral_arc_length_batch(np.ones(3), 4.0)
    with pytest.raises(ValueError, match='^speeds must be finite$'):
        spectral_arc_length_batch(np.array([[1.0, np.inf]]), 4.0)


def test_sparc_batch_matches_rows():
    rng = np.random.default_rng(4)
    speeds = np.abs(rng.normal(size=(6, 101))) + 0.1
    lengths = np.array([101, 64, 65, 10, 1, 0])
    speeds[3, 10:] = np.nan  # past the episode's end: ignored
    got = spectral_arc_length_batch(speeds, 4.0, lengths)
    want = [spectral_arc_length(speeds[k, :n], 4.0) for k, n in enumerate(lengths)]
    assert got == pytest.approx(want, abs=1e-12)


def test_sparc_batch_computes_float32_in_float32_and_takes_float_lengths():
    rng = np.random.default_rng(16)
    speeds = np.abs(rng.normal(size=(3, 40))) + 0.1
    want = spectral_arc_length_batch(speeds, 4.0, [40, 30, 20])
    as64 = spectral_arc_length_batch(speeds.astype(np.float32).astype(np.float64), 4.0,
                                     [40, 30, 20])
    got32 = spectral_arc_length_batch(speeds.astype(np.float32), 4.0, [40, 30, 20])
    assert got32.dtype == np.float64
    # float32 arithmetic: close to the float64 result of the same inputs, but not it.
    np.testing.assert_allclose(got32, as64, atol=1e-5)
    assert not np.array_equal(got32, as64)
    # Integers are taken in float64.
    ints = np.array([[1, 2, 3, 2, 1] * 8])
    np.testing.assert_array_equal(spectral_arc_length_batch(ints, 4.0),
                                  spectral_arc_length_batch(ints.astype(np.float64), 4.0))
    np.testing.assert_array_equal(spectral_arc_length_batch(speeds, 4.0, np.array([40.0, 30.0,
                                                                                   20.0])), want)


@pytest.mark.parametrize('lengths', [[-1, 3], [3, 41], [41, -1]])
def test_sparc_batch_names_bad_lengths(lengths):
    with pytest.raises(ValueError, match=r'^lengths must be within 0\.\.T$'):
        spectral_arc_length_batch(np.ones((2, 40)), 4.0, lengths)


def test_path_speed():
    path = np.array([[0.0, 0.0], [0.3, 0.4], [0.3, 0.4], [0.3, 0.6]])
    assert path_speed(path, 0.25) == pytest.approx([2.0, 0.0, 0.8])


def test_rms_magnitude_by_hand_over_each_series_own_points():
    v = np.zeros((2, 4, 2))
    v[0, :, 0] = [3.0, 3.0, 3.0, 99.0]
    v[0, :, 1] = [4.0, 0.0, 0.0, 99.0]       # magnitudes 5, 3, 3; the 99s are past its end
    v[1, :2] = [[1.0, 1.0], [np.nan, 7.0]]    # one point: the NaN after it is never read
    got = rms_magnitude_batch(v, np.array([3, 1]))
    assert got.dtype == np.float64
    np.testing.assert_allclose(got, [np.sqrt((25 + 9 + 9) / 3), np.sqrt(2.0)])
    assert rms_magnitude_batch(np.ones((1, 3, 2)), np.array([0])).tolist() == [0.0]
    np.testing.assert_allclose(rms_magnitude_batch(np.full((1, 5, 2), 2.0)), [np.sqrt(8.0)])


def test_rms_magnitude_refuses_what_it_cannot_measure():
    with pytest.raises(ValueError, match='finite'):
        rms_magnitude_batch(np.array([[[np.inf, 0.0]]]))
    with pytest.raises(ValueError, match='within'):
        rms_magnitude_batch(np.zeros((1, 3, 2)), np.array([4]))
    with pytest.raises(ValueError, match=r'\(B, T, D\)'):
        rms_magnitude_batch(np.zeros((3, 2)))
