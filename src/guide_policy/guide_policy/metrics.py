"""The user test's metrics: Fréchet distance of two paths and SPARC of a speed profile.

Plain functions on arrays, batched over a leading axis where the CMA-ES trainer
needs it (512 episodes a generation). Paths are 2-D polylines in metres, speeds
in m/s, sampling rates in Hz.

Fréchet distance
----------------
A discrete Fréchet distance on the polylines' own vertices depends on how
densely they happen to be sampled (a 4 Hz person path against a 1 cm goal path
reads up to half a step too high). So both polylines are first resampled at one
fixed arc-length spacing delta from their start (points at s = 0, delta,
2 delta, ..., and the end point) plus every vertex where the polyline turns by
more than FRECHET_CORNER_RAD, and the discrete Fréchet distance (Eiter and
Mannila 1994) of those samples is taken by dynamic programming over the
anti-diagonals of the coupling table, all episodes at once. Subdividing an
edge or padding a path by repeating its end therefore changes nothing. With
d_F the exact (continuous) Fréchet distance of the two original polylines,

    d_F - 2 e  <=  result  <=  d_F + delta + 2 e,   e = (delta / 2) sin(phi),

where phi is the most either polyline turns within one spacing without a kept
vertex: each chord through the samples then stays within e of its polyline
(e <= 0.1 delta for phi <= 0.2 rad; about delta phi / 8 on an arc), and delta
is Eiter and Mannila's bound for samples at most delta apart. On smooth paths
the error is far smaller: zero where the distance is attained at a pair of
samples (the ends, equal arc lengths) and about delta**2 / (8 d_F) elsewhere.

frechet_distance uses delta = 5 mm and keeps corners. frechet_distance_batch,
the CMA-ES reward, uses delta = 5 cm and the grid alone (e <= delta / 2, so
d_F - delta <= result <= d_F + 2 delta); bench/bench_metrics.py measures it
against the 5 mm form on reward-like paths (a few mm at most) and its time.

SPARC
-----
The spectral arc length of Balasubramanian et al. (2015), their reference code
with the cut-off clipped to the Nyquist frequency: at the paper's 4 Hz only
0-2 Hz exists, and without the clip the FFT's mirror image above fs / 2 would be
counted as movement.
"""

import numpy as np

FRECHET_SPACING_M = 0.005
"""Arc-length resampling of frechet_distance, m: 800 samples for a 4 m path."""
FRECHET_BATCH_SPACING_M = 0.05
"""Arc-length resampling of frechet_distance_batch (the CMA-ES reward), m: 81 samples for 4 m."""
FRECHET_CORNER_RAD = 0.2
"""Vertices turning more than this, rad, are kept among the samples: corners are not cut."""
SPARC_PAD_LEVEL = 4
SPARC_FC_HZ = 10.0
SPARC_AMP_THRESHOLD = 0.05
SPARC_STILL_MPS = 1e-9
"""Below this mean speed, m/s, a profile counts as no movement at all (SPARC 0)."""


def arc_length(path_xy):
    """Return the cumulative arc length (..., N), m, of polylines (..., N, 2); 0 at the start."""
    path_xy = np.asarray(path_xy)
    seg = np.hypot(*np.moveaxis(np.diff(path_xy, axis=-2), -1, 0))
    out = np.zeros(path_xy.shape[:-1], dtype=np.result_type(path_xy.dtype, np.float32))
    np.cumsum(seg, axis=-1, out=out[..., 1:])
    return out


def turning_rad(path_xy):
    """Return how much polylines (B, M, 2) turn at each vertex (B, M), rad; 0 at the ends."""
    d = np.diff(path_xy, axis=-2)
    heading = np.arctan2(d[..., 1], d[..., 0])
    turn = np.abs((np.diff(heading, axis=-1) + np.pi) % (2 * np.pi) - np.pi)
    # A zero-length segment has no heading: no turn there.
    still = np.hypot(d[..., 0], d[..., 1]) == 0
    turn = np.where(still[..., 1:] | still[..., :-1], 0.0, turn)
    pad = np.zeros(turn.shape[:-1] + (1,), turn.dtype)
    return np.concatenate([pad, turn, pad], axis=-1)


