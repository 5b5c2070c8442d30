"""Tests of stereonav.crb, the per-frame-pair Cramér–Rao bound, against independent references.

* the analytic Jacobian vs central finite differences of an independent projection model
  (scipy Rotation for the DCM, the rotation perturbation applied as a matrix exponential);
* the Schur-complement bound vs the motion block of the inverse of the full Fisher matrix;
* exact invariances of the model: σ_px scaling, (f, σ_px) scaling, scaling of the whole geometry
  (landmarks, r_c, baseline), principal point;
* a Monte Carlo of a full two-frame bundle adjustment (scipy least_squares over the MRP, r_c and
  all landmarks, with finite-difference Jacobians): its error covariance must match the bound,
  scored exactly as the module docstring defines the errors;
* the debris reference numbers of DESIGN.md section 6 (range scaling and the r_c/rotation
  coupling; see test_debris_reference_numbers for the absolute level).
Run from the repository root: PYTHONPATH=sim python -m pytest tests/python/test_crb.py -q
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from stereonav.crb import (
    frame_pair_crb,
    frame_pair_crb_batch,
    measurement_jacobian,
    predict_measurements,
)

F_PX = 6909.0  # [px] debris preset: f = 38 mm, 5.5 um pixels
BASE_M = 0.3  # [m]
SIG_PX = 0.1  # [px]
CYL_L, CYL_R = 0.6, 0.115  # [m] debris cylinder, axis along body x
OMEGA_T = np.radians([0.0, 4.0, 4.0])  # [rad/s] body rate
V_C = np.array([-0.41, -0.01, -0.02])  # [m/s] centroid velocity in C
DT = 0.1  # [s]


# --------------------------------------------------------------------------------------
# independent references
# --------------------------------------------------------------------------------------


def dcm_passive(sigma):
    """A(σ) from scipy (as_matrix() is the active matrix: transpose it)."""
    return Rotation.from_mrp(sigma).as_matrix().T


def project_ref(q, f=F_PX, b=BASE_M, cx=0.0, cy=0.0):
    x, y, z = q[:, 0], q[:, 1], q[:, 2]
    return np.column_stack([cx + f * y / x, cy + f * z / x, cx + f * (y - b) / x])


def debris_landmarks(n, rng, centre_C, dcm_CT, visible_only=True):
    """n points uniform by area on the cylinder surface (body frame T, axis x), placed at
    centre_C with attitude dcm_CT (columns: body axes in C); with visible_only keep only those
    whose outward normal faces the camera (n·(0 − p) > 0)."""
    out = np.empty((0, 3))
    a_lat, a_cap = 2 * np.pi * CYL_R * CYL_L, np.pi * CYL_R**2
    while len(out) < n:
        m = 4 * n
        k = rng.choice(3, size=m, p=np.array([a_lat, a_cap, a_cap]) / (a_lat + 2 * a_cap))
        phi = rng.uniform(0, 2 * np.pi, m)
        xs = rng.uniform(-CYL_L / 2, CYL_L / 2, m)
        rr = CYL_R * np.sqrt(rng.uniform(0, 1, m))
        lat = k == 0
        x_cap = np.where(k == 1, CYL_L / 2, -CYL_L / 2)
        p_T = np.where(lat[:, None], np.column_stack([xs, CYL_R * np.cos(phi), CYL_R * np.sin(phi)]),
                       np.column_stack([x_cap, rr * np.cos(phi), rr * np.sin(phi)]))
        n_T = np.where(lat[:, None], np.column_stack([0 * xs, np.cos(phi), np.sin(phi)]),
                       np.column_stack([np.sign(x_cap), 0 * xs, 0 * xs]))
        p_C = centre_C + p_T @ dcm_CT.T
        keep = np.einsum("ij,ij->i", n_T @ dcm_CT.T, -p_C) > 0 if visible_only else np.ones(m, bool)
        out = np.vstack([out, p_C[keep]])
    return out[:n]


def debris_pair(seed, range_m, n=60, direction=(1.0, 0.0, 0.0), visible_only=True):
    """A debris frame pair: random attitude, centroid at range_m along `direction`, the body
    spinning about its centroid at OMEGA_T and the centroid moving at V_C for DT.
    Rigid motion p' = R(p − c) + c'  ->  A = R, r_c = c − Rᵀc'."""
    rng = np.random.default_rng(seed)
    d = np.asarray(direction, float)
    c = range_m * d / np.linalg.norm(d)
    dcm_CT = Rotation.random(random_state=rng).as_matrix()
    p = debris_landmarks(n, rng, c, dcm_CT, visible_only)
    R = Rotation.from_rotvec(dcm_CT @ OMEGA_T * DT).as_matrix()
    sigma = Rotation.from_matrix(R.T).as_mrp()  # passive A(σ) = R
    r_c = c - R.T @ (c + V_C * DT)
    return p, sigma, r_c


