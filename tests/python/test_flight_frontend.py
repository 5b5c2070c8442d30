"""The flight image front-end (stereonav.flight.FrontEnd) from Python: the binding's contract,
degenerate images, and accuracy on rendered debris-approach frames against the renderer's truth
and against the same pipeline assembled from plain cv2 calls (tools/bench/cv2_frontend.py)."""
import sys
from pathlib import Path

import numpy as np
import pytest

import stereonav.flight as fl

BENCH = Path(__file__).resolve().parents[2] / "tools" / "bench"


@pytest.fixture(scope="module")
def frames30():
    """Three rendered frames of the debris approach started at 30 m (window, 0.7 px blur, 2 DN)."""
    from stereonav.frontend_study import render_sequence
    from stereonav.sim.scenario import load_preset

    p = load_preset("debris-approach", {"relative.r0_m": [29.0, 7.25, 1.81]})
    return render_sequence(p, 21, 3)


def _cam():
    return fl.StereoCamera(focal_px=1000.0, cx=160.0, cy=120.0, baseline_m=0.3)


def test_config_defaults_and_errors():
    c = fl.FrontEndConfig()
    assert c.max_features == 200 and c.min_features == 8 and c.auto_roi
    assert fl.FrontEndConfig(max_features=50, ncc_min=0.7).max_features == 50
    with pytest.raises(TypeError, match="no field 'bogus'"):
        fl.FrontEndConfig(bogus=1)
    with pytest.raises(ValueError, match="capacity_exceeded"):
        fl.FrontEnd(_cam(), fl.FrontEndConfig(max_features=fl.MAX_FEATURES + 1))
    with pytest.raises(ValueError, match="invalid_argument"):
        fl.FrontEnd(_cam(), fl.FrontEndConfig(klt_window_px=4))
    fe = fl.FrontEnd(_cam())
    lo, hi = fe.disparity_window
    assert lo == 1 and hi == int(np.ceil(300.0 / 10.0)) + 2  # d = f B / range over [10, 150] m, +-2 px
    img = np.zeros((64, 64), np.uint8)
    with pytest.raises(TypeError, match="uint8"):
        fe.process(img.astype(np.float32), img)
    with pytest.raises(ValueError, match="2-D"):
        fe.process(np.zeros((64, 64, 3), np.uint8), img)
    assert fe.process(img, np.zeros((64, 65), np.uint8)).status == fl.Status.INVALID_ARGUMENT
    assert fe.process(np.zeros((8, 8), np.uint8), np.zeros((8, 8), np.uint8)).status == fl.Status.INVALID_ARGUMENT


@pytest.mark.parametrize("kind", ["blank", "saturated", "noise", "out_of_view", "few"])
def test_degenerate_images_give_status_and_no_rows(kind, frames30):
    rig, _, _, fr = frames30
    left, right, origin, _ = fr[0]
    fe = fl.FrontEnd(fl.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m))
    assert fe.process(left, right, origin=origin).status == fl.Status.OK
    h, w = left.shape
    rng = np.random.default_rng(1)
    if kind == "blank":
        bad = np.zeros((h, w), np.uint8)
    elif kind == "saturated":
        bad = np.full((h, w), 255, np.uint8)
    elif kind == "noise":
        bad = np.clip(rng.normal(4, 2, (h, w)), 0, 255).astype(np.uint8)
    elif kind == "out_of_view":  # the target left the window: only its edge strip remains
        bad = np.zeros((h, w), np.uint8)
        bad[:, :3] = left[:, :3]
    else:  # fewer than min_features corners: one bright square
        bad = np.zeros((h, w), np.uint8)
        bad[h // 3:h // 3 + 20, w // 3:w // 3 + 20] = 200
    r = fe.process(bad, bad, origin=origin)
    assert r.status == fl.Status.TOO_FEW_POINTS
    assert r.count == 0 and r.uvL_t.shape == (0, 2) and r.uvR_t1.shape == (0, 2)
    assert r.features_left.shape == (0, 2)
    again = fe.process(left, right, origin=origin)
    assert again.status == fl.Status.OK and not again.linked and again.count == 0


def test_rendered_pair_accuracy_and_end_to_end(frames30):
    from stereonav.frontend_study import corner_errors
    from stereonav.montecarlo.frontend import surface_truth
    from stereonav.montecarlo.trials import flight_camera
    from stereonav.sim.measurements import motion_truth
    from stereonav.sim.mrp import mrp_to_dcm

    rig, shape, truth, fr = frames30
    fe = fl.FrontEnd(flight_camera(rig))
    first = fe.process(fr[0][0], fr[0][1], origin=fr[0][2])
    assert first.status == fl.Status.OK and not first.linked and first.count == 0 and first.uvL_t.shape == (0, 2)
    r = fe.process(fr[1][0], fr[1][1], origin=fr[1][2])
    assert r.status == fl.Status.OK and r.linked
    assert r.count >= 60
    rows = (r.uvL_t, r.uvR_t, r.uvL_t1, r.uvR_t1)
    C = mrp_to_dcm(truth.sigma_TC)
    same, _, _ = surface_truth(rig, shape, truth.r_TC_C[0], C[0], truth.r_TC_C[1], C[1], *rows)
    assert same.mean() >= 0.9
    # Rows at a true texture corner: positions within a fraction of a pixel, disparity much better
    # (the detector's bias on small blurred L-corners is common to both images).
    e = corner_errors(fr[0][3], fr[1][3], *rows)
    assert len(e) >= 10
    assert np.median(np.abs(e[:, :3])) < 0.6
    assert np.median(np.abs(e[:, 0] - e[:, 2])) < 0.1
    # End to end: the rows go straight into the estimator.
    est = fl.MotionEstimator(flight_camera(rig), fl.EstimatorConfig(method="fast", pixel_sigma_px=0.15))
    res = est.estimate(*rows)
    assert res.status == fl.Status.OK
    s_true, rc_true = motion_truth(truth.r_TC_C[:1], C[:1], truth.r_TC_C[1:2], C[1:2])
    dA = mrp_to_dcm(np.asarray(res.sigma)) @ mrp_to_dcm(s_true[0]).T
    rot_err_deg = np.degrees(np.arccos(np.clip((np.trace(dA) - 1) / 2, -1, 1)))
    assert rot_err_deg < 1.0


def test_same_correspondences_as_plain_cv2_pipeline(frames30):
    sys.path.insert(0, str(BENCH))
    from cv2_frontend import Cv2FrontEnd

    from stereonav.montecarlo.trials import flight_camera

    rig, _, _, fr = frames30
    fe, peer = fl.FrontEnd(flight_camera(rig)), Cv2FrontEnd(rig.focal_px, rig.baseline_m)
    for f in fr[:2]:
        a, b = fe.process(f[0], f[1], origin=f[2]), peer.process(f[0], f[1], origin=f[2])
    assert a.count > 50 and abs(a.count - b.count) <= 0.05 * a.count
    A = np.hstack([a.uvL_t, a.uvR_t, a.uvL_t1, a.uvR_t1])
    B = np.hstack([b.uvL_t, b.uvR_t, b.uvL_t1, b.uvR_t1])
    d = np.abs(A[:, None, :] - B[None]).max(axis=2).min(axis=1)
    assert np.mean(d < 0.02) >= 0.95
