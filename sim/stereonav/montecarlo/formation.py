"""Campaign kind ``formation``: paper 002's relative-navigation filter in a Monte Carlo.

One trial (:func:`trial`) of a formation preset (``formation-flying``, ``formation-flying-close``):

1. Truth: ``simulate_truth`` -- both spacecraft from their Keplerian elements, two-body + J2,
   the target's position relative to the left camera in the inertially fixed camera frame C.
2. Measurements, one stereo frame per ``scenario.dt_s``: the true pixels of the target
   (pinhole, ``camera`` section) with u_L, v_L + N(0, pixel_noise_px^2) and u_R +
   N(0, matching_noise_px^2), v_R = v_L (the model of :mod:`stereonav.sim.measurements`).
3. Filter: the flight ``stereonav.flight.RelativeNavFilter`` (C++), state [rho_N, rho_dot_N]
   in ECI, started at truth + N(0, diag(sigma_r^2, sigma_v^2)) per axis with P0 =
   diag(sigma_r^2, sigma_v^2) (``filter.initial_*``), the chief's ECI state from its elements
   at t0 (a GNSS fix; the filter carries it by two-body RK4), white acceleration of PSD
   q = process_noise_mps2^2 * dt. At t0 the first frame is processed; afterwards every frame is
   ``predict(dt)``, ``update_bearing(uv_L)`` (step 1) and ``update_stereo(uv_L, uv_R)`` (step 2),
   with ``filter.stereo_model`` ("disparity", "decorrelated" or the paper's "independent") and
   ``filter.dynamics`` ("eq4", "two_body", "two_body_j2": the mean's model).
4. Scoring after each frame: the error e = x_est - x_true in C axes (x = depth along the
   boresight), the filter's sigmas in C, NEES e^T P^-1 e (6 dof) and of the position (3 dof),
   and the NIS of both steps with their statuses.

The summary (:func:`build_summary`) carries the issue's four headline keys at the top level
(``position_error_m_at_50s``, ``position_error_m_at_100s``, ``velocity_error_mps_at_100s``: RMS
over trials; ``nees_in_bounds_fraction``: share of time steps whose average NEES over the trials
lies inside its two-sided 95 % chi-square interval), the NEES/NIS statistics, the goals of
paper 002 against this run, the information limit at the run's range, and ``pcrb``: the posterior
Cramér-Rao bound of the same model (:mod:`stereonav.pcrb`) with the run's RMS error over it
(docs/filter.md).
"""
from __future__ import annotations

import html
import math
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .seeds import sub_seeds

__all__ = ["trial", "build_summary", "write_report", "summary_lines", "filter_config", "run_filter",
           "pixel_measurements", "SUMMARY_SCHEMA", "STREAMS"]

SUMMARY_SCHEMA = "stereonav.montecarlo.formation/1"
STREAMS = ("truth", "measurements", "filter")
GOAL_TIME_S = 50.0           # the issue: position error < 1 m within 50 s
PAPER_TIME_S = 100.0         # paper 002: "about 1 m in 100 s"
GOAL_POSITION_M = 1.0
GOAL_RANGE_FRACTION = 0.01   # paper 002: "no more than 1 % of real value"
GOAL_NEES_FRACTION = 0.90    # the issue: average NEES inside its 95 % interval at >= 90 % of steps
_SIG = 10


def _r(x: Any) -> Any:
    if x is None:
        return None
    x = float(x)
    return float(f"{x:.{_SIG}g}") if math.isfinite(x) else None


# --------------------------------------------------------------------------------------
# Trial
# --------------------------------------------------------------------------------------


def filter_config(preset: Mapping, rig=None):
    """``stereonav.flight.RelativeNavFilterConfig`` of a formation preset."""
    import stereonav.flight as fl
    from stereonav.sim.camera import StereoRig

    rig = rig or StereoRig.from_preset(preset["camera"])
    cam = preset["camera"]
    f = preset["filter"]
    dt = float(preset["scenario"]["dt_s"])
    return fl.RelativeNavFilterConfig(fl.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m),
                                      pixel_sigma_px=float(cam["pixel_noise_px"]),
                                      match_sigma_px=float(cam["matching_noise_px"]),
                                      accel_psd=float(f["process_noise_mps2"]) ** 2 * dt,
                                      stereo_model=str(f.get("stereo_model", "decorrelated")),
                                      dynamics=str(f.get("dynamics") or "eq4"))


