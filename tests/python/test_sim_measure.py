"""Tests of the measurement half of the simulator: camera, geometry, measurements, render.

References are independent of the code under test: OpenCV (projectPoints, triangulatePoints,
cornerSubPix), scipy's Rotation for the synthetic attitudes, analytic ray casting, and the
closed-form parallel-stereo triangulation written out here.
"""
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stereonav.sim.camera import StereoRig, dcm_cv_from_ics, in_fov, project, triangulate
from stereonav.sim.geometry import Cuboid, Cylinder, body_to_camera, shape_from_preset, visible
from stereonav.sim.measurements import (KIND_INLIER, KIND_PADDING, KIND_STEREO, KIND_TEMPORAL_RANDOM,
                                        KIND_TEMPORAL_SWAP, frame_pairs, motion_truth, pair)
from stereonav.sim.mrp import mrp_to_dcm
from stereonav.sim.render import make_texture, render_stereo

F_DEBRIS = 38.0 / 5.5 * 1000.0
CYL = Cylinder(0.6, 0.1155)
CUBE = Cuboid((0.3, 0.1, 0.1))


def debris_rig():
    return StereoRig.from_preset({"focal_length_mm": 38.0, "pixel_pitch_um": 5.5, "baseline_m": 0.3,
                                  "fov_deg": 170.0})


def small_rig(fov=90.0):
    return StereoRig(focal_px=900.0, cx_px=319.5, cy_px=239.5, baseline_m=0.1, width_px=640,
                     height_px=480, fov_deg=fov)


def dcm_TC_from_active(R_active):
    """Passive dcm_TC (C → T components) of the body attitude whose axes are R_active's columns."""
    return np.swapaxes(R_active, -1, -2)


def synthetic_truth(K=300, dt=0.1, r0=(20.0, 3.0, 1.0), v=(-0.05, -0.01, 0.005),
                    omega_deg=(1.0, 4.0, 4.0), seed=0):
    """Constant-velocity, constant-rate trajectory built with scipy (independent of mrp.py)."""
    t = dt * np.arange(K)
    r = np.asarray(r0) + t[:, None] * np.asarray(v)
    C0 = Rotation.random(random_state=seed).as_matrix().T
    rot = Rotation.from_rotvec(t[:, None] * np.radians(omega_deg))           # body rate in T
    dcm_TC = rot.as_matrix().transpose(0, 2, 1) @ C0                         # Ċ = −[ω×] C
    sigma = Rotation.from_matrix(dcm_TC.transpose(0, 2, 1)).as_mrp()         # scipy: active = Cᵀ
    return SimpleNamespace(t=t, r_TC_C=r, sigma_TC=sigma), dcm_TC


def closed_form_triangulation(f, cx, cy, B, uvL, uvR):
    """Paper 000 eq 9 written out: (x, y, z) = B/p (f, u_L − cx, v_L − cy), p = u_L − u_R."""
    p = uvL[..., 0] - uvR[..., 0]
    return np.stack([f * B / p, (uvL[..., 0] - cx) * B / p, (uvL[..., 1] - cy) * B / p], axis=-1)


FP_DEFAULTS = dict(pixel_noise_px=0.0, matching_noise_px=0.0, inlier_ratio=0.5,
                   outlier_temporal_fraction=0.5, p_lost=0.0)


# ------------------------------------------------------------------------------------------
# camera
# ------------------------------------------------------------------------------------------
def test_from_preset_focal_and_defaults():
    rig = debris_rig()
    assert rig.focal_px == pytest.approx(6909.0909, rel=1e-6)
    half = rig.width_px // 2
    assert rig.width_px == rig.height_px and rig.focal_px * np.tan(np.radians(85.0)) <= half + 1
    assert rig.cx_px == pytest.approx((rig.width_px - 1) / 2)
    assert np.allclose(rig.K, [[rig.focal_px, 0, rig.cx_px], [0, rig.focal_px, rig.cy_px], [0, 0, 1]])
    with pytest.raises(ValueError, match="baseline_m"):
        StereoRig.from_preset({"focal_length_mm": 38.0, "pixel_pitch_um": 5.5})
    with pytest.raises(ValueError, match="fov_deg"):
        StereoRig(1000.0, 0.0, 0.0, 0.1, 10, 10, 190.0)


def test_dcm_cv_from_ics_is_the_axis_permutation():
    R = dcm_cv_from_ics()
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    ex, ey, ez = np.eye(3)
    assert np.allclose(R @ ex, [0, 0, 1])      # boresight -> OpenCV z (forward)
    assert np.allclose(R @ ey, [1, 0, 0])      # baseline / image u -> OpenCV x (right)
    assert np.allclose(R @ ez, [0, 1, 0])      # image v -> OpenCV y (down)


