#!/usr/bin/env python3
"""Paper 001's monocular pose (stereonav.flight) against OpenCV's solvePnP, and the value of the
dynamics prior in DE generations.

Frames: ``--seeds`` seeded separations of the ``cubesat-separation`` preset (101 frames each,
0.5 -> 9.5 m, the preset's dispersions; stereonav.montecarlo.separation.separation_frames): the
8 corners of the 3U as markers, those on faces turned to the camera seen (7 of 8 mostly), i.i.d.
N(0, pixel_noise_px) pixel noise (0.1 px in the preset; ``--noise`` overrides).

Rows (all on the same frames and visible markers):
  * ``ours_prior``: stereonav.flight.estimate_separation, dynamics prior on (frame k's initial
    guess = frame k-1's estimate propagated by RK4 of paper 001 eqs 1-2), LS centre of mass +
    LM refinement, the preset's DE (NP 30, G <= 100, stop at RMS 0.2 px);
  * ``ours_noprior``: the same, full Krylov box every frame;
  * ``ours_paper_prior``: the paper's algorithm (eq 6, no refinement), prior on;
  * ``cv2_iterative``: cv2.solvePnP(SOLVEPNP_ITERATIVE) (DLT/homography init + LM), no guess;
  * ``cv2_iterative_guess``: the same with useExtrinsicGuess from the previous frame's pose
    (the peer given a prior, for fairness);
  * ``cv2_sqpnp``: cv2.solvePnP(SOLVEPNP_SQPNP) (globally optimal, Terzakis & Lourakis 2020).
Failure: no pose returned or attitude error > 5 deg (a wrong minimum). Errors over the rest.
Time per frame: ours from the C++ loop (steady_clock around estimate(), no Python in it); the
peers' around the Python call (a few microseconds of binding overhead included).

Generations study (``--gen-seeds`` separations): the preset's DE with the DE stop off and a fixed
G in GEN_GRID, with and without the prior, refinement off (the DE alone, as in the paper) and on;
the median attitude error against G, and the smallest G that reaches a given median error.

Outputs: one JSON line per row, markdown tables (``--markdown FILE``), and with ``--plots DIR``
the figures mono_vs_solvepnp.png and generations_vs_accuracy.png.

    .venv/bin/python tools/bench/bench_mono_vs_solvepnp.py --seeds 20 --gen-seeds 5 \
        --markdown docs/results/separation/bench.md --plots docs/results/separation   # ~2 min
"""
from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

GEN_GRID = (1, 2, 3, 5, 8, 12, 20, 30, 50, 80, 120)
GROSS_DEG = 5.0
RANGE_EDGES = (0.0, 3.0, 6.0, 10.0)


