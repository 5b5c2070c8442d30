"""Accuracy of the frame-to-frame estimator against the Cramér–Rao bound, cell by cell.

The study of the estimator issue (DESIGN.md §6): for ranges 80/40/20/10/5 m and inlier ratios
w = 0.75/0.5/0.25, ``pairs`` independent frame pairs of the debris-approach scenario (the debris
cylinder with 60 surface landmarks, random attitude, the (0, 4, 4) °/s tumble over Δt = 0.1 s,
0.1 px noise, outliers half temporal half stereo), each estimated with no prior (zero motion as
the RANSAC start) by each method. Per cell: the RMS, median and 90th-percentile rotation error
(principal angle of A_est·A_trueᵀ) and r_c error, each divided by the RMS of the per-pair bound
(:func:`stereonav.crb.frame_pair_crb`) over the same pairs, and the failures (non-OK status).

A ratio below 1 is possible in the median (the error distribution is not Gaussian at far range:
it has heavy tails, DESIGN.md §6) but not, beyond sampling noise, in the RMS of an unbiased
estimator; at 60–80 m a single pair is near the bas-relief ambiguity (rotation angle trades
against the target's depth relief, which 0.44 m of depth noise cannot pin down), the estimator
is biased towards its starting point there, and no two-frame method attains the bound.
"""
from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from types import SimpleNamespace

import numpy as np

from stereonav.estimator_settings import NAMED_SETTINGS

RANGES_M = (80.0, 40.0, 20.0, 10.0, 5.0)
INLIER_RATIOS = (0.75, 0.5, 0.25)


def _cell(args):
    """One (range, w, method) cell: errors and bounds over ``pairs`` pairs."""
    range_m, w, method, pairs, seed = args[:5]
    overrides = args[5] if len(args) > 5 else None
    from scipy.spatial.transform import Rotation

    import stereonav.flight as f
    from stereonav.crb import frame_pair_crb
    from stereonav.sim import geometry, measurements, scenario
    from stereonav.sim import mrp as smrp
    from stereonav.sim.camera import StereoRig

    preset = scenario.load_preset("debris-approach")
    rig = StereoRig.from_preset(preset["camera"])
    shape = geometry.shape_from_preset(preset["target"])
    rng = np.random.default_rng([seed, int(range_m * 10), int(w * 100)])
    lm, nm = shape.landmarks(int(preset["target"]["landmarks"]), rng)
    cam = f.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m)
    kw = dict(method=method, use_previous_as_prior=False, seed=seed)
    if method == "paper":  # the paper's n <= 5 with a DE budget that fits the per-frame bound
        kw.update(sample_size=3, de_population=20, de_generations=30, de_refine_generations=40)
    elif method in NAMED_SETTINGS:  # a named setting of docs/results.md (e.g. "paper-4M")
        kw.update(NAMED_SETTINGS[method])
    if overrides:
        kw.update(overrides)
    est = f.MotionEstimator(cam, f.EstimatorConfig(**kw))
    direction = np.array([80.0, 20.0, 5.0]) / np.linalg.norm([80.0, 20.0, 5.0])
    dt = float(preset["scenario"]["dt_s"])
    omega_T = np.radians(preset["target"]["omega0_deg_s"])
    v = np.array(preset["relative"]["v0_mps"])
    rows = []
    for _ in range(pairs):
        r0 = direction * range_m
        C0 = smrp.mrp_to_dcm(smrp.quat_to_mrp(rng.normal(size=4)))
        C1 = Rotation.from_rotvec(omega_T * dt).as_matrix().T @ C0
        truth = SimpleNamespace(r_TC_C=np.array([r0, r0 + v * dt]), sigma_TC=smrp.dcm_to_mrp(np.array([C0, C1])),
                                t=np.array([0.0, dt]))
        fp = measurements.frame_pairs(truth, shape, lm, nm, rig, pixel_noise_px=0.1, matching_noise_px=0.1,
                                      inlier_ratio=w, outlier_temporal_fraction=0.5, p_lost=0.0, rng=rng)
        n = int(fp.count[0])
        inl = fp.is_inlier[0, :n]
        crb = frame_pair_crb(fp.p_t_C[0, :n][inl], fp.sigma[0], fp.r_c[0], rig.focal_px, rig.baseline_m, 0.1,
                             cx=rig.cx_px, cy=rig.cy_px)
        r = est.estimate(fp.uvL_t[0, :n], fp.uvR_t[0, :n], fp.uvL_t1[0, :n], fp.uvR_t1[0, :n])
        if r.ok:
            E = f.mrp_to_dcm(r.sigma) @ f.mrp_to_dcm(fp.sigma[0]).T
            rows.append((f.mrp_principal_angle(f.dcm_to_mrp(E)), np.linalg.norm(r.r_c - fp.r_c[0]),
                         crb.rot_rms_rad, crb.rc_rms_m, r.iterations))
        else:
            rows.append((np.nan, np.nan, crb.rot_rms_rad, crb.rc_rms_m, r.iterations))
    a = np.array(rows)
    ok = np.isfinite(a[:, 0])
    # The bound over the same (successful) pairs as the errors it is compared with.
    b_rot = float(np.sqrt(np.mean(a[ok, 2] ** 2)))
    b_rc = float(np.sqrt(np.mean(a[ok, 3] ** 2)))
    if not ok.any():  # every pair failed (the paper method at close range): no statistics
        nan = float("nan")
        return {"range_m": range_m, "w": w, "method": method, "pairs": pairs, "failures": int((~ok).sum()),
                "crb_rot_deg": nan, "crb_rc_m": nan, "rot_rms_ratio": nan, "rot_median_ratio": nan,
                "rot_p90_ratio": nan, "rc_rms_ratio": nan, "rc_median_ratio": nan, "rot_rms_deg": nan,
                "rc_rms_m": nan, "rot_max_deg": nan, "rc_max_m": nan, "mean_iterations": float(np.mean(a[:, 4]))}
    rms = lambda x: float(np.sqrt(np.mean(x ** 2)))  # noqa: E731
    return {"range_m": range_m, "w": w, "method": method, "pairs": pairs, "failures": int((~ok).sum()),
            "crb_rot_deg": float(np.degrees(b_rot)), "crb_rc_m": b_rc,
            "rot_rms_ratio": rms(a[ok, 0]) / b_rot, "rot_median_ratio": float(np.median(a[ok, 0])) / b_rot,
            "rot_p90_ratio": float(np.percentile(a[ok, 0], 90)) / b_rot,
            "rc_rms_ratio": rms(a[ok, 1]) / b_rc, "rc_median_ratio": float(np.median(a[ok, 1])) / b_rc,
            "rot_rms_deg": float(np.degrees(rms(a[ok, 0]))), "rc_rms_m": rms(a[ok, 1]),
            "rot_max_deg": float(np.degrees(np.max(a[ok, 0]))) if ok.any() else float("nan"),
            "rc_max_m": float(np.max(a[ok, 1])) if ok.any() else float("nan"),
            "mean_iterations": float(np.mean(a[:, 4]))}


