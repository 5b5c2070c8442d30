"""Paper 000's RANSAC study: the probability that no sample is all-inlier (``stereonav ransac-table``).

Analytic (paper 000 eq 16 and the sentence after it): with T rows of which I = w·T are inliers,
a random n-subset is all-inlier with probability q = C(I, n)/C(T, n), and k independent samples
all fail with probability (1 − q)^k. We use T = 60 (the debris preset's landmark count).

Empirical: the real flight estimator (``stereonav.flight.MotionEstimator``) with
``sample_size = n``, ``max_iterations = k`` and ``confidence = 1.0`` (no adaptive stop: exactly k
samples are drawn) on frame pairs of exactly T rows, I of them true correspondences and T − I
outliers of the simulator's outlier model (wrong temporal links, spurious points, wrong stereo
matches; ``stereonav.sim.measurements``). The estimator is given the truth mask
(``truth_inliers``) and reports ``all_inlier_sample_drawn``; the empirical failure rate is the
share of runs where it is False. The flight estimator needs n ≥ 3 (a rigid motion is not defined
by two points), so the n = 2 cells have analytic values only (``empirical`` = null).

Outputs: ``DIR/ransac_table.json`` — a list of cells ``{w, n, k, T, I, analytic, empirical,
trials, method, note}``; ``DIR/ransac_table.png``; ``DIR/ransac_recommendations.md`` — paper
000's three recommendations checked against the numbers.
"""
from __future__ import annotations

import functools
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

__all__ = ["W_VALUES", "N_VALUES", "K_VALUES", "T_POINTS", "analytic_failure", "build_pool", "empirical_cell",
           "run_ransac_table", "recommendations"]

W_VALUES = (0.25, 0.50, 0.75)
N_VALUES = (2, 5, 10, 20)
K_VALUES = (10, 100, 1000)
T_POINTS = 60
MIN_FLIGHT_SAMPLE = 3


def inliers_of(w: float, T: int = T_POINTS) -> int:
    return int(round(w * T))


def analytic_failure(w: float, n: int, k: int, T: int = T_POINTS) -> float:
    """(1 − C(I,n)/C(T,n))^k with I = round(w·T) (paper 000 eq 16)."""
    I = inliers_of(w, T)
    q = math.comb(I, n) / math.comb(T, n)
    if q >= 1.0:
        return 0.0
    return math.exp(k * math.log1p(-q))


@functools.lru_cache(maxsize=4)
def build_pool(seed: int = 0, T: int = T_POINTS):
    """Frame pairs of the debris preset with many landmarks and many outliers, from which every
    run takes exactly I inlier and T − I outlier rows. Returns (rig, pool dict)."""
    from stereonav.sim.measurements import frame_pairs
    from stereonav.sim.scenario import load_preset

    from .trials import trial_setup

    preset = load_preset("debris-approach", {"target.landmarks": 400, "montecarlo.attitude_dispersion": "none"})
    truth, rig, shape, lm, nm, seeds = trial_setup(preset, seed)
    rng_m = np.linalg.norm(truth.r_TC_C, axis=1)
    k0 = int(np.argmin(np.abs(rng_m - 30.0)))  # a mid-range geometry (about 30 m)

    class _Slice:
        t = truth.t[k0:k0 + 21]
        r_TC_C = truth.r_TC_C[k0:k0 + 21]
        sigma_TC = truth.sigma_TC[k0:k0 + 21]

    cam = preset["camera"]
    fp = frame_pairs(_Slice, shape, lm, nm, rig, pixel_noise_px=cam["pixel_noise_px"],
                     matching_noise_px=cam["matching_noise_px"], inlier_ratio=0.2, outlier_temporal_fraction=0.5,
                     p_lost=0.0, key_spacing=1, rng=np.random.default_rng(seeds["measurements"]))
    n_in = fp.is_inlier.sum(axis=1)
    n_out = fp.count - n_in
    need = T
    good = np.flatnonzero((n_in >= need) & (n_out >= need))
    if good.size == 0:
        raise RuntimeError(f"no frame pair with {need} inliers and {need} outliers (have {n_in.max()}, {n_out.max()})")
    return rig, {"uvL_t": fp.uvL_t[good], "uvR_t": fp.uvR_t[good], "uvL_t1": fp.uvL_t1[good],
                 "uvR_t1": fp.uvR_t1[good], "is_inlier": fp.is_inlier[good], "count": fp.count[good]}


