"""Accuracy of the flight image front-end on rendered images with known truth.

``stereonav frontend-accuracy`` (docs/frontend.md): for each range bin of the debris approach
(summary.RANGE_BINS_M between 10 and 100 m) the debris-approach preset is started at the bin's
centre range (same direction and velocity as the preset, a uniformly random attitude per trial),
a short sequence is rendered (``stereonav.montecarlo.frontend``: fixed window, 0.7 px blur, 2 DN
noise) and run through ``stereonav.flight.FrontEnd``. Per pair of consecutive frames:

* **inlier ratio**: rows whose back-projected surface point re-projects within 1.5 px of the three
  other measured positions (``frontend.surface_truth``), over all rows;
* **sub-pixel error**: rows whose left point at t lies within 1.0 px of a texture corner's true
  projection (``RenderInfo``) are compared with that corner's true projections in all four images
  (u_L, v_L at t and t+1, u_R at t and t+1); median and RMS of |error| per coordinate [px];
* **tracked landmarks**: rows per pair (correspondences handed to the estimator).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["render_sequence", "corner_errors", "evaluate_sequence", "frontend_accuracy", "markdown_table", "BINS_M"]

BINS_M = ((10.0, 20.0), (20.0, 40.0), (40.0, 60.0), (60.0, 100.0))
CORNER_PX = 1.0


def render_sequence(preset: dict, seed: int, frames: int, window=None):
    """Rendered frames of one trial: (rig, shape, truth, list of (left, right, origin, info) or None).

    ``window`` (w, h) forces the window size (the benchmark's 1024 x 1024); default: the trial's."""
    from stereonav.montecarlo.frontend import RENDER, trial_windows
    from stereonav.montecarlo.trials import trial_setup
    from stereonav.sim.mrp import mrp_to_dcm
    from stereonav.sim.render import make_texture, render_stereo

    truth, rig, shape, _, _, seeds = trial_setup(preset, seed, frames)
    (w, h), origins = trial_windows(truth, rig, shape, preset)
    if window is not None:
        w, h = (int(v) for v in window)
        from stereonav.sim.render import auto_roi

        origins = []
        for k in range(truth.t.size):
            r = auto_roi(rig, shape, truth.r_TC_C[k], mrp_to_dcm(truth.sigma_TC[k]))
            origins.append((int(r[0] + r[2] // 2 - w // 2), int(r[1] + r[3] // 2 - h // 2)))
    tex = make_texture(shape)
    rng = np.random.default_rng(seeds["render"])
    C = mrp_to_dcm(truth.sigma_TC)
    out = []
    for k in range(truth.t.size):
        if origins[k] is None:
            out.append(None)
            continue
        roi = (origins[k][0], origins[k][1], w, h)
        left, right, info = render_stereo(rig, shape, truth.r_TC_C[k], C[k], roi=roi, rng=rng, texture=tex, **RENDER)
        out.append((left, right, origins[k], info))
    return rig, shape, truth, out


def corner_errors(info0, info1, uvL0, uvR0, uvL1, uvR1):
    """Errors (m, 6) of rows whose left point at t is within CORNER_PX of a true corner projection:
    (u_L, v_L, u_R at t; u_L, v_L, u_R at t+1) measured minus true [px]."""
    if len(uvL0) == 0:
        return np.zeros((0, 6))
    ok0 = info0.visible_L & info0.visible_R
    ids = info0.landmark_id[ok0]
    tL, tR = info0.uvL[ok0], info0.uvR[ok0]
    d = np.linalg.norm(uvL0[:, None, :] - tL[None], axis=2)
    j = np.argmin(d, axis=1)
    near = d[np.arange(len(j)), j] <= CORNER_PX
    pos1 = {int(i): n for n, i in enumerate(info1.landmark_id)}
    rows = []
    for i in np.flatnonzero(near):
        lid = int(ids[j[i]])
        n1 = pos1.get(lid)
        if n1 is None or not (info1.visible_L[n1] and info1.visible_R[n1]):
            continue
        rows.append([uvL0[i, 0] - tL[j[i], 0], uvL0[i, 1] - tL[j[i], 1], uvR0[i, 0] - tR[j[i], 0],
                     uvL1[i, 0] - info1.uvL[n1, 0], uvL1[i, 1] - info1.uvL[n1, 1], uvR1[i, 0] - info1.uvR[n1, 0]])
    return np.asarray(rows).reshape(-1, 6)


def evaluate_sequence(rig, shape, truth, frames, front_end, timer=None) -> dict:
    """Run ``front_end.process(left, right, origin=...)`` over the frames; per-pair statistics."""
    import time

    from stereonav.montecarlo.frontend import surface_truth
    from stereonav.sim.mrp import mrp_to_dcm

    C = mrp_to_dcm(truth.sigma_TC)
    counts, trues, errs, ranges, times = [], [], [], [], []
    prev = None
    for k, fr in enumerate(frames):
        if fr is None:
            front_end.reset()
            prev = None
            continue
        left, right, origin, info = fr
        t0 = time.perf_counter()
        res = front_end.process(left, right, origin=origin)
        times.append(time.perf_counter() - t0)
        if prev is not None and res.count > 0:
            rows = [np.asarray(x) for x in (res.uvL_t, res.uvR_t, res.uvL_t1, res.uvR_t1)]
            same, _, _ = surface_truth(rig, shape, truth.r_TC_C[k - 1], C[k - 1], truth.r_TC_C[k], C[k], *rows)
            counts.append(len(same))
            trues.append(int(same.sum()))
            errs.append(corner_errors(prev, info, *rows))
            ranges.append(float(np.linalg.norm(truth.r_TC_C[k - 1])))
        elif prev is not None:
            counts.append(0)
            trues.append(0)
            ranges.append(float(np.linalg.norm(truth.r_TC_C[k - 1])))
        prev = info
    return {"count": np.asarray(counts), "true": np.asarray(trues), "range_m": np.asarray(ranges),
            "corner_err": np.concatenate(errs) if errs else np.zeros((0, 6)), "time_s": np.asarray(times)}


def _bin_preset(lo: float, hi: float):
    from stereonav.sim.scenario import load_preset

    base = load_preset("debris-approach")
    r0 = np.asarray(base["relative"]["r0_m"], float)
    mid = 0.5 * (lo + hi)
    return load_preset("debris-approach", {"relative.r0_m": list(map(float, r0 / np.linalg.norm(r0) * mid))}), mid


def frontend_accuracy(out: str | Path, trials: int = 3, frames: int = 8, progress: bool = True) -> dict:
    """The study of the module docstring: writes ``frontend_accuracy.json`` and ``frontend_accuracy.png``
    into ``out`` and returns the table (one dict per range bin)."""
    from stereonav.montecarlo.frontend import flight_front_end

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = []
    todo = [(b, s) for b in BINS_M for s in range(trials)]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(todo), desc="frontend-accuracy", unit="trial")
    for lo, hi in BINS_M:
        preset, mid = _bin_preset(lo, hi)
        agg = {"count": [], "true": [], "err": [], "time": []}
        for s in range(trials):
            rig, shape, truth, frames_ = render_sequence(preset, 1000 + s, frames)
            r = evaluate_sequence(rig, shape, truth, frames_, flight_front_end(rig))
            agg["count"].append(r["count"])
            agg["true"].append(r["true"])
            agg["err"].append(r["corner_err"])
            agg["time"].append(r["time_s"])
            if bar is not None:
                bar.update(1)
        cnt = np.concatenate(agg["count"])
        tru = np.concatenate(agg["true"])
        err = np.concatenate(agg["err"])
        ae = np.abs(err)
        row = {"range_bin_m": [lo, hi], "range_m": mid, "pairs": int(cnt.size),
               "tracked_median": float(np.median(cnt)) if cnt.size else 0.0,
               "tracked_min": int(cnt.min()) if cnt.size else 0,
               "inlier_ratio": float(tru.sum() / max(cnt.sum(), 1)),
               "corner_rows": int(err.shape[0]),
               "corner_fraction": float(err.shape[0] / max(cnt.sum(), 1)),
               "err_median_px": {n: float(np.median(ae[:, i])) if err.size else math.nan
                                 for i, n in enumerate(("uL_t", "vL_t", "uR_t", "uL_t1", "vL_t1", "uR_t1"))},
               "err_rms_px": {n: float(np.sqrt(np.mean(err[:, i] ** 2))) if err.size else math.nan
                              for i, n in enumerate(("uL_t", "vL_t", "uR_t", "uL_t1", "vL_t1", "uR_t1"))},
               "disparity_err_median_px": float(np.median(np.abs(err[:, 0] - err[:, 2]))) if err.size else math.nan,
               "time_ms_median": float(1e3 * np.median(np.concatenate(agg["time"])))}
        table.append(row)
    if bar is not None:
        bar.close()
    (out / "frontend_accuracy.json").write_text(json.dumps({"trials": trials, "frames": frames, "bins": table},
                                                           indent=1))
    _plot(table, out / "frontend_accuracy.png")
    return {"trials": trials, "frames": frames, "bins": table}


def _plot(table, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = [b["range_m"] for b in table]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].plot(r, [b["inlier_ratio"] for b in table], "o-")
    ax[0].set_ylim(0, 1.02)
    ax[0].set_ylabel("correspondence inlier ratio")
    for key, mk in (("uL_t", "o-"), ("vL_t", "s-"), ("uR_t", "^-"), ("uL_t1", "o--"), ("uR_t1", "^--")):
        ax[1].plot(r, [b["err_rms_px"][key] for b in table], mk, label=key)
    ax[1].plot(r, [b["disparity_err_median_px"] for b in table], "k:", label="|disparity| median")
    ax[1].set_ylabel("error vs true corner projection, RMS [px]")
    ax[1].legend(fontsize=7)
    ax[2].plot(r, [b["tracked_median"] for b in table], "o-", label="median")
    ax[2].plot(r, [b["tracked_min"] for b in table], "v:", label="min")
    ax[2].set_ylabel("tracked landmarks per pair")
    ax[2].legend(fontsize=7)
    for a in ax:
        a.set_xlabel("range [m]")
        a.grid(alpha=0.3)
    fig.suptitle("Flight front-end on rendered debris-approach images, by range bin")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown_table(bins) -> str:
    """The table of docs/results.md from ``frontend_accuracy(...)["bins"]``."""
    lines = ["| range bin [m] | pairs | tracked landmarks / pair (median, min) | inlier ratio | rows at a texture corner "
             "| error u_L, v_L, u_R at t: median (RMS) [px] | at t+1 | disparity error, median [px] | ms / frame |",
             "|---|---|---|---|---|---|---|---|---|"]
    for b in bins:
        m, r = b["err_median_px"], b["err_rms_px"]
        lines.append(f"| {b['range_bin_m'][0]:g}-{b['range_bin_m'][1]:g} | {b['pairs']} | {b['tracked_median']:.0f}, "
                     f"{b['tracked_min']} | {b['inlier_ratio']:.3f} | {b['corner_rows']} ({100 * b['corner_fraction']:.0f} %) | "
                     f"{m['uL_t']:.3f}, {m['vL_t']:.3f}, {m['uR_t']:.3f} ({r['uL_t']:.2f}, {r['vL_t']:.2f}, {r['uR_t']:.2f}) | "
                     f"{m['uL_t1']:.3f}, {m['vL_t1']:.3f}, {m['uR_t1']:.3f} | {b['disparity_err_median_px']:.3f} | "
                     f"{b['time_ms_median']:.1f} |")
    return "\n".join(lines)
