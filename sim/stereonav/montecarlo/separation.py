"""Campaign kind ``separation``: paper 001's monocular pose of a separating 3U CubeSat.

One trial (:func:`trial`) is one seeded separation (preset ``cubesat-separation``):

1. The trial seed is split into the streams ``truth`` (the preset's [montecarlo] dispersions,
   ``simulate_truth``: Euler + gravity gradient truth, orbits with J2) and ``measurements``
   (pixel noise).
2. Markers m_i (``[mono] markers``): the 8 corners of the cuboid (default) or the preset's
   surface landmarks. A marker is seen when it lies on a face turned towards the camera
   (``visibility = "faces"``; for a convex body that is exactly the unoccluded points) and
   inside the sensor; its pixels (paper 001 eq 4, the left camera of the rig) get i.i.d.
   N(0, camera.pixel_noise_px) noise.
3. The flight estimator (``stereonav.flight.estimate_separation``, C++) runs the whole
   separation twice: with the dynamics prior (frame k's initial guess = frame k-1's estimate
   propagated by RK4 of eqs 1-2; paper 001 step 8) and without (full Krylov-angle box every
   frame). Frame 0 has no prior in either run. ``method = "paper"`` uses eq 6 for the centre of
   mass and no refinement (the paper's algorithm); ``"fast"`` least squares + Levenberg-Marquardt.
4. Scoring per frame: Krylov-angle errors |Δθ|, |Δψ|, |Δφ| (wrapped) [deg] (paper Fig. 5), the
   principal angle of A_est A_trueᵀ [deg], the centre-of-mass error per axis [m] (Fig. 6) and
   its norm, for the final estimate, eq 6 and least squares; a frame whose attitude error
   exceeds ``mono.gross_error_deg`` counts as a failure (a wrong minimum), as does a non-OK status.

:func:`build_summary` bins the errors by time (1 s) and by true range (1 m up to 10 m) and
tests the paper's finding "accuracy drops with distance" with a Spearman rank correlation and
the ratio of the far-bin to the near-bin median. :func:`write_report` draws the paper's Figs.
5-6 (errors against time) and the same against range.
"""
from __future__ import annotations

import html
import math
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .seeds import sub_seeds

__all__ = ["STREAMS", "TIME_BIN_S", "RANGE_BINS_M", "markers_B", "separation_frames", "flight_objects",
           "score_run", "trial", "build_summary", "write_report", "summary_lines"]

STREAMS = ("truth", "measurements", "landmarks")
TIME_BIN_S = 1.0
RANGE_BINS_M = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, math.inf)
SCHEMA = "stereonav.montecarlo.separation/1"
_SIG = 10


def _r(x: Any) -> Any:
    if x is None:
        return None
    x = float(x)
    return float(f"{x:.{_SIG}g}") if math.isfinite(x) else None


def markers_B(preset: Mapping, seed: int | None = None) -> np.ndarray:
    """The marker points (N, 3) [m] in the body frame about the centre of mass (``[mono] markers``)."""
    tg = preset["target"]
    mode = preset.get("mono", {}).get("markers", "corners")
    if mode == "corners":
        if tg["shape"] != "cuboid":
            raise ValueError(f"mono.markers = 'corners' needs a cuboid target, got {tg['shape']!r}")
        h = 0.5 * np.asarray(tg["size_m"], dtype=float)
        return np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    from stereonav.sim.geometry import shape_from_preset

    lm, _ = shape_from_preset(tg).landmarks(int(tg.get("landmarks", 24)), np.random.default_rng(seed))
    return lm


