"""Monte Carlo campaign engine: storage, SIGKILL + resume, Dask, errors, seeds, summary.

The campaigns here use the synthetic trial functions of ``mc_synthetic.py`` (milliseconds per
trial, same per-pair arrays as the real debris trial), so they test the engine, not the physics;
test_montecarlo_debris.py runs the real trial.
"""
from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stereonav.montecarlo import CampaignConfig, ConfigMismatch, run_campaign, trial_seed
from stereonav.montecarlo.store import CampaignStore, pack_arrays, unpack_arrays
from stereonav.montecarlo.summary import RANGE_BINS_M, load_campaign_arrays
from stereonav.sim.scenario import load_preset

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
STEREONAV = REPO / ".venv" / "bin" / "stereonav"
SYN = "mc_synthetic:synthetic_trial"


@pytest.fixture(scope="module")
def preset():
    return load_preset("debris-approach")


@pytest.fixture(autouse=True)
def _tests_on_path(monkeypatch):
    """Worker processes (spawned pools, Dask workers, CLI subprocesses) import mc_synthetic."""
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))


def _cfg(preset, trials=6, seed=3, fn=SYN, **kw):
    return CampaignConfig(scenario="debris-approach", preset=preset, trials=trials, seed=seed, trial_fn=fn, **kw)


def _rows(db: Path) -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return con.execute("SELECT idx, status, seed FROM trials ORDER BY idx").fetchall()
    except sqlite3.OperationalError:  # table not created yet
        return []
    finally:
        con.close()


def _cli_cmd(out: Path, trials: int, workers: int, fn: str = SYN, extra=()):
    exe = [str(STEREONAV)] if STEREONAV.exists() else [sys.executable, "-m", "stereonav.cli"]
    return exe + ["run", "debris-approach", "--trials", str(trials), "--seed", "11", "--workers", str(workers),
                  "--out", str(out), "--trial-fn", fn, "--no-report", *extra]


# ---------------------------------------------------------------------------------------------
def test_trial_seed_is_the_spawned_child_and_independent_of_count():
    for base in (0, 7, 2**40):
        kids = np.random.SeedSequence(base).spawn(12)
        for i in (0, 5, 11):
            want = int(kids[i].generate_state(1, np.uint64)[0]) & ((1 << 63) - 1)
            assert trial_seed(base, i) == want
    assert len({trial_seed(0, i) for i in range(1000)}) == 1000
    assert trial_seed(0, 1) != trial_seed(1, 1)


def test_npz_blob_roundtrip():
    arrays = {"a": np.arange(5.0), "b": np.array([True, False]), "c": np.full((3, 2), np.nan, dtype=np.float32)}
    back = unpack_arrays(pack_arrays(arrays))
    assert set(back) == set(arrays)
    for k in arrays:
        np.testing.assert_array_equal(back[k], arrays[k])
        assert back[k].dtype == arrays[k].dtype
    with pytest.raises(TypeError):
        pack_arrays({"x": np.array([object()])})


