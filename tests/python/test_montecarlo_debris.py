"""The real debris trial (simulation + flight estimator + scoring) and `stereonav run` end to end."""
from __future__ import annotations

import json

import numpy as np
import pytest

fl = pytest.importorskip("stereonav.flight")
if not hasattr(fl, "estimate_sequence"):
    pytest.skip("stereonav.flight has no estimate_sequence yet", allow_module_level=True)

from stereonav.montecarlo.trials import debris_trial  # noqa: E402
from stereonav.sim.mrp import mrp_to_dcm  # noqa: E402
from stereonav.sim.scenario import load_preset  # noqa: E402

REQUIRED = ("t_s", "range_m", "status", "rot_err_deg", "rc_err_m", "has_data", "crb_rot_deg", "crb_rc_m",
            "omega_err_deg_s", "centroid_err_m", "inlier_ratio_true", "inlier_ratio_seen")


@pytest.fixture(scope="module")
def preset():
    return load_preset("debris-approach")


@pytest.fixture(scope="module")
def trial(preset):
    return debris_trial(preset, 2024, method="fast", mode="measurements", frames=41)


def test_debris_trial_arrays_and_accuracy(trial):
    a = trial["arrays"]
    for k in REQUIRED:
        assert k in a and a[k].shape == (40,), k
    ok = (a["status"] == 0) & a["has_data"]
    assert ok.mean() > 0.9
    assert np.all(a["range_m"] > 75)  # the first 4 s of the approach from 80 m
    np.testing.assert_allclose(np.diff(a["t_s"]), 0.1, rtol=1e-9)
    rot, bound = a["rot_err_deg"][ok], a["crb_rot_deg"][ok]
    assert np.all(np.isfinite(rot)) and np.all(bound > 0)
    # a single pair at 80 m: the error is of the order of the per-pair bound (DESIGN.md section 6)
    assert 0.1 < np.median(rot / bound) < 5
    assert np.median(a["rc_err_m"][ok]) < 3 * np.median(a["crb_rc_m"][ok])
    assert np.nanmedian(a["inlier_ratio_seen"]) == pytest.approx(0.75, abs=0.06)
    assert np.nanmean(a["inlier_precision"]) > 0.9
    assert np.all(np.isnan(a["rot_err_deg"][a["status"] != 0]))


def test_debris_trial_is_a_function_of_its_seed(preset, trial):
    again = debris_trial(preset, 2024, method="fast", mode="measurements", frames=41)["arrays"]
    other = debris_trial(preset, 2025, method="fast", mode="measurements", frames=41)["arrays"]
    for k, v in trial["arrays"].items():
        np.testing.assert_array_equal(again[k], v, err_msg=k)
    assert not np.array_equal(other["rot_err_deg"], trial["arrays"]["rot_err_deg"], equal_nan=True)


def test_rotation_error_is_the_principal_angle(preset):
    from stereonav.montecarlo.trials import score_pairs

    s_true = np.array([[0.01, -0.02, 0.005]])
    axis = np.array([0.0, 0.6, 0.8])
    ang = np.radians(0.3)
    d = axis * np.tan(ang / 4)  # error rotation of 0.3 deg
    A_est = mrp_to_dcm(d) @ mrp_to_dcm(s_true[0])
    from stereonav.sim.mrp import dcm_to_mrp

    est = {"status": np.array([0]), "sigma": dcm_to_mrp(A_est)[None], "r_c": np.array([[1.0, 2.0, 2.0]]),
           "inliers": np.ones((1, 4), bool), "num_inliers": np.array([4]), "iterations": np.array([1])}
    sc = score_pairs(est, s_true, np.zeros((1, 3)), np.ones((1, 4), bool), np.array([4]))
    assert sc["rot_err_deg"][0] == pytest.approx(0.3, rel=1e-6)
    assert sc["rc_err_m"][0] == pytest.approx(3.0)


def test_image_mode_trial_runs_the_front_end(preset):
    p = load_preset("debris-approach", {"relative.r0_m": [25.0, 5.0, 2.0]})
    a = debris_trial(p, 7, method="fast", mode="images", frames=4)["arrays"]
    assert a["status"].shape == (3,)
    assert np.all(a["count"] > 50) and np.all(a["n_true_inliers"] > 30)
    ok = a["status"] == 0
    assert ok.all()
    assert np.all(a["rot_err_deg"][ok] < 10 * a["crb_rot_deg"][ok])


def test_cli_run_real_trials(tmp_path):
    from stereonav.cli import main

    out = tmp_path / "camp"
    rc = main(["run", "debris-approach", "--trials", "2", "--frames", "21", "--workers", "1", "--out", str(out),
               "--no-progress", "--seed", "5"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["trials"]["ok"] == 2 and s["pairs"]["total"] == 40
    assert s["campaign"]["frames"] == 21 and s["campaign"]["method"] == "fast"
    far = next(b for b in s["range_bins"] if b["range_m"] == [60.0, 100.0])
    assert far["scored"] == s["pairs"]["scored"] > 30
    assert far["cramer_rao"]["rotation"]["rms_ratio"] is not None
    assert (out / "report.html").exists() and (out / "stereo_frame.png").exists()


def test_real_campaign_summary_independent_of_worker_count(tmp_path, preset):
    from stereonav.montecarlo import CampaignConfig, run_campaign
    from stereonav.montecarlo.trials import limit_frames

    cfg = CampaignConfig(scenario="debris-approach", preset=limit_frames(preset, 31), trials=3, seed=9, frames=31)
    run_campaign(cfg, tmp_path / "w1", workers=1, progress=False, report=False)
    run_campaign(cfg, tmp_path / "w2", workers=2, progress=False, report=False)
    a = (tmp_path / "w1" / "summary.json").read_bytes()
    assert a == (tmp_path / "w2" / "summary.json").read_bytes()
    assert json.loads(a)["pairs"]["scored"] == 90