@pytest.mark.parametrize("rig", [debris_rig(), small_rig()])
def test_project_matches_cv2_projectPoints_both_cameras(rig, rng):
    p_C = np.column_stack([rng.uniform(1.0, 80.0, 400), rng.uniform(-5, 5, 400), rng.uniform(-5, 5, 400)])
    uvL, uvR = project(rig, p_C)
    rvec, _ = cv2.Rodrigues(dcm_cv_from_ics())
    for uv, r_cam in ((uvL, np.zeros(3)), (uvR, np.array([0.0, rig.baseline_m, 0.0]))):
        tvec = -dcm_cv_from_ics() @ r_cam
        ref, _ = cv2.projectPoints(p_C.reshape(-1, 1, 3), rvec, tvec, rig.K, None)
        assert np.allclose(uv, ref.reshape(-1, 2), rtol=0, atol=1e-6)
    assert np.allclose(uvL[:, 0] - uvR[:, 0], rig.focal_px * rig.baseline_m / p_C[:, 0])
    assert np.array_equal(uvL[:, 1], uvR[:, 1])


def test_project_behind_camera_is_nan():
    uvL, uvR = project(small_rig(), np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [2.0, 0.1, 0.1]]))
    assert np.isnan(uvL[:2]).all() and np.isnan(uvR[:2]).all() and np.isfinite(uvL[2]).all()
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        project(small_rig(), np.zeros((4, 2)))


def test_triangulate_matches_cv2_triangulatePoints(rng):
    rig = small_rig()
    p_C = np.column_stack([rng.uniform(0.5, 10, 100), rng.uniform(-1, 1, 100), rng.uniform(-1, 1, 100)])
    uvL, uvR = project(rig, p_C)
    R = dcm_cv_from_ics()
    P1 = rig.K @ np.hstack([R, np.zeros((3, 1))])
    P2 = rig.K @ np.hstack([R, -(R @ [0.0, rig.baseline_m, 0.0])[:, None]])
    X = cv2.triangulatePoints(P1, P2, uvL.T.copy(), uvR.T.copy())
    ref = (X[:3] / X[3]).T
    assert np.allclose(triangulate(rig, uvL, uvR), ref, atol=1e-7)
    assert np.allclose(triangulate(rig, uvL, uvR), p_C, atol=1e-9)


def test_in_fov_cone_edge_sensor_edge_and_behind():
    rig = StereoRig(1000.0, 4999.5, 4999.5, 0.2, 10000, 10000, 60.0)   # sensor wider than the cone
    half = np.radians(30.0)
    eps = 1e-6
    d = 10.0
    inside = [d * np.cos(half - eps), 0.0, d * np.sin(half - eps)]
    outside = [d * np.cos(half + eps), 0.0, d * np.sin(half + eps)]
    assert in_fov(rig, np.array(inside), "left") and not in_fov(rig, np.array(outside), "left")
    assert not in_fov(rig, np.array([-1.0, 0.0, 0.0]), "left")
    # In the left cone but, seen from the right camera at (0, B, 0), outside it:
    y = d * np.tan(half - eps)           # towards -y the right camera sees it at a larger angle
    p = np.array([d, -y, 0.0])
    assert in_fov(rig, p, "left") and not in_fov(rig, p, "right") and not in_fov(rig, p)
    # Sensor bound: a narrow sensor with a wide cone.
    rig2 = small_rig(fov=170.0)
    x = 5.0
    u_edge = rig2.width_px - 0.5
    y_in = (u_edge - 0.01 - rig2.cx_px) * x / rig2.focal_px
    y_out = (u_edge + 0.01 - rig2.cx_px) * x / rig2.focal_px
    assert in_fov(rig2, np.array([x, y_in, 0.0]), "left")
    assert not in_fov(rig2, np.array([x, y_out, 0.0]), "left")


# ------------------------------------------------------------------------------------------
# geometry
# ------------------------------------------------------------------------------------------
def test_cylinder_radius_from_inertia_and_preset():
    cyl = Cylinder.from_mass_properties(0.6, 12.0, 0.08)
    assert cyl.radius_m == pytest.approx(np.sqrt(2 * 0.08 / 12), rel=1e-12)
    assert np.allclose(cyl.inertia_kgm2(12.0), [0.08, 0.4, 0.4], atol=1e-12)
    assert shape_from_preset({"shape": "cuboid", "size_m": [0.3, 0.1, 0.1]}) == CUBE
    with pytest.raises(ValueError, match="unknown target shape"):
        shape_from_preset({"shape": "sphere"})


