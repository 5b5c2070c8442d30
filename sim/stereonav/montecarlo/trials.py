"""Trial functions of the Monte Carlo campaigns.

:func:`debris_trial` (the default of ``stereonav run``) is one seeded run of a stereo scenario
preset (``debris-approach`` and any preset with a cylinder/cuboid target):

1. The trial seed is split (:func:`stereonav.montecarlo.seeds.sub_seeds`) into independent
   streams: ``truth`` (the preset's [montecarlo] dispersions, ``simulate_truth``), ``landmarks``
   (surface points, ``shape.landmarks``), ``measurements`` (``frame_pairs``: noise, losses,
   outliers), ``estimator`` (the flight estimator's PRNG seed) and ``render`` (image noise).
2. ``mode="measurements"``: ``stereonav.sim.measurements.frame_pairs`` injects pixel
   measurements with the preset's noise, drop-outs and outliers (inlier ratio w).
   ``mode="images"``: every frame is rendered (``stereonav.sim.render.render_stereo``) and the
   flight image front-end (``stereonav.flight.FrontEnd``, via :mod:`stereonav.montecarlo.frontend`) detects, stereo-matches and tracks
   features; the truth of each row comes from the renderer's corner ground truth.
3. The flight measurement path (``stereonav.flight.track_sequence``, C++): the estimator links
   every pair (k, k + key_frame_spacing) and the motion tracker turns the increments into the
   angular velocity and the centroid, its constant-rate prediction seeding each estimate.
4. Scoring (per pair; DESIGN.md §3, §6): rotation error = principal angle of
   A(σ_est)·A(σ_true)ᵀ [deg]; r_c error = |r_c,est − r_c,true| [m]; the tracker's
   |ω_est − ω_true| [deg/s] and |r_est − r_TC_C| [m] and its update status; the per-pair
   Cramér–Rao bound (``stereonav.crb.frame_pair_crb_batch``) from the true positions of the
   pair's true correspondences, evaluated on the systematic subsample of pairs with
   ``k0 % CRB_PAIR_STRIDE == 0`` (every 10th pair; NaN elsewhere): the bound is a smooth
   function of the geometry, so its per-bin RMS and the error/bound ratios are estimated from
   that subsample at a tenth of the cost (docs/montecarlo.md).

The returned arrays are those of :mod:`stereonav.montecarlo.summary`, plus ``k0``, ``count``,
``n_true_inliers``, ``num_inliers``, ``iterations``, ``inlier_precision``,
``all_inlier_sample_drawn``, ``tracker_status`` (per pair). Stage timings go to the ``time_*``
scalars.
"""
from __future__ import annotations

import copy
import time

import numpy as np

from .seeds import sub_seeds

__all__ = ["limit_frames", "debris_trial", "trial_setup", "render_example_frame", "estimator_config",
           "flight_camera", "score_pairs", "tracker_config", "tracker_scores", "STREAMS", "CRB_PAIR_STRIDE",
           "TRACKER_REJECTED"]

STREAMS = ("truth", "landmarks", "measurements", "estimator", "render")
MIN_TRUE_CORRESPONDENCES = 3  # fewer: the pair carries no motion information (target out of view)
# The Cramér–Rao bound is evaluated on pairs with k0 % CRB_PAIR_STRIDE == 0 (module docstring).
CRB_PAIR_STRIDE = 10
TRACKER_REJECTED = 10  # stereonav.flight.Status.kRejected: the tracker's gate or SNR floor refused it


def limit_frames(preset: dict, frames: int) -> dict:
    """A copy of ``preset`` whose duration covers at most ``frames`` frames (frames-1 intervals)."""
    if frames < 2:
        raise ValueError(f"frames must be >= 2, got {frames}")
    p = copy.deepcopy(preset)
    dt = p["scenario"]["dt_s"]
    p["scenario"]["duration_s"] = min(p["scenario"]["duration_s"], (frames - 1) * dt)
    return p