def resample(path_xy, spacing_m, lengths=None, corner_rad=None):
    """Resample polylines (B, M, 2) at a fixed arc-length spacing from their start.

    Returns (B, K, 2): points at s = 0, spacing, 2 spacing, ... to the end,
    the shorter paths padded by repeating their end. With corner_rad, every
    vertex turning more than that is kept as well (in arc-length order), so no
    corner is cut; a vertex inside a straight run is not, so subdividing an edge
    changes nothing. lengths (B,) counts the valid points of each path (the rest
    is ignored); a path of one point, or one that never moves, becomes that
    point repeated.
    """
    path_xy = np.asarray(path_xy)
    batch, m = path_xy.shape[:2]
    lengths = np.full(batch, m) if lengths is None else np.asarray(lengths, dtype=np.int64)
    if m == 0 or np.any(lengths < 1) or np.any(lengths > m):
        raise ValueError('every path needs at least one and at most M valid points')
    dt = np.result_type(path_xy.dtype, np.float32)
    d = np.diff(path_xy, axis=1)
    seg_len = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2).astype(dt, copy=False)
    # Segments past a path's last valid point have no length: the rest is ignored.
    last_seg = np.maximum(lengths - 2, 0)
    if np.any(lengths < m):
        seg_len[np.arange(m - 1)[None, :] >= (lengths - 1)[:, None]] = 0.0
    s = np.zeros((batch, m), dt)
    np.cumsum(seg_len, axis=1, out=s[:, 1:])
    total = s[:, -1]
    count = int(np.ceil(np.max(total) / spacing_m + 1e-6)) + 1
    target = np.minimum(np.arange(count, dtype=dt)[None, :] * dt.type(spacing_m),
                        total[:, None])
    if corner_rad is not None and m > 2:
        # Corners join the grid; other vertices become end repeats, then cut off.
        corner = turning_rad(path_xy) > corner_rad
        corner &= np.arange(m)[None, :] < (lengths - 1)[:, None]
        target = np.sort(np.concatenate([target, np.where(corner, s, total[:, None])], axis=1),
                         axis=1)
        target = target[:, :count + int(corner.sum(axis=1).max())]
    if m == 1:
        return np.repeat(path_xy[:, :1], target.shape[1], axis=1).astype(dt, copy=False)
    # One searchsorted for all rows: each row's arc lengths offset past the previous row's.
    offset = (np.arange(batch) * (float(np.max(total, initial=0.0)) + 1.0))[:, None]
    flat_s = (s + offset).ravel()
    seg = np.searchsorted(flat_s, (target + offset).ravel(), side='right').reshape(target.shape)
    seg = np.clip(seg - 1 - (np.arange(batch) * m)[:, None], 0, last_seg[:, None])
    idx = seg + (np.arange(batch) * m)[:, None]
    s_flat = s.ravel()
    s0 = s_flat[idx]
    ds = s_flat[idx + 1] - s0
    frac = np.clip((target - s0) / np.where(ds > 0, ds, 1.0), 0.0, 1.0)[..., None]
    xy = path_xy.reshape(-1, 2).astype(dt, copy=False)
    p0 = np.take(xy, idx, axis=0)
    return p0 + frac * (np.take(xy, idx + 1, axis=0) - p0)


def _discrete_frechet_sq(a, b):
    """Return the squared discrete Fréchet distance (B,) of sequences a (B, N, 2), b (B, M, 2).

    Anti-diagonal k of the coupling table holds the cells (i, k - i); each depends
    only on diagonals k - 1 and k - 2, so one numpy step fills a diagonal of every
    episode. The batch is the last axis and b is reversed, so each diagonal's
    points and table entries are contiguous blocks (numpy is ~10x faster on those
    than on row slices); squared distances keep the max/min order and save a
    sqrt per cell. Tables hold one leading inf entry, so cell i - 1 of i = 0
    needs no special case.
    """
    n, m = a.shape[1], b.shape[1]
    if n > m:  # Let the diagonals run along the shorter axis.
        a, b, n, m = b, a, m, n
    batch = max(a.shape[0], b.shape[0])
    dt = np.result_type(a.dtype, b.dtype)

    def lay_out(coord):
        return np.ascontiguousarray(np.broadcast_to(coord.T, (coord.shape[1], batch)), dtype=dt)

    ax, ay = lay_out(a[..., 0]), lay_out(a[..., 1])
    bx, by = lay_out(b[:, ::-1, 0]), lay_out(b[:, ::-1, 1])
    r2, r1, r0 = (np.full((n + 1, batch), np.inf, dt) for _ in range(3))
    dx, dy = np.empty((n, batch), dt), np.empty((n, batch), dt)
    r1[1] = (ax[0] - bx[m - 1]) ** 2 + (ay[0] - by[m - 1]) ** 2
    for k in range(1, n + m - 1):
        lo, hi = max(0, k - m + 1), min(k, n - 1)
        w, j = hi - lo + 1, m - 1 - k + lo
        cx, cy = dx[:w], dy[:w]
        np.subtract(ax[lo:hi + 1], bx[j:j + w], out=cx)
        np.multiply(cx, cx, out=cx)
        np.subtract(ay[lo:hi + 1], by[j:j + w], out=cy)
        np.multiply(cy, cy, out=cy)
        np.add(cx, cy, out=cx)
        # Predecessors of (i, k - i): (i, k-1-i) = r1[i], (i-1, k-i) = r1[i-1],
        # (i-1, k-1-i) = r2[i-1]; table index = i + 1.
        best = r0[lo + 1:hi + 2]
        np.minimum(r1[lo + 1:hi + 2], r1[lo:hi + 1], out=best)
        np.minimum(best, r2[lo:hi + 1], out=best)
        np.maximum(best, cx, out=best)
        if lo > 0:
            r0[lo] = np.inf  # left over from diagonal k - 3; read as cell i - 1 next
        r2, r1, r0 = r1, r0, r2
    return r1[n]