def _surface_residual(shape, p, n):
    """Distance of points from the exact surface, and the angle of n from the true normal."""
    if isinstance(shape, Cylinder):
        rho = np.hypot(p[:, 1], p[:, 2])
        side = np.abs(rho - shape.radius_m) < 1e-12
        cap = np.abs(np.abs(p[:, 0]) - shape.length_m / 2) < 1e-12
        assert np.all(side | cap)
        n_true = np.where(side[:, None], np.column_stack([0 * rho, p[:, 1] / rho, p[:, 2] / rho]),
                          np.column_stack([np.sign(p[:, 0]), 0 * rho, 0 * rho]))
        inside = np.where(side, np.abs(p[:, 0]) <= shape.length_m / 2, rho <= shape.radius_m)
    else:
        h = np.asarray(shape.size_m) / 2
        on = np.abs(np.abs(p) - h) < 1e-12
        assert np.all(on.sum(axis=1) == 1)
        n_true = on * np.sign(p)
        inside = np.all(np.abs(p) <= h + 1e-12, axis=1)
    return inside, np.einsum("ij,ij->i", n, n_true)


@pytest.mark.parametrize("shape", [CYL, CUBE])
def test_landmarks_on_surface_outward_normals_reproducible_spread(shape):
    p, n = shape.landmarks(60, 11)
    inside, cos = _surface_residual(shape, p, n)
    assert inside.all() and np.allclose(cos, 1.0)
    p2, n2 = shape.landmarks(60, 11)
    assert np.array_equal(p, p2) and np.array_equal(n, n2)
    assert not np.array_equal(p, shape.landmarks(60, 12)[0])

    def min_dist(q):
        d = np.linalg.norm(q[:, None] - q[None], axis=-1)
        return d[np.triu_indices(len(q), 1)].min()

    plain = np.median([min_dist(shape.landmarks(60, s, spread=False)[0]) for s in range(10)])
    assert min_dist(p) > 2.0 * plain
    pm, _ = shape.landmarks(200, 3, edge_margin_m=0.02)
    assert _surface_residual(shape, pm, shape.landmarks(200, 3, edge_margin_m=0.02)[1])[0].all()
    with pytest.raises(ValueError, match="edge_margin_m"):
        shape.landmarks(10, 0, edge_margin_m=1.0)


@pytest.mark.parametrize("shape", [CYL, CUBE])
def test_visibility_matches_ray_casting(shape, rng):
    """Convex facing test == analytic first-hit ray cast from both cameras (FOV not binding)."""
    rig = StereoRig(2000.0, 4999.5, 4999.5, 0.3, 10000, 10000, 170.0)
    lm, nrm = shape.landmarks(300, 5)
    K = 40
    dcm_TC = dcm_TC_from_active(Rotation.random(K, random_state=3).as_matrix())
    r = np.column_stack([rng.uniform(1.0, 5.0, K), rng.uniform(-0.5, 0.5, K), rng.uniform(-0.5, 0.5, K)])
    mask = visible(shape, lm, nrm, r, dcm_TC, rig)
    ref = np.ones_like(mask)
    for cam in (np.zeros(3), np.array([0.0, rig.baseline_m, 0.0])):
        o_T = np.einsum("kij,kj->ki", dcm_TC, cam - r)                     # camera in body frame
        d_T = lm[None] - o_T[:, None]
        t_hit = shape.first_hit(o_T[:, None, :], d_T)
        ref &= np.abs(t_hit - 1.0) < 1e-9                                  # first hit = landmark
    assert mask.shape == (K, 300)
    assert np.array_equal(mask, ref)
    assert 0.2 < mask.mean() < 0.8


def test_far_side_hidden_and_caps():
    rig = small_rig()
    r = np.array([3.0, 0.0, 0.0])
    C = np.diag([-1.0, -1.0, 1.0])                     # body +x points back at the camera
    lm = np.array([[0.15, 0.0, 0.0], [-0.15, 0.0, 0.0], [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]])
    nrm = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    vis = visible(CUBE, lm, nrm, r, C, rig)
    assert vis.tolist() == [True, False, False, False]  # near end face only (sides edge-on/away)
    # Cylinder seen from the side: front of the side visible, back of the side and both caps hidden.
    C2 = dcm_TC_from_active(Rotation.from_rotvec([0, 0, np.pi / 2]).as_matrix())  # axis along ICS y
    cyl_lm = np.array([[0.0, 0.0, 0.1155], [0.0, 0.0, -0.1155], [0.3, 0.0, 0.0], [-0.3, 0.0, 0.0]])
    cyl_n = np.array([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0], [-1.0, 0, 0]])
    front = (C2 @ np.array([-1.0, 0, 0]))                # body direction towards the camera
    cyl_lm[0] = 0.1155 * front
    cyl_n[0] = front
    cyl_lm[1], cyl_n[1] = -cyl_lm[0], -front
    v2 = visible(CYL, cyl_lm, cyl_n, np.array([3.0, 0.0, 0.0]), C2, rig)
    assert v2.tolist() == [True, False, False, False]
    # Tilt it so the camera looks at the +x cap: that cap becomes visible, the -x cap stays hidden.
    C3 = dcm_TC_from_active(Rotation.from_rotvec([0, 0, 2.0]).as_matrix())
    v3 = visible(CYL, cyl_lm[2:], cyl_n[2:], np.array([3.0, 0.0, 0.0]), C3, rig)
    assert v3.tolist() == [True, False]


