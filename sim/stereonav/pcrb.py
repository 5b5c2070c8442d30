"""Posterior Cramér-Rao bound of the formation filter (paper 002) and the filter against it.

``stereonav pcrb PRESET [--trials N] [--seed S] [--out DIR]`` computes, for a formation preset
(``formation-flying``, ``formation-flying-close``), the posterior Cramér-Rao bound (PCRB) of the
relative position and velocity over the run, runs N trials of the flight filter on the same truth
(:mod:`stereonav.montecarlo.formation`) and writes ``pcrb_<preset>.png`` (the filter's RMS position
error and its own sigma against the bound, total, depth and lateral) and ``pcrb_<preset>.json``.

The bound (Tichavský, Muravchik & Nehorai 1998, "Posterior Cramér-Rao bounds for discrete-time
nonlinear filtering", eq 21 with additive Gaussian noise) for x_{k+1} = Phi_k x_k + w_k,
w_k ~ N(0, Q_k), and the pixel measurement z_k = h(x_k) + v_k:

    J_0     = P_0^-1 + H_0^T Sigma^-1 H_0
    J_{k+1} = D22 - D21 (J_k + D11)^-1 D12,
    D11 = Phi^T Q^-1 Phi,  D12 = D21^T = -Phi^T Q^-1,  D22 = Q^-1 + H_{k+1}^T Sigma^-1 H_{k+1},

and E[e e^T] >= J_k^-1 for any estimator (computed in the equivalent information form, below). The model is the filter's own: Phi and Q of eq 4 with
the white acceleration of PSD q (``RelativeNavFilter.discrete_model``, the chief at each step's
midpoint on its true orbit), the prior P_0 = diag(sigma_r^2, sigma_v^2), and per frame the three
pixels m = (u_L, v_L, u_R) of the target, independent with Sigma = diag(sp^2, sp^2, sm^2): all the
information a frame holds, i.e. the bearing and the stereo measurement with their correlation (the
bearing (u_L, v_L) and the disparity u_L - u_R share u_L; docs/filter.md section 3). H_k is the
Jacobian of m at the truth (the truth is deterministic: the expectation over it is trivial).
Through the matrix inversion lemma the same recursion is J_{k+1} = (Phi J_k^-1 Phi^T + Q)^-1 +
H^T Sigma^-1 H, which also holds for a tiny or zero Q (the presets' q = 1e-16 makes Q^-1 useless
in floating point); the bound is computed with the filter's q and with q = 0 (the truth has no
random acceleration: the lower of the two).
"""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Mapping

import numpy as np

__all__ = ["pixel_jacobian", "discrete_models", "pcrb_recursion", "formation_pcrb", "monte_carlo", "ideal_nees_fractions",
           "main"]


def pixel_jacobian(r_TC_C: np.ndarray, dcm_CN: np.ndarray, focal_px: float, baseline_m: float) -> np.ndarray:
    """Jacobian (3, 6) of (u_L, v_L, u_R) [px] with respect to x = [rho_N, rho_dot_N] at r_TC_C [m].

    u_L = c_x + f y/x, v_L = c_y + f z/x, u_R = c_x + f (y - B)/x (rectified pair, paper 002 eq 1),
    r_TC_C = dcm_CN rho_N (the left camera at the chief's reference point)."""
    x, y, z = (float(v) for v in r_TC_C)
    f, B = float(focal_px), float(baseline_m)
    d = np.array([[-f * y / x**2, f / x, 0.0],
                  [-f * z / x**2, 0.0, f / x],
                  [-f * (y - B) / x**2, f / x, 0.0]])
    H = np.zeros((3, 6))
    H[:, :3] = d @ dcm_CN
    return H


def discrete_models(r_chief_mid_N: np.ndarray, dt: np.ndarray, q: float, mu: float = 3.986004418e14):
    """(Phi_k, Q_k) of eq 4 (the flight filter's closed form and Van Loan series) per step."""
    import stereonav.flight as fl

    Phi, Q = [], []
    for rc, h in zip(r_chief_mid_N, dt):
        P, Qk = fl.RelativeNavFilter.discrete_model(np.asarray(rc, float), mu, float(h), float(q))
        Phi.append(P)
        Q.append(Qk)
    return np.array(Phi), np.array(Q)


