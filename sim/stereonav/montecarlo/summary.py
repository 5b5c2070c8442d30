"""Campaign summary (``summary.json``) and timing (``timing.json``) from the stored trials.

Per-pair arrays a trial function returns (all shape (P,), P = frame pairs of the trial):

==================== ======= =====================================================================
name                 need    meaning
==================== ======= =====================================================================
``t_s``              yes     time of the pair's first frame [s]
``range_m``          yes     true range |r_TC_C| at the first frame [m]
``status``           yes     estimator status (0 = OK; anything else is a failure)
``rot_err_deg``      yes     principal angle of A(σ_est)·A(σ_true)ᵀ [deg] (NaN if not OK)
``rc_err_m``         yes     |r_c,est − r_c,true| [m] (NaN if not OK)
``has_data``         no      pair is scorable: ≥ 3 true correspondences (default: all True);
                             pairs without data (target out of view) are counted, not scored
``crb_rot_deg``      no      per-pair Cramér–Rao bound, RMS rotation [deg] (NaN: not evaluated —
                             the debris trial evaluates every 10th pair, ``trials.CRB_PAIR_STRIDE``)
``crb_rc_m``         no      per-pair Cramér–Rao bound, RMS r_c [m] (NaN: not evaluated)
``omega_err_deg_s``  no      tracker angular-velocity error |ω_est − ω_true| [deg/s] (NaN: none)
``centroid_err_m``   no      tracker centroid position error |r_est − r_TC_C| [m] (NaN: none)
``tracker_status``   no      status of the tracker's update (0 ok, 10 rejected: its innovation
                             gate or its SNR floor; else the increment's failure status)
``inlier_ratio_true`` no     share of true correspondences among the pair's rows
``inlier_ratio_seen`` no     the estimator's num_inliers / rows (NaN if not OK)
==================== ======= =====================================================================

The summary depends only on the stored arrays (in trial-index order), the trials' statuses and
the campaign config, never on timing, worker count or completion order: the same campaign gives
a byte-identical ``summary.json`` however it was run or resumed. Timings go to ``timing.json``.
The keys are documented in ``docs/montecarlo.md``.
"""
from __future__ import annotations

import math
import platform
from typing import Any, Iterable, Mapping

import numpy as np

__all__ = ["SUMMARY_SCHEMA", "RANGE_BINS_M", "PAPER_000", "build_summary", "summary_lines", "timing_summary", "load_campaign_arrays",
           "error_stats", "range_bin_index"]

SUMMARY_SCHEMA = "stereonav.montecarlo.summary/1"
RANGE_BINS_M = (0.0, 10.0, 20.0, 40.0, 60.0, 100.0, math.inf)
# Paper 000, section 5: "The maximum error values are 1.2 m and 0.2 degrees and correspond to the
# initial distance between nanosatellites and space debris of 80 m."
PAPER_000 = {"max_translation_m": 1.2, "max_rotation_deg": 0.2, "range_m": 80.0}
PAPER_WINDOW_M = (75.0, math.inf)  # pairs "at the initial 80 m" (the debris run starts at 82.6 m)

TRACKER_REJECTED = 10  # stereonav.flight.Status.kRejected
METRICS = (("rotation_deg", "rot_err_deg"), ("translation_rc_m", "rc_err_m"),
           ("omega_deg_s", "omega_err_deg_s"), ("centroid_m", "centroid_err_m"))
_SIG = 10  # significant digits kept in summary.json


def _r(x: Any) -> Any:
    """JSON-safe, rounded float (None for NaN/inf)."""
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return float(f"{x:.{_SIG}g}")


def error_stats(e: np.ndarray) -> dict:
    """n, RMS, max, median and 95th percentile of the finite values of ``e``."""
    e = np.asarray(e, dtype=np.float64)
    e = e[np.isfinite(e)]
    if e.size == 0:
        return {"n": 0, "rms": None, "max": None, "median": None, "p95": None}
    return {"n": int(e.size), "rms": _r(np.sqrt(np.mean(e * e))), "max": _r(e.max()),
            "median": _r(np.median(e)), "p95": _r(np.percentile(e, 95))}


