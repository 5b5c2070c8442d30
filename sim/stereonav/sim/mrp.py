"""Vectorised modified Rodrigues parameter (MRP) utilities.

Conventions (DESIGN.md section 3), identical to Basilisk's ``RigidBodyKinematics``:

* ``mrp_to_dcm(sigma_BN)`` is the *passive* direction cosine matrix [BN]: it maps
  N components of a vector to B components, ``v_B = C @ v_N``. This is the matrix
  A(sigma) of paper 000 eq 12 and Basilisk ``MRP2C``.
* ``mrp_compose(s1, s2)`` gives the MRP of the successive rotation "first s1, then s2":
  ``mrp_to_dcm(mrp_compose(s1, s2)) == mrp_to_dcm(s2) @ mrp_to_dcm(s1)`` (Basilisk ``addMRP``).
* Quaternions are scalar-first Euler parameters (beta0, beta1, beta2, beta3) of the same
  passive DCM (Basilisk ``EP``).
* Results are returned as the *short* set, |sigma| <= 1 (principal angle <= 180 deg).

Relation to scipy: ``Rotation.from_mrp(sigma).as_matrix()`` is the *active* rotation matrix,
i.e. the transpose of ``mrp_to_dcm(sigma)``; scipy's MRP vector is the same vector as ours.

All functions accept arrays of shape (..., 3) (quaternions (..., 4), DCMs (..., 3, 3)) and
broadcast over the leading dimensions. Reference: Schaub & Junkins, *Analytical Mechanics
of Space Systems*, sections 3.5-3.7 (cited below as S&J).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "skew",
    "mrp_to_dcm",
    "dcm_to_mrp",
    "mrp_shadow",
    "mrp_short",
    "mrp_compose",
    "mrp_bmat",
    "principal_angle",
    "quat_to_mrp",
    "mrp_to_quat",
    "dcm_to_quat",
]

# Below this |denominator| the composition formula is re-evaluated with the shadow set of
# the second MRP (Basilisk addMRP uses the same threshold).
_COMPOSE_DEN_MIN = 0.1


def _as_vec3(x, name: str) -> np.ndarray:
    """Return ``x`` as a float64 array with a trailing axis of length 3 (ValueError otherwise)."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


def _as_mat33(x, name: str) -> np.ndarray:
    """Return ``x`` as a float64 array with trailing shape (3, 3) (ValueError otherwise)."""
    a = np.asarray(x, dtype=float)
    if a.ndim < 2 or a.shape[-2:] != (3, 3):
        raise ValueError(f"{name} must have shape (..., 3, 3), got {a.shape}")
    return a


def skew(v) -> np.ndarray:
    """Cross-product matrix [v x] so that ``skew(a) @ b == cross(a, b)`` (S&J eq 3.31)."""
    v = _as_vec3(v, "v")
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out


def mrp_to_dcm(sigma) -> np.ndarray:
    """Passive DCM of an MRP, paper 000 eq 12 / S&J eq 3.154 / Basilisk ``MRP2C``.

    C = I + (8 [s x]^2 - 4 (1 - s^T s) [s x]) / (1 + s^T s)^2.

    Valid for any MRP (short or long set). ``sigma`` (..., 3) -> (..., 3, 3).
    """
    s = _as_vec3(sigma, "sigma")
    sx = skew(s)
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    eye = np.broadcast_to(np.eye(3), sx.shape)
    return eye + (8.0 * sx @ sx - 4.0 * (1.0 - s2) * sx) / (1.0 + s2) ** 2