def test_sigkill_mid_campaign_then_resume_matches_uninterrupted(tmp_path):
    """SIGKILL the CLI (and its worker processes) when the DB holds some but not all trials; the
    same command resumes, no trial is lost or duplicated, and summary.json is byte-identical."""
    n = 14
    killed = tmp_path / "killed"
    env = dict(os.environ, MC_TEST_SLEEP_S="0.35")
    proc = subprocess.Popen(_cli_cmd(killed, n, 2, extra=["--no-progress"]), env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    db = killed / "campaign.sqlite"
    deadline = time.monotonic() + 90
    stored = 0
    while time.monotonic() < deadline and proc.poll() is None:
        if db.exists():
            stored = len(_rows(db))
            if 1 <= stored < n:
                break
        time.sleep(0.05)
    assert proc.poll() is None, f"campaign ended before it could be killed: {proc.communicate()}"
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its pool, as a killed job would be
    proc.wait(timeout=30)
    after_kill = _rows(db)
    assert 1 <= len(after_kill) < n, f"kill was not mid-way: {len(after_kill)} of {n} stored"

    res = subprocess.run(_cli_cmd(killed, n, 2), env=dict(os.environ, MC_TEST_SLEEP_S="0"), capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert f"{len(after_kill)} of {n} trials already stored" in res.stderr
    rows = _rows(db)
    assert [r[0] for r in rows] == list(range(n))
    assert all(r[1] == "ok" for r in rows)
    # trials stored before the kill were kept, not re-run (same rows, same seeds)
    assert set(after_kill) <= set(rows)
    assert [int(r[2]) for r in rows] == [trial_seed(11, i) for i in range(n)]

    fresh = tmp_path / "fresh"
    res2 = subprocess.run(_cli_cmd(fresh, n, 1), env=dict(os.environ, MC_TEST_SLEEP_S="0"), capture_output=True,
                          text=True, timeout=120)
    assert res2.returncode == 0, res2.stderr
    a, b = (killed / "summary.json").read_bytes(), (fresh / "summary.json").read_bytes()
    assert a == b
    s = json.loads(a)
    assert s["trials"]["ok"] == n and s["pairs"]["scored"] > 0
    assert "wall_s" in json.loads((killed / "timing.json").read_text())
    assert "wall_s" not in a.decode()


def test_resume_with_other_settings_is_refused(tmp_path, preset, capsys):
    out = tmp_path / "c"
    run_campaign(_cfg(preset, trials=2), out, progress=False, report=False)
    with pytest.raises(ConfigMismatch, match=r"refusing to resume.*seed"):
        run_campaign(_cfg(preset, trials=2, seed=4), out, progress=False, report=False)
    from stereonav.cli import main

    rc = main(["run", "debris-approach", "--trials", "2", "--seed", "3", "--workers", "1", "--out", str(out),
               "--trial-fn", SYN, "--no-report", "--no-progress", "--set", "camera.baseline_m=0.5"])
    err = capsys.readouterr().err
    assert rc == 3
    assert "refusing to resume" in err and "camera.baseline_m" in err


def test_extending_a_campaign_reuses_stored_trials(tmp_path, preset):
    out = tmp_path / "ext"
    r1 = run_campaign(_cfg(preset, trials=3), out, progress=False, report=False)
    assert r1.ran == 3
    r2 = run_campaign(_cfg(preset, trials=5), out, progress=False, report=False)
    assert (r2.ran, r2.skipped) == (2, 3)
    ref = run_campaign(_cfg(preset, trials=5), tmp_path / "ref", progress=False, report=False)
    assert (out / "summary.json").read_bytes() == (tmp_path / "ref" / "summary.json").read_bytes()
    assert ref.summary["trials"]["ok"] == 5


def test_local_pool_equals_in_process(tmp_path, preset):
    a = run_campaign(_cfg(preset, trials=5), tmp_path / "w1", workers=1, progress=False, report=False)
    b = run_campaign(_cfg(preset, trials=5), tmp_path / "w2", workers=2, progress=False, report=False)
    assert (tmp_path / "w1" / "summary.json").read_bytes() == (tmp_path / "w2" / "summary.json").read_bytes()
    with CampaignStore(tmp_path / "w2") as st:
        pids = {r["worker"].split(":")[1] for r in st.iter_trials(with_arrays=False)}
    assert str(os.getpid()) not in pids  # really ran in worker processes
    assert a.summary == b.summary


def test_dask_local_cluster_equals_local(tmp_path, preset):
    distributed = pytest.importorskip("distributed")
    os.environ["MC_TEST_SLEEP_S"] = "0.05"
    try:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                      silence_logs=40) as cluster:
            run_campaign(_cfg(preset, trials=8), tmp_path / "dask", scheduler=cluster.scheduler_address,
                         progress=False, report=False)
    finally:
        os.environ.pop("MC_TEST_SLEEP_S", None)
    run_campaign(_cfg(preset, trials=8), tmp_path / "local", workers=1, progress=False, report=False)
    assert (tmp_path / "dask" / "summary.json").read_bytes() == (tmp_path / "local" / "summary.json").read_bytes()
    with CampaignStore(tmp_path / "dask") as st:
        recs = list(st.iter_trials(with_arrays=False))
    assert len(recs) == 8
    assert str(os.getpid()) not in {r["worker"].split(":")[1] for r in recs}


def test_failing_trial_is_recorded_and_campaign_completes(tmp_path, preset):
    n = 9
    res = run_campaign(_cfg(preset, trials=n, fn="mc_synthetic:failing_trial"), tmp_path / "f", workers=2,
                       progress=False, report=True)
    bad = [i for i in range(n) if trial_seed(3, i) % 3 == 0]
    assert 0 < len(bad) < n, "seed choice must give some failing and some passing trials"
    s = res.summary
    assert s["trials"]["error"] == len(bad) and s["trials"]["ok"] == n - len(bad)
    assert s["trials"]["error_indices"] == bad
    with CampaignStore(tmp_path / "f") as st:
        recs = {r["idx"]: r for r in st.iter_trials()}
    assert sorted(recs) == list(range(n))
    for i in bad:
        assert recs[i]["status"] == "error"
        tb = recs[i]["traceback"]
        assert "Traceback (most recent call last)" in tb and "failing_trial" in tb
        assert f"synthetic failure for seed {trial_seed(3, i)}" in tb
        assert recs[i]["arrays"] == {}
    assert "synthetic failure" in s["trials"]["error_messages"][str(bad[0])]
    assert "Error trials" in (tmp_path / "f" / "report.html").read_text()


def test_worker_process_crash_is_an_error_trial(tmp_path, preset):
    """A trial that kills its worker process (like a segfault) is retried alone, then recorded."""
    n = 6
    res = run_campaign(_cfg(preset, trials=n, fn="mc_synthetic:crashing_trial"), tmp_path / "crash", workers=2,
                       progress=False, report=False)
    bad = [i for i in range(n) if trial_seed(3, i) % 4 == 1]
    assert 0 < len(bad) < n
    assert res.summary["trials"]["error_indices"] == bad
    assert res.summary["trials"]["ok"] == n - len(bad)
    assert "worker process died" in res.summary["trials"]["error_messages"][str(bad[0])]


def test_summary_numbers_follow_from_the_stored_arrays(tmp_path, preset):
    res = run_campaign(_cfg(preset, trials=4), tmp_path / "s", progress=False, report=False)
    s = res.summary
    with CampaignStore(tmp_path / "s") as st:
        a, tag, _ = load_campaign_arrays(st, 4)
    scored = a["has_data"].astype(bool)
    ok = scored & (a["status"] == 0)
    assert s["pairs"]["total"] == a["status"].size and s["pairs"]["scored"] == int(scored.sum())
    assert s["pairs"]["failures"] == int((scored & (a["status"] != 0)).sum()) > 0
    assert len(s["range_bins"]) == len(RANGE_BINS_M) - 1
    b = next(x for x in s["range_bins"] if x["range_m"] == [60.0, 100.0])
    sel = ok & (a["range_m"] >= 60) & (a["range_m"] < 100)
    e, bound = a["rot_err_deg"][sel], a["crb_rot_deg"][sel]
    assert b["rotation_deg"]["rms"] == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=1e-9)
    assert b["rotation_deg"]["max"] == pytest.approx(e.max(), rel=1e-9)
    cr = b["cramer_rao"]["rotation"]
    assert cr["rms_ratio"] == pytest.approx(np.sqrt(np.mean(e ** 2)) / np.sqrt(np.mean(bound ** 2)), rel=1e-9)
    assert cr["median_ratio"] == pytest.approx(np.median(e / bound), rel=1e-9)
    assert cr["p90_ratio"] == pytest.approx(np.percentile(e / bound, 90), rel=1e-9)
    assert sum(x["pairs"] for x in s["range_bins"]) == s["pairs"]["total"]
    for key in ("rotation_deg", "translation_rc_m", "omega_deg_s", "centroid_m"):
        assert set(s["overall"][key]) == {"n", "rms", "max", "median", "p95"}
    assert s["paper_000"]["paper_max_translation_m"] == 1.2 and s["paper_000"]["paper_max_rotation_deg"] == 0.2
    assert s["inlier_ratio"]["nominal"] == 0.75 and 0.6 < s["inlier_ratio"]["seen"]["median"] < 0.8