def _visible(preset: Mapping, m_B: np.ndarray, p_C: np.ndarray, dcm_TC: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(K, N) markers seen: in front, inside the sensor and (``faces``) on a face towards the camera."""
    cam = preset["camera"]
    K, N = p_C.shape[:2]
    seen = (p_C[..., 0] > 0.01) & (uv[..., 0] >= -0.5) & (uv[..., 0] <= cam["width_px"] - 0.5) & \
           (uv[..., 1] >= -0.5) & (uv[..., 1] <= cam["height_px"] - 0.5)
    if preset.get("mono", {}).get("visibility", "faces") == "all" or preset["target"]["shape"] != "cuboid":
        return seen
    h = 0.5 * np.asarray(preset["target"]["size_m"], dtype=float)
    front = np.zeros((K, N), dtype=bool)
    # a cuboid point is unoccluded iff it lies on a face whose outward normal points at the camera
    for ax in range(3):
        for sgn in (-1.0, 1.0):
            on_face = np.abs(m_B[:, ax] - sgn * h[ax]) < 1e-9 * max(h)
            if not on_face.any():
                continue
            n_T = np.zeros(3)
            n_T[ax] = sgn
            c_T = n_T * h[ax]
            n_C = np.einsum("kji,j->ki", dcm_TC, n_T)  # dcm_TC^T n_T
            c_C = (p_C[:, 0, :] - np.einsum("kji,j->ki", dcm_TC, m_B[0])) + np.einsum("kji,j->ki", dcm_TC, c_T)
            facing = np.einsum("ki,ki->k", n_C, -c_C) > 0.0
            front |= facing[:, None] & on_face[None, :]
    return seen & front


def separation_frames(preset: Mapping, seed: int):
    """Truth and noisy marker pixels of one seeded separation.

    Returns a dict: ``t`` (K,), ``truth`` (``scenario.Truth``), ``markers_B`` (N, 3),
    ``dcm_TC`` (K, 3, 3), ``krylov_true`` (K, 3) [rad], ``uv_true`` / ``uv`` (K, N, 2) [px],
    ``visible`` (K, N), ``camera`` (``stereonav.flight.MonoCamera``), ``seeds``.
    """
    import stereonav.flight as fl
    from stereonav.sim.geometry import body_to_camera
    from stereonav.sim.mrp import mrp_to_dcm
    from stereonav.sim.scenario import simulate_truth

    seeds = sub_seeds(seed, STREAMS)
    truth = simulate_truth(preset, seeds["truth"])
    m_B = markers_B(preset, seeds["landmarks"])
    dcm = mrp_to_dcm(truth.sigma_TC)
    p_C = body_to_camera(m_B, truth.r_TC_C, dcm)
    c = preset["camera"]
    f = float(c["focal_length_px"])
    cam = fl.MonoCamera(f, float(c["cx_px"]), float(c["cy_px"]))
    with np.errstate(divide="ignore", invalid="ignore"):
        uv_true = np.stack([c["cx_px"] + f * p_C[..., 1] / p_C[..., 0], c["cy_px"] + f * p_C[..., 2] / p_C[..., 0]], axis=-1)
    vis = _visible(preset, m_B, p_C, dcm, uv_true)
    rng = np.random.default_rng(seeds["measurements"])
    uv = uv_true + float(c["pixel_noise_px"]) * rng.standard_normal(uv_true.shape)
    uv = np.where(vis[..., None], uv, 0.0)
    kry = np.array([fl.dcm_to_krylov(d) for d in dcm])
    return {"t": truth.t, "truth": truth, "markers_B": m_B, "dcm_TC": dcm, "krylov_true": kry, "uv_true": uv_true,
            "uv": uv, "visible": vis, "camera": cam, "seeds": seeds}


def flight_objects(preset: Mapping, method: str = "fast", *, seed: int = 1, **over):
    """(MonoPoseConfig, RigidBodyParams, omega0) of a preset; ``over`` overrides config fields."""
    import stereonav.flight as fl
    from stereonav.sim.orbits import MU_EARTH, R_EARTH

    mo = preset["mono"]
    kw = dict(population=mo["de_population"], generations=mo["de_generations"], F=mo["de_F"], CR=mo["de_CR"],
              strategy=mo["de_strategy"], prior_half_width_rad=math.radians(mo["prior_half_width_deg"]),
              target_rms_px=mo["target_rms_px"], position="eq6" if method == "paper" else "ls",
              refine=method != "paper", seed=seed)
    kw.update(over)
    cfg = fl.MonoPoseConfig(**kw)
    o = preset["orbit"]
    R = R_EARTH + 1e3 * float(o.get("altitude_km", 400.0)) if o["model"] == "circular" else 1e3 * o["chief"]["a_km"]
    gg = MU_EARTH / R**3 if preset["target"].get("gravity_gradient", True) else 0.0
    # The camera frame of the truth is inertially fixed (scenario.py item 2): omega_CN = 0; with
    # pointing "along_track", y_C is the radial direction at t0 (it turns by ~0.7 deg in 10 s).
    body = fl.RigidBodyParams(np.asarray(preset["target"]["inertia_kgm2"], float), gg_rate2_s2=gg,
                              r_hat_C=np.array([0.0, 1.0, 0.0]), omega_CN_C=np.zeros(3))
    omega0 = np.radians(np.asarray(preset["target"]["omega0_deg_s"], float))
    return cfg, body, omega0


def _wrap_deg(a: np.ndarray) -> np.ndarray:
    return np.degrees((a + np.pi) % (2 * np.pi) - np.pi)


def score_run(fr: Mapping, run: Mapping, gross_deg: float) -> dict:
    """Per-frame errors of one ``estimate_separation`` run against the truth of ``fr``."""
    ok = np.asarray(run["status"]) == 0
    dcm_e, dcm_t = np.asarray(run["dcm_TC"]), fr["dcm_TC"]
    c = (np.einsum("kij,kij->k", dcm_e, dcm_t) - 1.0) / 2.0
    ang = np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))
    kerr = np.abs(_wrap_deg(np.asarray(run["krylov_rad"]) - fr["krylov_true"]))
    r_t = fr["truth"].r_TC_C
    out = {"status": np.asarray(run["status"]).astype(np.int64), "rot_err_deg": np.where(ok, ang, np.nan)}
    for j, name in enumerate(("theta", "psi", "phi")):
        out[f"{name}_err_deg"] = np.where(ok, kerr[:, j], np.nan)
    for key, src in (("rc", "r_TC_C"), ("rc_eq6", "r_TC_C_eq6"), ("rc_ls", "r_TC_C_ls")):
        d = np.asarray(run[src]) - r_t
        good = ok if key == "rc" else ok & np.any(np.asarray(run[src]) != 0.0, axis=1)
        out[f"{key}_err_m"] = np.where(good, np.linalg.norm(d, axis=1), np.nan)
        if key == "rc":
            for j, ax in enumerate("xyz"):
                out[f"rc_{ax}_err_m"] = np.where(ok, np.abs(d[:, j]), np.nan)
    out["gross"] = ok & (ang > gross_deg)
    out["failed"] = ~ok | out["gross"]
    out["generations"] = np.asarray(run["generations"]).astype(np.int64)
    out["cost_px"] = np.asarray(run["cost_px"])
    out["time_s"] = np.asarray(run["time_s"])
    return out


def trial(preset: Mapping, seed: int, *, method: str = "fast", mode: str = "measurements", frames: int | None = None) -> dict:
    """One seeded separation through the flight mono-pose estimator, with and without the prior."""
    import stereonav.flight as fl

    if mode != "measurements":
        raise ValueError(f"the separation kind simulates marker pixels only (mode 'measurements'), got {mode!r}")
    t0 = time.perf_counter()
    fr = separation_frames(preset, seed)
    t1 = time.perf_counter()
    gross = float(preset["mono"]["gross_error_deg"])
    dt = float(preset["scenario"]["dt_s"])
    arrays: dict[str, np.ndarray] = {"t_s": fr["t"], "range_m": np.linalg.norm(fr["truth"].r_TC_C, axis=1),
                                     "n_visible": fr["visible"].sum(axis=1).astype(np.int64),
                                     "has_data": fr["visible"].sum(axis=1) >= 3}
    times = {}
    for tag, use_prior in (("", True), ("np_", False)):
        cfg, body, omega0 = flight_objects(preset, method, seed=int(fr["seeds"]["measurements"]) % (2**63) + 1)
        est = fl.MonoPoseEstimator(fr["camera"], fr["markers_B"], cfg)
        ts = time.perf_counter()
        run = fl.estimate_separation(est, fr["uv"], fr["visible"], dt_s=dt, body=body, omega0_TN_T=omega0,
                                     use_prior=use_prior, rk4_steps=int(preset["mono"]["rk4_steps"]))
        times[f"time_{tag or 'prior_'}estimate_s"] = time.perf_counter() - ts
        sc = score_run(fr, run, gross)
        if tag:
            for k in ("status", "rot_err_deg", "rc_err_m", "failed", "generations", "time_s"):
                arrays[tag + k] = sc[k]
        else:
            arrays.update(sc)
    return {"arrays": arrays, "scalars": {"time_truth_s": t1 - t0, **times, "markers": int(len(fr["markers_B"]))}}


# ------------------------------------------------------------------------------------------------
# Summary
# ------------------------------------------------------------------------------------------------

def _stats(x: np.ndarray) -> dict:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0, "median": None, "rms": None, "p90": None, "max": None}
    return {"n": int(x.size), "median": _r(np.median(x)), "rms": _r(np.sqrt(np.mean(x * x))),
            "p90": _r(np.percentile(x, 90)), "max": _r(np.max(x))}


ERROR_KEYS = ("rot_err_deg", "theta_err_deg", "psi_err_deg", "phi_err_deg", "rc_err_m", "rc_x_err_m", "rc_y_err_m",
              "rc_z_err_m", "rc_eq6_err_m", "rc_ls_err_m", "np_rot_err_deg", "np_rc_err_m")


def _spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return None
    from scipy.stats import spearmanr

    return _r(spearmanr(x[ok], y[ok]).statistic)


def _bins(a: Mapping[str, np.ndarray], by: np.ndarray, edges) -> list[dict]:
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (by >= lo) & (by < hi) & a["has_data"]
        if not sel.any():
            continue
        fail = a["failed"][sel]
        b = {"bin": [_r(lo), _r(hi) if math.isfinite(hi) else None], "frames": int(sel.sum()),
             "failures": int(fail.sum()), "failure_rate": _r(fail.mean()),
             "np_failure_rate": _r(a["np_failed"][sel].mean()),
             "generations_mean": _r(a["generations"][sel].mean()), "np_generations_mean": _r(a["np_generations"][sel].mean())}
        good = sel & ~a["failed"]
        for k in ERROR_KEYS:
            if k.startswith("np_"):
                b[k] = _stats(a[k][sel & ~a["np_failed"]])
            else:
                b[k] = _stats(a[k][good])
        out.append(b)
    return out


def build_summary(store, cfg, config_hash: str) -> dict:
    """summary.json of a separation campaign (errors by time and range, the paper's trend test)."""
    from .summary import load_campaign_arrays

    a, tag, records = load_campaign_arrays(store, cfg.trials)
    n_ok = sum(r["status"] == "ok" for r in records)
    s: dict = {"schema": SCHEMA, "kind": "separation",
               "campaign": {"scenario": cfg.scenario, "trials": cfg.trials, "seed": cfg.seed, "method": cfg.method,
                            "mode": cfg.mode, "frames": cfg.frames, "overrides": dict(cfg.overrides),
                            "config_hash": config_hash},
               "trials": {"ok": int(n_ok), "error": int(len(records) - n_ok)}}
    if not tag.size:
        s.update({"frames": {"scored": 0}, "time_bins": [], "range_bins": [], "overall": {}, "trend": {}})
        return s
    for k in ("has_data", "failed", "np_failed", "gross"):
        a[k] = a[k].astype(bool)
    hd = a["has_data"]
    good = hd & ~a["failed"]
    s["frames"] = {"total": int(tag.size), "scored": int(hd.sum()), "without_data": int((~hd).sum()),
                   "failures": int((a["failed"] & hd).sum()), "failure_rate": _r((a["failed"] & hd).sum() / max(1, hd.sum())),
                   "status_failures": int(((a["status"] != 0) & hd).sum()), "gross_errors": int((a["gross"] & hd).sum()),
                   "np_failures": int((a["np_failed"] & hd).sum()),
                   "np_failure_rate": _r((a["np_failed"] & hd).sum() / max(1, hd.sum())),
                   "markers_visible_median": _r(np.median(a["n_visible"]))}
    s["overall"] = {k: _stats(a[k][(hd & ~a["np_failed"]) if k.startswith("np_") else good]) for k in ERROR_KEYS}
    s["overall"]["generations_mean"] = _r(a["generations"][hd].mean())
    s["overall"]["np_generations_mean"] = _r(a["np_generations"][hd].mean())
    # (per-frame wall times are stored in the arrays, time_s / np_time_s, but kept out of the
    # summary, which must not depend on timing; the bench measures speed)
    t_edges = np.arange(0.0, float(np.max(a["t_s"])) + TIME_BIN_S + 1e-9, TIME_BIN_S)
    s["time_bins"] = _bins(a, a["t_s"], t_edges)
    s["range_bins"] = _bins(a, a["range_m"], RANGE_BINS_M)
    rb = [b for b in s["range_bins"] if b["frames"] >= 10]
    trend = {"spearman_range_vs_rot_err": _spearman(a["range_m"][good], a["rot_err_deg"][good]),
             "spearman_range_vs_rc_err": _spearman(a["range_m"][good], a["rc_err_m"][good])}
    if len(rb) >= 2:
        near, far = rb[0], rb[-1]
        trend.update({"near_bin_m": near["bin"], "far_bin_m": far["bin"],
                      "rot_median_ratio_far_near": _r((far["rot_err_deg"]["median"] or np.nan) / (near["rot_err_deg"]["median"] or np.nan)),
                      "rc_median_ratio_far_near": _r((far["rc_err_m"]["median"] or np.nan) / (near["rc_err_m"]["median"] or np.nan))})
    rho_r, rho_c = trend["spearman_range_vs_rot_err"], trend["spearman_range_vs_rc_err"]
    trend["paper_001_finding"] = "accuracy drops with distance"
    trend["confirmed"] = bool(rho_r is not None and rho_c is not None and rho_r > 0.3 and rho_c > 0.3)
    s["trend"] = trend
    return s


def _g(x, d: int = 3) -> str:
    return "–" if x is None else f"{x:.{d}g}"


def summary_lines(s: Mapping) -> list[str]:
    """Console lines of ``stereonav run`` for a separation campaign."""
    fr = s.get("frames", {})
    if not fr.get("scored"):
        return ["  no scored frames"]
    o = s["overall"]
    out = [f"  {fr['scored']} scored frames, {fr['failures']} failures ({_g(100 * fr['failure_rate'])} %), "
           f"without prior {fr['np_failures']}",
           f"  attitude error median {_g(o['rot_err_deg']['median'])} RMS {_g(o['rot_err_deg']['rms'])} deg "
           f"(no prior: {_g(o['np_rot_err_deg']['median'])} / {_g(o['np_rot_err_deg']['rms'])}); centre of mass "
           f"median {_g(o['rc_err_m']['median'])} RMS {_g(o['rc_err_m']['rms'])} m (eq 6: "
           f"{_g(o['rc_eq6_err_m']['median'])} / {_g(o['rc_eq6_err_m']['rms'])}, LS: {_g(o['rc_ls_err_m']['median'])} / "
           f"{_g(o['rc_ls_err_m']['rms'])})"]
    for b in s["range_bins"]:
        lo, hi = b["bin"]
        out.append(f"  range [{lo:g}, {'inf' if hi is None else format(hi, 'g')}) m: {b['frames']} frames, attitude "
                   f"median {_g(b['rot_err_deg']['median'])} RMS {_g(b['rot_err_deg']['rms'])} deg, CoM median "
                   f"{_g(b['rc_err_m']['median'])} RMS {_g(b['rc_err_m']['rms'])} m")
    t = s["trend"]
    out.append(f"  paper 001 'accuracy drops with distance': Spearman(range, attitude err) "
               f"{_g(t.get('spearman_range_vs_rot_err'))}, (range, CoM err) {_g(t.get('spearman_range_vs_rc_err'))}; "
               f"far/near median ratio {_g(t.get('rot_median_ratio_far_near'))} / {_g(t.get('rc_median_ratio_far_near'))}"
               f" -> {'confirmed' if t.get('confirmed') else 'not confirmed'}")
    return out


# ------------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------------

def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _binned(a, by, edges, key, sel):
    mid, med, lo, hi = [], [], [], []
    for l, h in zip(edges[:-1], edges[1:]):
        m = sel & (by >= l) & (by < h) & np.isfinite(a[key])
        if m.sum() < 3:
            continue
        v = a[key][m]
        mid.append(0.5 * (l + min(h, l + 1.0)))
        med.append(np.median(v))
        lo.append(np.percentile(v, 10))
        hi.append(np.percentile(v, 90))
    return np.array(mid), np.array(med), np.array(lo), np.array(hi)


def plot_figures(a: Mapping[str, np.ndarray], out: Path) -> list[tuple[str, str]]:
    """The paper's Figs. 5-6 (errors vs time) and the same vs range; returns (file, caption) pairs."""
    plt = _plt()
    sel = a["has_data"] & ~a["failed"]
    t_edges = np.arange(0.0, float(np.max(a["t_s"])) + 0.5 + 1e-9, 0.5)
    r_edges = np.arange(0.0, float(np.max(a["range_m"])) + 0.5 + 1e-9, 0.5)
    figs = []
    for by, edges, xlabel, stem in ((a["t_s"], t_edges, "time since separation [s]", "time"),
                                    (a["range_m"], r_edges, "true range [m]", "range")):
        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        for key, lab in (("phi_err_deg", "φ (roll)"), ("psi_err_deg", "ψ (yaw)"), ("theta_err_deg", "θ (pitch)")):
            x, med, lo, hi = _binned(a, by, edges, key, sel)
            ax[0].plot(x, med, label=f"{lab} median")
            ax[0].fill_between(x, lo, hi, alpha=0.15)
        ax[0].set_yscale("log")
        ax[0].set_xlabel(xlabel)
        ax[0].set_ylabel("Krylov-angle error [deg]")
        ax[0].set_title("Fig. 5 analogue: orientation errors (median, 10-90 %)")
        ax[0].legend(fontsize=8)
        for key, lab in (("rc_x_err_m", "X_c (depth)"), ("rc_y_err_m", "Y_c"), ("rc_z_err_m", "Z_c")):
            x, med, lo, hi = _binned(a, by, edges, key, sel)
            ax[1].plot(x, med, label=f"{lab} median")
            ax[1].fill_between(x, lo, hi, alpha=0.15)
        for key, lab, ls in (("rc_eq6_err_m", "|r| eq 6 (DE attitude)", "--"), ("rc_ls_err_m", "|r| LS (DE attitude)", ":")):
            x, med, _, _ = _binned(a, by, edges, key, sel)
            ax[1].plot(x, med, ls, color="k", label=lab)
        ax[1].set_yscale("log")
        ax[1].set_xlabel(xlabel)
        ax[1].set_ylabel("centre-of-mass error [m]")
        ax[1].set_title("Fig. 6 analogue: centre-of-mass errors")
        ax[1].legend(fontsize=8)
        fig.tight_layout()
        name = f"errors_vs_{stem}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        figs.append((name, f"Krylov-angle and centre-of-mass errors against {xlabel.split(' [')[0]} "
                           "(median and 10–90 % band across trials, failures excluded)."))
    fig, ax = plt.subplots(figsize=(6, 4))
    for key, lab, sl in (("rot_err_deg", "with dynamics prior", sel), ("np_rot_err_deg", "without prior (full box)",
                                                                     a["has_data"] & ~a["np_failed"])):
        x, med, lo, hi = _binned(a, a["range_m"], r_edges, key, sl)
        ax.plot(x, med, label=lab)
        ax.fill_between(x, lo, hi, alpha=0.15)
    ax.set_yscale("log")
    ax.set_xlabel("true range [m]")
    ax.set_ylabel("attitude error (principal angle) [deg]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "prior_vs_none.png", dpi=110)
    plt.close(fig)
    figs.append(("prior_vs_none.png", "Attitude error with and without the dynamics prior, against range."))
    return figs


def _table(head, rows) -> str:
    h = "".join(f"<th>{c}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


def write_report(out_dir, store, cfg, summary) -> Path:
    """report.html with the Fig. 5-6 analogues and the binned tables."""
    from .summary import load_campaign_arrays

    out = Path(out_dir)
    a, tag, _ = load_campaign_arrays(store, cfg.trials)
    figs = []
    if tag.size:
        for k in ("has_data", "failed", "np_failed"):
            a[k] = a[k].astype(bool)
        figs = plot_figures(a, out)
    s = summary
    rows = []
    for b in s.get("range_bins", []):
        lo, hi = b["bin"]
        rows.append([f"[{lo:g}, {hi:g})" if hi is not None else f"≥ {lo:g}", b["frames"], b["failures"],
                     _g(b["rot_err_deg"]["median"]), _g(b["rot_err_deg"]["rms"]), _g(b["rot_err_deg"]["p90"]),
                     _g(b["theta_err_deg"]["median"]), _g(b["psi_err_deg"]["median"]), _g(b["phi_err_deg"]["median"]),
                     _g(b["rc_err_m"]["median"]), _g(b["rc_err_m"]["rms"]), _g(b["rc_eq6_err_m"]["median"]),
                     _g(b["rc_ls_err_m"]["median"]), _g(b["np_rot_err_deg"]["median"]), _g(b["generations_mean"])])
    bins_t = _table(["range [m]", "frames", "failures", "att. median [°]", "att. RMS [°]", "att. p90 [°]",
                     "θ median [°]", "ψ median [°]", "φ median [°]", "CoM median [m]", "CoM RMS [m]",
                     "eq 6 median [m]", "LS median [m]", "no-prior att. median [°]", "generations"], rows)
    lines = "".join(f"<li>{html.escape(x)}</li>" for x in summary_lines(s))
    imgs = "\n".join(f"<figure><img src='{n}' alt='{n}'><figcaption>{html.escape(c)}</figcaption></figure>" for n, c in figs)
    doc = f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>stereonav: {html.escape(cfg.scenario)} (paper 001 mono pose)</title>
<style>body{{font-family:sans-serif;max-width:1200px;margin:2em auto}} table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:2px 6px;font-size:90%}} img{{max-width:100%}}</style></head><body>
<h1>{html.escape(cfg.scenario)}: monocular pose (paper 001)</h1>
<p>{s['trials']['ok']} ok / {s['trials']['error']} error trials, method {html.escape(cfg.method)}, seed {cfg.seed}.
Methods and conventions: docs/monopose.md.</p>
<ul>{lines}</ul>
<h2>By range</h2>{bins_t}
<h2>Figures</h2>{imgs}
</body></html>"""
    path = out / "report.html"
    path.write_text(doc, encoding="utf-8")
    return path