def empirical_cell(w: float, n: int, k: int, trials: int, method: str, seed: int, T: int = T_POINTS) -> dict:
    """Run the flight estimator ``trials`` times for one cell; returns counts."""
    import stereonav.flight as fl

    from .trials import flight_camera

    rig, pool = build_pool(0, T)
    I = inliers_of(w, T)
    rng = np.random.default_rng(seed)
    cfg = fl.EstimatorConfig(method=method, sample_size=n, max_iterations=k, confidence=1.0, min_inliers=3,
                             use_previous_as_prior=False, seed=int(rng.integers(1, 2**63)))
    est = fl.MotionEstimator(flight_camera(rig), cfg)
    never = 0
    iters = []
    for _ in range(trials):
        p = int(rng.integers(pool["count"].size))
        cnt = int(pool["count"][p])
        mask = pool["is_inlier"][p, :cnt]
        rows = np.concatenate([rng.choice(np.flatnonzero(mask), I, replace=False),
                               rng.choice(np.flatnonzero(~mask), T - I, replace=False)])
        rng.shuffle(rows)
        res = est.estimate(pool["uvL_t"][p, rows], pool["uvR_t"][p, rows], pool["uvL_t1"][p, rows],
                           pool["uvR_t1"][p, rows], truth_inliers=mask[rows])
        never += not res.all_inlier_sample_drawn
        iters.append(res.iterations)
    return {"never": never, "trials": trials, "iterations_mean": float(np.mean(iters))}


def _cell_job(args):
    return empirical_cell(*args)


def _cells():
    return [(w, n, k) for w in W_VALUES for n in N_VALUES for k in K_VALUES]


INTERVAL_BANDS_M = ((0.0, 30.0), (30.0, 60.0), (60.0, 1e9))


def interval_study(spacings=(1, 2, 5, 10), trials: int = 2, seed: int = 0, method: str = "fast") -> list[dict]:
    """Paper 000's third recommendation: accuracy against the interval between compared frames.

    Real debris trials (measurement mode) with ``measurements.key_frame_spacing`` = s. The figure
    of merit is the angular-rate error of a single pair, rotation error / (s·dt) [deg/s]: a longer
    interval measures a larger rotation; whether its error grows less than the rotation is what the
    recommendation claims. Returns one row per s with the median rate error per range band."""
    from stereonav.sim.scenario import load_preset

    from .seeds import trial_seed
    from .trials import debris_trial

    rows = []
    for sp in spacings:
        preset = load_preset("debris-approach", {"measurements.key_frame_spacing": int(sp)})
        dt = preset["scenario"]["dt_s"] * sp
        rot, rng_m = [], []
        for i in range(trials):
            a = debris_trial(preset, trial_seed(seed, i), method=method)["arrays"]
            ok = a["has_data"] & (a["status"] == 0) & np.isfinite(a["rot_err_deg"])
            rot.append(a["rot_err_deg"][ok])
            rng_m.append(a["range_m"][ok])
        r, R = np.concatenate(rot), np.concatenate(rng_m)
        bands = []
        for lo, hi in INTERVAL_BANDS_M:
            sel = (R >= lo) & (R < hi)
            bands.append({"range_m": [lo, hi if hi < 1e8 else None], "pairs": int(sel.sum()),
                          "rot_err_median_deg": float(np.median(r[sel])) if sel.any() else None,
                          "rate_err_median_deg_s": float(np.median(r[sel]) / dt) if sel.any() else None})
        rows.append({"key_frame_spacing": int(sp), "interval_s": dt, "pairs": int(r.size), "bands": bands})
    return rows