def pixel_measurements(rig, r_TC_C: np.ndarray, sigma_p: float, sigma_m: float, rng) -> tuple[np.ndarray, np.ndarray]:
    """Noisy left and right pixels (K, 2) of a point target at r_TC_C (K, 3)."""
    x, y, z = r_TC_C[:, 0], r_TC_C[:, 1], r_TC_C[:, 2]
    uL = rig.cx_px + rig.focal_px * y / x
    vL = rig.cy_px + rig.focal_px * z / x
    uR = uL - rig.focal_px * rig.baseline_m / x
    n = rng.standard_normal((3, x.size))
    left = np.stack([uL + sigma_p * n[0], vL + sigma_p * n[1]], axis=1)
    right = np.stack([uR + sigma_m * n[2], left[:, 1]], axis=1)
    return left, right


def run_filter(cfg, x0: np.ndarray, P0: np.ndarray, rc0: np.ndarray, vc0: np.ndarray, dcm_CN: np.ndarray,
               t: np.ndarray, left: np.ndarray, right: np.ndarray, x_true_N: np.ndarray | None = None) -> dict:
    """Run the flight filter over a measurement sequence; per-step arrays (module docstring, item 4).

    ``x_true_N`` (K, 6): the truth, for the error/NEES arrays (omitted: only estimates)."""
    import stereonav.flight as fl

    flt = fl.RelativeNavFilter(cfg)
    st = flt.initialise(x0, P0, rc0, vc0, dcm_CN)
    if st != fl.Status.OK:
        raise ValueError(f"RelativeNavFilter.initialise: {fl.status_name(int(st))}")
    K = t.size
    out = {"x": np.zeros((K, 6)), "P": np.zeros((K, 6, 6)), "nis_bearing": np.full(K, np.nan),
           "nis_stereo": np.full(K, np.nan), "stereo_dof": np.zeros(K, np.uint8),
           "bearing_status": np.zeros(K, np.uint8), "stereo_status": np.zeros(K, np.uint8),
           "predict_status": np.zeros(K, np.uint8)}
    for k in range(K):
        if k > 0:
            out["predict_status"][k] = int(flt.predict(float(t[k] - t[k - 1])))
        sb = int(flt.update_bearing(left[k]))
        if sb == 0:
            out["nis_bearing"][k] = flt.nis_bearing
        ss = int(flt.update_stereo(left[k], right[k]))
        if ss == 0 or ss == 10:
            out["nis_stereo"][k] = flt.nis_stereo if ss == 0 else np.nan
        out["stereo_dof"][k] = flt.stereo_dof if ss == 0 else 0
        out["bearing_status"][k], out["stereo_status"][k] = sb, ss
        out["x"][k] = flt.x
        out["P"][k] = flt.P
    out["counters"] = flt.counters
    if x_true_N is not None:
        e = out["x"] - x_true_N
        Pinv_e = np.linalg.solve(out["P"], e[:, :, None])[:, :, 0]
        out["nees"] = np.einsum("ki,ki->k", e, Pinv_e)
        ep = e[:, :3]
        out["nees_pos"] = np.einsum("ki,ki->k", ep, np.linalg.solve(out["P"][:, :3, :3], ep[:, :, None])[:, :, 0])
        out["err_N"] = e
    return out


def _initial_state(preset: Mapping, x_true0: np.ndarray, rng) -> tuple[np.ndarray, np.ndarray]:
    f = preset["filter"]
    sr, sv = float(f["initial_position_error_m"]), float(f["initial_velocity_error_mps"])
    sd = np.array([sr, sr, sr, sv, sv, sv])
    return x_true0 + sd * rng.standard_normal(6), np.diag(sd * sd)