def test_visibility_fov_edge():
    rig = small_rig()
    lm, nrm = CUBE.landmarks(400, 1)
    C = dcm_TC_from_active(Rotation.from_rotvec([0.3, 0.2, 0.1]).as_matrix())
    x = 1.0
    r = np.array([x, (rig.width_px - 1 - rig.cx_px) * x / rig.focal_px, 0.0])   # centre on the right edge
    vis = visible(CUBE, lm, nrm, r, C, rig)
    p_C = r + lm @ C
    uvL, uvR = project(rig, p_C)
    on_sensor = np.all((uvL >= -0.5) & (uvL <= [rig.width_px - 0.5, rig.height_px - 0.5]), axis=1) & \
        np.all((uvR >= -0.5) & (uvR <= [rig.width_px - 0.5, rig.height_px - 0.5]), axis=1)
    facing = visible(CUBE, lm, nrm, r, C, StereoRig(900.0, 4999.5, 4999.5, 0.1, 10000, 10000, 170.0))
    assert np.array_equal(vis, facing & on_sensor)
    assert (facing & ~on_sensor).any() and (facing & on_sensor).any()


@pytest.mark.parametrize("shape", [CYL, CUBE])
def test_faces_are_ccw_outward_and_on_the_body(shape):
    faces = shape.faces()
    assert len(faces) == (shape.n_facets + 2 if isinstance(shape, Cylinder) else 6)
    for f in faces:
        a, b = f.polygon_ab[:, 0], f.polygon_ab[:, 1]
        area = 0.5 * np.sum(a * np.roll(b, -1) - np.roll(a, -1) * b)
        assert area > 0                                           # CCW in (u, v), u x v = n
        c = f.corners_T
        assert np.allclose((c - c.mean(axis=0)) @ f.normal_T, 0)   # planar, normal ⟂ face
        assert c.mean(axis=0) @ f.normal_T > 0                    # outward (origin = centre)
        n_poly = np.cross(c[1] - c[0], c[2] - c[1])
        assert n_poly @ f.normal_T > 0                            # CCW seen from outside
        # Vertices on the exact surface (cylinder facets are inscribed).
        if isinstance(shape, Cylinder):
            assert np.allclose(np.hypot(c[:, 1], c[:, 2]), shape.radius_m)
            assert np.allclose(np.abs(c[:, 0]), shape.length_m / 2)
        else:
            assert np.allclose(np.abs(c), np.asarray(shape.size_m) / 2)
    total = sum(0.5 * abs(np.sum(f.polygon_ab[:, 0] * np.roll(f.polygon_ab[:, 1], -1)
                                 - np.roll(f.polygon_ab[:, 0], -1) * f.polygon_ab[:, 1])) for f in faces)
    if isinstance(shape, Cuboid):
        sx, sy, sz = shape.size_m
        assert total == pytest.approx(2 * (sx * sy + sy * sz + sx * sz))


def test_geometry_rejects_bad_shapes():
    rig = small_rig()
    with pytest.raises(ValueError, match=r"landmarks_T must have shape \(N, 3\)"):
        visible(CUBE, np.zeros((5, 2)), np.zeros((5, 2)), np.ones(3), np.eye(3), rig)
    with pytest.raises(ValueError, match="disagree on the number of frames"):
        visible(CUBE, np.zeros((5, 3)), np.zeros((5, 3)), np.ones((4, 3)), np.tile(np.eye(3), (3, 1, 1)), rig)
    with pytest.raises(ValueError, match="size_m"):
        Cuboid((0.3, -0.1, 0.1))
    assert body_to_camera(np.zeros((2, 3)), np.ones((4, 3)), np.tile(np.eye(3), (4, 1, 1))).shape == (4, 2, 3)


# ------------------------------------------------------------------------------------------
# measurements
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def traj():
    truth, dcm_TC = synthetic_truth()
    lm, nrm = CYL.landmarks(60, 2)
    return truth, dcm_TC, lm, nrm