def tracker_subsampled_trial(preset, seed, *, method="fast", mode="measurements", frames=None):
    """synthetic_trial plus a tracker status per pair (some 10 = rejected) and the Cramér–Rao bound
    only on every 10th pair, as the debris trial stores them."""
    from mc_synthetic import synthetic_trial

    res = synthetic_trial(preset, seed, method=method, mode=mode, frames=frames)
    a = res["arrays"]
    P = a["status"].size
    rng = np.random.default_rng(seed + 1)
    a["tracker_status"] = np.where(a["status"] != 0, a["status"], np.where(rng.random(P) < 0.05, 10, 0)).astype(np.uint8)
    a["k0"] = np.arange(P, dtype=np.int32)
    for k in ("crb_rot_deg", "crb_rc_m"):
        a[k] = np.where(a["k0"] % 10 == 0, a[k], np.nan)
    return res


def test_summary_tracker_rejections_and_subsampled_bound(tmp_path, preset):
    fn = "test_montecarlo_campaign:tracker_subsampled_trial"
    res = run_campaign(_cfg(preset, trials=3, fn=fn), tmp_path / "t", progress=False, report=True)
    s = res.summary
    with CampaignStore(tmp_path / "t") as st:
        a, _, _ = load_campaign_arrays(st, 3)
    scored = a["has_data"].astype(bool)
    ok = scored & (a["status"] == 0)
    rej = a["tracker_status"] == 10
    assert s["overall"]["tracker"] == {"updates": int(ok.sum()), "rejected": int((ok & rej).sum()),
                                       "rejected_fraction": pytest.approx((ok & rej).sum() / ok.sum(), rel=1e-9)}
    assert 0.01 < s["overall"]["tracker"]["rejected_fraction"] < 0.1
    sub = np.isfinite(a["crb_rot_deg"])
    assert s["pairs"]["crb_evaluated"] == int((scored & sub).sum()) < s["pairs"]["scored"] / 5
    for b in s["range_bins"]:
        sel = ok & (a["range_m"] >= b["range_m"][0]) & (a["range_m"] < (b["range_m"][1] or np.inf))
        assert b["tracker"]["updates"] == int(sel.sum()) and b["tracker"]["rejected"] == int((sel & rej).sum())
        assert b["omega_deg_s"]["n"] == b["centroid_m"]["n"] == int(sel.sum())  # all pairs, not the subsample
        cr = b["cramer_rao"]["rotation"]
        assert cr["n"] == int((sel & sub).sum())
        if cr["n"]:  # bound RMS and ratios from the subsample (like for like)
            e, bound = a["rot_err_deg"][sel & sub], a["crb_rot_deg"][sel & sub]
            assert cr["bound_rms"] == pytest.approx(np.sqrt(np.mean(bound ** 2)), rel=1e-9)
            assert cr["rms_ratio"] == pytest.approx(np.sqrt(np.mean(e ** 2) / np.mean(bound ** 2)), rel=1e-9)
    html_text = (tmp_path / "t" / "report.html").read_text()
    assert "tracker rejected" in html_text and "every 10th pair" in html_text