def frechet_distance(goal_xy, path_xy, spacing_m=FRECHET_SPACING_M,
                     corner_rad=FRECHET_CORNER_RAD):
    """Return the Fréchet distance, m, between two polylines (N, 2) and (M, 2).

    Independent of either polyline's sampling density to within the bounds in
    the module docstring (spacing_m = 5 mm; on smooth paths well under 1 mm).
    An empty polyline raises ValueError.
    """
    goal_xy = np.asarray(goal_xy, dtype=np.float64)
    path_xy = np.asarray(path_xy, dtype=np.float64)
    if goal_xy.ndim != 2 or path_xy.ndim != 2 or goal_xy.shape[-1] != 2 \
            or path_xy.shape[-1] != 2:
        raise ValueError('polylines must be (N, 2)')
    return float(frechet_distance_batch(goal_xy, path_xy[None], spacing_m=spacing_m,
                                        corner_rad=corner_rad)[0])


def frechet_distance_batch(goal_xy, paths_xy, lengths=None, goal_index=None,
                           spacing_m=FRECHET_BATCH_SPACING_M, corner_rad=None):
    """Return the Fréchet distances (B,), m, of B paths against their goals.

    goal_xy: one goal (N, 2) for all, one per path (B, N, 2), or G goals
    (G, N, 2) with goal_index (B,) naming each path's goal (a generation's 16
    goals for its 512 episodes: resampled once each). paths_xy (B, M, 2), of
    which lengths (B,) points are valid (all if None; the rest, e.g. after an
    episode stopped, is ignored). The result's dtype follows the inputs
    (float32 in, float32 out). corner_rad: keep vertices turning more than this
    among the samples (None, the default here: the grid alone, which is
    faster and does not let a noisy path's many small zigzags grow the table).
    """
    goal_xy, paths_xy = np.asarray(goal_xy), np.asarray(paths_xy)
    if paths_xy.ndim != 3 or paths_xy.shape[-1] != 2:
        raise ValueError('paths must be (B, M, 2)')
    dtype = np.result_type(goal_xy.dtype, paths_xy.dtype, np.float32)
    batch = paths_xy.shape[0]
    if batch == 0:
        return np.zeros(0, dtype)
    if goal_xy.ndim == 2:
        goal_xy = goal_xy[None]
    if goal_xy.ndim != 3 or goal_xy.shape[-1] != 2:
        raise ValueError('goals must be (N, 2) or (G, N, 2)')
    if goal_index is None and goal_xy.shape[0] not in (1, batch):
        raise ValueError('one goal, one per path, or goal_index')
    goal = resample(goal_xy.astype(dtype, copy=False), spacing_m, corner_rad=corner_rad)
    if goal_index is not None:
        goal = goal[np.asarray(goal_index)]
    path = resample(paths_xy.astype(dtype, copy=False), spacing_m, lengths,
                    corner_rad=corner_rad)
    return np.sqrt(_discrete_frechet_sq(goal, path)).astype(dtype, copy=False)


def path_speed(path_xy, step_s):
    """Return the speeds (..., N - 1), m/s, of a path (..., N, 2) sampled every step_s seconds."""
    return np.diff(arc_length(path_xy), axis=-1) / step_s


def _nfft(n, pad_level):
    """Return the padded FFT length(s) 2 ** (ceil(log2 n) + pad_level) of lengths n (>= 1)."""
    n = np.maximum(np.asarray(n, dtype=np.int64), 1)
    return np.left_shift(1, (np.ceil(np.log2(n)).astype(np.int64) + pad_level))