def trial(preset: dict, seed: int, *, method: str = "fast", mode: str = "measurements",
          frames: int | None = None) -> dict:
    """One seeded formation trial (module docstring); ``method`` is not used (one filter)."""
    from stereonav.sim.camera import StereoRig
    from stereonav.sim.scenario import _chief_state, simulate_truth

    from .trials import limit_frames

    if mode != "measurements":
        raise ValueError("the formation kind injects pixel measurements only (mode='measurements')")
    if frames is not None:
        preset = limit_frames(preset, frames)
    times = {}
    t0 = time.perf_counter()
    seeds = sub_seeds(seed, STREAMS)
    truth = simulate_truth(preset, seeds["truth"])
    rig = StereoRig.from_preset(preset["camera"])
    rc0, vc0 = _chief_state(preset)
    dcm = truth.dcm_CN
    x_true = np.concatenate([truth.r_TC_C @ dcm, truth.v_TC_C @ dcm], axis=1)  # C -> N (camera at the chief)
    times["time_truth_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    cam = preset["camera"]
    left, right = pixel_measurements(rig, truth.r_TC_C, float(cam["pixel_noise_px"]), float(cam["matching_noise_px"]),
                                     np.random.default_rng(seeds["measurements"]))
    x0, P0 = _initial_state(preset, x_true[0], np.random.default_rng(seeds["filter"]))
    res = run_filter(filter_config(preset, rig), x0, P0, rc0, vc0, dcm, truth.t, left, right, x_true)
    times["time_filter_s"] = time.perf_counter() - t0
    # Errors and sigmas in C axes: x = depth along the boresight, y/z lateral.
    err_C = np.concatenate([res["err_N"][:, :3] @ dcm.T, res["err_N"][:, 3:] @ dcm.T], axis=1)
    Pp = dcm @ res["P"][:, :3, :3] @ dcm.T
    Pv = dcm @ res["P"][:, 3:, 3:] @ dcm.T
    sig_C = np.concatenate([np.sqrt(np.diagonal(Pp, axis1=1, axis2=2)), np.sqrt(np.diagonal(Pv, axis1=1, axis2=2))],
                           axis=1)
    arrays = {"t_s": truth.t, "range_m": np.linalg.norm(truth.r_TC_C, axis=1),
              "status": res["bearing_status"], "stereo_status": res["stereo_status"],
              "predict_status": res["predict_status"], "err_C": err_C, "sigma_C": sig_C,
              "pos_err_m": np.linalg.norm(err_C[:, :3], axis=1), "vel_err_mps": np.linalg.norm(err_C[:, 3:], axis=1),
              "pos_sigma_m": np.sqrt(np.trace(Pp, axis1=1, axis2=2)),
              "nees": res["nees"], "nees_pos": res["nees_pos"], "nis_bearing": res["nis_bearing"],
              "nis_stereo": res["nis_stereo"], "stereo_dof": res["stereo_dof"],
              "disparity_px": rig.focal_px * rig.baseline_m / truth.r_TC_C[:, 0]}
    return {"arrays": arrays, "scalars": {**times, **{f"n_{k}": int(v) for k, v in res["counters"].items()}}}


# --------------------------------------------------------------------------------------
# Summary
# --------------------------------------------------------------------------------------


def load_trials(store, trials: int) -> tuple[dict[str, np.ndarray], list[dict]]:
    """Per-trial arrays stacked to (n_ok, K, ...) (ok trials, index order) and all trial records."""
    cols: dict[str, list[np.ndarray]] = {}
    records = []
    for rec in store.iter_trials(below=trials):
        arrays = rec.pop("arrays")
        records.append(rec)
        if rec["status"] != "ok" or not arrays:
            continue
        for k, v in arrays.items():
            cols.setdefault(k, []).append(np.asarray(v))
    lens = {v[0].shape[0] for v in cols.values()} if cols else set()
    if len(lens) > 1:
        raise ValueError("formation trials of different lengths in one campaign")
    return {k: np.stack(v) for k, v in cols.items()}, records


def chi2_interval(dof: int, n: int, p: float = 0.95) -> tuple[float, float]:
    """Two-sided p interval of the average of n chi-square(dof) variables: chi2(n dof) / n."""
    from scipy.stats import chi2

    lo, hi = chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * n)
    return float(lo / n), float(hi / n)


