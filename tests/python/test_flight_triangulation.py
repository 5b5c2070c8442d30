"""Triangulation (paper 000 eqs 2-9) against cv2.triangulatePoints, the fixed-point bound, bad inputs."""
import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import stereonav.flight as f

F, CX, CY, B = 6909.0, 1024.0, 1024.0, 0.3


def project_parallel(p):
    """Pinhole projection of DESIGN.md section 3 (left camera at 0, right at (0, B, 0))."""
    uL = CX + F * p[:, 1] / p[:, 0]
    vL = CY + F * p[:, 2] / p[:, 0]
    uR = CX + F * (p[:, 1] - B) / p[:, 0]
    return np.c_[uL, vL], np.c_[uR, vL]


# ICS (x boresight, y right, z down) -> OpenCV camera axes (x right, y down, z boresight).
ICS_TO_CV = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


def cv_triangulate(P1, P2, uv1, uv2):
    X = cv2.triangulatePoints(P1, P2, uv1.T.astype(np.float64), uv2.T.astype(np.float64))
    return (X[:3] / X[3]).T


def test_parallel_matches_opencv(rng):
    p = np.c_[rng.uniform(3, 200, 300), rng.uniform(-15, 15, 300), rng.uniform(-15, 15, 300)]
    uvl, uvr = project_parallel(p)
    uvl += rng.normal(0, 0.1, uvl.shape)
    uvr[:, 0] += rng.normal(0, 0.1, len(p))
    uvr[:, 1] = uvl[:, 1]
    cam = f.StereoCamera(F, CX, CY, B)
    pts, st = f.triangulate(cam, uvl, uvr)
    assert (st == 0).all()
    K = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1.0]])
    # OpenCV: points in the left camera's cv frame; right camera centre at +B along cv x.
    P1 = K @ np.c_[np.eye(3), np.zeros(3)]
    P2 = K @ np.c_[np.eye(3), [-B, 0, 0]]
    ref_cv = cv_triangulate(P1, P2, uvl, uvr)
    ref = ref_cv @ ICS_TO_CV  # cv -> ICS: p_ics = ICS_TO_CV.T @ p_cv
    np.testing.assert_allclose(pts, ref, rtol=1e-7, atol=1e-7)


def photo_camera_from_cv(R_cv, centre, fpx=F):
    """The paper's image orientation C of a camera whose OpenCV rotation (ICS -> cv camera) is R_cv.

    Ray direction in ICS: C (u', v', -f); in the cv camera frame the ray is (u', v', f), so
    C = R_cv^T diag(1, 1, -1).
    """
    C = R_cv.T @ np.diag([1.0, 1.0, -1.0])
    return f.PhotoCamera(C, fpx, CX, CY, centre)


def test_general_rig_matches_opencv(rng):
    """Non-parallel rig: converging cameras with arbitrary base vector, against OpenCV's DLT."""
    K = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1.0]])
    for trial in range(20):
        R1 = Rotation.from_rotvec(rng.normal(0, 0.05, 3)).as_matrix() @ ICS_TO_CV
        R2 = Rotation.from_rotvec(rng.normal(0, 0.05, 3)).as_matrix() @ ICS_TO_CV
        c1 = np.zeros(3)
        c2 = np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.2, 1.0), rng.uniform(-0.1, 0.1)])
        p = np.c_[rng.uniform(5, 60, 50), rng.uniform(-3, 3, 50), rng.uniform(-3, 3, 50)]
        P1 = K @ np.c_[R1, -R1 @ c1]
        P2 = K @ np.c_[R2, -R2 @ c2]
        uv1 = cv2.convertPointsFromHomogeneous((P1 @ np.c_[p, np.ones(50)].T).T).reshape(-1, 2)
        uv2 = cv2.convertPointsFromHomogeneous((P2 @ np.c_[p, np.ones(50)].T).T).reshape(-1, 2)
        pts, st = f.triangulate_general(photo_camera_from_cv(R1, c1), photo_camera_from_cv(R2, c2), uv1, uv2)
        assert (st == 0).all()
        np.testing.assert_allclose(pts, p, rtol=1e-8)
        # With pixel noise, both estimators land close together (the rays nearly intersect).
        n1, n2 = uv1 + rng.normal(0, 0.1, uv1.shape), uv2 + rng.normal(0, 0.1, uv2.shape)
        pts_n, _ = f.triangulate_general(photo_camera_from_cv(R1, c1), photo_camera_from_cv(R2, c2), n1, n2)
        ref = cv_triangulate(P1, P2, n1, n2)
        depth_sigma = p[:, 0] ** 2 * 0.15 / (F * np.linalg.norm(c2))
        assert np.all(np.linalg.norm(pts_n - ref, axis=1) < 3 * depth_sigma + 1e-6)