def _ang(Ae, At):
    c = (np.einsum("...ij,...ij->...", Ae, At) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


_P = np.array([[0, 1.0, 0], [0, 0, 1.0], [1.0, 0, 0]])  # OpenCV camera axes <- ICS (x right, y down, z fwd)


def cv2_run(fr, flag, guess: bool):
    import cv2

    c = fr["camera"]
    K = np.array([[c.focal_px, 0, c.cx_px], [0, c.focal_px, c.cy_px], [0, 0, 1.0]])
    Kf = len(fr["t"])
    dcm = np.full((Kf, 3, 3), np.nan)
    r = np.full((Kf, 3), np.nan)
    secs = np.zeros(Kf)
    ok = np.zeros(Kf, bool)
    rvec = tvec = None
    for k in range(Kf):
        v = fr["visible"][k]
        if v.sum() < 4:  # solvePnP needs 4 points (ITERATIVE 4 non-planar or 6)
            continue
        obj = np.ascontiguousarray(fr["markers_B"][v])
        img = np.ascontiguousarray(fr["uv"][k][v]).reshape(-1, 1, 2)
        t0 = time.perf_counter()
        try:
            if guess and rvec is not None:
                good, rv, tv = cv2.solvePnP(obj, img, K, None, rvec.copy(), tvec.copy(), True, flag)
            else:
                good, rv, tv = cv2.solvePnP(obj, img, K, None, flags=flag)
        except cv2.error:
            good = False
        secs[k] = time.perf_counter() - t0
        if not good:
            continue
        R_cv, _ = cv2.Rodrigues(rv)
        dcm[k] = (_P.T @ R_cv).T
        r[k] = _P.T @ tv.ravel()
        ok[k] = np.all(np.isfinite(dcm[k])) and np.all(np.isfinite(r[k]))
        if ok[k]:
            rvec, tvec = rv, tv
    return {"ok": ok, "dcm": dcm, "r": r, "time_s": secs}


def ours_run(fr, preset, *, use_prior=True, method="fast", **over):
    import stereonav.flight as fl
    from stereonav.montecarlo.separation import flight_objects

    cfg, body, omega0 = flight_objects(preset, method, seed=1, **over)
    est = fl.MonoPoseEstimator(fr["camera"], fr["markers_B"], cfg)
    run = fl.estimate_separation(est, fr["uv"], fr["visible"], dt_s=float(preset["scenario"]["dt_s"]), body=body,
                                 omega0_TN_T=omega0, use_prior=use_prior, rk4_steps=int(preset["mono"]["rk4_steps"]))
    return {"ok": np.asarray(run["status"]) == 0, "dcm": np.asarray(run["dcm_TC"]), "r": np.asarray(run["r_TC_C"]),
            "time_s": np.asarray(run["time_s"]), "generations": np.asarray(run["generations"])}


def _stats(x):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {"median": None, "rms": None, "p90": None}
    return {"median": float(np.median(x)), "rms": float(np.sqrt(np.mean(x * x))), "p90": float(np.percentile(x, 90))}


def score(frames, runs):
    ang, pos, fail, secs, rng, gens = [], [], [], [], [], []
    for fr, run in zip(frames, runs):
        has = fr["visible"].sum(axis=1) >= 4
        a = np.where(run["ok"], _ang(np.nan_to_num(run["dcm"]), fr["dcm_TC"]), np.nan)
        p = np.where(run["ok"], np.linalg.norm(np.nan_to_num(run["r"]) - fr["truth"].r_TC_C, axis=1), np.nan)
        f = ~run["ok"] | (a > GROSS_DEG)
        a = np.where(f, np.nan, a)
        p = np.where(f, np.nan, p)
        ang.append(a[has]); pos.append(p[has]); fail.append(f[has]); secs.append(run["time_s"][has])
        rng.append(np.linalg.norm(fr["truth"].r_TC_C, axis=1)[has])
        gens.append(run.get("generations", np.full(len(has), np.nan))[has])
    ang, pos, fail, secs, rng, gens = map(np.concatenate, (ang, pos, fail, secs, rng, gens))
    out = {"frames": int(ang.size), "failure_rate": float(fail.mean()), "angle_deg": _stats(ang), "position_m": _stats(pos),
           "time_per_frame_us": float(np.median(secs) * 1e6), "generations_mean": float(np.nanmean(gens)) if np.isfinite(gens).any() else None,
           "by_range": []}
    for lo, hi in zip(RANGE_EDGES[:-1], RANGE_EDGES[1:]):
        sel = (rng >= lo) & (rng < hi)
        out["by_range"].append({"range_m": [lo, hi], "frames": int(sel.sum()), "failure_rate": float(fail[sel].mean()),
                                "angle_deg": _stats(ang[sel]), "position_m": _stats(pos[sel])})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--gen-seeds", type=int, default=5)
    ap.add_argument("--noise", type=float, default=None, help="pixel noise [px] (default: the preset's)")
    ap.add_argument("--markdown", default=None)
    ap.add_argument("--plots", default=None)
    ap.add_argument("--tiny", action="store_true", help="smoke mode: 2 seeds, 21 frames, short grid")
    args = ap.parse_args(argv)
    import cv2

    from stereonav.montecarlo.separation import separation_frames
    from stereonav.montecarlo.trials import limit_frames
    from stereonav.sim.scenario import load_preset

    cv2.setNumThreads(1)
    over = {} if args.noise is None else {"camera.pixel_noise_px": args.noise}
    preset = load_preset("cubesat-separation", over)
    seeds, gseeds, grid = args.seeds, args.gen_seeds, GEN_GRID
    if args.tiny:
        preset = limit_frames(preset, 21)
        seeds, gseeds, grid = 2, 1, (1, 5, 20)
    frames = [separation_frames(preset, 1000 + s) for s in range(seeds)]
    rows = {
        "ours_prior": [ours_run(fr, preset, use_prior=True) for fr in frames],
        "ours_noprior": [ours_run(fr, preset, use_prior=False) for fr in frames],
        "ours_paper_prior": [ours_run(fr, preset, use_prior=True, method="paper") for fr in frames],
        "cv2_iterative": [cv2_run(fr, cv2.SOLVEPNP_ITERATIVE, False) for fr in frames],
        "cv2_iterative_guess": [cv2_run(fr, cv2.SOLVEPNP_ITERATIVE, True) for fr in frames],
        "cv2_sqpnp": [cv2_run(fr, cv2.SOLVEPNP_SQPNP, False) for fr in frames],
    }
    results = {}
    for name, runs in rows.items():
        results[name] = score(frames, runs)
        print(json.dumps({"row": name, **results[name]}))
    md = ["| estimator | frames | failure rate | angle median [°] | angle RMS [°] | angle p90 [°] | position median [mm] "
          "| position RMS [mm] | position p90 [mm] | time per frame [µs] | DE generations (mean) |",
          "|---|---|---|---|---|---|---|---|---|---|---|"]
    f3 = lambda x, s=1.0: "–" if x is None else f"{x * s:.3g}"  # noqa: E731
    for name, r in results.items():
        a, p = r["angle_deg"], r["position_m"]
        md.append(f"| {name} | {r['frames']} | {100 * r['failure_rate']:.2f} % | {f3(a['median'])} | {f3(a['rms'])} | "
                  f"{f3(a['p90'])} | {f3(p['median'], 1e3)} | {f3(p['rms'], 1e3)} | {f3(p['p90'], 1e3)} | "
                  f"{r['time_per_frame_us']:.0f} | {f3(r['generations_mean'])} |")
    md += ["", "By range (angle median [°] / position median [mm]):", "",
           "| estimator | " + " | ".join(f"[{lo:g}, {hi:g}) m" for lo, hi in zip(RANGE_EDGES[:-1], RANGE_EDGES[1:])) + " |",
           "|---|" + "---|" * (len(RANGE_EDGES) - 1)]
    for name, r in results.items():
        md.append(f"| {name} | " + " | ".join(f"{f3(b['angle_deg']['median'])} / {f3(b['position_m']['median'], 1e3)}"
                                              for b in r["by_range"]) + " |")
    # Generations study
    gframes = frames[:gseeds]
    study = {}
    for refine in (False, True):
        for use_prior in (True, False):
            key = f"{'prior' if use_prior else 'noprior'}_{'refine' if refine else 'de_only'}"
            med = []
            for G in grid:
                runs = [ours_run(fr, preset, use_prior=use_prior, generations=G, target_rms_px=0.0, refine=refine)
                        for fr in gframes]
                sc = score(gframes, runs)
                med.append((G, sc["angle_deg"]["median"], sc["failure_rate"], sc["position_m"]["median"]))
            study[key] = med
            print(json.dumps({"study": key, "grid": [m[0] for m in med], "angle_median_deg": [m[1] for m in med],
                              "failure_rate": [m[2] for m in med], "position_median_m": [m[3] for m in med]}))
    ref = study["prior_refine"][-1][1] or float("nan")
    md += ["", "Generations study (DE stop off; median attitude error [°] / failure rate):", "",
           "| G | " + " | ".join(study) + " |", "|---|" + "---|" * len(study)]
    for i, G in enumerate(grid):
        md.append(f"| {G} | " + " | ".join(f"{f3(study[k][i][1])} / {100 * study[k][i][2]:.1f} %" for k in study) + " |")
    md += ["", "Smallest G whose median attitude error is within the factor of the best (G = "
           f"{grid[-1]}, prior, refined: {ref:.3g}°) and failure rate <= 1 %:", "",
           "| factor | " + " | ".join(study) + " |", "|---|" + "---|" * len(study)]
    for fac in (1.1, 1.5, 2.0, 5.0):
        cells = []
        for k in study:
            g = next((G for G, m, fr_, _ in study[k] if m is not None and m <= fac * ref and fr_ <= 0.01), None)
            cells.append("> " + str(grid[-1]) if g is None else str(g))
        md.append(f"| {fac:g} | " + " | ".join(cells) + " |")
    text = "\n".join(md)
    print(text)
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as fh:
            fh.write(text + "\n")
    if args.plots:
        import os

        import matplotlib

        matplotlib.use("Agg", force=True)
        import matplotlib.pyplot as plt

        os.makedirs(args.plots, exist_ok=True)
        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        mids = [0.5 * (lo + hi) for lo, hi in zip(RANGE_EDGES[:-1], RANGE_EDGES[1:])]
        for name, r in results.items():
            ax[0].plot(mids, [b["angle_deg"]["median"] for b in r["by_range"]], "o-", label=name)
            ax[1].plot(mids, [(b["position_m"]["median"] or np.nan) * 1e3 for b in r["by_range"]], "o-", label=name)
        ax[0].set_ylabel("attitude error, median [deg]")
        ax[1].set_ylabel("centre-of-mass error, median [mm]")
        for x in ax:
            x.set_xlabel("true range [m]")
            x.set_yscale("log")
        ax[0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(os.path.join(args.plots, "mono_vs_solvepnp.png"), dpi=110)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(6, 4))
        for k, med in study.items():
            ax.plot([m[0] for m in med], [m[1] if m[1] is not None else np.nan for m in med], "o-", label=k)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("DE generations G (NP = 30)")
        ax.set_ylabel("median attitude error [deg]")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(args.plots, "generations_vs_accuracy.png"), dpi=110)
        plt.close(fig)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
