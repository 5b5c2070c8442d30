"""Measurement injection: stereo frame pairs with pixel noise, lost landmarks and outliers.

For each pair of frames (k, k + s), s = ``key_spacing``, :func:`frame_pairs` produces the rows a
front-end would hand to the robust linking stage of paper 000 (section 3): for every row, the
stereo measurement (u_L, v_L, u_R, v_R) at t and at t + 1.

Model (all choices documented here; DESIGN.md §3–§6):

* **Geometry.** Landmark ℓ_T sits at p_C = r_TC_C + dcm_TCᵀ ℓ_T (left-camera ICS), projected by
  :func:`stereonav.sim.camera.project`. A landmark is *observed* in frame k when it is visible to
  both cameras (:func:`stereonav.sim.geometry.visible`: facing, convex ⇒ unoccluded, in both
  fields of view) and not lost. Losses are per *frame*: each landmark is missed by the detector
  in each frame independently with probability ``p_lost``, so a pair loses a correspondence with
  probability 1 − (1 − p_lost)² and overlapping pairs see consistent detections. New landmarks
  appear (and old ones disappear) naturally as the target rotates: a landmark is a true
  correspondence of a pair only if it is observed in both of its frames.
* **Noise** is drawn once per frame (a frame is one image, shared by the pairs (k − s, k) and
  (k, k + s)): u_L, v_L get i.i.d. N(0, σ_p²), σ_p = ``pixel_noise_px`` (feature localisation in
  the left image); u_R gets an independent N(0, σ_m²), σ_m = ``matching_noise_px`` (the position
  the stereo matcher reports in the right image; to model right-image detection plus matching
  error, pass their root-sum-square); v_R = v_L (measured) exactly — a rectified matcher searches
  along the left feature's row, so v_R carries no independent information. The measurement
  vector of DESIGN.md §6 is therefore (u_L, v_L, u_R) with standard deviations (σ_p, σ_p, σ_m),
  i.i.d. σ when σ_m = σ_p (the presets' choice); the disparity noise is hypot(σ_p, σ_m).
* **Outliers.** With I true correspondences in a pair, O = I (1 − w)/w outlier rows are added
  (stochastic rounding, so E[I/(I + O)] ≈ w = ``inlier_ratio``; the ratio of every pair is w to
  within one row). Each outlier is *temporal* with probability ``outlier_temporal_fraction``,
  else *stereo*:

  - temporal: the row links the (correctly triangulable) t measurement of one observed landmark
    to the t + 1 measurement of a different observed landmark (``KIND_TEMPORAL_SWAP``), or, with
    probability ``temporal_random_fraction`` (or when no other landmark exists), one side is a
    spurious point drawn uniformly in the target's image square (projected centre ± f·R/x,
    R = bounding radius) with a disparity in the target's range [fB/(x + R), fB/(x − R)]
    (``KIND_TEMPORAL_RANDOM``; the side is chosen at random);
  - stereo: a correct temporal link of an observed landmark whose right-image match, in one of
    the two frames (chosen at random), is wrong: u_R = u_L − p' with p' = p ± δ, δ ~ U(δ_min,
    δ_max), δ_min = max(0.05 p, 1 px), δ_max = max(0.5 p, 2 δ_min), the minus sign only when
    p − δ ≥ p/2; hence p' > 0 and the implied depth is off by ≥ 5 % (``KIND_STEREO``).

  Outlier rows reuse the frame's noisy measurements of the landmarks they borrow (same image),
  so a left feature can appear in one inlier and one outlier row.
* **Order.** The valid rows of each pair are shuffled (seeded); padding rows (index ≥ count)
  are NaN with ``landmark_id`` = −1 and ``outlier_kind`` = ``KIND_PADDING``.
* **Truth per pair** in the project's motion model p_{t+1} = A(σ)(p_t − r_c) (paper 000
  eqs 11–12, DESIGN.md §3): with C_k = dcm_TC(t_k), p_t = r0 + C0ᵀ ℓ and p_{t+1} = r1 + C1ᵀ ℓ, so
  p_{t+1} = C1ᵀ C0 (p_t − r0) + r1 = A (p_t − r_c) with A = dcm_CT(t1)·dcm_TC(t0) = C1ᵀ C0,
  σ = dcm_to_mrp(A) (short set) and r_c = r0 − Aᵀ r1.
* **Random streams.** ``rng`` spawns four independent child generators (detection, noise,
  outliers, shuffling), so e.g. changing ``inlier_ratio`` keeps the inlier noise realisation
  (common random numbers across Monte Carlo settings).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import StereoRig
from .geometry import visibility_and_points
from .mrp import dcm_to_mrp, mrp_to_dcm

__all__ = [
    "FramePairs",
    "frame_pairs",
    "pair",
    "motion_truth",
    "measurement_settings",
    "KIND_PADDING",
    "KIND_INLIER",
    "KIND_TEMPORAL_SWAP",
    "KIND_TEMPORAL_RANDOM",
    "KIND_STEREO",
]

KIND_PADDING = -1
KIND_INLIER = 0
KIND_TEMPORAL_SWAP = 1
KIND_TEMPORAL_RANDOM = 2
KIND_STEREO = 3


@dataclass
class FramePairs:
    """Padded correspondences of P frame pairs (rows ≥ ``count[i]`` are padding).

    Per row (P, Nmax, ·): ``uvL_t, uvR_t, uvL_t1, uvR_t1`` [px] (NaN padding); ``is_inlier``;
    ``landmark_id`` (−1 for outliers and padding); ``outlier_kind`` (KIND_* codes); ``p_t_C``
    true position at t of the landmark of an inlier row [m] (NaN otherwise).
    Per pair (P, ·): ``count``; frame indices ``k0, k1``; times ``t0, t1`` [s] (NaN if the truth
    had no ``t``); truth ``sigma`` (MRP of A) and ``r_c`` [m] of p_{t+1} = A(σ)(p_t − r_c);
    ``range_m`` = |r_TC_C(t0)| [m].
    Per frame (K, N): ``observed`` — landmark visible in both cameras and not lost.
    Settings: ``pixel_noise_px`` (σ of u_L, v_L), ``matching_noise_px`` (σ of u_R),
    ``inlier_ratio``, ``key_spacing``.
    """

    uvL_t: np.ndarray
    uvR_t: np.ndarray
    uvL_t1: np.ndarray
    uvR_t1: np.ndarray
    count: np.ndarray
    is_inlier: np.ndarray
    landmark_id: np.ndarray
    outlier_kind: np.ndarray
    k0: np.ndarray
    k1: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    sigma: np.ndarray
    r_c: np.ndarray
    range_m: np.ndarray
    p_t_C: np.ndarray
    observed: np.ndarray
    pixel_noise_px: float
    matching_noise_px: float
    inlier_ratio: float
    key_spacing: int

    @property
    def n_pairs(self) -> int:
        return int(self.count.shape[0])

    @property
    def n_max(self) -> int:
        return int(self.uvL_t.shape[1])


def pair(fp: FramePairs, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The four (count_i, 2) arrays (uvL_t, uvR_t, uvL_t1, uvR_t1) of pair ``i`` (views, no copy)."""
    if not (-fp.n_pairs <= i < fp.n_pairs):
        raise IndexError(f"pair index {i} out of range for {fp.n_pairs} pairs")
    n = int(fp.count[i])
    return fp.uvL_t[i, :n], fp.uvR_t[i, :n], fp.uvL_t1[i, :n], fp.uvR_t1[i, :n]