def test_noise_free_triangulation_recovers_p_t(traj):
    truth, dcm_TC, lm, nrm = traj
    rig = debris_rig()
    fp = frame_pairs(truth, CYL, lm, nrm, rig, rng=1, **FP_DEFAULTS)
    m = fp.is_inlier
    args = (rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m)
    P0 = closed_form_triangulation(*args, fp.uvL_t, fp.uvR_t)
    # Truth computed here from the trajectory, not from the module's p_t_C.
    p_ref = truth.r_TC_C[fp.k0][:, None, :] + np.einsum("pji,pnj->pni", dcm_TC[fp.k0], lm[np.maximum(fp.landmark_id, 0)])
    assert m.sum() > 1000
    assert np.allclose(P0[m], p_ref[m], rtol=0, atol=1e-8)
    assert np.allclose(fp.p_t_C[m], p_ref[m], atol=1e-9)
    assert np.isnan(fp.p_t_C[~m]).all()


def test_motion_truth_maps_p_t_to_p_t1_for_inliers(traj):
    truth, dcm_TC, lm, nrm = traj
    rig = debris_rig()
    fp = frame_pairs(truth, CYL, lm, nrm, rig, key_spacing=3, rng=2, **FP_DEFAULTS)
    assert np.all(fp.k1 - fp.k0 == 3) and fp.n_pairs == len(truth.t) - 3
    args = (rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m)
    P0 = closed_form_triangulation(*args, fp.uvL_t, fp.uvR_t)
    P1 = closed_form_triangulation(*args, fp.uvL_t1, fp.uvR_t1)
    A = mrp_to_dcm(fp.sigma)
    pred = np.einsum("pij,pnj->pni", A, P0 - fp.r_c[:, None, :])
    m = fp.is_inlier
    assert np.allclose(pred[m], P1[m], atol=1e-7)
    # Landmarks transformed directly with the body attitudes (scipy-built) agree too.
    lid = fp.landmark_id
    p1_ref = truth.r_TC_C[fp.k1][:, None, :] + np.einsum("pji,pnj->pni", dcm_TC[fp.k1], lm[np.maximum(lid, 0)])
    assert np.allclose(pred[m], p1_ref[m], atol=1e-7)
    # ... and every outlier row violates the motion (by far more than the noise-free residual).
    bad = (fp.outlier_kind > 0)
    assert bad.sum() > 1000
    assert np.all(np.linalg.norm(pred[bad] - P1[bad], axis=-1) > 1e-3)
    # motion_truth against a rigid transform written p' = R p + t: A = R, r_c = -R^T t.
    Rm = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    tvec = np.array([0.5, -1.0, 2.0])
    C0 = np.eye(3)
    sig, rc = motion_truth(np.zeros(3), C0, tvec, Rm.T)          # r1 = t, C1 = R^T  => A = R
    assert np.allclose(mrp_to_dcm(sig), Rm) and np.allclose(rc, -Rm.T @ tvec)


@pytest.mark.parametrize("w", [0.25, 0.5, 0.75, 1.0])
def test_inlier_ratio_matches_w(traj, w):
    truth, _, lm, nrm = traj
    fp = frame_pairs(truth, CYL, lm, nrm, debris_rig(), **{**FP_DEFAULTS, "inlier_ratio": w}, rng=4)
    n_in = fp.is_inlier.sum(axis=1)
    total = fp.count.sum()
    ratio = n_in.sum() / total
    assert abs(ratio - w) <= 4 * np.sqrt(w * (1 - w) / total) + 1e-12
    x = n_in * (1 - w) / w                                   # outliers per pair: floor or ceil
    n_out = fp.count - n_in
    assert np.all((n_out >= np.floor(x - 1e-9)) & (n_out <= np.ceil(x + 1e-9)))


def test_outlier_kinds_and_properties(traj):
    truth, dcm_TC, lm, nrm = traj
    rig = debris_rig()
    f_t = 0.3
    fp = frame_pairs(truth, CYL, lm, nrm, rig, **{**FP_DEFAULTS, "inlier_ratio": 0.4,
                                                   "outlier_temporal_fraction": f_t}, rng=5)
    kind = fp.outlier_kind
    n_out = (kind > 0).sum()
    n_temp = np.isin(kind, [KIND_TEMPORAL_SWAP, KIND_TEMPORAL_RANDOM]).sum()
    assert abs(n_temp / n_out - f_t) < 4 * np.sqrt(f_t * (1 - f_t) / n_out)
    assert (kind == KIND_TEMPORAL_RANDOM).any() and (kind == KIND_TEMPORAL_SWAP).any()
    valid = kind != KIND_PADDING
    for uvL, uvR in ((fp.uvL_t, fp.uvR_t), (fp.uvL_t1, fp.uvR_t1)):
        disp = uvL[..., 0] - uvR[..., 0]
        assert np.all(disp[valid] > 0)
        assert np.array_equal(uvL[..., 1][valid], uvR[..., 1][valid])
    # Stereo outliers: one of the two frames has a disparity off by >= max(5 %, 1 px) - noise (0 here).
    st = kind == KIND_STEREO
    p_true = rig.focal_px * rig.baseline_m / truth.r_TC_C[fp.k0, 0]   # ~ disparity of the target
    d0 = fp.uvL_t[..., 0] - fp.uvR_t[..., 0]
    d1 = fp.uvL_t1[..., 0] - fp.uvR_t1[..., 0]
    off = np.maximum(np.abs(d0 / p_true[:, None] - 1), np.abs(d1 / p_true[:, None] - 1))
    assert np.all(off[st] > 0.03)                     # >= 5 % minus the target's depth extent
    assert np.all(off[st] < 0.6)                      # and still plausible (p' in [p/2, 1.5 p])
    assert np.all(fp.landmark_id[kind != KIND_INLIER] == -1)
    assert np.array_equal(fp.is_inlier, kind == KIND_INLIER)
    assert np.all(fp.landmark_id[fp.is_inlier] >= 0)