def _dist(x: np.ndarray) -> dict:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0, "mean": None, "p5": None, "median": None, "p95": None, "min": None}
    return {"n": int(x.size), "mean": _r(x.mean()), "p5": _r(np.percentile(x, 5)), "median": _r(np.median(x)),
            "p95": _r(np.percentile(x, 95)), "min": _r(x.min())}


def range_bin_index(range_m: np.ndarray, edges: Iterable[float] = RANGE_BINS_M) -> np.ndarray:
    """Bin of each range: i with edges[i] <= r < edges[i + 1] (-1 outside)."""
    edges = np.asarray(list(edges), dtype=np.float64)
    i = np.searchsorted(edges, np.asarray(range_m, dtype=np.float64), side="right") - 1
    return np.where((i >= 0) & (i < edges.size - 1), i, -1)


def load_campaign_arrays(store, trials: int) -> tuple[dict[str, np.ndarray], np.ndarray, list[dict]]:
    """Concatenate the per-pair arrays of the ok trials (index order) and tag each pair with its
    trial index; also return the list of all trial records (without arrays)."""
    cols: dict[str, list[np.ndarray]] = {}
    tag: list[np.ndarray] = []
    records: list[dict] = []
    for rec in store.iter_trials(below=trials):
        arrays = rec.pop("arrays")
        records.append(rec)
        if rec["status"] != "ok" or not arrays:
            continue
        p = int(np.asarray(arrays["status"]).size)
        tag.append(np.full(p, rec["idx"], dtype=np.int64))
        for k, v in arrays.items():
            cols.setdefault(k, []).append(np.asarray(v).reshape(p, -1) if np.asarray(v).ndim > 1 else np.asarray(v))
    out = {k: np.concatenate(v) for k, v in cols.items() if len(v) == len(tag)}
    return out, (np.concatenate(tag) if tag else np.zeros(0, dtype=np.int64)), records


def _ratio_stats(err: np.ndarray, bound: np.ndarray) -> dict:
    ok = np.isfinite(err) & np.isfinite(bound) & (bound > 0)
    if not ok.any():
        return {"n": 0, "bound_rms": None, "rms_ratio": None, "median_ratio": None, "p90_ratio": None}
    e, b = err[ok], bound[ok]
    per = e / b
    return {"n": int(ok.sum()), "bound_rms": _r(np.sqrt(np.mean(b * b))),
            "rms_ratio": _r(np.sqrt(np.mean(e * e)) / np.sqrt(np.mean(b * b))),
            "median_ratio": _r(np.median(per)), "p90_ratio": _r(np.percentile(per, 90))}


def _tracker_stats(a: Mapping[str, np.ndarray], ok: np.ndarray) -> dict:
    """How often the flight tracker rejected an OK increment (status 10: gate or SNR floor)."""
    if "tracker_status" not in a:
        return {"updates": 0, "rejected": 0, "rejected_fraction": None}
    n = int(ok.sum())
    rej = int((a["tracker_status"][ok] == TRACKER_REJECTED).sum())
    return {"updates": n, "rejected": rej, "rejected_fraction": _r(rej / n) if n else None}


def _block(a: Mapping[str, np.ndarray], sel: np.ndarray) -> dict:
    """Failures, error statistics, tracker rejections and Cramér–Rao ratios of the selected pairs."""
    scored = sel & a["has_data"]
    ok = scored & (a["status"] == 0)
    n_sc = int(scored.sum())
    out: dict[str, Any] = {"pairs": int(sel.sum()), "scored": n_sc, "failures": int(n_sc - ok.sum()),
                           "failure_rate": _r((n_sc - ok.sum()) / n_sc) if n_sc else None}
    for name, key in METRICS:
        out[name] = error_stats(a[key][ok]) if key in a else error_stats(np.zeros(0))
    out["tracker"] = _tracker_stats(a, ok)
    crb = {}
    for name, ekey, bkey in (("rotation", "rot_err_deg", "crb_rot_deg"), ("translation_rc", "rc_err_m", "crb_rc_m")):
        crb[name] = _ratio_stats(a[ekey][ok], a[bkey][ok]) if bkey in a else _ratio_stats(np.zeros(0), np.zeros(0))
    out["cramer_rao"] = crb
    return out