def _consistency(x: np.ndarray, dof: int) -> dict:
    """Average over trials per step of a chi-square statistic (n_trials, K), against its 95 % band."""
    with np.errstate(invalid="ignore"):
        n = np.sum(np.isfinite(x), axis=0)
        avg = np.where(n > 0, np.nansum(x, axis=0) / np.maximum(n, 1), np.nan)
    ok = n > 0
    if not ok.any():
        return {"dof": dof, "steps": 0, "mean": None, "in_bounds_fraction": None, "bounds_95": None}
    nmin = int(n[ok].min())
    lo, hi = chi2_interval(dof, nmin)
    inside = (avg[ok] >= lo) & (avg[ok] <= hi)
    return {"dof": dof, "steps": int(ok.sum()), "trials_per_step_min": nmin, "mean": _r(np.nanmean(avg)),
            "median": _r(np.nanmedian(avg)), "bounds_95": [_r(lo), _r(hi)], "in_bounds_fraction": _r(inside.mean()),
            "above_fraction": _r((avg[ok] > hi).mean()), "below_fraction": _r((avg[ok] < lo).mean())}


def _at(a: Mapping, key: str, t_s: float) -> dict:
    """RMS, median and max over trials of ``a[key]`` at the step nearest t_s."""
    t = a["t_s"][0]
    if t_s > t[-1] + 1e-9:
        return {"t_s": None, "rms": None, "median": None, "max": None}
    k = int(np.argmin(np.abs(t - t_s)))
    v = a[key][:, k]
    v = v[np.isfinite(v)]
    return {"t_s": _r(t[k]), "rms": _r(np.sqrt(np.mean(v * v))) if v.size else None,
            "median": _r(np.median(v)) if v.size else None, "max": _r(v.max()) if v.size else None}


def _information_limit(preset: Mapping, range_m: float) -> dict:
    """What one stereo frame and N frames can say about depth at this range (paper 002 eq 3)."""
    cam = preset["camera"]
    f_px = cam["focal_length_mm"] * 1e3 / cam["pixel_pitch_um"]
    disp_sigma = math.hypot(cam["pixel_noise_px"], cam["matching_noise_px"])
    per_frame = range_m ** 2 * disp_sigma / (f_px * cam["baseline_m"])
    bearing_lateral = range_m * cam["pixel_noise_px"] / f_px
    n50 = int(round(GOAL_TIME_S / preset["scenario"]["dt_s"])) + 1
    return {"range_m": _r(range_m), "disparity_px": _r(f_px * cam["baseline_m"] / range_m),
            "stereo_depth_sigma_per_frame_m": _r(per_frame),
            "stereo_depth_sigma_50s_if_static_m": _r(per_frame / math.sqrt(n50)),
            "bearing_lateral_sigma_per_frame_m": _r(bearing_lateral),
            "note": "eq 3 with the disparity noise hypot(pixel, matching); N frames at best average to sigma/sqrt(N) "
                    "(a static target; estimating the velocity too costs more). Bearings alone with linear dynamics "
                    "(eq 4) leave the scale of the trajectory unobservable: the depth knowledge beyond stereo is the "
                    "prior's."}