def dcm_to_quat(C) -> np.ndarray:
    """Scalar-first Euler parameters (beta0 >= 0) of a passive DCM, Shepperd's method.

    S&J eqs 3.94-3.95 (Basilisk ``C2EP``): the largest of beta_i^2 is computed from the
    trace/diagonal and the others from the off-diagonal sums, which is robust for every
    rotation. ``C`` (..., 3, 3) -> (..., 4), unit norm, beta0 >= 0.
    """
    C = _as_mat33(C, "C")
    tr = np.trace(C, axis1=-2, axis2=-1)
    d = np.stack([tr, C[..., 0, 0], C[..., 1, 1], C[..., 2, 2]], axis=-1)
    b2 = np.stack(
        [
            (1.0 + tr) / 4.0,
            (1.0 + 2.0 * d[..., 1] - tr) / 4.0,
            (1.0 + 2.0 * d[..., 2] - tr) / 4.0,
            (1.0 + 2.0 * d[..., 3] - tr) / 4.0,
        ],
        axis=-1,
    )
    # Off-diagonal combinations (S&J eq 3.95) for the passive DCM:
    # b0 b1 = (C23 - C32)/4, b0 b2 = (C31 - C13)/4, b0 b3 = (C12 - C21)/4,
    # b2 b3 = (C23 + C32)/4, b3 b1 = (C31 + C13)/4, b1 b2 = (C12 + C21)/4.
    p01 = (C[..., 1, 2] - C[..., 2, 1]) / 4.0
    p02 = (C[..., 2, 0] - C[..., 0, 2]) / 4.0
    p03 = (C[..., 0, 1] - C[..., 1, 0]) / 4.0
    p23 = (C[..., 1, 2] + C[..., 2, 1]) / 4.0
    p31 = (C[..., 2, 0] + C[..., 0, 2]) / 4.0
    p12 = (C[..., 0, 1] + C[..., 1, 0]) / 4.0
    k = np.argmax(b2, axis=-1)
    bk = np.sqrt(np.maximum(np.take_along_axis(b2, k[..., None], axis=-1)[..., 0], 0.0))
    q = np.empty(C.shape[:-2] + (4,))
    cand = [
        np.stack([bk, p01 / bk, p02 / bk, p03 / bk], axis=-1),
        np.stack([p01 / bk, bk, p12 / bk, p31 / bk], axis=-1),
        np.stack([p02 / bk, p12 / bk, bk, p23 / bk], axis=-1),
        np.stack([p03 / bk, p31 / bk, p23 / bk, bk], axis=-1),
    ]
    for i in range(4):
        mask = k == i
        q[mask] = cand[i][mask]
    q *= np.where(q[..., :1] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_to_mrp(q) -> np.ndarray:
    """MRP (short set) of scalar-first Euler parameters, S&J eq 3.135: s = beta_v / (1 + beta0).

    The quaternion is normalised first, and flipped to beta0 >= 0 so that |s| <= 1.
    ``q`` (..., 4) -> (..., 3).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 4:
        raise ValueError(f"q must have shape (..., 4), got {q.shape}")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError("q must be non-zero")
    q = q / n
    q = q * np.where(q[..., :1] < 0.0, -1.0, 1.0)
    return q[..., 1:] / (1.0 + q[..., :1])


def mrp_to_quat(sigma) -> np.ndarray:
    """Scalar-first Euler parameters of an MRP, S&J eq 3.139.

    beta0 = (1 - s^T s)/(1 + s^T s), beta_v = 2 s/(1 + s^T s). beta0 >= 0 for the short set.
    ``sigma`` (..., 3) -> (..., 4).
    """
    s = _as_vec3(sigma, "sigma")
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    return np.concatenate([(1.0 - s2) / (1.0 + s2), 2.0 * s / (1.0 + s2)], axis=-1)


def dcm_to_mrp(C) -> np.ndarray:
    """Short-set MRP (|s| <= 1) of a passive DCM (inverse of ``mrp_to_dcm``; Basilisk ``C2MRP``).

    Computed through Shepperd's quaternion (``dcm_to_quat``) and S&J eq 3.135.
    ``C`` (..., 3, 3) -> (..., 3).
    """
    return quat_to_mrp(dcm_to_quat(C))


def mrp_shadow(sigma) -> np.ndarray:
    """Shadow MRP set s^S = -s / (s^T s), S&J eq 3.148 (same attitude, other set).

    Raises ValueError for the zero MRP, whose shadow is at infinity.
    """
    s = _as_vec3(sigma, "sigma")
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    if np.any(s2 == 0.0):
        raise ValueError("the shadow set of the zero MRP is at infinity")
    return -s / s2


def mrp_short(sigma) -> np.ndarray:
    """Map each MRP to the short set: the shadow (S&J eq 3.148) wherever |s| > 1."""
    s = _as_vec3(sigma, "sigma")
    s2 = np.sum(s * s, axis=-1, keepdims=True)
    return np.where(s2 > 1.0, -s / np.where(s2 > 1.0, s2, 1.0), s)


def mrp_compose(s1, s2) -> np.ndarray:
    """MRP of rotation s1 followed by s2 (S&J eq 3.152, Basilisk ``addMRP``), short set.

    C(result) = C(s2) @ C(s1), e.g. ``sigma_BN = mrp_compose(sigma_RN, sigma_BR)``.

        s = [(1 - |s1|^2) s2 + (1 - |s2|^2) s1 - 2 s2 x s1] / (1 + |s1|^2 |s2|^2 - 2 s1 . s2)

    Where the denominator is small (|den| < 0.1) the formula is re-evaluated with the shadow
    set of s2, which represents the same rotation; this avoids the 360 deg singularity.
    """
    a = _as_vec3(s1, "s1")
    b = _as_vec3(s2, "s2")
    a, b = np.broadcast_arrays(a, b)

    def _formula(x, y):
        x2 = np.sum(x * x, axis=-1, keepdims=True)
        y2 = np.sum(y * y, axis=-1, keepdims=True)
        den = 1.0 + x2 * y2 - 2.0 * np.sum(x * y, axis=-1, keepdims=True)
        num = (1.0 - x2) * y + (1.0 - y2) * x - 2.0 * np.cross(y, x)
        return num, den

    num, den = _formula(a, b)
    small = np.abs(den) < _COMPOSE_DEN_MIN
    if np.any(small):
        b2 = np.sum(b * b, axis=-1, keepdims=True)
        b_sh = -b / np.where(b2 > 0.0, b2, 1.0)
        num_s, den_s = _formula(a, b_sh)
        num = np.where(small, num_s, num)
        den = np.where(small, den_s, den)
    return mrp_short(num / den)


def mrp_bmat(sigma) -> np.ndarray:
    """B(s) of the MRP kinematics ds/dt = 1/4 B(s) omega_BN_B (S&J eq 3.163, Basilisk ``BmatMRP``).

    B = (1 - s^T s) I + 2 [s x] + 2 s s^T. ``sigma`` (..., 3) -> (..., 3, 3).
    """
    s = _as_vec3(sigma, "sigma")
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    eye = np.broadcast_to(np.eye(3), s.shape[:-1] + (3, 3))
    return (1.0 - s2) * eye + 2.0 * skew(s) + 2.0 * s[..., :, None] * s[..., None, :]


def principal_angle(sigma) -> np.ndarray:
    """Principal rotation angle Phi = 4 atan|s| of the short set, in [0, pi] rad (S&J eq 3.140)."""
    s = mrp_short(sigma)
    return 4.0 * np.arctan(np.linalg.norm(s, axis=-1))