def spectral_arc_length(speed, fs, pad_level=SPARC_PAD_LEVEL, fc_hz=SPARC_FC_HZ,
                        amp_threshold=SPARC_AMP_THRESHOLD):
    """Return SPARC (dimensionless, <= 0; closer to 0 is smoother) of a speed profile.

    speed (T,) in any unit sampled at fs Hz. The FFT is zero-padded to
    2 ** (ceil(log2 T) + pad_level) points, its magnitude normalised by the DC
    value, kept up to min(fc_hz, fs / 2) and then only up to the last frequency
    whose normalised magnitude is >= amp_threshold; the result is minus the
    length of that curve with frequency normalised by its own cut-off.

    A profile with no movement (empty, or mean speed below SPARC_STILL_MPS: a
    person who never walked) has no spectrum to measure and scores 0; the
    reward's time and Fréchet terms and the timeout penalty are what punish not
    moving. Non-finite speeds raise ValueError.
    """
    speed = np.asarray(speed, dtype=np.float64)
    if speed.ndim != 1:
        raise ValueError('speed must be (T,)')
    return float(spectral_arc_length_batch(speed[None], fs, None, pad_level, fc_hz,
                                           amp_threshold)[0])


def spectral_arc_length_batch(speeds, fs, lengths=None, pad_level=SPARC_PAD_LEVEL,
                              fc_hz=SPARC_FC_HZ, amp_threshold=SPARC_AMP_THRESHOLD):
    """Return SPARC (B,) of speed profiles (B, T), of which lengths (B,) samples are valid.

    The same as spectral_arc_length row by row; rows with the same padded FFT
    length are transformed together. Speeds are transformed in their type widened to at
    least float32 (float32, the CMA-ES reward's, ~1e-6 off float64; float64 stays float64;
    integers of 32 bits or more become float64); the result is float64.
    """
    speeds = np.asarray(speeds)
    speeds = speeds.astype(np.result_type(speeds.dtype, np.float32), copy=False)
    if speeds.ndim != 2:
        raise ValueError('speeds must be (B, T)')
    batch, t = speeds.shape
    lengths = np.full(batch, t) if lengths is None else np.asarray(lengths, dtype=np.int64)
    if np.any(lengths < 0) or np.any(lengths > t):
        raise ValueError('lengths must be within 0..T')
    valid = np.arange(t)[None, :] < lengths[:, None]
    speeds = np.where(valid, speeds, speeds.dtype.type(0))
    if not np.all(np.isfinite(speeds)):
        raise ValueError('speeds must be finite')
    out = np.zeros(batch)
    moving = np.abs(speeds.sum(axis=1)) > SPARC_STILL_MPS * np.maximum(lengths, 1)
    nffts = _nfft(lengths, pad_level)
    f_top = min(fc_hz, fs / 2.0)
    for nfft in np.unique(nffts[moving]):
        rows = np.flatnonzero(moving & (nffts == nfft))
        f = (np.arange(nfft // 2 + 1) * (fs / nfft)).astype(speeds.dtype)
        keep = f <= f_top + 1e-12 * fs
        mag = np.abs(np.fft.rfft(speeds[rows], n=nfft, axis=1))[:, keep]
        mag /= mag[:, :1]
        f = f[keep]
        # The cut-off: the last frequency whose normalised magnitude reaches the threshold.
        above = mag >= amp_threshold
        last = f.size - 1 - np.argmax(above[:, ::-1], axis=1)
        f_cut = f[last]
        df = np.diff(f)[None, :] / np.where(f_cut > 0, f_cut, 1.0)[:, None]
        seg = np.sqrt(df * df + np.diff(mag, axis=1) ** 2)
        seg[np.arange(f.size - 1)[None, :] >= last[:, None]] = 0.0
        out[rows] = -seg.sum(axis=1)
    return out


def rms_magnitude_batch(vectors, points=None):
    """Return the RMS magnitude (B,) of vector series (B, T, D) over their first points (B,).

    G + F's force term: the handle force (N) at each boundary an episode reached. A
    series with no valid point scores 0; non-finite values among the valid ones raise.
    """
    vectors = np.asarray(vectors, dtype=np.float64)
    if vectors.ndim != 3:
        raise ValueError('vectors must be (B, T, D)')
    batch, t, _ = vectors.shape
    points = np.full(batch, t) if points is None else np.asarray(points, dtype=np.int64)
    if np.any(points < 0) or np.any(points > t):
        raise ValueError('points must be within 0..T')
    valid = np.arange(t)[None, :] < points[:, None]
    sq = np.where(valid, np.sum(vectors * vectors, axis=-1), 0.0)
    if not np.all(np.isfinite(sq)):
        raise ValueError('vectors must be finite')
    return np.sqrt(sq.sum(axis=1) / np.maximum(points, 1))