def pcrb_recursion(P0: np.ndarray, Phi: np.ndarray, Q: np.ndarray, H: np.ndarray, Sigma: np.ndarray,
                   form: str = "information") -> np.ndarray:
    """Bound covariances J_k^-1 (K, 6, 6) of the recursion of the module docstring.

    ``Phi``, ``Q``: (K-1, 6, 6) from step k to k+1; ``H``: (K, m, 6) measurement Jacobians per frame
    (frame 0 included); ``Sigma``: (m, m) measurement covariance. ``form="tichavsky"``: eq 21 as
    printed (needs Q^-1: ill-conditioned for the presets' tiny Q); ``"information"`` (default): the
    same recursion through the matrix inversion lemma, J_{k+1} = (Phi J_k^-1 Phi^T + Q)^-1 + H^T
    Sigma^-1 H, valid for any Q >= 0."""
    if form not in ("information", "tichavsky"):
        raise ValueError(f"form must be 'information' or 'tichavsky', got {form!r}")
    Si = np.linalg.inv(Sigma)
    K = H.shape[0]
    J = np.linalg.inv(P0) + H[0].T @ Si @ H[0]
    out = np.zeros((K, 6, 6))
    out[0] = np.linalg.inv(J)
    for k in range(K - 1):
        Ik = H[k + 1].T @ Si @ H[k + 1]
        F, Qk = Phi[k], Q[k]
        if form == "tichavsky":
            Qi = np.linalg.inv(Qk)
            D11 = F.T @ Qi @ F
            D12 = -F.T @ Qi
            D22 = Qi + Ik
            J = D22 - D12.T @ np.linalg.solve(J + D11, D12)
        else:
            Pp = F @ np.linalg.solve(J, F.T) + Qk
            J = np.linalg.inv(0.5 * (Pp + Pp.T)) + Ik
        J = 0.5 * (J + J.T)
        out[k + 1] = np.linalg.inv(J)
    return out


def _truth_and_chief(preset: Mapping):
    """The (deterministic) truth, the chief's ECI positions at the step midpoints, dcm_CN."""
    from stereonav.sim import orbits
    from stereonav.sim.scenario import _chief_state, simulate_truth

    truth = simulate_truth(preset, None)
    rc0, vc0 = _chief_state(preset)
    t = truth.t
    t_mid = np.concatenate([[t[0]], 0.5 * (t[:-1] + t[1:])])
    r, _ = orbits.propagate(rc0, vc0, t_mid, j2=bool(preset["orbit"]["j2"]))
    return truth, r[1:]


def formation_pcrb(preset: Mapping, q: float | None = None) -> dict:
    """The PCRB of a formation preset (module docstring). ``q`` [m^2/s^3]: white-acceleration PSD
    (default: the filter's, ``filter.process_noise_mps2``^2 * dt_s).

    Returns t (K,), bound covariance ``P`` (K, 6, 6) in ECI, and in camera axes (x = depth):
    ``pos_m`` sqrt(trace), ``depth_m``, ``lateral_m``, ``vel_mps`` sqrt(trace), plus ``range_m``."""
    from stereonav.sim.camera import StereoRig

    truth, rc_mid = _truth_and_chief(preset)
    rig = StereoRig.from_preset(preset["camera"])
    cam, flt = preset["camera"], preset["filter"]
    dt_s = float(preset["scenario"]["dt_s"])
    if q is None:
        q = float(flt["process_noise_mps2"]) ** 2 * dt_s
    t = truth.t
    Phi, Q = discrete_models(rc_mid, np.diff(t), q)
    dcm = truth.dcm_CN
    H = np.array([pixel_jacobian(r, dcm, rig.focal_px, rig.baseline_m) for r in truth.r_TC_C])
    sp, sm = float(cam["pixel_noise_px"]), float(cam["matching_noise_px"])
    Sigma = np.diag([sp * sp, sp * sp, sm * sm])
    sr, sv = float(flt["initial_position_error_m"]), float(flt["initial_velocity_error_mps"])
    P0 = np.diag([sr * sr] * 3 + [sv * sv] * 3)
    Pb = pcrb_recursion(P0, Phi, Q, H, Sigma)
    Pp = dcm @ Pb[:, :3, :3] @ dcm.T
    d = np.diagonal(Pp, axis1=1, axis2=2)
    return {"t": t, "q": q, "P": Pb, "pos_m": np.sqrt(d.sum(axis=1)), "depth_m": np.sqrt(d[:, 0]),
            "lateral_m": np.sqrt(d[:, 1] + d[:, 2]),
            "vel_mps": np.sqrt(np.trace(Pb[:, 3:, 3:], axis1=1, axis2=2)),
            "range_m": np.linalg.norm(truth.r_TC_C, axis=1)}