def build_summary(store, cfg, chash: str) -> dict:
    """``summary.json`` of a formation campaign (module docstring; keys in docs/filter.md)."""
    a, records = load_trials(store, cfg.trials)
    errors = [r for r in records if r["status"] == "error"]
    out: dict[str, Any] = {
        "schema": SUMMARY_SCHEMA,
        "campaign": {"scenario": cfg.scenario, "seed": int(cfg.seed), "trials": int(cfg.trials), "frames": cfg.frames,
                     "overrides": cfg.overrides, "trial_fn": cfg.trial_fn, "config_hash": chash,
                     "camera_variant": cfg.preset["camera"].get("variant"),
                     "stereo_model": cfg.preset["filter"].get("stereo_model", "decorrelated"),
                     "dynamics": cfg.preset["filter"].get("dynamics") or "eq4"},
        "trials": {"requested": int(cfg.trials), "stored": len(records),
                   "ok": sum(1 for r in records if r["status"] == "ok"), "error": len(errors),
                   "error_indices": [r["idx"] for r in errors]},
    }
    if not a:
        out.update({"position_error_m_at_50s": None, "position_error_m_at_100s": None,
                    "velocity_error_mps_at_100s": None, "nees_in_bounds_fraction": None})
        return out
    at50, at100 = _at(a, "pos_err_m", GOAL_TIME_S), _at(a, "pos_err_m", PAPER_TIME_S)
    v100 = _at(a, "vel_err_mps", PAPER_TIME_S)
    nees = _consistency(a["nees"], 6)
    t = a["t_s"][0]
    after = t >= GOAL_TIME_S
    frac = a["pos_err_m"] / a["range_m"]
    max_frac = float(np.nanmax(frac[:, after])) if after.any() else None
    # Time the RMS position error first stays below 1 m.
    rms_t = np.sqrt(np.nanmean(a["pos_err_m"] ** 2, axis=0))
    below = rms_t < GOAL_POSITION_M
    t_conv = None
    if below.any():
        last_above = np.flatnonzero(~below)
        k = 0 if last_above.size == 0 else int(last_above[-1]) + 1
        t_conv = float(t[k]) if k < t.size else None
    sig50 = _at(a, "pos_sigma_m", GOAL_TIME_S)
    sd = a["sigma_C"]
    k50 = int(np.argmin(np.abs(t - GOAL_TIME_S)))
    k100 = int(np.argmin(np.abs(t - PAPER_TIME_S)))
    stereo_ok = a["stereo_status"] == 0
    out.update({
        "position_error_m_at_50s": at50["rms"],
        "position_error_m_at_100s": at100["rms"],
        "velocity_error_mps_at_100s": v100["rms"],
        "nees_in_bounds_fraction": nees["in_bounds_fraction"],
        "errors": {"position_m_at_50s": at50, "position_m_at_100s": at100, "velocity_mps_at_100s": v100,
                   "velocity_mps_at_50s": _at(a, "vel_err_mps", GOAL_TIME_S),
                   "position_m_final": _at(a, "pos_err_m", float(t[-1])),
                   "rms_position_below_1m_from_s": _r(t_conv),
                   "max_position_over_range_after_50s": _r(max_frac)},
        "filter_sigma": {"position_m_at_50s": sig50, "position_m_at_100s": _at(a, "pos_sigma_m", PAPER_TIME_S),
                         "depth_m_at_50s": _r(np.sqrt(np.mean(sd[:, k50, 0] ** 2))),
                         "lateral_m_at_50s": _r(np.sqrt(np.mean(sd[:, k50, 1] ** 2 + sd[:, k50, 2] ** 2))),
                         "depth_m_at_100s": _r(np.sqrt(np.mean(sd[:, k100, 0] ** 2))),
                         "lateral_m_at_100s": _r(np.sqrt(np.mean(sd[:, k100, 1] ** 2 + sd[:, k100, 2] ** 2)))},
        "consistency": {"nees": nees, "nees_position": _consistency(a["nees_pos"], 3),
                        "nis_bearing": _consistency(a["nis_bearing"], 2),
                        "nis_stereo": _consistency(np.where(a["stereo_dof"] == 1, a["nis_stereo"], np.nan), 1)
                        if (a["stereo_dof"] == 1).any() else _consistency(a["nis_stereo"], 3)},
        "measurements": {"steps": int(t.size), "bearing_rejected": int((a["status"] == 10).sum()),
                         "bearing_failed": int(((a["status"] != 0) & (a["status"] != 10)).sum()),
                         "stereo_accepted": int(stereo_ok.sum()), "stereo_rejected": int((a["stereo_status"] == 10).sum()),
                         "stereo_out_of_range": int(np.isin(a["stereo_status"], (3, 4)).sum()),
                         "stereo_status_counts": {str(int(s)): int((a["stereo_status"] == s).sum())
                                                  for s in np.unique(a["stereo_status"])},
                         "disparity_px_at_t0": _r(float(a["disparity_px"][0, 0]))},
        "information_limit": _information_limit(cfg.preset, float(a["range_m"][0, 0])),
        "range_m": {"t0": _r(float(a["range_m"][0, 0])), "min": _r(float(np.min(a["range_m"]))),
                    "max": _r(float(np.max(a["range_m"])))},
    })
    out["pcrb"] = _pcrb_block(cfg, a)
    out["goals"] = {
        "position_below_1m_at_50s": {"value": at50["rms"], "target": GOAL_POSITION_M,
                                     "met": bool(at50["rms"] is not None and at50["rms"] < GOAL_POSITION_M)},
        "position_below_1pct_of_range_after_50s": {"value": _r(max_frac), "target": GOAL_RANGE_FRACTION,
                                                   "met": bool(max_frac is not None and max_frac < GOAL_RANGE_FRACTION)},
        "nees_in_bounds_fraction": {"value": nees["in_bounds_fraction"], "target": GOAL_NEES_FRACTION,
                                    "met": bool(nees["in_bounds_fraction"] is not None
                                                and nees["in_bounds_fraction"] >= GOAL_NEES_FRACTION)},
        "paper_002_position_about_1m_at_100s": {"value": at100["rms"], "paper": 1.0},
    }
    return out