def trial_setup(preset: dict, seed: int, frames: int | None = None):
    """Truth, rig, shape, landmarks and the named sub-seeds of one trial (shared by the modes,
    the report's example frame and the benchmarks)."""
    from stereonav.sim.camera import StereoRig
    from stereonav.sim.geometry import shape_from_preset
    from stereonav.sim.scenario import simulate_truth

    if frames is not None:
        preset = limit_frames(preset, frames)
    seeds = sub_seeds(seed, STREAMS)
    truth = simulate_truth(preset, seeds["truth"])
    rig = StereoRig.from_preset(preset["camera"])
    shape = shape_from_preset(preset["target"])
    lm, nm = shape.landmarks(int(preset["target"].get("landmarks", 60)), np.random.default_rng(seeds["landmarks"]))
    return truth, rig, shape, lm, nm, seeds


def flight_camera(rig):
    import stereonav.flight as fl

    return fl.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m)


def estimator_config(preset: dict, method: str, seed: int, **extra):
    """``stereonav.flight.EstimatorConfig`` from the preset's [estimator] section."""
    import stereonav.flight as fl

    e = preset.get("estimator", {})
    kw = dict(method=method, sample_size=int(e.get("sample_size", 5)), max_iterations=int(e.get("max_iterations", 1000)),
              confidence=float(e.get("confidence", 0.999)), inlier_threshold_px=float(e.get("inlier_threshold_px", 0.5)),
              pixel_sigma_px=float(preset["camera"].get("pixel_noise_px", 0.1)) or 0.1,
              de_population=int(e.get("de_population", 30)), de_generations=int(e.get("de_generations", 100)),
              de_F=float(e.get("de_F", 0.7)), de_CR=float(e.get("de_CR", 0.9)), seed=int(seed),
              min_inlier_ratio=float(e.get("min_inlier_ratio", 0.0)))
    if "max_points" in e:  # else the flight default: no budget (cap::kMaxLandmarks)
        kw["max_points"] = int(e["max_points"])
    kw.update(extra)
    return fl.EstimatorConfig(**kw)


def _rotation_error_deg(sigma_est: np.ndarray, sigma_true: np.ndarray) -> np.ndarray:
    from stereonav.sim.mrp import dcm_to_mrp, mrp_to_dcm, principal_angle

    ok = np.all(np.isfinite(sigma_est), axis=1)
    out = np.full(sigma_est.shape[0], np.nan)
    if ok.any():
        E = mrp_to_dcm(sigma_est[ok]) @ np.swapaxes(mrp_to_dcm(sigma_true[ok]), -1, -2)
        out[ok] = np.degrees(principal_angle(dcm_to_mrp(E)))
    return out


def score_pairs(est: dict, sigma_true, r_c_true, is_inlier, count) -> dict:
    """Per-pair scores of an ``estimate_sequence`` result against the truth (module docstring)."""
    status = np.asarray(est["status"]).astype(np.uint8)
    ok = status == 0
    sig = np.where(ok[:, None], np.asarray(est["sigma"], dtype=np.float64), np.nan)
    rc = np.where(ok[:, None], np.asarray(est["r_c"], dtype=np.float64), np.nan)
    rot = _rotation_error_deg(sig, np.asarray(sigma_true))
    rce = np.linalg.norm(rc - np.asarray(r_c_true), axis=1)
    count = np.asarray(count)
    n_true = np.asarray(is_inlier).sum(axis=1)
    inl = np.asarray(est["inliers"], dtype=bool)
    n_est = np.asarray(est["num_inliers"]).astype(np.int64)
    tp = (inl & np.asarray(is_inlier)).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        seen = np.where(ok & (count > 0), n_est / count, np.nan)
        w_true = np.where(count > 0, n_true / count, np.nan)
        prec = np.where(ok & (n_est > 0), tp / n_est, np.nan)
    out = {"status": status, "rot_err_deg": rot, "rc_err_m": rce, "count": count.astype(np.int32),
           "n_true_inliers": n_true.astype(np.int32), "num_inliers": n_est.astype(np.int32),
           "iterations": np.asarray(est["iterations"]).astype(np.int32),
           "inlier_ratio_true": w_true, "inlier_ratio_seen": seen, "inlier_precision": prec,
           "has_data": n_true >= MIN_TRUE_CORRESPONDENCES}
    if "all_inlier_sample_drawn" in est:
        out["all_inlier_sample_drawn"] = np.asarray(est["all_inlier_sample_drawn"], dtype=bool)
    return out


