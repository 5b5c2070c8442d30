"""HIL scenario of the pipeline's FILTER mode (paper 002): a formation preset
(``[montecarlo] kind = "formation"``: ``formation-flying-close`` at 100 m, ``formation-flying``
at 36.7 km), seeded exactly as the formation campaign's :func:`stereonav.montecarlo.formation.trial`
builds it (truth, noisy left/right pixels of the deputy, the initial state drawn from the
``filter`` stream, the chief's ECI state at t0, the camera attitude), sent as SET_MODE FILTER,
FILTER_CONFIGURE, one FILTER_FRAME per frame and the REQUEST_HK barrier. The pipeline runs the
filter as :func:`stereonav.montecarlo.formation.run_filter` does (first frame at the initial
state, then predict + bearing + stereo on the same pixels), so the two give bit-identical
estimates (:func:`run_filter_reference`).
"""
from __future__ import annotations

import collections
import dataclasses
from pathlib import Path

import numpy as np

from .driver import _stats, common_summary, write_common
from .packets import FilterConfig, TcEncoder, select


@dataclasses.dataclass
class FilterScenario:
    """Frame k (its FILTER_FRAME's frame_id) at t_s[k]."""
    name: str
    config: FilterConfig
    t_s: np.ndarray       # (K,) [s]
    left: np.ndarray      # (K, 2) [px] the deputy's left pixel (noisy)
    right: np.ndarray     # (K, 2) [px] its right pixel
    x_true_N: np.ndarray  # (K, 6) [m, m/s] true [rho_N, rho_dot_N]
    dcm_CN: np.ndarray    # (3, 3)
    reference: dict       # what formation.run_filter needs: cfg, x0, P0, rc0, vc0


def is_filter_preset(name: str) -> bool:
    """True for the presets of the formation campaign (``[montecarlo] kind = "formation"``)."""
    from stereonav.sim.scenario import load_preset

    return load_preset(name).get("montecarlo", {}).get("kind") == "formation"


def load_filter_scenario(name: str, frames: int, *, seed: int | None = None) -> FilterScenario:
    """The first ``frames`` frames of formation preset ``name`` (module docstring)."""
    from stereonav.montecarlo.formation import STREAMS, _initial_state, filter_config, pixel_measurements
    from stereonav.montecarlo.seeds import sub_seeds
    from stereonav.montecarlo.trials import limit_frames
    from stereonav.sim.camera import StereoRig
    from stereonav.sim.scenario import _chief_state, load_preset, simulate_truth

    preset = load_preset(name)
    if "filter" not in preset:
        raise ValueError(f"scenario {name!r} has no [filter] section: not a formation (relative-navigation) preset")
    if frames < 2:
        raise ValueError(f"frames must be >= 2, got {frames}")
    seed = int(preset.get("montecarlo", {}).get("seed", 0)) if seed is None else int(seed)
    preset = limit_frames(preset, frames)
    seeds = sub_seeds(seed, STREAMS)  # as formation.trial
    truth = simulate_truth(preset, seeds["truth"])
    rig = StereoRig.from_preset(preset["camera"])
    rc0, vc0 = _chief_state(preset)
    dcm = np.asarray(truth.dcm_CN, float)
    x_true = np.concatenate([truth.r_TC_C @ dcm, truth.v_TC_C @ dcm], axis=1)
    cam = preset["camera"]
    left, right = pixel_measurements(rig, truth.r_TC_C, float(cam["pixel_noise_px"]), float(cam["matching_noise_px"]),
                                     np.random.default_rng(seeds["measurements"]))
    x0, P0 = _initial_state(preset, x_true[0], np.random.default_rng(seeds["filter"]))
    cfg = filter_config(preset, rig)
    f = preset["filter"]
    dt = float(preset["scenario"]["dt_s"])
    fc = FilterConfig(focal_px=float(rig.focal_px), cx_px=float(rig.cx_px), cy_px=float(rig.cy_px),
                      baseline_m=float(rig.baseline_m), x0=x0, P0=P0, r_chief_N=np.asarray(rc0, float),
                      v_chief_N=np.asarray(vc0, float), dcm_CN=dcm, pixel_sigma_px=float(cam["pixel_noise_px"]),
                      match_sigma_px=float(cam["matching_noise_px"]),
                      accel_psd=float(f["process_noise_mps2"]) ** 2 * dt,  # as formation.filter_config
                      stereo_model=str(f.get("stereo_model", "decorrelated")),
                      dynamics=str(f.get("dynamics", "eq4")))
    ref = {"cfg": cfg, "x0": x0, "P0": P0, "rc0": np.asarray(rc0, float), "vc0": np.asarray(vc0, float)}
    return FilterScenario(name, fc, np.asarray(truth.t, float), left, right, x_true,
                          dcm, ref)