def run_study(pairs: int = 200, methods=("fast", "paper"), workers: int = 2, seed: int = 1,
              ranges=RANGES_M, ratios=INLIER_RATIOS, progress=True) -> list[dict]:
    jobs = [(r, w, m, pairs, seed) for m in methods for r in ranges for w in ratios]
    if workers <= 1:
        return [_cell(j) for j in jobs]
    with ProcessPoolExecutor(workers) as ex:
        out = []
        for k, res in enumerate(ex.map(_cell, jobs)):
            out.append(res)
            if progress:
                print(f"  cell {k + 1}/{len(jobs)}: {res['method']} {res['range_m']:g} m w={res['w']:g} "
                      f"rot RMS/bound {res['rot_rms_ratio']:.2f} median {res['rot_median_ratio']:.2f}", flush=True)
        return out


def markdown_table(cells: list[dict]) -> str:
    lines = ["| method | range [m] | w | bound rot [deg] | bound r_c [m] | rot RMS/bound | rot median/bound | "
             "rot p90/bound | r_c RMS/bound | r_c median/bound | failures | mean RANSAC iterations |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cells:
        lines.append(f"| {c['method']} | {c['range_m']:g} | {c['w']:g} | {c['crb_rot_deg']:.3f} | {c['crb_rc_m']:.4f} | "
                     f"{c['rot_rms_ratio']:.2f} | {c['rot_median_ratio']:.2f} | {c['rot_p90_ratio']:.2f} | "
                     f"{c['rc_rms_ratio']:.2f} | {c['rc_median_ratio']:.2f} | {c['failures']}/{c['pairs']} | "
                     f"{c['mean_iterations']:.0f} |")
    return "\n".join(lines)


def plot(cells: list[dict], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, method in zip(axes, ("fast", "paper")):
        for w, mk in zip(INLIER_RATIOS, ("o", "s", "^")):
            cs = sorted([c for c in cells if c["method"] == method and c["w"] == w], key=lambda c: c["range_m"])
            if not cs:
                continue
            r = [c["range_m"] for c in cs]
            ax.plot(r, [c["rot_rms_ratio"] for c in cs], mk + "-", label=f"RMS, w = {w:g}")
            ax.plot(r, [c["rot_median_ratio"] for c in cs], mk + "--", alpha=0.6, label=f"median, w = {w:g}")
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axhline(1.2, color="gray", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("range [m]")
        ax.set_title(f"method = {method}: rotation error / Cramér–Rao bound")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("ratio to the per-pair bound")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(out_dir: str, pairs: int, workers: int, methods, tracker: bool = False) -> int:
    os.makedirs(out_dir, exist_ok=True)
    if tracker:
        rows = tracker_study()
        with open(os.path.join(out_dir, "tracker_study.json"), "w") as fh:
            json.dump(rows, fh, indent=1)
        with open(os.path.join(out_dir, "tracker_study.md"), "w") as fh:
            fh.write(tracker_markdown(rows) + "\n")
        print(tracker_markdown(rows))
        return 0
    cells = run_study(pairs=pairs, methods=methods, workers=workers)
    with open(os.path.join(out_dir, "accuracy_cells.json"), "w") as fh:
        json.dump(cells, fh, indent=1)
    with open(os.path.join(out_dir, "accuracy_table.md"), "w") as fh:
        fh.write(markdown_table(cells) + "\n")
    plot(cells, os.path.join(out_dir, "accuracy_vs_crb.png"))
    print(markdown_table(cells))
    print(f"written: {out_dir}/accuracy_cells.json, accuracy_table.md, accuracy_vs_crb.png")
    return 0


def tracker_study(key_spacings=(1, 5, 10), trials: int = 4, seed: int = 3,
                  bins=((60, 100), (40, 60), (20, 40), (0, 20))) -> list[dict]:
    """The tracker on the debris-approach trajectory: for each key-frame spacing K and with or
    without the tracker's constant-rate prior, the RMS angular-velocity error [deg/s] of single
    increments (rate = -phi / (K dt)) and of the tracker's filtered omega, per range bin, over
    ``trials`` seeded trajectories (truth from the preset's dispersions)."""
    import stereonav.flight as f
    from stereonav.sim import camera, geometry, measurements, scenario
    from stereonav.sim.mrp import mrp_to_dcm

    p = scenario.load_preset("debris-approach")
    rig = camera.StereoRig.from_preset(p["camera"])
    shape = geometry.shape_from_preset(p["target"])
    cam = f.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m)
    dt = float(p["scenario"]["dt_s"])
    acc: dict = {}
    for trial in range(trials):
        truth = scenario.simulate_truth(p, seed + trial)
        rng = np.random.default_rng(seed + trial)
        lm, nm = shape.landmarks(int(p["target"]["landmarks"]), rng)
        for K in key_spacings:
            fp = measurements.frame_pairs(truth, shape, lm, nm, rig, pixel_noise_px=0.1, matching_noise_px=0.1,
                                          inlier_ratio=0.75, outlier_temporal_fraction=0.5, p_lost=0.02,
                                          key_spacing=K, rng=np.random.default_rng([seed, trial, K]))
            omega_C = np.einsum("kji,kj->ki", mrp_to_dcm(truth.sigma_TC[fp.k1]), truth.omega_TC_T[fp.k1])
            rng_m = np.linalg.norm(truth.r_TC_C[fp.k1], axis=1)
            for prior in (False, True):
                out = f.track_sequence(cam, f.EstimatorConfig(seed=seed + trial), f.TrackerConfig(dt_s=dt, key_frame_spacing=K),
                                       fp.uvL_t, fp.uvR_t, fp.uvL_t1, fp.uvR_t1, fp.count, truth.t[fp.k1],
                                       tracker_prior=prior)
                ok = out["status"] == 0
                raw = np.full((len(ok), 3), np.nan)
                raw[ok] = [f.MotionTracker.rate_from_increment(s, K * dt) for s in out["sigma"][ok]]
                e_raw = np.linalg.norm(raw - omega_C, axis=1)
                e_trk = np.linalg.norm(out["omega_TC_C"] - omega_C, axis=1)
                for lo, hi in bins:
                    m = (rng_m >= lo) & (rng_m < hi)
                    key = (K, prior, lo, hi)
                    a = acc.setdefault(key, {"raw": [], "trk": [], "sd": []})
                    a["raw"].append(e_raw[m & ok])
                    a["trk"].append(e_trk[m])
                    a["sd"].append(out["omega_sigma"][m])
    rows = []
    for (K, prior, lo, hi), a in sorted(acc.items(), key=lambda kv: (kv[0][0], kv[0][1], -kv[0][2])):
        raw, trk, sd = (np.concatenate(a[k]) for k in ("raw", "trk", "sd"))
        rows.append({"K": K, "tracker_prior": prior, "range_bin_m": [lo, hi],
                     "increment_rate_rms_deg_s": float(np.degrees(np.sqrt(np.nanmean(raw ** 2)))),
                     "tracker_rate_rms_deg_s": float(np.degrees(np.sqrt(np.nanmean(trk ** 2)))),
                     "tracker_rate_sigma_deg_s": float(np.degrees(np.nanmean(sd))), "pairs": int(trk.size)})
    return rows


def tracker_markdown(rows: list[dict]) -> str:
    lines = ["| K | tracker prior | range [m] | single increment, rate RMS [deg/s] | tracker omega RMS [deg/s] | "
             "tracker's own 1-sigma [deg/s] |", "|---|---|---|---|---|---|"]
    for r in rows:
        lo, hi = r["range_bin_m"]
        lines.append(f"| {r['K']} | {'on' if r['tracker_prior'] else 'off'} | {lo}–{hi} | "
                     f"{r['increment_rate_rms_deg_s']:.3f} | {r['tracker_rate_rms_deg_s']:.3f} | "
                     f"{r['tracker_rate_sigma_deg_s']:.3f} |")
    return "\n".join(lines)
