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


@pytest.fixture(scope="module")
def trial_all_crb(preset):
    """The same trial with the Cramér–Rao bound of every pair (crb_stride=1)."""
    return debris_trial(preset, 2024, method="fast", mode="measurements", frames=41, crb_stride=1)


def test_debris_trial_arrays_and_accuracy(trial, trial_all_crb):
    a = trial["arrays"]
    for k in REQUIRED:
        assert k in a and a[k].shape == (40,), k
    ok = (a["status"] == 0) & a["has_data"]
    assert ok.mean() > 0.9
    assert np.all(a["range_m"] > 75)  # the first 4 s of the approach from 80 m
    np.testing.assert_allclose(np.diff(a["t_s"]), 0.1, rtol=1e-9)
    a = trial_all_crb["arrays"]
    rot, bound = a["rot_err_deg"][ok], a["crb_rot_deg"][ok]
    assert np.all(np.isfinite(rot)) and np.all(bound > 0)
    # a single pair at 80 m: the error is of the order of the per-pair bound (DESIGN.md section 6)
    assert 0.1 < np.median(rot / bound) < 5
    assert np.median(a["rc_err_m"][ok]) < 3 * np.median(a["crb_rc_m"][ok])
    assert np.nanmedian(a["inlier_ratio_seen"]) == pytest.approx(0.75, abs=0.06)
    assert np.nanmean(a["inlier_precision"]) > 0.9
    assert np.all(np.isnan(a["rot_err_deg"][a["status"] != 0]))


def test_crb_is_evaluated_on_every_10th_pair(trial, trial_all_crb):
    from stereonav.montecarlo.trials import CRB_PAIR_STRIDE

    a, full = trial["arrays"], trial_all_crb["arrays"]
    assert CRB_PAIR_STRIDE == 10
    sub = a["k0"] % CRB_PAIR_STRIDE == 0
    assert sub.sum() == 4  # pairs 0, 10, 20, 30 of 40
    for k in ("crb_rot_deg", "crb_rc_m"):
        assert np.all(np.isnan(a[k][~sub])), k
        assert np.all(np.isfinite(full[k])) and np.all(full[k] > 0), k
        np.testing.assert_array_equal(a[k][sub], full[k][sub], err_msg=k)  # the subsample is the same bound
    for k, v in a.items():  # nothing else depends on the stride
        if not k.startswith("crb_"):
            np.testing.assert_array_equal(full[k], v, err_msg=k)
    assert trial["scalars"]["time_crb_s"] < trial_all_crb["scalars"]["time_crb_s"]


def test_tracker_runs_in_every_trial(trial):
    from stereonav.montecarlo.trials import TRACKER_REJECTED

    a = trial["arrays"]
    assert a["tracker_status"].shape == (40,) and a["tracker_status"].dtype == np.uint8
    ok = a["status"] == 0
    # OK increments are accepted or rejected by the tracker (its gate, or below its SNR floor: at 80 m
    # most single-pair increments are); failed ones pass their own status on
    assert set(np.unique(a["tracker_status"][ok]).tolist()) <= {0, TRACKER_REJECTED}
    # real tracker errors: finite (at 80 m the rate is still far from converged after 4 s)
    assert np.all(np.isfinite(a["omega_err_deg_s"])) and np.all(np.isfinite(a["centroid_err_m"]))
    assert np.all(a["omega_err_deg_s"] < 2 * np.linalg.norm([0.0, 4.0, 4.0]))
    assert np.median(a["centroid_err_m"]) < 0.3  # the visible-surface centroid, about a radius off the CoM


def test_tracker_converges_at_close_range():
    p = load_preset("debris-approach", {"relative.r0_m": [15.0, 3.0, 1.0]})
    a = debris_trial(p, 2024, method="fast", mode="measurements", frames=41)["arrays"]
    assert np.all(a["tracker_status"] == 0)
    # measured: 0.12 deg/s after the first pair, 0.02-0.045 deg/s after 1 s; centroid 0.09-0.11 m
    assert np.median(a["omega_err_deg_s"][10:]) < 0.1
    assert a["omega_err_deg_s"][10:].max() < 0.2
    assert np.median(a["centroid_err_m"]) < 0.2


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
    a = debris_trial(p, 7, method="fast", mode="images", frames=4, crb_stride=1)["arrays"]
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
    # the flight tracker's errors are real now, and its rejections are counted (per bin and overall)
    for key in ("omega_deg_s", "centroid_m"):
        assert far[key]["n"] == far["scored"] - far["failures"] and far[key]["rms"] > 0, key
    assert far["tracker"]["updates"] == far["scored"] - far["failures"]
    from stereonav.montecarlo.store import CampaignStore
    from stereonav.montecarlo.summary import load_campaign_arrays

    with CampaignStore(out) as st:
        a, _, _ = load_campaign_arrays(st, 2)
    ok = a["has_data"].astype(bool) & (a["status"] == 0)
    assert a["tracker_status"].shape == (40,)
    assert far["tracker"]["rejected"] == int(np.sum(ok & (a["tracker_status"] == 10)))
    assert far["tracker"]["rejected_fraction"] == pytest.approx(far["tracker"]["rejected"] / ok.sum(), rel=1e-9)
    assert s["overall"]["tracker"]["updates"] == far["tracker"]["updates"]
    assert s["pairs"]["crb_evaluated"] == 4  # the bound of pairs k0 = 0 and 10 of each trial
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