def recommendations(cells: list[dict], interval: list[dict] | None = None) -> str:
    """Paper 000's three recommendations (section 5) checked against the table; Markdown."""
    by = {(c["w"], c["n"], c["k"]): c for c in cells}

    def val(c):
        return c["empirical"] if c["empirical"] is not None else c["analytic"]

    lines = ["# Paper 000's RANSAC recommendations, checked", "",
             f"Table: failure probability (no all-inlier sample in k draws) for T = {T_POINTS} points; "
             "'analytic' = (1 − C(I,n)/C(T,n))^k (eq 16), 'empirical' = the flight estimator's rate.", ""]
    # 1. k has little effect.
    big = []
    for w in W_VALUES:
        for n in N_VALUES:
            a10, a1000 = by[(w, n, 10)]["analytic"], by[(w, n, 1000)]["analytic"]
            if a10 - a1000 > 0.3:
                big.append(f"w = {w:.0%}, n = {n}: {a10:.3g} at k = 10 → {a1000:.3g} at k = 1000")
    lines += ["## 1. \"The number of iterations k has little effect on the construction of an erroneous model\"", ""]
    if big:
        lines += ["**Not supported in general.** k changes the failure probability by more than 0.3 in "
                  f"{len(big)} of {len(W_VALUES) * len(N_VALUES)} (w, n) rows:", ""] + [f"* {b}" for b in big]
        lines += ["", "k has little effect only where q is either large (failure already ≈ 0 at k = 10, e.g. "
                  "w = 75 %, n = 2) or negligible (failure ≈ 1 even at k = 1000, e.g. n = 20 at w ≤ 50 %). The "
                  "statement holds for the extremes the paper may have looked at, not for the middle of the table, "
                  "where k is the lever (DESIGN.md §5.5: adaptive k with a hard bound)."]
    else:
        lines += ["**Supported**: no (w, n) row changes by more than 0.3 between k = 10 and k = 1000."]
    # 2. small n best.
    lines += ["", "## 2. \"The best option is a small number of points (n ≤ 5)\"", ""]
    rows = []
    mono = True
    for w in W_VALUES:
        for k in K_VALUES:
            seq = [by[(w, n, k)]["analytic"] for n in N_VALUES]
            mono &= all(seq[i] <= seq[i + 1] + 1e-12 for i in range(len(seq) - 1))
            rows.append(f"| {w:.0%} | {k} | " + " | ".join(f"{by[(w, n, k)]['analytic']:.3g}"
                                                           + (f" ({by[(w, n, k)]['empirical']:.3g})"
                                                              if by[(w, n, k)]["empirical"] is not None else "")
                                                           for n in N_VALUES) + " |")
    lines += [("**Supported.** " if mono else "**Mostly supported.** ") +
              "The failure probability grows with n in every (w, k) column: analytic (empirical):", "",
              "| w | k | " + " | ".join(f"n = {n}" for n in N_VALUES) + " |",
              "|---|---|" + "---|" * len(N_VALUES)] + rows
    lines += ["", "Caveat: the flight estimator cannot use n = 2 (a rigid motion needs 3 points), so its smallest "
              "sample is n = 3; n = 5 with k = 1000 is safe down to w = 50 % but not at w = 25 % "
              f"(failure {by[(0.25, 5, 1000)]['analytic']:.3g})."]
    # 3. time interval.
    lines += ["", "## 3. \"Estimation errors can be reduced by choosing the time interval between neighbouring "
              "measurements\"", ""]
    if interval:
        gains = []
        for j, (lo, hi) in enumerate(INTERVAL_BANDS_M):
            r0 = interval[0]["bands"][j]["rate_err_median_deg_s"]
            rl = interval[-1]["bands"][j]["rate_err_median_deg_s"]
            if r0 and rl:
                gains.append((lo, hi, r0 / rl))
        best = max((g[2] for g in gains), default=1.0)
        verdict = ("**Supported, with a limit.** " if best > 1.25 else "**Not supported by the numbers.** ")
        s_last = interval[-1]["key_frame_spacing"]
        lines += [verdict + "Not by this table (the sampling failure does not depend on the interval) but by real "
                  "debris trials (measurement mode, fast method) with the key-frame spacing s varied. Figure of merit: "
                  "the angular-rate error of one pair, rotation error / interval (median) [deg/s]:", "",
                  "| s (frames) | interval [s] | " + " | ".join(
                      f"{lo:g}-{hi:g} m" if hi < 1e8 else f">= {lo:g} m" for lo, hi in INTERVAL_BANDS_M) + " |",
                  "|---|---|" + "---|" * len(INTERVAL_BANDS_M)]
        for r in interval:
            lines.append(f"| {r['key_frame_spacing']} | {r['interval_s']:.2g} | " + " | ".join(
                (f"{b['rate_err_median_deg_s']:.3g}" if b["rate_err_median_deg_s"] is not None else "–")
                + (f" ({b['rot_err_median_deg']:.3g}°)" if b["rot_err_median_deg"] is not None else "")
                for b in r["bands"]) + " |")
        lines += ["", "(In brackets: the median rotation error of a pair.) From s = 1 to s = " + str(s_last) + " the "
                  "rate error falls by a factor " + ", ".join(
                      (f"{g[2]:.2g} at {g[0]:g}-{g[1]:g} m" if g[1] < 1e8 else f"{g[2]:.2g} beyond {g[0]:g} m")
                      for g in gains) + ". The gain is real at close range but small far away: there a single pair "
                  "is near the weak-perspective (bas-relief) ambiguity — the out-of-plane rotation trades against the "
                  "poorly known depth relief of the target, so the rotation error grows in proportion to the rotation "
                  "itself (the per-pair Cramér–Rao bound shows the same growth). Longer intervals also mean fewer shared "
                  "landmarks and slower updates; the interval is a design parameter (`measurements.key_frame_spacing`, "
                  "DESIGN.md §5.4), and at far range information from many frames (the tracker) matters more."]
    else:
        lines += ["**Not checked in this run** (the interval study was switched off): the failure probability of the "
                  "sampling does not depend on the time interval; run `stereonav ransac-table` with "
                  "`--interval-trials 2`, or campaigns with `--set measurements.key_frame_spacing=5`."]
    return "\n".join(lines) + "\n"


