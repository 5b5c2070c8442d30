"""The flight motion estimator (paper 000) against the simulator's truth and the Cramér–Rao bound."""
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import stereonav.flight as f
from stereonav.crb import frame_pair_crb
from stereonav.sim import camera as cam_mod
from stereonav.sim import geometry, measurements
from stereonav.sim import mrp as smrp

RIG = cam_mod.StereoRig(6909.0, 78971.5, 78971.5, 0.3, 157944, 157944, 170.0)  # the debris camera
SHAPE = geometry.Cylinder.from_mass_properties(0.6, 12.0, 0.08)
CAM = f.StereoCamera(RIG.focal_px, RIG.cx_px, RIG.cy_px, RIG.baseline_m)


def single_pairs(range_m, w, n_pairs, seed, n_landmarks=60):
    """Independent frame pairs at one range: random attitude, (0, 4, 4) deg/s over 0.1 s."""
    rng = np.random.default_rng(seed)
    lm, nm = SHAPE.landmarks(n_landmarks, rng)
    d = np.array([80.0, 20.0, 5.0]) / np.linalg.norm([80.0, 20.0, 5.0])
    out = []
    for _ in range(n_pairs):
        r0 = d * range_m
        r1 = r0 + np.array([-0.041, -0.001, -0.002])
        C0 = smrp.mrp_to_dcm(smrp.quat_to_mrp(rng.normal(size=4)))
        C1 = Rotation.from_rotvec(np.deg2rad([0.0, 0.4, 0.4])).as_matrix().T @ C0
        truth = SimpleNamespace(r_TC_C=np.array([r0, r1]), sigma_TC=smrp.dcm_to_mrp(np.array([C0, C1])),
                                t=np.array([0.0, 0.1]))
        fp = measurements.frame_pairs(truth, SHAPE, lm, nm, RIG, pixel_noise_px=0.1, matching_noise_px=0.1,
                                      inlier_ratio=w, outlier_temporal_fraction=0.5, p_lost=0.0, rng=rng)
        out.append(fp)
    return out


def rows(fp, i=0):
    n = fp.count[i]
    return [x[i, :n] for x in (fp.uvL_t, fp.uvR_t, fp.uvL_t1, fp.uvR_t1)]


def rot_err(s_est, s_true):
    return f.mrp_principal_angle(f.dcm_to_mrp(f.mrp_to_dcm(s_est) @ f.mrp_to_dcm(s_true).T))


@pytest.mark.parametrize("method", ["fast", "paper"])
def test_recovers_motion_and_flags_outliers(method):
    est = f.MotionEstimator(CAM, f.EstimatorConfig(method=method, sample_size=3 if method == "fast" else 5,
                                                   use_previous_as_prior=False))
    errs, misflag, total, failures = [], 0, 0, 0
    for fp in single_pairs(10.0, 0.5, 15, seed=1):
        r = est.estimate(*rows(fp))
        if r.status != f.Status.OK:  # the paper method's DE misses a consensus now and then at 10 m
            assert r.status == f.Status.NO_CONSENSUS
            failures += 1
            continue
        errs.append(rot_err(r.sigma, fp.sigma[0]))
        truth = fp.is_inlier[0, : fp.count[0]]
        misflag += np.sum(r.inliers != truth)
        total += truth.size
        assert np.linalg.norm(r.r_c - fp.r_c[0]) < 0.05
    assert failures <= (0 if method == "fast" else 2)
    assert np.degrees(np.mean(errs)) < (0.06 if method == "fast" else 0.3)
    assert misflag / total < (0.05 if method == "fast" else 0.08)


def test_fast_method_reaches_the_cramer_rao_bound_at_20m():
    """DESIGN.md section 6: up to ~20 m the estimator should sit at the bound (goal: RMS <= 1.2x)."""
    est = f.MotionEstimator(CAM, f.EstimatorConfig(use_previous_as_prior=False))
    e_rot, e_rc, b_rot, b_rc = [], [], [], []
    for fp in single_pairs(20.0, 0.75, 120, seed=2):
        r = est.estimate(*rows(fp))
        assert r.status == f.Status.OK
        inl = fp.is_inlier[0, : fp.count[0]]
        crb = frame_pair_crb(fp.p_t_C[0, : fp.count[0]][inl], fp.sigma[0], fp.r_c[0], RIG.focal_px,
                             RIG.baseline_m, 0.1, cx=RIG.cx_px, cy=RIG.cy_px)
        e_rot.append(rot_err(r.sigma, fp.sigma[0]))
        e_rc.append(np.linalg.norm(r.r_c - fp.r_c[0]))
        b_rot.append(crb.rot_rms_rad)
        b_rc.append(crb.rc_rms_m)
    rms = lambda x: np.sqrt(np.mean(np.square(x)))  # noqa: E731
    ratio_rot, ratio_rc = rms(e_rot) / rms(b_rot), rms(e_rc) / rms(b_rc)
    assert 0.8 < ratio_rot < 1.2, ratio_rot
    assert 0.8 < ratio_rc < 1.2, ratio_rc


