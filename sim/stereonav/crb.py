"""Per-frame-pair Cramér–Rao bound (CRB) of the motion of a rigid target seen by a stereo pair.

Model (DESIGN.md sections 3 and 6)
----------------------------------
Camera frame C (ICS): x boresight, y towards the right camera (image u), z = x × y (image v).
Left camera at the origin, right camera at (0, B, 0), rectified parallel stereo. A point
q = (x, y, z) [m] projects to the three pixel measurements

    u_L = cx + f·y/x,   v_L = cy + f·z/x,   u_R = cx + f·(y − B)/x.

For one frame pair (t, t+1) every landmark i (true position p_i [m] in C at t) is measured at t
as h(p_i) and at t+1 as h(A(σ)·(p_i − r_c)): 6 pixel measurements per landmark, i.i.d. Gaussian
with standard deviation σ_px. A(σ) is the passive DCM of the MRP σ (paper 000 eq 12,
``stereonav.sim.mrp.mrp_to_dcm``), r_c [m] the offset of the motion p_{t+1} = A·(p_t − r_c).

Unknowns: θ = [δθ (3), r_c (3), p_1 (3), …, p_N (3)] — the motion plus the N landmark positions
at t, which are nuisance parameters. The bound on the motion is the 6×6 motion block of F⁻¹,
F = JᵀJ/σ_px², computed by the Schur complement: the landmark block of F is block-diagonal
(3×3 per landmark), so each landmark is eliminated on its own (vectorised over landmarks and
over frame pairs), S = Σ_i (M_i − C_i L_i⁻¹ C_iᵀ), cov = σ_px²·S⁻¹.

Parametrisation of the rotation (local, left/"global" perturbation)
-------------------------------------------------------------------
    A = exp(−[δθ×]) · A_true,     δθ ∈ R³ [rad],

i.e. δθ is the rotation vector of the *error rotation* A_est·A_trueᵀ = exp(−[δθ×]) (a passive
DCM, the same convention as A; its MRP is tan(|δθ|/4)·δθ/|δθ| ≈ δθ/4, and
``A(mrp_compose(σ_true, δθ/4)) ≈ A_est``). δθ is expressed in the camera frame at t+1.
The translation part is r_c itself, in metres, in C.

What "rotation error" and "r_c error" mean (score the Monte Carlo in exactly this way)
--------------------------------------------------------------------------------------
* rotation error angle  = principal angle of A(σ_est)·A(σ_true)ᵀ, in [0, π] [rad]
  (= |δθ|; equal to 4·atan|σ_err| with σ_err the short MRP of that matrix);
* r_c error             = |r_c,est − r_c,true| [m] (Euclidean norm, camera frame).

To first order, E[angle²] ≥ trace(cov_rot) and E[|Δr_c|²] ≥ trace(cov_rc), so
``rot_rms_rad = sqrt(trace cov_rot)`` and ``rc_rms_m = sqrt(trace cov_rc)`` are lower bounds on
the RMS of those two errors for any unbiased estimator using this one frame pair. (The trace is
the same for the right perturbation A_true·exp(−[δθ×]); only the frame of δθ and the
cross-covariance with r_c change.) Note that r_c couples to the rotation through the range
(r_c = c − Aᵀc' for a target rotating about a point c moving to c'), so at long range the
r_c bound is roughly rot_rms · range.

Ordering of the measurement vector used by :func:`measurement_jacobian`: landmark-major,
[u_L, v_L, u_R at t, u_L, v_L, u_R at t+1] for landmark 0, then landmark 1, …
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stereonav.sim.mrp import mrp_to_dcm, skew

__all__ = [
    "CrbResult",
    "frame_pair_crb",
    "frame_pair_crb_batch",
    "predict_measurements",
    "measurement_jacobian",
]

# A pair whose (scale-normalised) reduced Fisher matrix has an eigenvalue below this fraction of
# the largest is treated as unobservable (e.g. fewer than 3 or collinear landmarks): the bound
# is then +inf.
_REL_EIG_MIN = 1e-13


@dataclass(frozen=True)
class CrbResult:
    """Cramér–Rao bound of the motion of one frame pair (see the module docstring)."""

    cov_rot: np.ndarray  #: (3,3) [rad²] covariance bound of δθ (error rotation vector)
    cov_rc: np.ndarray  #: (3,3) [m²] covariance bound of r_c
    cov: np.ndarray  #: (6,6) [rad², rad·m, m²] joint bound of [δθ, r_c]
    rot_rms_rad: float  #: [rad] sqrt(trace cov_rot): RMS bound of the rotation-error angle
    rc_rms_m: float  #: [m] sqrt(trace cov_rc): RMS bound of |r_c,est − r_c,true|
    fisher: np.ndarray  #: (6,6) reduced (landmarks eliminated) Fisher information of [δθ, r_c]
    n_landmarks: int  #: number of landmarks used

    @property
    def rot_rms_deg(self) -> float:
        """[deg] RMS bound of the rotation-error angle."""
        return math.degrees(self.rot_rms_rad)


# --------------------------------------------------------------------------------------
# input checks
# --------------------------------------------------------------------------------------


def _check_camera(focal_px, baseline_m, pixel_sigma_px) -> tuple[float, float, float]:
    f, b, s = float(focal_px), float(baseline_m), float(pixel_sigma_px)
    for name, val in (("focal_px", f), ("baseline_m", b), ("pixel_sigma_px", s)):
        if not (math.isfinite(val) and val > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {val}")
    return f, b, s


def _check_motion(sigma, r_c, lead: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    sig = np.asarray(sigma, dtype=float)
    rc = np.asarray(r_c, dtype=float)
    if sig.shape != lead + (3,) or rc.shape != lead + (3,):
        raise ValueError(f"sigma and r_c must have shape {lead + (3,)}, got {sig.shape}, {rc.shape}")
    if not (np.all(np.isfinite(sig)) and np.all(np.isfinite(rc))):
        raise ValueError("sigma and r_c must be finite")
    return sig, rc


# --------------------------------------------------------------------------------------
# projection and its Jacobian
# --------------------------------------------------------------------------------------


def _project(q, f, b, cx, cy) -> np.ndarray:
    """(..., 3) points in C -> (..., 3) pixels (u_L, v_L, u_R)."""
    x, y, z = q[..., 0], q[..., 1], q[..., 2]
    return np.stack([cx + f * y / x, cy + f * z / x, cx + f * (y - b) / x], axis=-1)


def _projection_jacobian(q, f, b) -> np.ndarray:
    """d(u_L, v_L, u_R)/d(x, y, z): (..., 3) -> (..., 3, 3). Independent of cx, cy."""
    x, y, z = q[..., 0], q[..., 1], q[..., 2]
    fx = f / x
    H = np.zeros(q.shape[:-1] + (3, 3))
    H[..., 0, 0] = -fx * y / x
    H[..., 0, 1] = fx
    H[..., 1, 0] = -fx * z / x
    H[..., 1, 2] = fx
    H[..., 2, 0] = -fx * (y - b) / x
    H[..., 2, 1] = fx
    return H


def predict_measurements(p_t_C, sigma, r_c, focal_px, baseline_m, cx=0.0, cy=0.0) -> np.ndarray:
    """Noise-free pixels (N, 6): [u_L, v_L, u_R] at t then at t+1, for landmarks p_t_C (N, 3)."""
    p = np.asarray(p_t_C, dtype=float)
    sig, rc = _check_motion(sigma, r_c, ())
    A = mrp_to_dcm(sig)
    q = (p - rc) @ A.T
    return np.concatenate([_project(p, focal_px, baseline_m, cx, cy),
                           _project(q, focal_px, baseline_m, cx, cy)], axis=-1)


def _blocks(p, sig, rc, f, b):
    """Per-landmark Jacobian blocks for pairs (P, N).

    Returns H0 (P,N,3,3) = d(pixels at t)/dp_i, G (P,N,3,6) = d(pixels at t+1)/d[δθ, r_c],
    K (P,N,3,3) = d(pixels at t+1)/dp_i. With A = exp(−[δθ×])A_true, q = A(p − r_c):
    dq/dδθ = [q×], dq/dr_c = −A, dq/dp = A.
    """
    A = mrp_to_dcm(sig)  # (P,3,3)
    q = np.einsum("pij,pnj->pni", A, p - rc[:, None, :])  # (P,N,3)
    H0 = _projection_jacobian(p, f, b)
    H1 = _projection_jacobian(q, f, b)
    K = H1 @ A[:, None]  # (P,N,3,3)
    G = np.concatenate([H1 @ skew(q), -K], axis=-1)  # (P,N,3,6)
    return H0, G, K, q


def measurement_jacobian(p_t_C, sigma, r_c, focal_px, baseline_m) -> np.ndarray:
    """Dense Jacobian (6N, 6+3N) of all pixels w.r.t. [δθ, r_c, p_1 … p_N] (analytic).

    Rows: landmark-major, [u_L, v_L, u_R](t), [u_L, v_L, u_R](t+1) per landmark. For tests and
    small N; the bound itself never forms this matrix.
    """
    p = np.asarray(p_t_C, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"p_t_C must have shape (N, 3), got {p.shape}")
    sig, rc = _check_motion(sigma, r_c, ())
    n = p.shape[0]
    H0, G, K, _ = _blocks(p[None], sig[None], rc[None], float(focal_px), float(baseline_m))
    J = np.zeros((6 * n, 6 + 3 * n))
    for i in range(n):
        J[6 * i:6 * i + 3, 6 + 3 * i:9 + 3 * i] = H0[0, i]
        J[6 * i + 3:6 * i + 6, :6] = G[0, i]
        J[6 * i + 3:6 * i + 6, 6 + 3 * i:9 + 3 * i] = K[0, i]
    return J


# --------------------------------------------------------------------------------------
# the bound
# --------------------------------------------------------------------------------------


def _reduced_fisher(p, valid, sig, rc, f, b) -> np.ndarray:
    """Schur complement of the landmark blocks, S (P,6,6), in units of 1/σ_px² = 1.

    Per landmark: M = GᵀG, C = GᵀK, L = H0ᵀH0 + KᵀK; S = Σ_valid (M − C L⁻¹ Cᵀ).
    """
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        H0, G, K, q = _blocks(p, sig, rc, f, b)
    if np.any(valid & ~((p[..., 0] > 0.0) & (q[..., 0] > 0.0))):
        raise ValueError("every landmark must be in front of the camera (x > 0) at t and t+1")
    # ignored rows contribute nothing: G = K = 0, H0 = I (so L = I stays invertible)
    vm = valid[..., None, None]
    H0 = np.where(vm, H0, np.eye(3))
    G = np.where(vm, G, 0.0)
    K = np.where(vm, K, 0.0)
    Gt = np.swapaxes(G, -1, -2)
    M = Gt @ G  # (P,N,6,6)
    C = Gt @ K  # (P,N,6,3)
    L = np.swapaxes(H0, -1, -2) @ H0 + np.swapaxes(K, -1, -2) @ K  # (P,N,3,3)
    X = np.linalg.solve(L, np.swapaxes(C, -1, -2))  # L⁻¹Cᵀ (P,N,3,6)
    S_i = M - C @ X
    S = S_i.sum(axis=1)
    return 0.5 * (S + np.swapaxes(S, -1, -2))


def _invert_info(S) -> tuple[np.ndarray, np.ndarray]:
    """Invert (P,6,6) information matrices; unobservable ones give +inf covariance.

    Returns cov (P,6,6) and ok (P,) bool. The check is done on the diagonally scaled matrix
    (unit-free), so the threshold does not depend on rad vs m.
    """
    d = np.sqrt(np.clip(np.einsum("pii->pi", S), 0.0, None))
    good_diag = np.all(d > 0.0, axis=-1)
    dinv = np.where(d > 0.0, 1.0 / np.where(d > 0.0, d, 1.0), 0.0)
    Sn = S * dinv[:, :, None] * dinv[:, None, :]
    w, V = np.linalg.eigh(Sn)
    ok = good_diag & (w[:, 0] > _REL_EIG_MIN * w[:, -1])
    winv = np.where(ok[:, None], 1.0 / np.where(ok[:, None], w, 1.0), 0.0)
    covn = (V * winv[:, None, :]) @ np.swapaxes(V, -1, -2)
    cov = covn * dinv[:, :, None] * dinv[:, None, :]
    cov[~ok] = np.inf
    return cov, ok


def frame_pair_crb(p_t_C, sigma, r_c, focal_px, baseline_m, pixel_sigma_px, cx=0.0, cy=0.0) -> CrbResult:
    """CRB of the motion [δθ, r_c] of one frame pair.

    p_t_C (N,3) [m]: true inlier landmark positions in C at t; sigma (3,): true MRP of A;
    r_c (3,) [m]: true offset; focal_px [px]; baseline_m [m]; pixel_sigma_px [px].
    cx, cy [px] are accepted for API symmetry: the bound does not depend on them.
    Raises ValueError for bad shapes, non-finite values, landmarks with x <= 0, or N < 3.
    A geometrically unobservable set (e.g. collinear landmarks) returns infinite covariances.
    """
    f, b, s = _check_camera(focal_px, baseline_m, pixel_sigma_px)
    p = np.asarray(p_t_C, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"p_t_C must have shape (N, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("p_t_C must be finite")
    if p.shape[0] < 3:
        raise ValueError(f"the motion needs at least 3 landmarks, got {p.shape[0]}")
    sig, rc = _check_motion(sigma, r_c, ())
    S = _reduced_fisher(p[None], np.ones((1, p.shape[0]), bool), sig[None], rc[None], f, b)
    cov, _ = _invert_info(S)
    cov = cov[0] * s * s
    cov_rot, cov_rc = cov[:3, :3].copy(), cov[3:, 3:].copy()
    return CrbResult(
        cov_rot=cov_rot,
        cov_rc=cov_rc,
        cov=cov,
        rot_rms_rad=float(math.sqrt(np.trace(cov_rot))),
        rc_rms_m=float(math.sqrt(np.trace(cov_rc))),
        fisher=S[0] / (s * s),
        n_landmarks=int(p.shape[0]),
    )


def frame_pair_crb_batch(p_t_C, sigma, r_c, focal_px, baseline_m, pixel_sigma_px, cx=0.0, cy=0.0,
                         *, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """RMS bounds for P frame pairs at once.

    p_t_C (P, Nmax, 3) [m] with rows containing NaN ignored (padding / outliers); sigma (P,3);
    r_c (P,3) [m]. Returns (rot_rms_rad (P,), rc_rms_m (P,)); +inf for a pair whose motion is
    unobservable (fewer than 3 usable landmarks, collinear landmarks).
    """
    f, b, s = _check_camera(focal_px, baseline_m, pixel_sigma_px)
    p = np.asarray(p_t_C, dtype=float)
    if p.ndim != 3 or p.shape[2] != 3:
        raise ValueError(f"p_t_C must have shape (P, Nmax, 3), got {p.shape}")
    n_pairs = p.shape[0]
    sig, rc = _check_motion(sigma, r_c, (n_pairs,))
    valid = np.all(np.isfinite(p), axis=-1)
    p = np.where(valid[..., None], p, 1.0)  # ignored rows: any finite value, masked below
    rot = np.empty(n_pairs)
    trans = np.empty(n_pairs)
    step = max(1, int(chunk))
    for lo in range(0, n_pairs, step):
        sl = slice(lo, min(n_pairs, lo + step))
        v = valid[sl]
        pc = p[sl]
        S = _reduced_fisher(pc, v, sig[sl], rc[sl], f, b)
        cov, ok = _invert_info(S)
        ok &= v.sum(axis=1) >= 3
        tr_rot = np.einsum("pii->p", cov[:, :3, :3]) * s * s
        tr_rc = np.einsum("pii->p", cov[:, 3:, 3:]) * s * s
        rot[sl] = np.where(ok, np.sqrt(np.abs(tr_rot)), np.inf)
        trans[sl] = np.where(ok, np.sqrt(np.abs(tr_rc)), np.inf)
    return rot, trans