def tracker_config(preset: dict):
    """``stereonav.flight.TrackerConfig`` of a preset: its frame interval and key-frame spacing."""
    import stereonav.flight as fl

    return fl.TrackerConfig(dt_s=float(preset["scenario"]["dt_s"]),
                            key_frame_spacing=int(preset["measurements"]["key_frame_spacing"]))


def tracker_scores(est: dict, truth, k1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Angular-velocity [deg/s] and centroid [m] errors of the flight motion tracker after each
    pair, against the truth at the pair's later frame: |omega_est - omega_TC_C| with
    omega_TC_C = dcm_CT omega_TC_T, and |r_est - r_TC_C| (r_est tracks the visible-surface
    centroid, which sits up to a radius off the centre of mass: docs/montecarlo.md)."""
    from stereonav.sim.mrp import mrp_to_dcm

    dcm_TC = mrp_to_dcm(truth.sigma_TC[k1])
    omega_C = np.einsum("kji,kj->ki", dcm_TC, truth.omega_TC_T[k1])
    om = np.degrees(np.linalg.norm(np.asarray(est["omega_TC_C"]) - omega_C, axis=1))
    cen = np.linalg.norm(np.asarray(est["centroid_C"]) - truth.r_TC_C[k1], axis=1)
    return om, cen


def debris_trial(preset: dict, seed: int, *, method: str = "fast", mode: str = "measurements",
                 frames: int | None = None, crb_stride: int = CRB_PAIR_STRIDE) -> dict:
    """One seeded trial of a stereo scenario (module docstring); returns per-pair arrays.

    ``crb_stride``: the Cramér–Rao bound is computed for pairs with ``k0 % crb_stride == 0``
    (1 = every pair; campaigns use the default ``CRB_PAIR_STRIDE``)."""
    if int(crb_stride) < 1:
        raise ValueError(f"crb_stride must be >= 1, got {crb_stride}")
    import stereonav.flight as fl

    from stereonav.crb import frame_pair_crb_batch

    times: dict[str, float] = {}
    t0 = time.perf_counter()
    truth, rig, shape, lm, nm, seeds = trial_setup(preset, seed, frames)
    cam = preset["camera"]
    meas = preset["measurements"]
    times["time_truth_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if mode == "measurements":
        from stereonav.sim.measurements import frame_pairs

        fp = frame_pairs(truth, shape, lm, nm, rig, pixel_noise_px=float(cam["pixel_noise_px"]),
                         matching_noise_px=float(cam["matching_noise_px"]), inlier_ratio=float(meas["inlier_ratio"]),
                         outlier_temporal_fraction=float(meas["outlier_temporal_fraction"]),
                         p_lost=float(meas["p_lost_per_frame"]), key_spacing=int(meas["key_frame_spacing"]),
                         rng=np.random.default_rng(seeds["measurements"]))
        pairs = {"uvL_t": fp.uvL_t, "uvR_t": fp.uvR_t, "uvL_t1": fp.uvL_t1, "uvR_t1": fp.uvR_t1, "count": fp.count,
                 "is_inlier": fp.is_inlier, "k0": fp.k0, "k1": fp.k1, "sigma": fp.sigma, "r_c": fp.r_c,
                 "range_m": fp.range_m, "p_t_C": fp.p_t_C}
        pixel_sigma = float(cam["pixel_noise_px"])
    elif mode == "images":
        from .frontend import image_frame_pairs

        pairs = image_frame_pairs(truth, rig, shape, preset, seeds["render"])
        pixel_sigma = float(pairs.pop("pixel_sigma_px"))
    else:
        raise ValueError(f"mode must be 'measurements' or 'images', got {mode!r}")
    times["time_measurements_s"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # The flight measurement path: estimator + tracker in C++, the tracker's constant-rate
    # prediction seeding each estimate (as on board).
    est = fl.track_sequence(flight_camera(rig), estimator_config(preset, method, seeds["estimator"]),
                            tracker_config(preset), pairs["uvL_t"], pairs["uvR_t"], pairs["uvL_t1"],
                            pairs["uvR_t1"], pairs["count"].astype(np.int64), truth.t[pairs["k1"]],
                            tracker_prior=True, truth_inliers=pairs["is_inlier"])
    times["time_estimator_s"] = time.perf_counter() - t0
    arrays = score_pairs(est, pairs["sigma"], pairs["r_c"], pairs["is_inlier"], pairs["count"])

    t0 = time.perf_counter()
    sub = np.flatnonzero(np.asarray(pairs["k0"]) % int(crb_stride) == 0)
    rot_b = np.full(arrays["status"].size, np.nan)
    rc_b = np.full(arrays["status"].size, np.nan)
    if sub.size:
        with np.errstate(invalid="ignore", divide="ignore"):  # unobservable pairs come back as +inf
            rot_b[sub], rc_b[sub] = frame_pair_crb_batch(pairs["p_t_C"][sub], pairs["sigma"][sub], pairs["r_c"][sub],
                                                         rig.focal_px, rig.baseline_m, max(pixel_sigma, 1e-6))
    times["time_crb_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    om, cen = tracker_scores(est, truth, pairs["k1"])
    times["time_tracker_s"] = time.perf_counter() - t0
    arrays.update({"t_s": truth.t[pairs["k0"]], "k0": pairs["k0"].astype(np.int32), "range_m": pairs["range_m"],
                   "crb_rot_deg": np.degrees(rot_b), "crb_rc_m": rc_b, "omega_err_deg_s": om, "centroid_err_m": cen,
                   "tracker_status": np.asarray(est["tracker_status"]).astype(np.uint8)})
    return {"arrays": arrays, "scalars": {**times, "pixel_sigma_px": pixel_sigma}}


def render_example_frame(preset: dict, seed: int, frames: int | None = None):
    """Left and right images of one frame of the trial with seed ``seed``: the closest frame
    (smallest range) at which the whole target is within 40 deg of the boresight (further off
    axis the 170 deg pinhole stretches the image). Returns (left, right, caption)."""
    from stereonav.sim.mrp import mrp_to_dcm
    from stereonav.sim.render import render_stereo
    from stereonav.sim.scenario import target_in_view_report

    truth, rig, shape, _, _, seeds = trial_setup(preset, seed, frames)
    rep = target_in_view_report(preset, truth)
    rng_m = np.linalg.norm(truth.r_TC_C, axis=1)
    inview = np.asarray(rep["off_boresight_edge_deg"]) <= min(40.0, rep["half_angle_deg"])
    cand = np.flatnonzero(inview) if inview.any() else np.arange(rng_m.size)
    k = int(cand[np.argmin(rng_m[cand])])
    left, right, info = render_stereo(rig, shape, truth.r_TC_C[k], mrp_to_dcm(truth.sigma_TC[k]), roi="auto",
                                      noise_sigma=2.0, rng=seeds["render"])
    cap = (f"Rendered stereo frame of trial 0 at t = {truth.t[k]:.1f} s, range {rng_m[k]:.1f} m "
           f"(region of interest {info.roi[2]}x{info.roi[3]} px at ({info.roi[0]}, {info.roi[1]}) of the "
           f"{rig.width_px}x{rig.height_px} px virtual sensor; {int(np.sum(info.visible_L & info.visible_R))} texture "
           "corners seen by both cameras)")
    return left, right, cap