def test_reported_covariance_is_consistent():
    """NEES of the 6-dof error with the estimator's own covariance averages ~6 (chi-square, 6 dof)."""
    est = f.MotionEstimator(CAM, f.EstimatorConfig(use_previous_as_prior=False))
    nees = []
    for fp in single_pairs(10.0, 1.0, 150, seed=3):
        r = est.estimate(*rows(fp))
        E = f.mrp_to_dcm(r.sigma) @ f.mrp_to_dcm(fp.sigma[0]).T  # = exp(-[dtheta x])
        dtheta = Rotation.from_matrix(E.T).as_rotvec()
        e = np.r_[dtheta, r.r_c - fp.r_c[0]]
        nees.append(e @ np.linalg.solve(r.covariance, e))
    # mean of 150 chi2(6) draws: 6 +- 0.28 (1 sigma); allow the first-order covariance 15 %.
    assert 5.0 < np.mean(nees) < 7.0, np.mean(nees)


def test_sequence_call_matches_per_pair_calls_bit_for_bit():
    fps = single_pairs(30.0, 0.75, 1, seed=4)[0]
    # a short trajectory: stack several single pairs into padded arrays
    pairs = single_pairs(30.0, 0.75, 6, seed=5)
    nmax = max(p.count[0] for p in pairs)
    arr = {k: np.full((len(pairs), nmax, 2), np.nan) for k in ("uvL_t", "uvR_t", "uvL_t1", "uvR_t1")}
    count = np.array([p.count[0] for p in pairs])
    for i, p in enumerate(pairs):
        for k in arr:
            arr[k][i, : p.count[0]] = getattr(p, k)[0, : p.count[0]]
    cfg = f.EstimatorConfig(seed=7)
    seq = f.estimate_sequence(CAM, cfg, arr["uvL_t"], arr["uvR_t"], arr["uvL_t1"], arr["uvR_t1"], count)
    est = f.MotionEstimator(CAM, cfg)
    for i, p in enumerate(pairs):
        r = est.estimate(*rows(p))
        assert int(r.status) == seq["status"][i]
        np.testing.assert_array_equal(r.sigma, seq["sigma"][i])
        np.testing.assert_array_equal(r.r_c, seq["r_c"][i])
        np.testing.assert_array_equal(r.inliers, seq["inliers"][i, : p.count[0]])
    assert fps.count[0] > 0


def test_bad_inputs_are_statuses_or_clear_errors():
    est = f.MotionEstimator(CAM, f.EstimatorConfig())
    fp = single_pairs(20.0, 0.75, 1, seed=6)[0]
    a, b, c, d = rows(fp)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        est.estimate(a[:, :1], b, c, d)
    with pytest.raises(ValueError, match="same N"):
        est.estimate(a[:-1], b, c, d)
    with pytest.raises(ValueError, match="at most 256"):
        est.estimate(*(np.tile(x, (10, 1)) for x in (a, b, c, d)))
    nan = a.copy()
    nan[:] = np.nan
    r = est.estimate(nan, b, c, d)
    assert r.status == f.Status.TOO_FEW_POINTS and not r.ok
    assert np.all(np.isfinite(r.sigma))  # no silent NaN
    r = est.estimate(a[:2], b[:2], c[:2], d[:2])
    assert r.status == f.Status.TOO_FEW_POINTS
    with pytest.raises(ValueError, match="method"):
        f.EstimatorConfig(method="magic")
    with pytest.raises(ValueError, match="EstimatorConfig"):
        f.EstimatorConfig(sample_size=2)
    with pytest.raises(ValueError, match="EstimatorConfig"):
        f.EstimatorConfig(de_population=1000, method="paper")