def test_padding_shuffle_and_pair_accessor(traj):
    truth, _, lm, nrm = traj
    fp = frame_pairs(truth, CYL, lm, nrm, debris_rig(), rng=6, **FP_DEFAULTS)
    j = np.arange(fp.n_max)[None, :]
    pad = j >= fp.count[:, None]
    for a in (fp.uvL_t, fp.uvR_t, fp.uvL_t1, fp.uvR_t1):
        assert a.shape == (fp.n_pairs, fp.n_max, 2) and a.dtype == np.float64
        assert np.isnan(a[pad]).all() and np.isfinite(a[~pad]).all()
    assert np.all(fp.outlier_kind[pad] == KIND_PADDING) and np.all(fp.landmark_id[pad] == -1)
    # Shuffled: inliers are not simply the first rows.
    n_in = fp.is_inlier.sum(axis=1)
    first_rows_all_inliers = np.array([fp.is_inlier[i, :n].all() for i, n in enumerate(n_in)])
    assert first_rows_all_inliers.mean() < 0.05
    # Inlier landmark ids are unique within a pair.
    for i in range(0, fp.n_pairs, 17):
        ids = fp.landmark_id[i][fp.is_inlier[i]]
        assert len(ids) == len(np.unique(ids))
    i = int(np.argmax(fp.count))
    rows = pair(fp, i)
    assert all(r.shape == (fp.count[i], 2) for r in rows)
    assert np.array_equal(rows[2], fp.uvL_t1[i, :fp.count[i]])
    with pytest.raises(IndexError):
        pair(fp, fp.n_pairs)