def filter_telecommands(sc: FilterScenario, enc: TcEncoder | None = None) -> tuple[bytes, int]:
    """The run's stream (SET_MODE FILTER, FILTER_CONFIGURE, the frames, barrier) and its barrier."""
    enc = enc or TcEncoder()
    frames = [enc.filter_frame(k, float(sc.t_s[k]), sc.left[k], sc.right[k]) for k in range(len(sc.t_s))]
    return enc.mode_run("FILTER", enc.filter_configure(sc.config), frames)


def run_filter_reference(sc: FilterScenario) -> dict:
    """stereonav.montecarlo.formation.run_filter (the direct RelativeNavFilter binding) on the same
    measurements and initial conditions."""
    from stereonav.montecarlo.formation import run_filter

    r = sc.reference
    return run_filter(r["cfg"], r["x0"], r["P0"], r["rc0"], r["vc0"], sc.dcm_CN, sc.t_s, sc.left, sc.right,
                      sc.x_true_N)


def filter_errors(sc: FilterScenario, est: list) -> dict:
    """Per FILTER_ESTIMATE: position [m] and velocity [m/s] errors against the truth, NEES (6 dof)."""
    n = len(est)
    pos, vel, nees = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    for j, t in enumerate(est):
        k = int(t.fields["frame_id"])
        if k >= len(sc.t_s):
            continue
        e = np.asarray(t.fields["x"]) - sc.x_true_N[k]
        pos[j], vel[j] = np.linalg.norm(e[:3]), np.linalg.norm(e[3:])
        nees[j] = float(e @ np.linalg.solve(np.asarray(t.fields["P"]), e))
    return {"pos_err_m": pos, "vel_err_mps": vel, "nees": nees}


def summarise_filter(sc: FilterScenario, tms, errors, info: dict, target: str, digest: str) -> dict:
    est = select(tms, "FILTER_ESTIMATE")
    err = filter_errors(sc, est)
    return {
        **common_summary(tms, errors, info, target, sc.name, "FILTER", len(sc.t_s), len(est), digest),
        "bearing_status": dict(collections.Counter(str(t.fields["bearing_status"]) for t in est)),
        "stereo_status": dict(collections.Counter(str(t.fields["stereo_status"]) for t in est)),
        "pos_err_m": _stats(err["pos_err_m"]), "vel_err_mps": _stats(err["vel_err_mps"]),
        "nees": _stats(err["nees"]),
        "pos_err_m_final": float(err["pos_err_m"][-1]) if est else None,
        "x_final": est[-1].fields["x"] if est else None,
    }


def write_filter_outputs(out: Path, tc: bytes, tm: bytes, tms, sc: FilterScenario, summary: dict) -> None:
    write_common(out, tc, tm, tms, summary)
    est = select(tms, "FILTER_ESTIMATE")
    err = filter_errors(sc, est)
    with open(out / "estimates.csv", "w") as f:
        f.write("frame_id,t_s,range_m,predict_status,bearing_status,stereo_status,nis_bearing,nis_stereo,"
                "x,y,z,vx,vy,vz,sigma_x,sigma_y,sigma_z,true_x,true_y,true_z,true_vx,true_vy,true_vz,"
                "pos_err_m,vel_err_mps,nees\n")
        for j, t in enumerate(est):
            e = t.fields
            k = int(e["frame_id"])
            tr = sc.x_true_N[k] if k < len(sc.t_s) else [np.nan] * 6
            sig = np.sqrt(np.diag(np.asarray(e["P"]))[:3])
            vals = [k, e["t_s"], float(np.linalg.norm(tr[:3])), e["predict_status"], e["bearing_status"],
                    e["stereo_status"], e["nis_bearing"], e["nis_stereo"], *e["x"], *sig, *tr,
                    err["pos_err_m"][j], err["vel_err_mps"][j], err["nees"][j]]
            f.write(",".join(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v) for v in vals) + "\n")