def test_paper_within_budget_setting_keeps_the_papers_80m_accuracy():
    """The named setting "paper-4M" (stereonav.estimator_settings; docs/results.md §1, §4): at 80 m,
    the only range paper 000 gives figures for (§5: maximum errors 1.2 m and 0.2°), its r_c error
    stays below the paper's 1.2 m maximum and its rotation RMS near the per-pair bound (the 0.2°
    is below the bound of this camera, docs/results.md §6)."""
    from stereonav.estimator_settings import NAMED_SETTINGS

    est = f.MotionEstimator(CAM, f.EstimatorConfig(**NAMED_SETTINGS["paper-4M"], use_previous_as_prior=False))
    errs, rc_errs, bounds = [], [], []
    for fp in single_pairs(80.0, 0.75, 20, seed=5):
        r = est.estimate(*rows(fp))
        assert r.status == f.Status.OK
        n = fp.count[0]
        inl = fp.is_inlier[0, :n]
        crb = frame_pair_crb(fp.p_t_C[0, :n][inl], fp.sigma[0], fp.r_c[0], RIG.focal_px, RIG.baseline_m, 0.1,
                             cx=RIG.cx_px, cy=RIG.cy_px)
        errs.append(rot_err(r.sigma, fp.sigma[0]))
        rc_errs.append(np.linalg.norm(r.r_c - fp.r_c[0]))
        bounds.append(crb.rot_rms_rad)
    assert max(rc_errs) < 1.2
    assert np.sqrt(np.mean(np.square(errs))) < 1.5 * np.sqrt(np.mean(np.square(bounds)))


def test_fast_method_refuses_only_samples_holding_a_wrong_match():
    """The sample-consistency test (a fast hypothesis fitted from the prior is scored only if the
    sample's own weighted cost after the fit is within 4 thr^2 and at least 64 sigma^2, chi-square(3)
    for an all-inlier sample): on the simulator's frames at 80 m (rows shuffled, pixel and matching noise) it never
    refuses a sample of a clean frame, and refuses the temporal swaps the rigidity pre-test lets
    through at w = 0.75."""
    est = f.MotionEstimator(CAM, f.EstimatorConfig(method="fast", use_previous_as_prior=False))
    clean = [est.estimate(*rows(fp)) for fp in single_pairs(80.0, 1.0, 20, seed=3)]
    dirty = [est.estimate(*rows(fp)) for fp in single_pairs(80.0, 0.75, 20, seed=3)]
    assert all(r.status == f.Status.OK for r in clean + dirty)
    assert sum(r.inconsistent_samples for r in clean) == 0
    assert sum(r.hypotheses for r in clean) >= 20
    assert sum(r.inconsistent_samples for r in dirty) >= 10
    paper = f.MotionEstimator(CAM, f.EstimatorConfig(method="paper", use_previous_as_prior=False, max_iterations=5))
    assert all(paper.estimate(*rows(fp)).inconsistent_samples == 0 for fp in single_pairs(80.0, 0.75, 3, seed=3))


def _triangulation_cov(uvL, uvR, h=1e-3):
    """Covariance of the triangulated points for unit pixel noise on (u_L, v_L, u_R): J J^T, J by
    central differences of the simulator's triangulation (independent of the flight code)."""
    J = np.zeros(uvL.shape[:-1] + (3, 3))
    for c, (dl, dr) in enumerate((((1, 0), (0, 0)), ((0, 1), (0, 0)), ((0, 0), (1, 0)))):
        dl, dr = np.array(dl) * h, np.array(dr) * h
        J[..., :, c] = (cam_mod.triangulate(RIG, uvL + dl, uvR + dr)
                        - cam_mod.triangulate(RIG, uvL - dl, uvR - dr)) / (2 * h)
    return J @ np.swapaxes(J, -1, -2)


@pytest.mark.parametrize("range_m, tol", [(5.0, 2e-3), (20.0, 0.03), (80.0, 0.12)])
def test_rms_residual_is_the_inlier_metric_over_the_inliers(range_m, tol):
    """rms_residual_px = sqrt(mean over the inliers of d^2), d^2 = e^T (A S0 A^T + S1)^-1 e at the
    returned motion, formed here from the simulator's triangulation. The estimator's weights are
    those of its last linearisation, one converged step before the result, hence the tolerance:
    measured 6e-4, 1.4 % and 7.6 % at worst over these 20 pairs at 5, 20 and 80 m, where the
    depth-to-lateral noise ratio grows with the range."""
    est = f.MotionEstimator(CAM, f.EstimatorConfig(method="fast", use_previous_as_prior=False))
    for fp in single_pairs(range_m, 0.75, 20, seed=4):
        uvL0, uvR0, uvL1, uvR1 = rows(fp)
        r = est.estimate(uvL0, uvR0, uvL1, uvR1)
        assert r.status == f.Status.OK
        A = f.mrp_to_dcm(r.sigma)
        p0, p1 = cam_mod.triangulate(RIG, uvL0, uvR0), cam_mod.triangulate(RIG, uvL1, uvR1)
        M = A @ _triangulation_cov(uvL0, uvR0) @ A.T + _triangulation_cov(uvL1, uvR1)
        e = p1 - (p0 - r.r_c) @ A.T
        d2 = np.einsum("ki,ki->k", e, np.linalg.solve(M, e[..., None])[..., 0])
        ref = np.sqrt(np.mean(d2[r.inliers]))
        assert abs(r.rms_residual_px - ref) <= tol * ref