def test_image_orientation_matrix_paper_case():
    C = f.image_orientation_matrix(0.0, np.pi / 2, 0.0)
    np.testing.assert_allclose(C, [[0, 0, -1], [1, 0, 0], [0, 1, 0]], atol=1e-15)
    C = f.image_orientation_matrix(0.3, 1.2, -0.7)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-12)


def test_fixed_point_within_documented_bound(rng):
    """Over the working range of disparities, fixed vs double on the same quantised inputs."""
    cam = f.StereoCamera(F, CX, CY, B)
    q_cam = f.StereoCamera(round(F * 256) / 256, round(CX * 256) / 256, round(CY * 256) / 256,
                           round(B * 65536) / 65536)
    n = 5000
    disp = np.exp(rng.uniform(np.log(0.5), np.log(4096), n))
    uL = rng.uniform(-80000, 80000, n) + CX
    vL = rng.uniform(-80000, 80000, n) + CY
    uvl = np.round(np.c_[uL, vL] * 256) / 256
    uR = np.round((uvl[:, 0] - disp) * 256) / 256
    uvr = np.c_[uR, uvl[:, 1]]
    pf, sf = f.triangulate_fixed(cam, uvl, uvr)
    pd, sd = f.triangulate(q_cam, uvl, uvr)
    ok = (sf == 0) & (sd == 0)
    assert ok.mean() > 0.95
    # Rows that fail in fixed point only leave the Q15.16 range (|coordinate| > 32767 m).
    assert np.all(np.abs(pd[(sd == 0) & (sf != 0)]).max(axis=1) > 32767)
    c = np.c_[np.full(n, q_cam.focal_px), uvl[:, 0] - q_cam.cx, uvl[:, 1] - q_cam.cy]
    bq16 = round(B * 65536)
    bound = np.vectorize(lambda x: f.fixed_error_bound_m(x, bq16))(c)
    err = np.abs(pf - pd)
    assert np.all(err[ok] <= bound[ok])
    assert (err[ok] / bound[ok]).max() > 0.2  # the bound is tight enough to mean something
    # Against the unquantised double path the error is dominated by input rounding (1/512 px).
    pt, _ = f.triangulate(cam, uvl, uvr)
    rel = np.abs(pf[ok, 0] - pt[ok, 0]) / pt[ok, 0]
    assert np.median(rel) < 1e-4


def test_bad_inputs_give_statuses_not_silent_nans():
    cam = f.StereoCamera(F, CX, CY, B)
    uvl = np.array([[1100.0, 1000], [1100, 1000], [np.nan, 1000], [1100, np.inf], [1100.2, 1000]])
    uvr = np.array([[1090.0, 1000], [1110, 1000], [1000, 1000], [1090, 1000], [1100, 1000]])
    for fn in (f.triangulate, f.triangulate_fixed):
        pts, st = fn(cam, uvl, uvr)
        names = [f.status_name(int(s)) for s in st]
        assert names == ["ok", "non_positive_disparity", "non_finite", "non_finite", "out_of_range"]
        assert np.isfinite(pts[0]).all() and np.isnan(pts[1:]).all()
    with pytest.raises(ValueError, match="same number of rows"):
        f.triangulate(cam, uvl, uvr[:2])
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        f.triangulate(cam, uvl[:, :1], uvr)
    with pytest.raises(ValueError, match="StereoCamera"):
        f.StereoCamera(F, CX, CY, -0.3)
    with pytest.raises(ValueError, match="StereoCamera"):
        f.StereoCamera(np.nan, CX, CY, 0.3)


def test_unit_vector_cost_zero_at_truth(rng):
    sigma, r_c = np.array([0.01, -0.02, 0.005]), np.array([0.05, -0.02, 0.01])
    A = f.mrp_to_dcm(sigma)
    p_t = np.array([80.0, 20, 5]) + rng.uniform(-0.3, 0.3, (60, 3))
    p_t1 = (p_t - r_c) @ A.T
    assert f.unit_vector_cost(sigma, r_c, p_t, p_t1) < 1e-28
    m = p_t1 / np.linalg.norm(p_t1, axis=1, keepdims=True)
    d = p_t - (r_c + [0.01, 0, 0])
    pred = (d / np.linalg.norm(d, axis=1, keepdims=True)) @ A.T
    assert f.unit_vector_cost(sigma, r_c + [0.01, 0, 0], p_t, p_t1) == pytest.approx(
        np.mean(np.sum((m - pred) ** 2, axis=1)), rel=1e-10)
    with pytest.raises(ValueError, match="degenerate"):
        f.unit_vector_cost(sigma, p_t[0], p_t, p_t1)
