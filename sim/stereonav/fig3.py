"""Paper 002's Fig. 3 (stereo depth error against range, four cameras) and what the filter reaches.

``stereonav fig3 [--out DIR] [--samples N]`` writes into DIR (default ``docs/results/formation``):

* ``fig3_depth_error.png`` -- (a) Fig. 3 itself over 0-100 m: the analytic depth error of eq 3,
  dz = z^2 dd / (f b) with dd = 0.5 px x 7.4 um, beside the Monte Carlo RMS depth error of the flight
  triangulation (``stereonav.flight.triangulate``, paper 000 eq 9 = paper 002 eq 1) on N noisy pixel
  pairs per range (the 0.5 px matching error on u_R), for f = 80 / 125 mm and b = 0.5 / 1 m;
  (b) the same out to 50 km on log axes, with the formation-flying preset's 36.7 km marked (the
  Monte Carlo is drawn where >= 95 % of the pairs still triangulate, i.e. the disparity stays
  positive and above the 0.5 px working floor).
* ``filter_reach.png`` -- the flight filter's own position sigma sqrt(trace P) at 50 s and 100 s
  against range for the four cameras: the formation-flying trajectory scaled to each range
  (eq 4 is linear, so the scaled trajectory is a solution too), noise-free pixels, the preset's
  noise model and prior, the process noise scaled with the range (what eq 4 leaves out, the
  differential J2 and gravity terms, grows with the separation). Beside it the 1 m and the 1 %-of-range goals.
* ``fig3.json`` -- the numbers of both plots.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

__all__ = ["depth_error_analytic", "depth_error_monte_carlo", "filter_reach", "scale_observability", "main", "VARIANTS"]

VARIANTS = (("f80_b0p5", 80.0, 0.5), ("f80_b1", 80.0, 1.0), ("f125_b0p5", 125.0, 0.5), ("f125_b1", 125.0, 1.0))
PIXEL_UM = 7.4
MATCH_PX = 0.5


def depth_error_analytic(z_m, f_mm: float, b_m: float, match_px: float = MATCH_PX, pixel_um: float = PIXEL_UM):
    """Paper 002 eq 3: dz = z^2 dd / (f b), dd = match_px * pixel pitch [m]."""
    z = np.asarray(z_m, dtype=float)
    return z**2 * (match_px * pixel_um * 1e-6) / (f_mm * 1e-3 * b_m)


def depth_error_monte_carlo(z_m, f_mm: float, b_m: float, samples: int, rng, match_px: float = MATCH_PX):
    """RMS depth error of the flight triangulation and the share of pairs that triangulate, per range."""
    import stereonav.flight as fl

    f_px = f_mm * 1e3 / PIXEL_UM
    cam = fl.StereoCamera(f_px, 1023.5, 1023.5, b_m)
    rms, share = [], []
    for z in np.asarray(z_m, dtype=float):
        y, zz = 0.02 * z, -0.01 * z  # slightly off axis
        uL = 1023.5 + f_px * y / z
        vL = 1023.5 + f_px * zz / z
        left = np.tile([uL, vL], (samples, 1))
        right = left.copy()
        right[:, 0] = uL - f_px * b_m / z + match_px * rng.standard_normal(samples)
        pts, st = fl.triangulate(cam, left, right)
        good = np.asarray(st) == 0
        share.append(float(good.mean()))
        e = pts[good, 0] - z
        rms.append(float(np.sqrt(np.mean(e * e))) if good.any() else math.nan)
    return np.array(rms), np.array(share)


def filter_reach(preset_name: str = "formation-flying", ranges_m=None, times_s=(50.0, 100.0)) -> dict:
    """sqrt(trace P_pos) of the flight filter at ``times_s`` against range, per camera (module docstring)."""
    from stereonav.montecarlo.formation import filter_config, run_filter
    from stereonav.sim.camera import StereoRig
    from stereonav.sim.scenario import _chief_state, load_preset, simulate_truth

    ranges = np.asarray(ranges_m if ranges_m is not None else np.logspace(1, math.log10(40000.0), 16), dtype=float)
    base = load_preset(preset_name, {"scenario.duration_s": float(max(times_s))})
    truth = simulate_truth(base)
    r0 = float(np.linalg.norm(truth.r_TC_C[0]))
    rc0, vc0 = _chief_state(base)
    out: dict = {"ranges_m": ranges.tolist(), "times_s": list(times_s), "variants": {}}
    sigma_a0 = float(base["filter"]["process_noise_mps2"])
    for name, _, _ in VARIANTS:
        sig = {t: [] for t in times_s}
        for R in ranges:
            s = R / r0
            # What eq 4 leaves out scales with the separation: the process noise with it.
            p = load_preset(preset_name, {"camera.variant": name, "scenario.duration_s": float(max(times_s)),
                                          "filter.process_noise_mps2": sigma_a0 * s})
            rig = StereoRig.from_preset(p["camera"])
            cfg = filter_config(p, rig)
            rC, vC = truth.r_TC_C * s, truth.v_TC_C * s
            x = rC[:, 0]
            left = np.stack([rig.cx_px + rig.focal_px * rC[:, 1] / x, rig.cy_px + rig.focal_px * rC[:, 2] / x], axis=1)
            right = np.stack([left[:, 0] - rig.focal_px * rig.baseline_m / x, left[:, 1]], axis=1)
            xt = np.concatenate([rC @ truth.dcm_CN, vC @ truth.dcm_CN], axis=1)
            f = p["filter"]
            sd = np.array([f["initial_position_error_m"]] * 3 + [f["initial_velocity_error_mps"]] * 3)
            res = run_filter(cfg, xt[0], np.diag(sd**2), rc0, vc0, truth.dcm_CN, truth.t, left, right)
            for t in times_s:
                k = int(np.argmin(np.abs(truth.t - t)))
                sig[t].append(float(np.sqrt(np.trace(res["P"][k, :3, :3]))))
        out["variants"][name] = {f"position_sigma_m_at_{int(t)}s": v for t, v in sig.items()}
    return out


def scale_observability(preset_name: str = "formation-flying", range_change_m: float = 7.0, duration_s: float = 100.0) -> dict:
    """Can bearings see the range at all? Scale the deputy's initial relative state (position and
    velocity) by (1 + eps) so that the range changes by ``range_change_m``, propagate both orbits
    with the truth model (two-body + J2, nonlinear), and compare the lines of sight. Eq 4 is linear
    and homogeneous, so under it the scaled trajectory has exactly the same bearings; only the
    truth's nonlinearity separates them. Returns the largest bearing change [rad] and the Fisher
    information of the range change from one bearing per second at the preset's pixel noise
    (SNR^2 = sum |db|^2 / sigma_b^2), i.e. the bearing-only range sigma = change / sqrt(SNR^2)."""
    from stereonav.sim import orbits
    from stereonav.sim.scenario import _chief_state, _elements_rv, load_preset

    p = load_preset(preset_name)
    rc0, vc0 = _chief_state(p)
    rd0, vd0 = _elements_rv(p["orbit"]["deputy"])
    t = np.arange(0.0, duration_s + 0.5 * p["scenario"]["dt_s"], p["scenario"]["dt_s"])
    rho0 = float(np.linalg.norm(rd0 - rc0))
    eps = range_change_m / rho0

    def los(e):
        r, _ = orbits.propagate(np.stack([rc0, rc0 + (rd0 - rc0) * (1 + e)]), np.stack([vc0, vc0 + (vd0 - vc0) * (1 + e)]),
                                t, j2=bool(p["orbit"]["j2"]), rtol=1e-13, atol_m=1e-9)
        d = r[:, 1] - r[:, 0]
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    db = np.linalg.norm(los(eps) - los(0.0), axis=1)
    sigma_b = p["camera"]["pixel_noise_px"] / p["camera"]["focal_length_px"]
    snr2 = float(np.sum(db**2) / sigma_b**2)
    return {"range_m": rho0, "range_change_m": range_change_m, "duration_s": duration_s,
            "max_bearing_change_rad": float(db.max()), "bearing_sigma_rad": float(sigma_b), "fisher_snr2": snr2,
            "bearing_only_range_sigma_m": float(range_change_m / math.sqrt(snr2)) if snr2 > 0 else math.inf}


def main(out_dir: str | Path = "docs/results/formation", samples: int = 4000, seed: int = 0) -> int:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    z_lin = np.linspace(5.0, 100.0, 20)
    z_log = np.logspace(1, math.log10(50000.0), 25)
    data: dict = {"match_noise_px": MATCH_PX, "pixel_pitch_um": PIXEL_UM, "samples_per_range": samples,
                  "z_linear_m": z_lin.tolist(), "z_log_m": z_log.tolist(), "variants": {}}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for j, (name, f_mm, b_m) in enumerate(VARIANTS):
        c = f"C{j}"
        lab = f"f = {f_mm:g} mm, b = {b_m:g} m"
        a_lin = depth_error_analytic(z_lin, f_mm, b_m)
        mc_lin, sh_lin = depth_error_monte_carlo(z_lin, f_mm, b_m, samples, rng)
        a_log = depth_error_analytic(z_log, f_mm, b_m)
        mc_log, sh_log = depth_error_monte_carlo(z_log, f_mm, b_m, samples, rng)
        axes[0].plot(z_lin, a_lin, color=c, lw=1.3, label=f"{lab}: eq 3")
        axes[0].plot(z_lin, mc_lin, "o", color=c, ms=4, mfc="none", label=f"{lab}: Monte Carlo")
        good = sh_log >= 0.95
        axes[1].loglog(z_log, a_log, color=c, lw=1.3, label=lab)
        axes[1].loglog(z_log[good], mc_log[good], "o", color=c, ms=4, mfc="none")
        data["variants"][name] = {"focal_length_mm": f_mm, "baseline_m": b_m, "analytic_linear_m": a_lin.tolist(),
                                  "monte_carlo_linear_m": mc_lin.tolist(), "analytic_log_m": a_log.tolist(),
                                  "monte_carlo_log_m": [v if g else None for v, g in zip(mc_log.tolist(), good)],
                                  "triangulated_share_log": sh_log.tolist(),
                                  "max_rel_diff_linear": float(np.max(np.abs(mc_lin / a_lin - 1.0)))}
    axes[0].set_xlabel("range Z [m]")
    axes[0].set_ylabel("depth error Δz (1σ) [m]")
    axes[0].set_title(f"(a) paper 002 Fig. 3: Δz = Z²Δδ/(f b), Δδ = {MATCH_PX} px × {PIXEL_UM} µm\n"
                      f"lines eq 3, circles flight triangulation ({samples} pairs per range)", fontsize=9)
    axes[0].legend(fontsize=6.5, ncol=2)
    axes[0].grid(alpha=0.3)
    axes[1].axvline(36700.0, color="k", ls=":", lw=1)
    axes[1].text(36700.0, 1e-1, " formation-flying\n preset, 36.7 km", fontsize=7, ha="right")
    axes[1].loglog(z_log, z_log, color="0.5", ls="--", lw=0.8, label="Δz = Z")
    axes[1].set_xlabel("range Z [m]")
    axes[1].set_ylabel("depth error Δz (1σ) [m]")
    axes[1].set_title("(b) the same to 50 km (circles: Monte Carlo where ≥ 95 % of pairs triangulate)", fontsize=9)
    axes[1].legend(fontsize=7)
    axes[1].grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "fig3_depth_error.png", dpi=100)
    plt.close(fig)

    reach = filter_reach()
    data["filter_reach"] = reach
    data["scale_observability"] = obs = scale_observability()
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    R = np.asarray(reach["ranges_m"])
    for j, (name, f_mm, b_m) in enumerate(VARIANTS):
        v = reach["variants"][name]
        ax.loglog(R, v["position_sigma_m_at_50s"], color=f"C{j}", lw=1.3, label=f"f = {f_mm:g} mm, b = {b_m:g} m, 50 s")
        ax.loglog(R, v["position_sigma_m_at_100s"], color=f"C{j}", lw=1.0, ls="--", label="  100 s")
    ax.axhline(1.0, color="k", lw=0.8, ls=":", label="1 m goal")
    ax.loglog(R, 0.01 * R, color="0.4", lw=0.8, ls="-.", label="1 % of range")
    ax.axhline(7.0 * math.sqrt(3), color="0.6", lw=0.8, label="the prior: 7 m per axis")
    ax.axvline(36700.0, color="k", ls=":", lw=1)
    ax.set_xlabel("range [m] (paper 002's trajectory scaled)")
    ax.set_ylabel("filter position σ, sqrt(trace P) [m]")
    ax.set_title("What the two-step filter reaches (flight filter, its own covariance)", fontsize=9)
    ax.legend(fontsize=6.5, ncol=2)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "filter_reach.png", dpi=100)
    plt.close(fig)
    (out / "fig3.json").write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    for name, _, _ in VARIANTS:
        v = reach["variants"][name]
        print(f"{name}: eq 3 vs Monte Carlo on 5-100 m within {100 * data['variants'][name]['max_rel_diff_linear']:.1f} %; "
              f"filter sigma at 50 s: {v['position_sigma_m_at_50s'][0]:.3g} m at {R[0]:.0f} m, "
              f"{v['position_sigma_m_at_50s'][-1]:.3g} m at {R[-1]:.0f} m")
    print(f"bearings only at {obs['range_m']:.0f} m over {obs['duration_s']:.0f} s: a {obs['range_change_m']:g} m range change "
          f"moves the line of sight by at most {obs['max_bearing_change_rad']:.2e} rad (bearing sigma "
          f"{obs['bearing_sigma_rad']:.2e} rad): bearing-only range sigma {obs['bearing_only_range_sigma_m']:.3g} m")
    print(f"wrote {out / 'fig3_depth_error.png'}, {out / 'filter_reach.png'}, {out / 'fig3.json'}")
    return 0