# --------------------------------------------------------------------------------------
# Jacobian and Schur complement
# --------------------------------------------------------------------------------------


def _stacked_pixels(theta, sigma0, n, f=F_PX, b=BASE_M):
    """Pixels (6N,) for θ = [δθ, r_c, p_1..p_N], with A = exp(−[δθ×])·A(σ0)."""
    A = Rotation.from_rotvec(theta[:3]).as_matrix().T @ dcm_passive(sigma0)
    P = theta[6:].reshape(n, 3)
    q = (P - theta[3:6]) @ A.T
    return np.column_stack([project_ref(P, f, b), project_ref(q, f, b)]).ravel()


def test_predict_measurements_matches_reference_projection():
    p, s, rc = debris_pair(1, 12.0, n=15)
    z = predict_measurements(p, s, rc, F_PX, BASE_M, cx=640.0, cy=-3.0)
    A = dcm_passive(s)
    ref = np.column_stack([project_ref(p, cx=640.0, cy=-3.0), project_ref((p - rc) @ A.T, cx=640.0, cy=-3.0)])
    np.testing.assert_allclose(z, ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("range_m", [3.0, 20.0, 80.0])
def test_jacobian_matches_central_differences(range_m):
    n = 7
    p, s, rc = debris_pair(2, range_m, n=n)
    s = s + np.array([0.05, -0.03, 0.02])  # a larger, generic rotation as well
    J = measurement_jacobian(p, s, rc, F_PX, BASE_M)
    theta0 = np.concatenate([np.zeros(3), rc, p.ravel()])
    Jn = np.empty_like(J)
    for k in range(theta0.size):
        h = 1e-6 * max(1.0, abs(theta0[k]))
        e = np.zeros_like(theta0)
        e[k] = h
        Jn[:, k] = (_stacked_pixels(theta0 + e, s, n) - _stacked_pixels(theta0 - e, s, n)) / (2 * h)
    assert np.max(np.abs(J - Jn)) < 1e-6 * np.max(np.abs(J))


@pytest.mark.parametrize("range_m", [5.0, 20.0, 80.0])
def test_schur_complement_equals_full_inverse(range_m):
    p, s, rc = debris_pair(3, range_m, n=25)
    J = measurement_jacobian(p, s, rc, F_PX, BASE_M)
    full = np.linalg.inv(J.T @ J / SIG_PX**2)[:6, :6]
    res = frame_pair_crb(p, s, rc, F_PX, BASE_M, SIG_PX)
    np.testing.assert_allclose(res.cov, full, rtol=1e-6, atol=1e-9 * np.max(np.abs(full)))
    np.testing.assert_allclose(res.cov_rot, full[:3, :3], rtol=1e-6, atol=1e-9 * np.max(np.abs(full[:3, :3])))
    assert res.rot_rms_rad == pytest.approx(math.sqrt(np.trace(full[:3, :3])), rel=1e-6)
    assert res.rc_rms_m == pytest.approx(math.sqrt(np.trace(full[3:, 3:])), rel=1e-6)
    assert res.rot_rms_deg == pytest.approx(math.degrees(res.rot_rms_rad))
    assert res.n_landmarks == 25


# --------------------------------------------------------------------------------------
# exact properties of the model
# --------------------------------------------------------------------------------------


def test_scaling_laws_and_principal_point_invariance():
    p, s, rc = debris_pair(4, 30.0, n=40)
    ref = frame_pair_crb(p, s, rc, F_PX, BASE_M, SIG_PX)
    # the bound is linear in the pixel noise
    two = frame_pair_crb(p, s, rc, F_PX, BASE_M, 2 * SIG_PX)
    assert two.rot_rms_rad == pytest.approx(2 * ref.rot_rms_rad, rel=1e-9)
    assert two.rc_rms_m == pytest.approx(2 * ref.rc_rms_m, rel=1e-9)
    # only the angular noise σ_px/f matters
    fs = frame_pair_crb(p, s, rc, 3 * F_PX, BASE_M, 3 * SIG_PX)
    np.testing.assert_allclose(fs.cov, ref.cov, rtol=1e-7, atol=1e-12 * np.max(np.abs(ref.cov)))
    # scaling all lengths (landmarks, r_c, baseline) by k leaves every pixel unchanged:
    # the rotation bound is invariant, the r_c bound scales by k
    k = 2.5
    sc = frame_pair_crb(k * p, s, k * rc, F_PX, k * BASE_M, SIG_PX)
    assert sc.rot_rms_rad == pytest.approx(ref.rot_rms_rad, rel=1e-7)
    assert sc.rc_rms_m == pytest.approx(k * ref.rc_rms_m, rel=1e-7)
    # principal point
    pp = frame_pair_crb(p, s, rc, F_PX, BASE_M, SIG_PX, cx=1023.5, cy=767.5)
    np.testing.assert_array_equal(pp.cov, ref.cov)
    # more landmarks: repeating the same set twice halves the information's inverse
    dbl = frame_pair_crb(np.vstack([p, p]), s, rc, F_PX, BASE_M, SIG_PX)
    np.testing.assert_allclose(dbl.cov, ref.cov / 2, rtol=1e-7, atol=1e-12 * np.max(np.abs(ref.cov)))


def test_degenerate_and_invalid_inputs():
    p, s, rc = debris_pair(5, 10.0, n=10)
    with pytest.raises(ValueError):
        frame_pair_crb(p[:2], s, rc, F_PX, BASE_M, SIG_PX)
    with pytest.raises(ValueError):
        frame_pair_crb(p * np.array([-1.0, 1, 1]), s, rc, F_PX, BASE_M, SIG_PX)  # behind the camera
    with pytest.raises(ValueError):
        frame_pair_crb(p, s, rc, F_PX, BASE_M, 0.0)
    with pytest.raises(ValueError):
        frame_pair_crb(p[:, :2], s, rc, F_PX, BASE_M, SIG_PX)
    # collinear landmarks: the rotation about their line is unobservable
    line = np.array([10.0, 0.0, 0.0]) + np.linspace(-0.3, 0.3, 8)[:, None] * np.array([0.2, 1.0, 0.5])
    res = frame_pair_crb(line, s, rc, F_PX, BASE_M, SIG_PX)
    assert math.isinf(res.rot_rms_rad) and math.isinf(res.rc_rms_m)


def test_batch_matches_single_calls_and_ignores_nan_rows():
    rng = np.random.default_rng(7)
    ranges = [5.0, 12.0, 40.0, 80.0, 20.0]
    n_max = 60
    P = np.full((len(ranges) + 1, n_max, 3), np.nan)
    S = np.zeros((len(ranges) + 1, 3))
    RC = np.zeros((len(ranges) + 1, 3))
    expect = []
    for j, r in enumerate(ranges):
        n = int(rng.integers(5, n_max + 1))
        p, s, rc = debris_pair(10 + j, r, n=n)
        rows = rng.permutation(n_max)[:n]  # inliers scattered among NaN rows
        P[j, rows] = p
        S[j], RC[j] = s, rc
        res = frame_pair_crb(p, s, rc, F_PX, BASE_M, SIG_PX)
        expect.append((res.rot_rms_rad, res.rc_rms_m))
    P[-1, :2] = P[0, :2]  # last pair: only 2 valid landmarks -> unobservable
    S[-1], RC[-1] = S[0], RC[0]
    rot, trans = frame_pair_crb_batch(P, S, RC, F_PX, BASE_M, SIG_PX, chunk=2)
    np.testing.assert_allclose(np.column_stack([rot[:-1], trans[:-1]]), np.array(expect), rtol=1e-9)
    assert np.isinf(rot[-1]) and np.isinf(trans[-1])
    with pytest.raises(ValueError):
        frame_pair_crb_batch(P[:, :, :2], S, RC, F_PX, BASE_M, SIG_PX)


def test_speed_single_call_60_landmarks():
    p, s, rc = debris_pair(6, 80.0, n=60)
    frame_pair_crb(p, s, rc, F_PX, BASE_M, SIG_PX)
    t = []
    for _ in range(30):
        t0 = time.perf_counter()
        frame_pair_crb(p, s, rc, F_PX, BASE_M, SIG_PX)
        t.append(time.perf_counter() - t0)
    assert np.median(t) < 5e-3


# --------------------------------------------------------------------------------------
# Monte Carlo: a two-frame bundle adjustment attains the bound at short range
# --------------------------------------------------------------------------------------


def _bundle_adjustment_errors(p, s, rc, trials, seed):
    """Errors [δθ, Δr_c] (trials, 6) of the ML estimate (least squares over MRP, r_c, landmarks,
    started at truth), plus the principal angle of A_est·A_trueᵀ."""
    n = len(p)

    def model(x):
        A = dcm_passive(x[:3])
        P = x[6:].reshape(n, 3)
        return np.column_stack([project_ref(P), project_ref((P - x[3:6]) @ A.T)]).ravel()

    x0 = np.concatenate([s, rc, p.ravel()])
    z0 = model(x0)
    A0 = dcm_passive(s)
    rng = np.random.default_rng(seed)
    err = np.empty((trials, 6))
    ang = np.empty(trials)
    for k in range(trials):
        z = z0 + SIG_PX * rng.standard_normal(z0.shape)
        sol = least_squares(lambda x: (model(x) - z) / SIG_PX, x0, method="lm", x_scale="jac",
                            xtol=1e-10, ftol=1e-12)
        assert sol.success
        E = dcm_passive(sol.x[:3]) @ A0.T  # = exp(−[δθ×]) (passive) -> active rotvec is δθ
        err[k, :3] = Rotation.from_matrix(E.T).as_rotvec()
        err[k, 3:] = sol.x[3:6] - rc
        ang[k] = math.acos(np.clip((np.trace(E) - 1.0) / 2.0, -1.0, 1.0))
    return err, ang


@pytest.mark.parametrize("range_m,n,seed", [(5.0, 8, 0), (10.0, 10, 0)])
def test_bundle_adjustment_attains_the_bound(range_m, n, seed):
    p, s, rc = debris_pair(seed, range_m, n=n)
    crb = frame_pair_crb(p, s, rc, F_PX, BASE_M, SIG_PX)
    err, ang = _bundle_adjustment_errors(p, s, rc, trials=200, seed=100 + seed)
    rot_rms = math.sqrt(np.mean(np.sum(err[:, :3] ** 2, axis=1)))
    rc_rms = math.sqrt(np.mean(np.sum(err[:, 3:] ** 2, axis=1)))
    ang_rms = math.sqrt(np.mean(ang**2))
    # the error angle as the Monte Carlo scores it (principal angle) is |δθ|
    np.testing.assert_allclose(ang, np.linalg.norm(err[:, :3], axis=1), rtol=1e-6)
    assert 0.85 < ang_rms / crb.rot_rms_rad < 1.15
    assert 0.85 < rc_rms / crb.rc_rms_m < 1.15
    # the full 6x6 covariance, including its rotation/translation correlation: mean NEES ≈ 6
    # (χ²₆ mean over 200 trials has a standard deviation of 0.245)
    nees = np.einsum("ki,ij,kj->k", err, np.linalg.inv(crb.cov), err)
    assert 5.1 < nees.mean() < 6.9
    assert rot_rms == pytest.approx(ang_rms, rel=1e-6)


# --------------------------------------------------------------------------------------
# DESIGN.md section 6 reference numbers
# --------------------------------------------------------------------------------------

DESIGN_REF = {80.0: (0.15, 0.19), 20.0: (0.025, 0.008)}  # [deg], [m]


def _median_bounds(range_m, layouts=12, **kw):
    out = []
    for seed in range(layouts):
        res = frame_pair_crb(*debris_pair(seed, range_m, **kw), F_PX, BASE_M, SIG_PX)
        out.append((res.rot_rms_deg, res.rc_rms_m))
    return np.median(np.array(out), axis=0)


def test_debris_reference_numbers():
    """60 visible-side landmarks, centroid on the boresight, random attitude (median of 12 layouts).

    What matches DESIGN §6: the r_c/rotation coupling (r_c bound ≈ rotation bound × range, as
    DESIGN's own numbers: 0.19 m / (0.15° · 80 m) = 0.91, 0.008 m / (0.025° · 20 m) = 0.92) and
    the range scaling from 80 m to 20 m (DESIGN: ×6.0 rotation, ×24 r_c).
    The absolute level is about 2.2× (80 m) and 2.6× (20 m) DESIGN's numbers for this layout;
    test_bundle_adjustment_attains_the_bound shows that an efficient estimator reaches this
    bound (so it is not loose). DESIGN's numbers are reproduced within ~20 % only by the per-axis
    RMS (÷√3) of landmarks spread over the whole surface, so this test pins only the factor band.
    """
    med = {r: _median_bounds(r) for r in DESIGN_REF}
    for r, (rot_ref, rc_ref) in DESIGN_REF.items():
        rot, rc = med[r]
        coupling = rc / (math.radians(rot) * r)
        assert coupling == pytest.approx(rc_ref / (math.radians(rot_ref) * r), rel=0.15)
        assert 1.0 < rot / rot_ref < 3.5
        assert 1.0 < rc / rc_ref < 3.5
    rot_scale = med[80.0][0] / med[20.0][0]
    rc_scale = med[80.0][1] / med[20.0][1]
    assert rot_scale == pytest.approx(DESIGN_REF[80.0][0] / DESIGN_REF[20.0][0], rel=0.25)
    assert rc_scale == pytest.approx(DESIGN_REF[80.0][1] / DESIGN_REF[20.0][1], rel=0.25)
    # the direction of the centroid hardly matters (r along (80, 20, 5) vs the boresight)
    off = _median_bounds(80.0, direction=(80.0, 20.0, 5.0))
    assert off[0] == pytest.approx(med[80.0][0], rel=0.25)
