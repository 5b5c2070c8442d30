"""Paper 001 monocular pose through the binding: against OpenCV's solvePnP on noiseless markers,
the RK4 prediction against the Python truth propagator (with a strong gravity gradient), bad
inputs, and the ``separation`` campaign kind end to end."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import stereonav.flight as fl
from stereonav.sim import attitude
from stereonav.sim.mrp import dcm_to_mrp, mrp_to_dcm

cv2 = pytest.importorskip("cv2")

F, CX, CY = 6000.0 / 5.5, 1023.5, 1023.5


def _corners():
    return np.array([[sx * 0.15, sy * 0.05, sz * 0.05] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])


def _cv_pose(uv, m_B):
    """solvePnP in OpenCV's camera frame (x right = our y, y down = our z, z forward = our x)."""
    K = np.array([[F, 0, CX], [0, F, CY], [0, 0, 1.0]])
    ok, rvec, tvec = cv2.solvePnP(m_B, uv.reshape(-1, 1, 2), K, None, flags=cv2.SOLVEPNP_SQPNP)
    assert ok
    R_cv, _ = cv2.Rodrigues(rvec)
    P = np.array([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]])  # cv <- ICS
    R_C = P.T @ R_cv  # body -> C rotation = dcm_TC^T
    return R_C.T, P.T @ tvec.ravel()


def test_noiseless_markers_match_solvepnp_and_truth():
    cam = fl.MonoCamera(F, CX, CY)
    m_B = _corners()
    est = fl.MonoPoseEstimator(cam, m_B, fl.MonoPoseConfig(population=40, generations=200))
    rng = np.random.default_rng(3)
    for _ in range(5):
        k = np.array([rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), rng.uniform(-3, 3)])
        A = fl.krylov_to_dcm(*k)
        r = np.array([rng.uniform(1.0, 9.0), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3)])
        uv = cam.project(r + m_B @ A)
        res = est.estimate(uv)
        assert res.ok and res.eq6_ok
        A_cv, r_cv = _cv_pose(uv, m_B)
        assert np.abs(res.dcm_TC - A).max() < 1e-8
        assert np.abs(res.r_TC_C - r).max() < 1e-7
        assert np.abs(A_cv - A).max() < 1e-6 and np.abs(r_cv - r).max() < 1e-5  # the peer agrees
        assert np.abs(res.r_TC_C_eq6 - r).max() < 1e-6 and np.abs(res.r_TC_C_ls - r).max() < 1e-6
        k_est = np.array(res.krylov_rad)
        assert np.abs(fl.krylov_to_dcm(*k_est) - A).max() < 1e-8


def test_accuracy_with_noise_is_comparable_to_solvepnp():
    cam = fl.MonoCamera(F, CX, CY)
    m_B = _corners()
    est = fl.MonoPoseEstimator(cam, m_B, fl.MonoPoseConfig())
    rng = np.random.default_rng(5)
    e_ours, e_cv = [], []
    for _ in range(40):
        k = np.array([rng.uniform(-1.0, 1.0), rng.uniform(-3, 3), rng.uniform(-3, 3)])
        A = fl.krylov_to_dcm(*k)
        r = np.array([3.0, 0.1, -0.05])
        uv = cam.project(r + m_B @ A) + 0.3 * rng.standard_normal((8, 2))
        res = est.estimate(uv, prior=k + np.radians(2.0) * rng.standard_normal(3))
        A_cv, _ = _cv_pose(uv, m_B)
        ang = lambda X: math.degrees(math.acos(min(1.0, (np.trace(X @ A.T) - 1) / 2)))  # noqa: E731
        e_ours.append(ang(res.dcm_TC))
        e_cv.append(ang(A_cv))
    # both are maximum-likelihood-type fits of the same residuals: medians within 10 %
    assert np.median(e_ours) <= 1.1 * np.median(e_cv)