def build_summary(store, cfg, chash: str) -> dict:
    """The campaign summary (module docstring; keys in docs/montecarlo.md)."""
    a, trial_of_pair, records = load_campaign_arrays(store, cfg.trials)
    n_pairs = int(trial_of_pair.size)
    if n_pairs:
        for key in ("t_s", "range_m", "status", "rot_err_deg", "rc_err_m"):
            if key not in a:
                raise KeyError(f"trial arrays lack the required {key!r} (see stereonav.montecarlo.summary)")
        a["status"] = a["status"].astype(np.int64)
        a["has_data"] = a["has_data"].astype(bool) if "has_data" in a else np.ones(n_pairs, dtype=bool)
        if "tracker_status" in a:
            a["tracker_status"] = a["tracker_status"].astype(np.int64)
    else:
        a = {"t_s": np.zeros(0), "range_m": np.zeros(0), "status": np.zeros(0, np.int64), "rot_err_deg": np.zeros(0),
             "rc_err_m": np.zeros(0), "has_data": np.zeros(0, bool)}
    errors = [r for r in records if r["status"] == "error"]
    status_counts = {}
    sc = a["status"][a["has_data"]]
    for s in np.unique(sc):
        status_counts[str(int(s))] = int((sc == s).sum())
    # scored pairs whose bound was evaluated (finite or +inf = unobservable; NaN = not evaluated)
    crb_evaluated = int((a["has_data"] & ~np.isnan(a["crb_rot_deg"])).sum()) if "crb_rot_deg" in a else 0
    every = np.ones(n_pairs, dtype=bool)
    overall = _block(a, every)
    bins = []
    bidx = range_bin_index(a["range_m"])
    for j in range(len(RANGE_BINS_M) - 1):
        blk = _block(a, bidx == j)
        hi = RANGE_BINS_M[j + 1]
        bins.append({"range_m": [RANGE_BINS_M[j], None if math.isinf(hi) else hi], **blk})
    win = (a["range_m"] >= PAPER_WINDOW_M[0]) & (a["range_m"] < PAPER_WINDOW_M[1])
    wblk = _block(a, win)
    ok = a["has_data"] & (a["status"] == 0)
    inl = {"nominal": _r(cfg.preset.get("measurements", {}).get("inlier_ratio")),
           "true": _dist(a["inlier_ratio_true"][a["has_data"]]) if "inlier_ratio_true" in a else _dist(np.zeros(0)),
           "seen": _dist(a["inlier_ratio_seen"][ok]) if "inlier_ratio_seen" in a else _dist(np.zeros(0))}
    return {
        "schema": SUMMARY_SCHEMA,
        "campaign": {"scenario": cfg.scenario, "method": cfg.method, "mode": cfg.mode, "seed": int(cfg.seed),
                     "trials": int(cfg.trials), "frames": cfg.frames, "overrides": cfg.overrides,
                     "trial_fn": cfg.trial_fn, "config_hash": chash},
        "trials": {"requested": int(cfg.trials), "stored": len(records),
                   "ok": sum(1 for r in records if r["status"] == "ok"), "error": len(errors),
                   "error_indices": [r["idx"] for r in errors],
                   "error_messages": {str(r["idx"]): _last_line(r["traceback"]) for r in errors}},
        "pairs": {"total": n_pairs, "scored": overall["scored"], "without_data": int(n_pairs - overall["scored"]),
                  "failures": overall["failures"], "failure_rate": overall["failure_rate"],
                  "status_counts": status_counts, "crb_evaluated": crb_evaluated},
        "overall": {k: overall[k] for k in ("rotation_deg", "translation_rc_m", "omega_deg_s", "centroid_m",
                                            "tracker", "cramer_rao")},
        "range_bins": bins,
        "inlier_ratio": inl,
        "paper_000": {"paper_max_translation_m": PAPER_000["max_translation_m"],
                      "paper_max_rotation_deg": PAPER_000["max_rotation_deg"],
                      "paper_range_m": PAPER_000["range_m"],
                      "window_range_m": [PAPER_WINDOW_M[0], None],
                      "this_run": {"pairs": wblk["scored"], "failures": wblk["failures"],
                                   "max_rotation_deg": wblk["rotation_deg"]["max"],
                                   "rms_rotation_deg": wblk["rotation_deg"]["rms"],
                                   "max_translation_rc_m": wblk["translation_rc_m"]["max"],
                                   "rms_translation_rc_m": wblk["translation_rc_m"]["rms"],
                                   "max_centroid_m": wblk["centroid_m"]["max"],
                                   "rms_centroid_m": wblk["centroid_m"]["rms"],
                                   "crb_rotation_deg_rms": wblk["cramer_rao"]["rotation"]["bound_rms"],
                                   "crb_translation_rc_m_rms": wblk["cramer_rao"]["translation_rc"]["bound_rms"]}},
    }


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def summary_lines(s: Mapping) -> list[str]:
    """The console lines of ``stereonav run`` for a debris campaign: pairs, then one per range bin."""
    out = [f"  {s['pairs']['scored']} scored pairs, {s['pairs']['failures']} failures"]
    for b in s["range_bins"]:
        if b["scored"]:
            lo, hi = b["range_m"]
            rot, rc, cr = b["rotation_deg"], b["translation_rc_m"], b["cramer_rao"]
            out.append(f"  range [{lo:g}, {'inf' if hi is None else format(hi, 'g')}) m: {b['scored']} pairs, "
                       f"rotation RMS {_g(rot['rms'])} max {_g(rot['max'])} deg, r_c RMS {_g(rc['rms'])} "
                       f"max {_g(rc['max'])} m, CRB ratio rot RMS {_g(cr['rotation']['rms_ratio'])} "
                       f"median {_g(cr['rotation']['median_ratio'])}")
    return out