def _pcrb_block(cfg, a: Mapping) -> dict | None:
    """The posterior Cramér-Rao bound of this preset (:mod:`stereonav.pcrb`) at 50 / 100 s, and the
    campaign's RMS position error over it (a ratio near 1: the filter reaches the bound)."""
    from stereonav import pcrb

    from .trials import limit_frames

    preset = limit_frames(cfg.preset, cfg.frames) if cfg.frames else cfg.preset
    bound, bound0 = pcrb.formation_pcrb(preset), pcrb.formation_pcrb(preset, q=0.0)
    t = a["t_s"][0]
    if bound["t"].shape != t.shape or not np.allclose(bound["t"], t):
        return None
    rms = np.sqrt(np.nanmean(a["pos_err_m"] ** 2, axis=0))
    out = {k: _r(v) if isinstance(v, float) else v for k, v in pcrb.summary_values(bound, bound0).items()}
    ratio = rms / bound["pos_m"]
    k50 = np.flatnonzero(np.abs(t - GOAL_TIME_S) < 1e-6)
    k100 = np.flatnonzero(np.abs(t - PAPER_TIME_S) < 1e-6)
    out["rms_over_bound_at_50s"] = _r(ratio[k50[0]]) if k50.size else None
    out["rms_over_bound_at_100s"] = _r(ratio[k100[0]]) if k100.size else None
    out["rms_over_bound_range"] = [_r(np.min(ratio)), _r(np.max(ratio))]
    return out


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def summary_lines(s: Mapping) -> list[str]:
    """Console lines of ``stereonav run`` for a formation campaign."""
    if s.get("position_error_m_at_50s") is None:
        return ["  no successful trials"]
    g = s["goals"]
    il = s["information_limit"]
    return [f"  range {_g(s['range_m']['t0'])} m (disparity {_g(il['disparity_px'])} px; one frame's stereo depth "
            f"sigma {_g(il['stereo_depth_sigma_per_frame_m'])} m), camera {s['campaign']['camera_variant']}, "
            f"stereo model {s['campaign']['stereo_model']}",
            f"  position error RMS {_g(s['position_error_m_at_50s'])} m at 50 s, {_g(s['position_error_m_at_100s'])} m "
            f"at 100 s (filter sigma {_g(s['filter_sigma']['position_m_at_50s']['rms'])} m at 50 s: depth "
            f"{_g(s['filter_sigma']['depth_m_at_50s'])}, lateral {_g(s['filter_sigma']['lateral_m_at_50s'])})",
            f"  velocity error RMS {_g(s['velocity_error_mps_at_100s'])} m/s at 100 s; max error/range after 50 s "
            f"{_g(s['errors']['max_position_over_range_after_50s'])}",
            f"  NEES mean {_g(s['consistency']['nees']['mean'])} (6 dof), in its 95 % band at "
            f"{_g(s['nees_in_bounds_fraction'])} of the steps; NIS bearing mean "
            f"{_g(s['consistency']['nis_bearing']['mean'])} (2 dof)",
            (f"  PCRB (same model): {_g(s['pcrb']['position_m_at_50s'])} m at 50 s, {_g(s['pcrb']['position_m_at_100s'])} m "
             f"at 100 s; RMS / bound {_g(s['pcrb']['rms_over_bound_at_50s'])} at 50 s" if s.get("pcrb") else "  PCRB: n/a"),
            "  goals: " + ", ".join(f"{k} {'met' if v['met'] else 'NOT met'}" for k, v in g.items() if "met" in v)]