# --------------------------------------------------------------------------------------------
# Truth of the motion model
# --------------------------------------------------------------------------------------------
def motion_truth(r0_C, dcm_TC0, r1_C, dcm_TC1) -> tuple[np.ndarray, np.ndarray]:
    """(σ, r_c) of p_{t+1} = A(σ)(p_t − r_c) between two poses (vectorised over leading axes).

    A = dcm_CT(t1)·dcm_TC(t0) = C1ᵀ C0 and r_c = r0 − Aᵀ r1 (derivation in the module
    docstring); σ = dcm_to_mrp(A), short set, so mrp_to_dcm(σ) = A (paper 000 eq 12).
    """
    C0 = np.asarray(dcm_TC0, dtype=np.float64)
    C1 = np.asarray(dcm_TC1, dtype=np.float64)
    r0 = np.asarray(r0_C, dtype=np.float64)
    r1 = np.asarray(r1_C, dtype=np.float64)
    A = np.swapaxes(C1, -1, -2) @ C0
    r_c = r0 - np.einsum("...ji,...j->...i", A, r1)
    return dcm_to_mrp(A), r_c


def measurement_settings(preset) -> dict:
    """Keyword arguments of :func:`frame_pairs` from a preset (``[camera]`` noise values and
    ``[measurements]``: inlier_ratio, outlier_temporal_fraction, p_lost_per_frame,
    key_frame_spacing)."""
    cam, meas = preset["camera"], preset["measurements"]
    return dict(pixel_noise_px=float(cam["pixel_noise_px"]),
                matching_noise_px=float(cam["matching_noise_px"]),
                inlier_ratio=float(meas["inlier_ratio"]),
                outlier_temporal_fraction=float(meas["outlier_temporal_fraction"]),
                p_lost=float(meas["p_lost_per_frame"]),
                key_spacing=int(meas.get("key_frame_spacing", 1)))