def test_seeded_reproducible(traj):
    truth, _, lm, nrm = traj
    kw = dict(pixel_noise_px=0.1, matching_noise_px=0.1, inlier_ratio=0.6,
              outlier_temporal_fraction=0.5, p_lost=0.1)
    a = frame_pairs(truth, CYL, lm, nrm, debris_rig(), rng=7, **kw)
    b = frame_pairs(truth, CYL, lm, nrm, debris_rig(), rng=np.random.default_rng(7), **kw)
    c = frame_pairs(truth, CYL, lm, nrm, debris_rig(), rng=8, **kw)
    for name in ("uvL_t", "uvR_t", "uvL_t1", "uvR_t1", "count", "is_inlier", "landmark_id",
                 "outlier_kind", "sigma", "r_c", "p_t_C", "observed"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert not np.array_equal(a.uvL_t, c.uvL_t, equal_nan=True)
    assert not np.array_equal(a.landmark_id, c.landmark_id)
    assert np.array_equal(a.sigma, c.sigma)            # truth does not depend on the seed


def test_noise_statistics_and_per_frame_consistency(traj):
    truth, dcm_TC, lm, nrm = traj
    rig = debris_rig()
    sp, sm = 0.5, 0.3
    fp = frame_pairs(truth, CYL, lm, nrm, rig, **{**FP_DEFAULTS, "pixel_noise_px": sp,
                                                   "matching_noise_px": sm, "inlier_ratio": 1.0}, rng=9)
    m = fp.is_inlier
    p = truth.r_TC_C[fp.k0][:, None, :] + np.einsum("pji,pnj->pni", dcm_TC[fp.k0], lm[np.maximum(fp.landmark_id, 0)])
    uvL, uvR = project(rig, p)
    eL = (fp.uvL_t - uvL)[m]
    eR = (fp.uvR_t[..., 0] - uvR[..., 0])[m]
    n = m.sum()
    tol = 5 / np.sqrt(2 * n)
    assert abs(eL[:, 0].std() / sp - 1) < tol and abs(eL[:, 1].std() / sp - 1) < tol
    assert abs(eR.std() / sm - 1) < tol
    assert abs(np.corrcoef(eL[:, 0], eR)[0, 1]) < 5 / np.sqrt(n)
    # The same image (frame k) gives the same measurement in pairs (k-1, k) and (k, k+1).
    i = 50
    ids1 = fp.landmark_id[i][m[i]]
    ids0 = fp.landmark_id[i + 1][m[i + 1]]
    common = np.intersect1d(ids1, ids0)
    assert len(common) > 5
    for lid in common:
        a = fp.uvL_t1[i][fp.landmark_id[i] == lid]
        b = fp.uvL_t[i + 1][fp.landmark_id[i + 1] == lid]
        assert np.array_equal(a, b)


def test_lost_landmarks_and_new_landmarks(traj):
    truth, dcm_TC, lm, nrm = traj
    rig = debris_rig()
    vis = visible(CYL, lm, nrm, truth.r_TC_C, dcm_TC, rig)
    both = (vis[:-1] & vis[1:]).sum()
    fp0 = frame_pairs(truth, CYL, lm, nrm, rig, rng=10, **FP_DEFAULTS)
    assert fp0.is_inlier.sum() == both                # no losses: every co-visible landmark
    q = 0.3
    fp = frame_pairs(truth, CYL, lm, nrm, rig, rng=10, **{**FP_DEFAULTS, "p_lost": q})
    expect = both * (1 - q) ** 2                      # lost per frame, independently
    assert abs(fp.is_inlier.sum() - expect) < 5 * np.sqrt(both * 0.5)
    # New landmarks appear as the target turns: inliers of pair i+20 unseen in pair i.
    appear = [np.setdiff1d(fp0.landmark_id[i + 20][fp0.is_inlier[i + 20]],
                           fp0.landmark_id[i][fp0.is_inlier[i]]).size for i in range(0, 250, 25)]
    assert sum(appear) > 0


def test_target_out_of_view_gives_empty_pairs():
    truth, _ = synthetic_truth(K=5, r0=(-5.0, 0.0, 0.0), v=(0, 0, 0))   # behind the camera
    lm, nrm = CUBE.landmarks(20, 0)
    fp = frame_pairs(truth, CUBE, lm, nrm, debris_rig(), rng=0, **FP_DEFAULTS)
    assert fp.n_max == 0 and np.all(fp.count == 0) and fp.uvL_t.shape == (4, 0, 2)


def test_frame_pairs_rejects_bad_input(traj):
    truth, _, lm, nrm = traj
    rig = debris_rig()
    bad = [({"inlier_ratio": 0.0}, "inlier_ratio"), ({"p_lost": 1.0}, "p_lost"),
           ({"pixel_noise_px": -1.0}, "pixel_noise_px"), ({"outlier_temporal_fraction": 1.5}, "outlier_temporal"),
           ({"key_spacing": 0}, "key_spacing")]
    for change, msg in bad:
        with pytest.raises(ValueError, match=msg):
            frame_pairs(truth, CYL, lm, nrm, rig, rng=0, **{**FP_DEFAULTS, **change})
    with pytest.raises(ValueError, match="rng is required"):
        frame_pairs(truth, CYL, lm, nrm, rig, rng=None, **FP_DEFAULTS)
    with pytest.raises(ValueError, match=r"r_TC_C must have shape \(K, 3\)"):
        frame_pairs(SimpleNamespace(r_TC_C=np.zeros((5, 2)), sigma_TC=np.zeros((5, 3))), CYL, lm, nrm, rig,
                    rng=0, **FP_DEFAULTS)
    with pytest.raises(ValueError, match="normals_T shape"):
        frame_pairs(truth, CYL, lm, nrm[:5], rig, rng=0, **FP_DEFAULTS)


# ------------------------------------------------------------------------------------------
# render
# ------------------------------------------------------------------------------------------
def _refine(img, uv, rng, win):
    """cornerSubPix started up to 1 px away from the true position; returns the errors [px]."""
    if len(uv) == 0:
        return np.zeros(0)
    true = uv.astype(np.float32).reshape(-1, 1, 2)
    start = true + rng.uniform(-1.0, 1.0, true.shape).astype(np.float32)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    cv2.cornerSubPix(img, start, (win, win), (-1, -1), crit)
    return np.linalg.norm(start - true, axis=-1).ravel()


@pytest.mark.parametrize("shape,ranges", [(CUBE, (3.0, 6.0)), (CYL, (5.0, 9.0))])
@pytest.mark.parametrize("pattern", ["checker", "random"])
def test_rendered_corners_match_projections(shape, ranges, pattern):
    """X-junction texture corners found by cornerSubPix within 0.5 px of their projections."""
    rig = debris_rig()
    tex = make_texture(shape, pattern=pattern)
    rng = np.random.default_rng(0)
    errors = []
    for rng_m in ranges:
        for rv in ([0.3, 0.9, 0.2], [1.2, -0.3, 0.4], [0.1, 0.1, 1.4]):
            C = dcm_TC_from_active(Rotation.from_rotvec(rv).as_matrix())
            r = np.array([rng_m, 0.1 * rng_m, -0.05 * rng_m])
            left, right, info = render_stereo(rig, shape, r, C, roi="auto", texture=tex)
            cell_px = rig.focal_px * min(tex.faces[0].cell_ab) / np.linalg.norm(r)
            win = int(min(5, max(2, cell_px // 2 - 1)))
            assert cell_px > 2 * win + 2
            offset = np.array(info.roi[:2])
            for img, uv, vis, cos in ((left, info.uvL, info.visible_L, info.cos_incidence_L),
                                      (right, info.uvR, info.visible_R, info.cos_incidence_R)):
                sel = vis & (cos > 0.5) & tex.is_x_corner[info.landmark_id]
                errors.append(_refine(img, uv[sel] - offset, rng, win))
    e = np.concatenate(errors)
    assert len(e) > 20
    assert e.max() < 0.5 and np.median(e) < 0.15


def test_render_roi_auto_is_a_crop_and_background_dark():
    rig = small_rig()
    C = dcm_TC_from_active(Rotation.from_rotvec([0.4, 0.7, -0.2]).as_matrix())
    r = np.array([1.2, 0.05, -0.03])
    full_l, full_r, info_full = render_stereo(rig, CUBE, r, C)
    roi_l, roi_r, info = render_stereo(rig, CUBE, r, C, roi="auto")
    u0, v0, w, h = info.roi
    assert (w, h) != (rig.width_px, rig.height_px)
    for full, crop in ((full_l, roi_l), (full_r, roi_r)):
        diff = np.abs(full[v0:v0 + h, u0:u0 + w].astype(int) - crop)
        assert diff.max() <= 1 and diff.mean() < 0.01
        outside = full.copy()
        outside[v0:v0 + h, u0:u0 + w] = 0
        assert outside.max() == 0                     # nothing of the target outside the ROI
    assert np.allclose(info.uvL, info_full.uvL, equal_nan=True)
    # Dark background: pixels farther than 2 px from the target's projected hull are 0.
    verts = np.concatenate([f.corners_T for f in CUBE.faces()])
    hull = cv2.convexHull(project(rig, r + verts @ C)[0].astype(np.float32))
    mask = np.zeros(full_l.shape, np.uint8)
    cv2.fillConvexPoly(mask, np.round(hull).astype(np.int32), 1)
    mask = cv2.dilate(mask, np.ones((5, 5), np.uint8))
    assert full_l[mask == 0].max() == 0 and (full_l[mask == 1] > 0).mean() > 0.9
    # Rectified pair: every corner sits on the same row in both images, shifted by f B / x.
    both = info.visible_L & info.visible_R
    assert np.allclose(info.uvL[both, 1], info.uvR[both, 1])


def test_render_noise_seeded_and_rejections():
    rig = small_rig()
    C = np.eye(3)
    r = np.array([1.5, 0.0, 0.0])
    a = render_stereo(rig, CYL, r, C, noise_sigma=3.0, rng=1)[0]
    b = render_stereo(rig, CYL, r, C, noise_sigma=3.0, rng=1)[0]
    c = render_stereo(rig, CYL, r, C, noise_sigma=3.0, rng=2)[0]
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    with pytest.raises(ValueError, match="needs rng"):
        render_stereo(rig, CYL, r, C, noise_sigma=1.0)
    with pytest.raises(ValueError, match="too large"):
        render_stereo(debris_rig(), CYL, np.array([20.0, 0, 0]), C)     # 158k x 158k sensor
    with pytest.raises(ValueError, match="one pose"):
        render_stereo(rig, CYL, np.zeros((2, 3)), C)


def test_texture_landmarks_feed_the_measurement_model():
    """Texture corners as measurement landmarks: render visibility == geometry visibility."""
    rig = small_rig()
    tex = make_texture(CYL, pattern="random", seed=3)
    assert len(tex.points_T) > 100 and np.allclose(np.linalg.norm(tex.normals_T, axis=1), 1)
    C = dcm_TC_from_active(Rotation.from_rotvec([0.2, 1.1, 0.3]).as_matrix())
    r = np.array([2.5, 0.02, 0.01])
    _, _, info = render_stereo(rig, CYL, r, C, texture=tex)
    geo = visible(CYL, tex.points_T, tex.normals_T, r, C, rig)
    ren = np.zeros(len(tex.points_T), bool)
    ren[info.landmark_id[info.visible_L & info.visible_R]] = True
    assert geo.sum() > 20
    # Geometry also requires the pixel on the sensor (ROI = sensor here), so the sets agree.
    assert np.array_equal(geo, ren)