# --------------------------------------------------------------------------------------
# Report
# --------------------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _plot_errors(plt, a: Mapping, path: Path, vel: bool) -> None:
    t = a["t_s"][0]
    off = 3 if vel else 0
    unit = "m/s" if vel else "m"
    names = ("x (depth, boresight)", "y (lateral, baseline)", "z (lateral)")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for j, ax in enumerate(axes.ravel()[:3]):
        e = a["err_C"][:, :, off + j]
        s3 = 3.0 * np.sqrt(np.mean(a["sigma_C"][:, :, off + j] ** 2, axis=0))
        for i in range(min(20, e.shape[0])):
            ax.plot(t, e[i], color="C0", lw=0.5, alpha=0.35)
        ax.plot(t, np.sqrt(np.mean(e ** 2, axis=0)), color="k", lw=1.2, label="Monte Carlo RMS")
        ax.plot(t, s3, color="C3", lw=1.2, ls="--", label="filter ±3σ")
        ax.plot(t, -s3, color="C3", lw=1.2, ls="--")
        lim = float(np.nanpercentile(np.abs(s3), 95)) * 1.3 or 1.0
        ax.set_ylim(-lim, lim)
        ax.set_title(f"{'velocity' if vel else 'position'} error, {names[j]}", fontsize=9)
        ax.set_ylabel(f"[{unit}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    ax = axes[1, 1]
    key = "vel_err_mps" if vel else "pos_err_m"
    m = a[key]
    ax.fill_between(t, np.percentile(m, 5, axis=0), np.percentile(m, 95, axis=0), color="C0", alpha=0.25, lw=0,
                    label="5-95 % of trials")
    ax.plot(t, np.sqrt(np.mean(m ** 2, axis=0)), color="k", lw=1.2, label="RMS of |error|")
    sig = np.sqrt(np.mean((a["sigma_C"][:, :, off:off + 3] ** 2).sum(axis=2), axis=0))
    ax.plot(t, sig, color="C3", ls="--", lw=1.2, label="filter sqrt(trace P)")
    if not vel:
        ax.axhline(GOAL_POSITION_M, color="C2", lw=1, ls=":", label="1 m goal")
        ax.axvline(GOAL_TIME_S, color="C2", lw=0.8, ls=":")
    ax.set_yscale("log")
    ax.set_title(f"|{'velocity' if vel else 'position'} error|", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, which="both")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{'Velocity' if vel else 'Position'} error against time (camera frame axes): "
                 f"{m.shape[0]} trials, 20 shown")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_consistency(plt, a: Mapping, path: Path) -> None:
    t = a["t_s"][0]
    stereo_dof = 1 if (a["stereo_dof"] == 1).any() else 3
    nis_s = np.where(a["stereo_dof"] == stereo_dof, a["nis_stereo"], np.nan)
    panels = (("nees", a["nees"], 6, "NEES (6 dof)"), ("nees_pos", a["nees_pos"], 3, "NEES of the position (3 dof)"),
              ("nis_b", a["nis_bearing"], 2, "NIS, step 1 bearing (2 dof)"),
              ("nis_s", nis_s, stereo_dof, f"NIS, step 2 stereo ({stereo_dof} dof)"))
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for ax, (_, x, dof, title) in zip(axes.ravel(), panels):
        n = np.sum(np.isfinite(x), axis=0)
        with np.errstate(invalid="ignore"):
            avg = np.nansum(x, axis=0) / np.maximum(n, 1)
        avg = np.where(n > 0, avg, np.nan)
        if np.isfinite(avg).any():
            lo, hi = chi2_interval(dof, int(n[n > 0].min()))
            ax.plot(t, avg, color="C0", lw=1.0, label=f"average over {int(n.max())} trials")
            ax.axhline(lo, color="C3", ls="--", lw=1, label="95 % chi-square interval")
            ax.axhline(hi, color="C3", ls="--", lw=1)
            ax.axhline(dof, color="k", lw=0.6, ls=":")
            ax.set_yscale("log")
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no accepted updates", ha="center", va="center", transform=ax.transAxes)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3, which="both")
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Consistency: average NEES and NIS against their 95 % chi-square intervals")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_report(out_dir, store, cfg, summary: Mapping) -> Path:
    """``report.html`` with ``errors_position.png``, ``errors_velocity.png`` and ``nees_nis.png``."""
    out = Path(out_dir)
    a, _ = load_trials(store, cfg.trials)
    plots = []
    if a:
        plt = _plt()
        _plot_errors(plt, a, out / "errors_position.png", vel=False)
        _plot_errors(plt, a, out / "errors_velocity.png", vel=True)
        _plot_consistency(plt, a, out / "nees_nis.png")
        plots = ["errors_position.png", "errors_velocity.png", "nees_nis.png"]
        from stereonav import pcrb

        from .trials import limit_frames

        preset = limit_frames(cfg.preset, cfg.frames) if cfg.frames else cfg.preset
        bound, bound0 = pcrb.formation_pcrb(preset), pcrb.formation_pcrb(preset, q=0.0)
        if bound["t"].shape == a["t_s"][0].shape:
            cmp = pcrb.compare(bound, {"err_C": a["err_C"], "sigma_C": a["sigma_C"]})
            pcrb._plot(out / "pcrb.png", cfg.scenario, bound, bound0, cmp, a["err_C"].shape[0])
            plots.append("pcrb.png")

    def row(k, v):
        return f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>"

    rows = [row(k, summary.get(k)) for k in ("position_error_m_at_50s", "position_error_m_at_100s",
                                             "velocity_error_mps_at_100s", "nees_in_bounds_fraction")]
    goals = [row(k, v) for k, v in (summary.get("goals") or {}).items()]
    info = [row(k, v) for k, v in (summary.get("information_limit") or {}).items()]
    sig = [row(k, v) for k, v in (summary.get("filter_sigma") or {}).items()]
    cons = [row(k, v) for k, v in (summary.get("consistency") or {}).items()]
    bnd = [row(k, v) for k, v in (summary.get("pcrb") or {}).items()]
    camp = [row(k, v) for k, v in summary["campaign"].items()]
    imgs = "".join(f'<p><img src="{p}" alt="{p}"></p>' for p in plots)
    text = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>stereonav formation campaign: {html.escape(cfg.scenario)}</title>
<style>body{{font-family:sans-serif;max-width:1150px;margin:auto}} td{{border:1px solid #ccc;padding:2px 6px;
font-size:13px}} table{{border-collapse:collapse;margin-bottom:1em}}</style></head><body>
<h1>Formation flying: paper 002's two-step filter ({html.escape(cfg.scenario)})</h1>
<h2>Headline</h2><table>{''.join(rows)}</table>
<h2>Goals</h2><table>{''.join(goals)}</table>
<h2>Filter sigma</h2><table>{''.join(sig)}</table>
<h2>Information at this range</h2><table>{''.join(info)}</table>
<h2>Posterior Cramér-Rao bound</h2><table>{''.join(bnd)}</table>
<h2>Consistency</h2><table>{''.join(cons)}</table>
<h2>Campaign</h2><table>{''.join(camp)}</table>
<h2>Plots</h2>{imgs}
<script>window.addEventListener('load',function(){{var i=document.images,n=0;for(var k=0;k<i.length;k++)
if(i[k].complete&&i[k].naturalWidth>0)n++;document.documentElement.setAttribute('data-images-loaded',n+'/'+i.length);}});
</script></body></html>
"""
    path = out / "report.html"
    path.write_text(text, encoding="utf-8")
    return path