def monte_carlo(preset: Mapping, trials: int, seed: int = 0, progress: bool = True) -> dict:
    """``trials`` runs of the flight filter on the preset's truth, the campaign's trial seeds
    (``stereonav run`` gives the same numbers): per-trial position errors and sigmas in C."""
    from stereonav.montecarlo import formation
    from stereonav.montecarlo.seeds import trial_seed

    rows = []
    for i in range(trials):
        a = formation.trial(preset, trial_seed(seed, i))["arrays"]
        rows.append((a["err_C"], a["sigma_C"]))
        if progress:
            print(f"\r  trial {i + 1}/{trials}", end="", flush=True)
    if progress:
        print()
    err = np.array([r[0] for r in rows])
    sig = np.array([r[1] for r in rows])
    return {"err_C": err, "sigma_C": sig}


def _campaign_draws(preset: Mapping, seed: int, trials: int, K: int, sd: np.ndarray, sp: float, sm: float):
    """The initial errors (trials, 6) and pixel noises (trials, K, 3) of ``stereonav run PRESET --seed
    seed``: the ``filter`` and ``measurements`` streams of each trial (montecarlo.formation)."""
    from stereonav.montecarlo import formation
    from stereonav.montecarlo.seeds import sub_seeds, trial_seed

    e0 = np.zeros((trials, 6))
    v = np.zeros((trials, K, 3))
    for i in range(trials):
        ss = sub_seeds(trial_seed(seed, i), formation.STREAMS)
        v[i] = (np.random.default_rng(ss["measurements"]).standard_normal((3, K)) * np.array([[sp], [sp], [sm]])).T
        e0[i] = sd * np.random.default_rng(ss["filter"]).standard_normal(6)
    return e0, v


def ideal_nees_fractions(preset: Mapping, seeds: int, trials: int = 100, draws: str = "own",
                         first_seed: int = 0, return_nees: bool = False):
    """What a perfectly consistent filter scores on the issue's NEES goal: the linear Kalman filter
    of the bound's model (same P0, Phi, Q, pixel Jacobians at the truth, Sigma), its errors driven
    by sampled prior and pixel noise, ``trials`` runs per seed; per seed, the share of time steps
    whose average NEES lies in its two-sided 95 % chi-square band (seeds first_seed..first_seed+seeds-1).

    ``draws="own"``: the errors from ``np.random.default_rng(seed)``; ``"campaign"``: exactly the
    initial errors and pixel noises of the flight trials of ``stereonav run PRESET --seed S``, so the
    ideal filter and the flight filter are compared on the same samples (docs/results.md §8.6).
    ``return_nees``: also the per-seed average NEES (seeds, K)."""
    from scipy.stats import chi2

    from stereonav.sim.camera import StereoRig

    if draws not in ("own", "campaign"):
        raise ValueError(f"draws must be 'own' or 'campaign', got {draws!r}")
    truth, rc_mid = _truth_and_chief(preset)
    rig = StereoRig.from_preset(preset["camera"])
    cam, flt = preset["camera"], preset["filter"]
    H = np.array([pixel_jacobian(r, truth.dcm_CN, rig.focal_px, rig.baseline_m) for r in truth.r_TC_C])
    q = float(flt["process_noise_mps2"]) ** 2 * float(preset["scenario"]["dt_s"])
    Phi, Q = discrete_models(rc_mid, np.diff(truth.t), q)
    sp, sm = float(cam["pixel_noise_px"]), float(cam["matching_noise_px"])
    Sigma = np.diag([sp * sp, sp * sp, sm * sm])
    sd = np.array([float(flt["initial_position_error_m"])] * 3 + [float(flt["initial_velocity_error_mps"])] * 3)
    K = truth.t.size
    lo, hi = chi2.ppf([0.025, 0.975], 6 * trials) / trials
    out, avgs = [], []
    for seed in range(first_seed, first_seed + seeds):
        if draws == "own":
            rng = np.random.default_rng(seed)
            e = rng.standard_normal((trials, 6)) * sd
        else:
            e, v_all = _campaign_draws(preset, seed, trials, K, sd, sp, sm)
        P = np.diag(sd * sd)
        avg = np.zeros(K)
        for k in range(K):
            if k:
                P = Phi[k - 1] @ P @ Phi[k - 1].T + Q[k - 1]
                e = e @ Phi[k - 1].T
            Hk = H[k]
            G = P @ Hk.T @ np.linalg.inv(Hk @ P @ Hk.T + Sigma)
            v = rng.standard_normal((trials, 3)) * np.sqrt(np.diag(Sigma)) if draws == "own" else v_all[:, k]
            e = e - (e @ Hk.T - v) @ G.T
            I_GH = np.eye(6) - G @ Hk
            P = I_GH @ P @ I_GH.T + G @ Sigma @ G.T
            avg[k] = np.mean(np.einsum("ni,ij,nj->n", e, np.linalg.inv(P), e))
        out.append(float(np.mean((avg >= lo) & (avg <= hi))))
        avgs.append(avg)
    return (np.array(out), np.array(avgs)) if return_nees else np.array(out)