# --------------------------------------------------------------------------------------------
# Argument checks
# --------------------------------------------------------------------------------------------
def _truth_arrays(truth_like):
    try:
        r = np.asarray(truth_like.r_TC_C, dtype=np.float64)
        s = np.asarray(truth_like.sigma_TC, dtype=np.float64)
    except AttributeError as exc:
        raise ValueError(f"truth_like needs attributes r_TC_C and sigma_TC ({exc})") from None
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"truth_like.r_TC_C must have shape (K, 3), got {r.shape}")
    if s.shape != r.shape:
        raise ValueError(f"truth_like.sigma_TC must have shape {r.shape} like r_TC_C, got {s.shape}")
    t = getattr(truth_like, "t", None)
    t = np.full(r.shape[0], np.nan) if t is None else np.asarray(t, dtype=np.float64)
    if t.shape != (r.shape[0],):
        raise ValueError(f"truth_like.t must have shape ({r.shape[0]},), got {t.shape}")
    return t, r, s


def _check_settings(pixel_noise_px, matching_noise_px, inlier_ratio, outlier_temporal_fraction,
                    p_lost, temporal_random_fraction, key_spacing, n_frames) -> None:
    for name, v in (("pixel_noise_px", pixel_noise_px), ("matching_noise_px", matching_noise_px)):
        if not (np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
    if not (0.0 < inlier_ratio <= 1.0):
        raise ValueError(f"inlier_ratio must be in (0, 1], got {inlier_ratio!r}")
    for name, v in (("outlier_temporal_fraction", outlier_temporal_fraction),
                    ("temporal_random_fraction", temporal_random_fraction)):
        if not (0.0 <= v <= 1.0):
            raise ValueError(f"{name} must be in [0, 1], got {v!r}")
    if not (0.0 <= p_lost < 1.0):
        raise ValueError(f"p_lost must be in [0, 1), got {p_lost!r}")
    if not (isinstance(key_spacing, (int, np.integer)) and 1 <= key_spacing < n_frames):
        raise ValueError(f"key_spacing must be an integer in [1, {n_frames - 1}] for {n_frames} frames, "
                         f"got {key_spacing!r}")


# --------------------------------------------------------------------------------------------
# Vectorised helpers
# --------------------------------------------------------------------------------------------
def _compress(mask: np.ndarray):
    """Per row of a (R, N) mask: True indices first (ascending), their count, and each index's rank."""
    order = np.argsort(~mask, axis=1, kind="stable")
    return order, mask.sum(axis=1), np.cumsum(mask, axis=1) - 1


def _pick(compressed, mask, rows, u, exclude=None):
    """Uniform pick of one True index of ``mask[rows]`` (u ∈ [0, 1) uniforms), optionally ≠ ``exclude``.

    Returns (index (M,), ok (M,)); ``ok`` is False (index −1) where no admissible index exists.
    """
    order, count, rank = compressed
    n_avail = count[rows]
    has_ex = None
    if exclude is not None:
        has_ex = mask[rows, exclude]
        n_avail = n_avail - has_ex
    ok = n_avail > 0
    j = np.minimum((u * n_avail).astype(np.int64), np.maximum(n_avail - 1, 0))
    if has_ex is not None:
        j += has_ex & (j >= rank[rows, exclude])
    idx = order[rows, np.minimum(j, mask.shape[1] - 1)]
    return np.where(ok, idx, -1), ok


def _stochastic_round(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """floor(x) + Bernoulli(frac(x)): integer with expectation x."""
    base = np.floor(x)
    return (base + (rng.random(x.shape) < (x - base))).astype(np.int64)


def _frame_measurements(p_C, vis, rig, sigma_p, sigma_m, rng):
    """Noisy per-frame measurements, flattened to rows f = k·N + n.

    Returns ``meas_L`` (K·N, 2) = (u_L, v_L) + N(0, σ_p²) each, ``meas_R`` (K·N, 2) =
    (u_R + N(0, σ_m²), measured v_L), and the true disparity f·B/x (K·N,). Noise is drawn
    for the ``vis`` landmarks only (independent of losses and outliers: common random numbers);
    the other rows are noise-free projections (never used as inliers).
    """
    x, y, z = (c.reshape(-1) for c in np.moveaxis(p_C, -1, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x = np.where(x > 0.0, rig.focal_px / x, np.nan)
    disp = rig.baseline_m * inv_x
    meas_L = np.empty((x.size, 2))
    meas_R = np.empty((x.size, 2))
    meas_L[:, 0] = rig.cx_px + y * inv_x
    meas_L[:, 1] = rig.cy_px + z * inv_x
    meas_R[:, 0] = meas_L[:, 0] - disp
    idx = np.flatnonzero(vis)
    n = rng.standard_normal((3, idx.size))
    meas_L[idx, 0] += sigma_p * n[0]
    meas_L[idx, 1] += sigma_p * n[1]
    meas_R[idx, 0] += sigma_m * n[2]
    meas_R[:, 1] = meas_L[:, 1]
    return meas_L, meas_R, disp


def _rows4(meas_L, meas_R, f):
    """(M, 4) = (u_L, v_L, u_R, v_R) of flattened frame rows ``f``."""
    return np.concatenate([np.take(meas_L, f, axis=0), np.take(meas_R, f, axis=0)], axis=1)


def _random_target_points(r_C, rig, bounding_radius, u):
    """Spurious stereo points (M, 4) in the target's image square, disparity in its depth range.

    u (3, M) uniforms; square = projected centre ± f·R/x; disparity ∈ [fB/(x + R), fB/(x − R)].
    """
    x = r_C[:, 0]
    half = rig.focal_px * bounding_radius / x
    uc = rig.cx_px + rig.focal_px * r_C[:, 1] / x
    vc = rig.cy_px + rig.focal_px * r_C[:, 2] / x
    p_lo = rig.focal_px * rig.baseline_m / (x + bounding_radius)
    p_hi = rig.focal_px * rig.baseline_m / np.maximum(x - bounding_radius, 0.5 * x)
    uL = uc + half * (2 * u[0] - 1)
    vL = vc + half * (2 * u[1] - 1)
    disp = p_lo + (p_hi - p_lo) * u[2]
    return np.stack([uL, vL, uL - disp, vL], axis=1)


def _wrong_disparity(p_true, u_mag, u_sign):
    """p' = p ± δ (see module docstring): positive, at least max(5 %, 1 px) away from p."""
    d_min = np.maximum(0.05 * p_true, 1.0)
    d_max = np.maximum(0.5 * p_true, 2.0 * d_min)
    delta = d_min + (d_max - d_min) * u_mag
    minus = (u_sign < 0.5) & (p_true - delta >= 0.5 * p_true)
    return np.where(minus, p_true - delta, p_true + delta)


def _shuffled_sources(n_in, n_out, n_max, rng):
    """Flat (P·n_max,) row indices into the table [true correspondences | outliers | padding row].

    Output row j of pair p takes source slot perm[p, j] of a random permutation of its
    count = n_in + n_out slots (slots < n_in: its true correspondences in landmark order, the
    rest its outliers); rows j ≥ count point at the padding row.
    """
    count = n_in + n_out
    n_true, n_false = int(n_in.sum()), int(n_out.sum())
    keys = rng.random((count.size, n_max))
    pad = np.arange(n_max)[None, :] >= count[:, None]
    keys[pad] = 2.0                                                  # padding sorts last
    perm = np.argsort(keys, axis=1)
    ni = n_in[:, None]
    src = np.where(perm < ni, (np.cumsum(n_in) - n_in)[:, None] + perm,
                   n_true + (np.cumsum(n_out) - n_out)[:, None] + perm - ni)
    src[pad] = n_true + n_false
    return src.ravel()


def _gather(table_true, table_false, src, fill):
    """Rows ``src`` of vstack(table_true, table_false, one ``fill`` row)."""
    pad = np.full((1,) + table_true.shape[1:], fill, dtype=table_true.dtype)
    return np.take(np.concatenate([table_true, table_false.astype(table_true.dtype), pad]), src, axis=0)


@dataclass(frozen=True)
class _Frames:
    """Per-frame data shared by the outlier generators (rows f = k·N + n)."""

    N: int
    observed: np.ndarray
    compressed: tuple
    meas_L: np.ndarray
    meas_R: np.ndarray
    disp: np.ndarray

    def rows4(self, k, n):
        return _rows4(self.meas_L, self.meas_R, k * self.N + n)

    def pick(self, k, u, exclude=None):
        return _pick(self.compressed, self.observed, k, u, exclude)


def _true_correspondences(observed, k0, k1):
    """Landmarks observed in both frames of each pair: mask (P, N), compressed form, counts, and
    the flat list of (pair, landmark) in pair-then-landmark order with its frame rows f0, f1."""
    N = observed.shape[1]
    inl = observed[k0] & observed[k1]
    comp = _compress(inl)
    n_in = comp[1]
    rows = np.repeat(np.arange(k0.size), n_in)
    lid = comp[0][rows, np.arange(rows.size) - np.repeat(np.cumsum(n_in) - n_in, n_in)]
    return inl, comp, n_in, lid, k0[rows] * N + lid, k1[rows] * N + lid


# --------------------------------------------------------------------------------------------
# Main entry point
# --------------------------------------------------------------------------------------------
def frame_pairs(truth_like, shape, landmarks_T, normals_T, rig: StereoRig, *,
                pixel_noise_px: float, matching_noise_px: float, inlier_ratio: float,
                outlier_temporal_fraction: float, p_lost: float, key_spacing: int = 1,
                rng, temporal_random_fraction: float = 0.5) -> FramePairs:
    """Correspondences of every frame pair (k, k + key_spacing) of a trajectory (model: module docstring).

    ``truth_like`` is any object with ``r_TC_C`` (K, 3) [m] and ``sigma_TC`` (K, 3) (and optionally
    ``t`` (K,) [s]), e.g. :class:`stereonav.sim.scenario.Truth`. ``landmarks_T``/``normals_T``
    (N, 3) are body-frame surface points and outward normals (e.g. ``shape.landmarks(n, rng)``).
    ``rng`` is an int seed or a ``np.random.Generator`` (required). Returns :class:`FramePairs`
    with P = K − key_spacing pairs.
    """
    t, r, s = _truth_arrays(truth_like)
    K = r.shape[0]
    if K < 2:
        raise ValueError(f"a trajectory of at least 2 frames is needed, got {K}")
    _check_settings(pixel_noise_px, matching_noise_px, inlier_ratio, outlier_temporal_fraction,
                    p_lost, temporal_random_fraction, key_spacing, K)
    if rng is None:
        raise ValueError("rng is required (an int seed or a np.random.Generator) for reproducibility")
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    g_det, g_noise, g_out, g_shuf = rng.spawn(4)

    # Per frame: visibility, detection, noisy measurements (rows f = k·N + n).
    C = mrp_to_dcm(s)
    vis, p_C = visibility_and_points(shape, landmarks_T, normals_T, r, C, rig)
    observed = vis & (g_det.random(vis.shape) >= p_lost)
    meas_L, meas_R, disp = _frame_measurements(p_C, vis, rig, pixel_noise_px, matching_noise_px, g_noise)
    frames = _Frames(vis.shape[1], observed, _compress(observed), meas_L, meas_R, disp)

    # Per pair: true correspondences and outliers (O = I (1 − w)/w, stochastically rounded).
    k0 = np.arange(K - key_spacing)
    k1 = k0 + key_spacing
    inl, comp_in, n_in, lid, f0, f1 = _true_correspondences(observed, k0, k1)
    n_out = _stochastic_round(n_in * (1.0 - inlier_ratio) / inlier_ratio, g_out)
    out_t, out_t1, out_kind = _outliers(np.repeat(np.arange(k0.size), n_out), k0, k1, inl, comp_in,
                                        frames, r, rig, shape, outlier_temporal_fraction,
                                        temporal_random_fraction, g_out)

    # Shuffle the rows of every pair and pad: gather from [true | outliers | padding] tables.
    n_max = int((n_in + n_out).max())
    src = _shuffled_sources(n_in, n_out, n_max, g_shuf)
    shp = (k0.size, n_max)

    def table(true_rows, false_rows, fill=np.nan):
        out = _gather(true_rows, false_rows, src, fill)
        return out.reshape(shp + out.shape[1:])

    n_false = out_kind.size
    p_t = np.stack([np.take(c.reshape(-1), f0) for c in np.moveaxis(p_C, -1, 0)], axis=1)
    kind = table(np.full(lid.size, KIND_INLIER, dtype=out_kind.dtype), out_kind, KIND_PADDING)
    sigma, r_c = motion_truth(r[k0], C[k0], r[k1], C[k1])
    return FramePairs(
        uvL_t=table(np.take(meas_L, f0, axis=0), out_t[:, 0:2]),
        uvR_t=table(np.take(meas_R, f0, axis=0), out_t[:, 2:4]),
        uvL_t1=table(np.take(meas_L, f1, axis=0), out_t1[:, 0:2]),
        uvR_t1=table(np.take(meas_R, f1, axis=0), out_t1[:, 2:4]),
        count=n_in + n_out, is_inlier=kind == KIND_INLIER,
        landmark_id=table(lid, np.full(n_false, -1), -1), outlier_kind=kind,
        k0=k0, k1=k1, t0=t[k0], t1=t[k1], sigma=sigma, r_c=r_c,
        range_m=np.linalg.norm(r[k0], axis=1), p_t_C=table(p_t, np.full((n_false, 3), np.nan)),
        observed=observed, pixel_noise_px=float(pixel_noise_px),
        matching_noise_px=float(matching_noise_px), inlier_ratio=float(inlier_ratio),
        key_spacing=int(key_spacing))


def _outliers(rows, k0, k1, inl, comp_in, fr: _Frames, r, rig, shape, f_temporal, f_random, rng):
    """Outlier rows of pairs ``rows`` (M,): (t measurements (M, 4), t+1 measurements (M, 4), kinds).

    Measurement columns are (u_L, v_L, u_R, v_R). Kinds and construction: module docstring.
    """
    M = rows.size
    out_t, out_t1 = np.empty((M, 4)), np.empty((M, 4))
    kind = np.full(M, KIND_STEREO, dtype=np.int64)
    temporal = rng.random(M) < f_temporal

    # Stereo outliers: a true correspondence with one wrong right-image match.
    st = np.flatnonzero(~temporal)
    u = rng.random((4, st.size))
    a, _ = _pick(comp_in, inl, rows[st], u[0])                    # n_in > 0 whenever n_out > 0
    ka, kb = k0[rows[st]], k1[rows[st]]
    m0, m1 = fr.rows4(ka, a), fr.rows4(kb, a)
    bad_t1 = u[1] < 0.5
    p_bad = _wrong_disparity(fr.disp[np.where(bad_t1, kb, ka) * fr.N + a], u[2], u[3])
    m0[:, 2] = np.where(bad_t1, m0[:, 2], m0[:, 0] - p_bad)
    m1[:, 2] = np.where(bad_t1, m1[:, 0] - p_bad, m1[:, 2])
    out_t[st], out_t1[st] = m0, m1

    # Temporal outliers: landmark a at t linked to a different landmark b at t + 1 ...
    tp = np.flatnonzero(temporal)
    u = rng.random((3, tp.size))
    ka, kb = k0[rows[tp]], k1[rows[tp]]
    a, _ = fr.pick(ka, u[0])
    b, ok_b = fr.pick(kb, u[1], exclude=a)
    m0, m1 = fr.rows4(ka, a), fr.rows4(kb, np.maximum(b, 0))
    kind[tp] = KIND_TEMPORAL_SWAP
    # ... or with one side a spurious point in the target's image area, the other side real.
    rnd = ~ok_b | (u[2] < f_random)
    if np.any(rnd):
        u = rng.random((5, int(rnd.sum())))
        spurious_t1 = (u[0] < 0.5)[:, None]
        k_sp = np.where(spurious_t1[:, 0], kb[rnd], ka[rnd])
        fake = _random_target_points(r[k_sp], rig, shape.bounding_radius_m, u[2:5])
        b_any, _ = fr.pick(kb[rnd], u[1])
        m0[rnd] = np.where(spurious_t1, m0[rnd], fake)
        m1[rnd] = np.where(spurious_t1, fake, fr.rows4(kb[rnd], b_any))
        kind[tp[rnd]] = KIND_TEMPORAL_RANDOM
    out_t[tp], out_t1[tp] = m0, m1
    return out_t, out_t1, kind