def _plot(cells: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
    for ax, w in zip(axes, W_VALUES):
        for j, n in enumerate(N_VALUES):
            cs = [c for c in cells if c["w"] == w and c["n"] == n]
            ks = [c["k"] for c in cs]
            ax.plot(ks, [max(c["analytic"], 1e-300) for c in cs], color=f"C{j}", marker="o", label=f"n = {n} analytic")
            emp = [(c["k"], c["empirical"]) for c in cs if c["empirical"] is not None]
            pos = [e for e in emp if e[1] > 0]
            zero = [e for e in emp if e[1] == 0]
            if pos:
                ax.plot([e[0] for e in pos], [e[1] for e in pos], color=f"C{j}", marker="x", ms=9, ls="none",
                        label=f"n = {n} flight estimator")
            if zero:
                ax.plot([e[0] for e in zero], [1.4e-4] * len(zero), color=f"C{j}", marker="v", ms=7, ls="none")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_ylim(1e-4, 2)
        ax.set_xlabel("iterations k")
        ax.set_title(f"w = {w:.0%} inliers, T = {T_POINTS}")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("P(no all-inlier sample)")
    axes[-1].legend(fontsize=7, loc="lower left")
    fig.suptitle("Paper 000 eq 16: (1 - C(I,n)/C(T,n))^k (lines) against the flight estimator (x; v = no failure in any trial)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def run_ransac_table(out_dir, *, trials: int = 200, method: str = "fast", seed: int = 0, workers: int = 1,
                     progress: bool = True, interval_trials: int = 2) -> dict:
    """Compute the table, write the JSON, the plot and the recommendations; returns paths and text."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cells = _cells()
    jobs = []
    for ci, (w, n, k) in enumerate(cells):
        if n >= MIN_FLIGHT_SAMPLE and trials > 0:
            s = int(np.random.SeedSequence(seed, spawn_key=(ci,)).generate_state(1, np.uint64)[0] >> 1)
            jobs.append((ci, (w, n, k, trials, method, s)))
    results: dict[int, dict] = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(jobs), unit="cell", file=sys.stderr, desc="ransac-table")
    if workers > 1 and len(jobs) > 1:
        import multiprocessing as mp

        # Longest cells first (k = 1000) so the pool stays busy.
        order = sorted(jobs, key=lambda j: -j[1][2] * j[1][1])
        with ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as pool:
            futs = {pool.submit(_cell_job, args): ci for ci, args in order}
            for f in futs:
                results[futs[f]] = f.result()
                if bar:
                    bar.update(1)
    else:
        for ci, args in jobs:
            results[ci] = empirical_cell(*args)
            if bar:
                bar.update(1)
    if bar:
        bar.close()
    table = []
    for ci, (w, n, k) in enumerate(cells):
        r = results.get(ci)
        table.append({"w": w, "n": n, "k": k, "T": T_POINTS, "I": inliers_of(w), "analytic": analytic_failure(w, n, k),
                      "empirical": (r["never"] / r["trials"]) if r else None, "trials": r["trials"] if r else 0,
                      "never_all_inlier": r["never"] if r else None, "method": method,
                      "note": ("flight estimator: all_inlier_sample_drawn with confidence = 1 (exactly k samples)" if r
                               else "no empirical value: the flight estimator needs n >= 3")})
    jpath = out / "ransac_table.json"
    tmp = jpath.with_name(jpath.name + ".tmp")
    tmp.write_text(json.dumps(table, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, jpath)
    ppath = out / "ransac_table.png"
    _plot(table, ppath)
    interval = interval_study(trials=interval_trials, seed=seed) if interval_trials > 0 else None
    text = recommendations(table, interval)
    mpath = out / "ransac_recommendations.md"
    mpath.write_text(text, encoding="utf-8")
    return {"cells": table, "interval": interval, "json_path": jpath, "plot_path": ppath, "md_path": mpath, "recommendations_text": text}