def test_rk4_prediction_matches_python_truth_with_gravity_gradient():
    I = np.array([0.00405, 0.0146, 0.0146])
    mu = 3.986004418e14 * 2.0e5  # a gravity gradient 2e5 times LEO's, so that it matters in 10 s
    R = 6.758e6
    r_hat = np.array([0.3, 0.9, -0.2])
    r_hat /= np.linalg.norm(r_hat)
    body = fl.RigidBodyParams(I, gg_rate2_s2=mu / R**3, r_hat_C=r_hat)
    A0 = fl.krylov_to_dcm(0.2, -0.5, 1.0)
    w0 = np.radians([0.0, 4.0, 4.0])
    t = np.array([0.0, 10.0])
    # the Python truth with the frame C = N inertially fixed and the body at R r_hat
    sig, w = attitude.propagate(dcm_to_mrp(A0), w0, I, t, r_N=lambda _t: R * r_hat, mu=mu)
    A_py = mrp_to_dcm(sig[-1])
    A_fl, w_fl = fl.propagate_rigid_body(body, A0, w0, 10.0, steps=1000)
    assert np.abs(A_fl - A_py).max() < 1e-9  # RK4 truncation ~4e-8 at 200 steps, ~1e-10 at 1000
    assert np.abs(w_fl - w[-1]).max() < 1e-9
    # and the torque mattered: the torque-free motion differs
    A_free, _ = fl.propagate_rigid_body(fl.RigidBodyParams(I), A0, w0, 10.0, steps=200)
    assert np.abs(A_free - A_py).max() > 1e-3


def test_bad_inputs_raise_clear_errors():
    cam = fl.MonoCamera(F, CX, CY)
    with pytest.raises(ValueError, match="markers_B"):
        fl.MonoPoseEstimator(cam, np.zeros((4, 2)), fl.MonoPoseConfig())
    with pytest.raises(ValueError, match="too_few_points"):
        fl.MonoPoseEstimator(cam, _corners()[:2], fl.MonoPoseConfig())
    with pytest.raises(ValueError, match="MonoPoseConfig"):
        fl.MonoPoseConfig(population=2)
    with pytest.raises(ValueError, match="position"):
        fl.MonoPoseConfig(position="eq7")
    with pytest.raises(ValueError):
        fl.MonoCamera(-1.0, 0.0, 0.0)
    est = fl.MonoPoseEstimator(cam, _corners(), fl.MonoPoseConfig())
    with pytest.raises(ValueError, match="uv must have shape"):
        est.estimate(np.zeros((7, 2)))
    uv = np.full((8, 2), np.nan)
    assert est.estimate(uv).status == fl.Status.NON_FINITE
    with pytest.raises(ValueError, match="RigidBodyParams"):
        fl.RigidBodyParams(np.array([1.0, 1.0, 5.0]))
    with pytest.raises(ValueError, match="bad_time"):
        fl.propagate_rigid_body(fl.RigidBodyParams(np.ones(3)), np.eye(3), np.zeros(3), 0.0)


def test_separation_campaign_end_to_end(tmp_path):
    from stereonav.montecarlo import CampaignConfig, run_campaign
    from stereonav.montecarlo.kinds import campaign_kind
    from stereonav.montecarlo.trials import limit_frames
    from stereonav.sim.scenario import load_preset

    preset = limit_frames(load_preset("cubesat-separation"), 31)
    kind = campaign_kind(preset)
    assert kind.name == "separation"
    cfg = CampaignConfig(scenario="cubesat-separation", preset=preset, trials=2, seed=0, frames=31, trial_fn=kind.trial)
    res = run_campaign(cfg, tmp_path / "sep", progress=False, report=True)
    s = json.loads((tmp_path / "sep" / "summary.json").read_text())
    assert s["kind"] == "separation" and s["trials"]["ok"] == 2
    assert s["frames"]["scored"] == 62
    o = s["overall"]
    assert 0.0 < o["rot_err_deg"]["median"] < 2.0 and 0.0 < o["rc_err_m"]["median"] < 0.05
    assert o["generations_mean"] < o["np_generations_mean"]  # the prior saves generations
    assert s["range_bins"] and s["time_bins"]
    assert (tmp_path / "sep" / "errors_vs_time.png").stat().st_size > 1000
    assert (tmp_path / "sep" / "errors_vs_range.png").exists()
    assert "paper 001" in (tmp_path / "sep" / "report.html").read_text()
    # the same campaign again is byte-identical (deterministic seeds, C++ DE seeded)
    res2 = run_campaign(cfg, tmp_path / "sep2", progress=False, report=False)
    assert res2.summary == res.summary | {"campaign": res2.summary["campaign"]}