def test_report_opens_in_headless_chromium(tmp_path, preset):
    chromium = next((c for c in ("chromium", "chromium-browser", "google-chrome") if _which(c)), None)
    if chromium is None:
        pytest.skip("no chromium on this machine")
    out = tmp_path / "rep"
    res = run_campaign(_cfg(preset, trials=3), out, progress=False, report=True)
    html_path = res.report
    assert html_path == out / "report.html"
    pngs = sorted(p.name for p in out.glob("*.png"))
    for name in ("errors_vs_time.png", "errors_vs_range.png", "inlier_ratio.png", "stereo_frame.png", "crb_ratio.png"):
        assert name in pngs
    dom = subprocess.run([chromium, "--headless", "--disable-gpu", "--no-sandbox", "--virtual-time-budget=10000",
                          "--dump-dom", html_path.as_uri()], capture_output=True, text=True, timeout=90).stdout
    n_img = dom.count("<img ")
    assert n_img >= 5
    assert f'data-images-loaded="{n_img}/{n_img}"' in dom, dom[:400]
    assert dom.count("<table") >= 3
    assert "paper 000" in dom and "Cramér–Rao" in dom
    shot = tmp_path / "shot.png"
    subprocess.run([chromium, "--headless", "--disable-gpu", "--no-sandbox", f"--screenshot={shot}",
                    "--window-size=1200,2000", html_path.as_uri()], capture_output=True, timeout=90)
    assert shot.exists() and shot.stat().st_size > 10_000


def _which(name):
    from shutil import which

    return which(name)