def _rms(x: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(x * x, axis=0))


def compare(bound: Mapping, mc: Mapping) -> dict:
    """RMS errors of the Monte Carlo against the bound, per step (C axes)."""
    e = mc["err_C"]
    s = mc["sigma_C"]
    return {"pos_rms_m": _rms(np.linalg.norm(e[:, :, :3], axis=2)), "depth_rms_m": _rms(e[:, :, 0]),
            "lateral_rms_m": _rms(np.linalg.norm(e[:, :, 1:3], axis=2)),
            "vel_rms_mps": _rms(np.linalg.norm(e[:, :, 3:], axis=2)),
            "filter_pos_sigma_m": np.sqrt(np.mean((s[:, :, :3] ** 2).sum(axis=2), axis=0))}


def _at(t: np.ndarray, v: np.ndarray, ts: float):
    k = int(np.argmin(np.abs(t - ts)))
    return float(v[k]) if abs(t[k] - ts) < 1e-6 else None


def _plot(path: Path, name: str, bound: Mapping, bound0: Mapping, cmp: Mapping, trials: int) -> None:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    t = bound["t"]
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4))
    for ax, (key, bkey, title) in zip(axes, (("pos_rms_m", "pos_m", "|position error|"),
                                             ("depth_rms_m", "depth_m", "depth (x_C, boresight)"),
                                             ("lateral_rms_m", "lateral_m", "lateral (y_C, z_C)"))):
        ax.plot(t, cmp[key], color="k", lw=1.3, label=f"filter RMS error ({trials} trials)")
        ax.plot(t, bound[bkey], color="C3", lw=1.3, ls="--", label=f"PCRB, filter's q = {bound['q']:.3g}")
        ax.plot(t, bound0[bkey], color="C1", lw=1.0, ls=":", label="PCRB, q = 0")
        if key == "pos_rms_m":
            ax.plot(t, cmp["filter_pos_sigma_m"], color="C0", lw=0.9, alpha=0.8, label="filter sqrt(trace P)")
            ax.axhline(1.0, color="C2", lw=0.8, ls=":", label="1 m goal")
            ax.axvline(50.0, color="C2", lw=0.6, ls=":")
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("[m]")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle(f"{name}: the flight filter's position error against the posterior Cramér-Rao bound "
                 f"(range {bound['range_m'][0]:.4g} m)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def summary_values(bound: Mapping, bound0: Mapping) -> dict:
    """The bound at the goal times (the keys of summary.json's ``pcrb``)."""
    t = bound["t"]
    r = bound["range_m"]
    after = t >= 50.0
    return {"q_m2ps3": bound["q"],
            "position_m_at_50s": _at(t, bound["pos_m"], 50.0), "position_m_at_100s": _at(t, bound["pos_m"], 100.0),
            "velocity_mps_at_100s": _at(t, bound["vel_mps"], 100.0),
            "depth_m_at_50s": _at(t, bound["depth_m"], 50.0), "lateral_m_at_50s": _at(t, bound["lateral_m"], 50.0),
            "position_m_at_50s_q0": _at(t, bound0["pos_m"], 50.0),
            "position_m_at_100s_q0": _at(t, bound0["pos_m"], 100.0),
            "max_position_over_range_after_50s": float(np.max(bound["pos_m"][after] / r[after])) if after.any() else None,
            "position_below_1m_possible_at_50s": bool((_at(t, bound0["pos_m"], 50.0) or math.inf) < 1.0)}


def main(preset_name: str, trials: int = 100, seed: int = 0, out: str = "docs/results/formation",
         overrides: Mapping | None = None, ideal_seeds: int = 0) -> int:
    from stereonav.sim.scenario import load_preset

    preset = load_preset(preset_name, dict(overrides or {}))
    if preset["montecarlo"].get("kind") != "formation":
        raise SystemExit(f"pcrb: {preset_name} is not a formation preset (montecarlo.kind = 'formation')")
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    bound = formation_pcrb(preset)
    bound0 = formation_pcrb(preset, q=0.0)
    print(f"pcrb {preset_name}: bound on |position error| {bound['pos_m'][50]:.4g} m at 50 s (q = 0: "
          f"{bound0['pos_m'][50]:.4g} m); running {trials} filter trials")
    mc = monte_carlo(preset, trials, seed)
    cmp = compare(bound, mc)
    t = bound["t"]
    name = preset["scenario"]["name"]
    _plot(out_dir / f"pcrb_{name}.png", name, bound, bound0, cmp, trials)
    res = {"preset": name, "trials": trials, "seed": seed, "bound": summary_values(bound, bound0),
           "filter": {"position_m_at_50s": _at(t, cmp["pos_rms_m"], 50.0),
                      "position_m_at_100s": _at(t, cmp["pos_rms_m"], 100.0),
                      "depth_m_at_50s": _at(t, cmp["depth_rms_m"], 50.0),
                      "lateral_m_at_50s": _at(t, cmp["lateral_rms_m"], 50.0),
                      "velocity_mps_at_100s": _at(t, cmp["vel_rms_mps"], 100.0)},
           "ratio_rms_to_bound": {"at_50s": _at(t, cmp["pos_rms_m"] / bound["pos_m"], 50.0),
                                  "at_100s": _at(t, cmp["pos_rms_m"] / bound["pos_m"], 100.0),
                                  "max_after_10s": float(np.max((cmp["pos_rms_m"] / bound["pos_m"])[t >= 10.0]))}}
    if ideal_seeds:
        fr = ideal_nees_fractions(preset, ideal_seeds, trials)
        res["ideal_filter_nees_in_bounds_fraction"] = {"seeds": ideal_seeds, "fractions": [round(x, 3) for x in fr],
                                                       "seeds_at_or_above_0.9": int(np.sum(fr >= 0.9))}
        print(f"  ideal linear Kalman filter, {ideal_seeds} seeds x {trials} runs: NEES in band >= 90 % of the steps "
              f"for {int(np.sum(fr >= 0.9))} seeds (mean fraction {fr.mean():.3f}, min {fr.min():.2f})")
        # The same ideal filter on the flight campaigns' own samples (stereonav run PRESET --seed S).
        frc = ideal_nees_fractions(preset, ideal_seeds, trials, draws="campaign")
        res["ideal_filter_nees_in_bounds_fraction_campaign_draws"] = {
            "seeds": ideal_seeds, "fractions": [round(x, 3) for x in frc], "seeds_at_or_above_0.9": int(np.sum(frc >= 0.9))}
        print(f"  the same on the campaigns' draws (stereonav run --seed 0..{ideal_seeds - 1}): >= 90 % for "
              f"{int(np.sum(frc >= 0.9))} seeds; seeds 0-9: {' '.join(f'{x:.2f}' for x in frc[:10])}")
    (out_dir / f"pcrb_{name}.json").write_text(json.dumps(res, indent=1) + "\n", encoding="utf-8")
    b, f = res["bound"], res["filter"]
    print(f"  at 50 s: filter RMS {f['position_m_at_50s']:.4g} m, bound {b['position_m_at_50s']:.4g} m "
          f"(q = 0: {b['position_m_at_50s_q0']:.4g} m); at 100 s: {f['position_m_at_100s']:.4g} m, "
          f"bound {b['position_m_at_100s']:.4g} m; wrote {out_dir / f'pcrb_{name}.png'}")
    return 0