def _last_line(tb: str | None) -> str:
    if not tb:
        return ""
    lines = [ln for ln in tb.strip().splitlines() if ln.strip()]
    return lines[-1].strip() if lines else ""


def timing_summary(store, cfg, *, wall_s: float, report_s: float, ran: Mapping, workers: int,
                   scheduler: str | None) -> dict:
    """Timings of this invocation and of the stored trials (not part of the summary)."""
    el = [r["elapsed_s"] for r in store.iter_trials(below=cfg.trials, with_arrays=False) if r["elapsed_s"]]
    extra: dict[str, float] = {}
    for r in store.iter_trials(below=cfg.trials, with_arrays=False):
        for k, v in (r["scalars"] or {}).items():
            if k.startswith("time_") and isinstance(v, (int, float)):
                extra[k] = extra.get(k, 0.0) + float(v)
    pairs = int(ran.get("pairs", 0))
    return {"wall_s": wall_s, "report_s": report_s, "trials_run": int(ran.get("n", 0)), "pairs_run": pairs,
            "pairs_per_s": pairs / wall_s if wall_s > 0 and pairs else None,
            "trials_per_s": ran.get("n", 0) / wall_s if wall_s > 0 else None,
            "trial_elapsed_s": {"sum": float(sum(el)), "mean": float(np.mean(el)) if el else None,
                                "max": float(max(el)) if el else None},
            "stage_time_s": extra, "workers": workers, "scheduler": scheduler,
            "host": platform.node(), "python": platform.python_version()}
