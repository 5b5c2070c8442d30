"""Smoke test of the peer benchmarks in tools/bench/: each runs in its tiny mode, prints JSON lines
with the documented keys, and the numbers are finite. The benchmarks' figures are in
tools/bench/README.md; this only checks that the scripts run and report."""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "tools" / "bench"


def _run(script: str) -> list[dict]:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, str(BENCH / script), "--tiny"], capture_output=True, text=True,
                         timeout=60, env=env, check=True).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.startswith("{")]
    assert rows, out
    assert "|---" in out  # the markdown table follows the JSON lines
    return rows


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


@pytest.mark.timeout(60)
def test_de_vs_scipy_tiny():
    rows = _run("bench_de_vs_scipy.py")
    assert {r["strategy"] for r in rows} == {"rand1bin", "best1bin"}
    for r in rows:
        assert r["bench"] == "de_vs_scipy"
        for k in ("n_points", "NP", "generations", "F", "CR", "cost_at_truth", "machine"):
            assert k in r
        for opt in ("flight", "scipy", "scipy_vec", "scipy_ccost"):
            for k in ("time_s", "cost_median", "cost_min", "evaluations"):
                assert _finite(r[opt][k]), (opt, k, r[opt])
            assert r[opt]["time_s"] > 0 and r[opt]["cost_median"] >= 0
            # same NP and generations: NP (G + 1) evaluations for both optimisers
            assert r[opt]["evaluations"] == r["NP"] * (r["generations"] + 1)
        for m in ("scipy", "scipy_vec", "scipy_ccost"):
            assert _finite(r[f"speed_ratio_{m}"]) and r[f"speed_ratio_{m}"] > 0
            assert _finite(r[f"cost_ratio_{m}"])


@pytest.mark.timeout(60)
def test_robust_vs_peer_tiny():
    rows = _run("bench_robust_vs_peer.py")
    scored = [r for r in rows if r["bench"] == "robust_vs_peer"]
    names = {r["estimator"] for r in scored}
    assert {"stereonav_fast", "stereonav_paper", "ref_kabsch_true_inliers"} <= names
    assert any(n.startswith("cv2_") for n in names)  # OpenCV is a project requirement
    tuned = {r["estimator"]: r for r in rows if r["bench"] == "robust_vs_peer_tuning"}
    for r in scored:
        for k in ("range_m", "w", "pairs", "failures", "failure_rate", "rot_rms_deg", "rot_median_deg",
                  "rc_rms_m", "rc_median_m", "time_median_ms", "machine"):
            assert k in r, k
        assert 0.0 <= r["failure_rate"] <= 1.0
        assert _finite(r["time_median_ms"]) and r["time_median_ms"] > 0
        if r["failures"] < r["pairs"]:
            for k in ("rot_rms_deg", "rot_median_deg", "rc_rms_m", "rc_median_m"):
                assert _finite(r[k]) and r[k] >= 0, (r["estimator"], k, r[k])
        if r["estimator"] in tuned:
            assert r["k"] == tuned[r["estimator"]]["k"] and _finite(r["threshold_m"])
    stereonav = [r for r in scored if r["estimator"].startswith("stereonav")]
    assert all(r["failures"] < r["pairs"] for r in stereonav)


@pytest.mark.timeout(60)
def test_mono_vs_solvepnp_tiny():
    rows = _run("bench_mono_vs_solvepnp.py")
    by = {r["row"]: r for r in rows if "row" in r}
    assert {"ours_prior", "ours_noprior", "cv2_iterative", "cv2_sqpnp"} <= set(by)
    for r in by.values():
        assert r["frames"] > 0 and 0.0 <= r["failure_rate"] <= 1.0
        assert _finite(r["angle_deg"]["median"]) and _finite(r["time_per_frame_us"])
    # the dynamics prior saves DE generations on the same frames
    assert by["ours_prior"]["generations_mean"] < by["ours_noprior"]["generations_mean"]
    studies = [r for r in rows if "study" in r]
    assert len(studies) == 4
def test_frontend_vs_cv2_tiny():
    rows = _run("bench_frontend_vs_cv2.py")
    assert [r["case"] for r in rows] == ["roi"]
    for r in rows:
        for side in ("flight", "cv2"):
            assert _finite(r[side]["ms"]) and r[side]["ms"] > 0
            assert 0.0 <= r[side]["inlier_ratio"] <= 1.0 and r[side]["count_median"] > 0
        assert _finite(r["ratio_cv2_over_flight"]) and r["ratio_cv2_over_flight"] > 0
def test_filter_vs_filterpy_tiny():
    (r,) = _run("bench_filter_vs_filterpy.py")
    assert r["bench"] == "filter_vs_filterpy"
    for k in ("flight", "filterpy", "filterpy_F"):
        assert _finite(r[k]["time_per_step_s"]) and r[k]["time_per_step_s"] > 0
    assert _finite(r["filterpy"]["speed_ratio"])
    assert r["max_rel_diff_x"] < 1e-9 and r["max_rel_diff_P"] < 1e-9
