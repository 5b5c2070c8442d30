"""HIL scenario of the pipeline's MONO_POSE mode (paper 001): the separation of a preset of the
separation campaign (``[montecarlo] kind = "separation"``: ``cubesat-separation``), seeded exactly as the separation campaign's
:func:`stereonav.montecarlo.separation.trial` builds it (``separation_frames`` +
``flight_objects``), sent as SET_MODE MONO_POSE, MONO_CONFIGURE, one MONO_FRAME per frame and the
REQUEST_HK barrier. The pipeline carries the dynamics prior from frame to frame itself, as
``stereonav.flight.estimate_separation`` does, so the two give bit-identical estimates.
"""
from __future__ import annotations

import collections
import dataclasses
import math
from pathlib import Path

import numpy as np

from .driver import _stats, common_summary, write_common
from .packets import MonoConfig, TcEncoder, select


@dataclasses.dataclass
class MonoScenario:
    name: str
    config: MonoConfig
    frame_id: np.ndarray     # (K,)
    t_s: np.ndarray          # (K,) [s]
    uv: np.ndarray           # (K, N, 2) [px] marker pixels (0 where not visible)
    visible: np.ndarray      # (K, N) bool
    dcm_true: np.ndarray     # (K, 3, 3) true dcm_TC
    krylov_true: np.ndarray  # (K, 3) [rad]
    r_true: np.ndarray       # (K, 3) [m] true r_TC_C
    reference: dict          # what estimate_separation needs: camera, markers_B, config, body, omega0, rk4_steps, dt_s

    @property
    def rows(self):  # frames sent (the summary's "pairs_sent" for the stereo scenario)
        return self.uv


def is_mono_preset(name: str) -> bool:
    """True for the presets of the separation campaign (``[montecarlo] kind = "separation"``)."""
    from stereonav.sim.scenario import load_preset

    return load_preset(name).get("montecarlo", {}).get("kind") == "separation"


def load_mono_scenario(name: str, frames: int, *, seed: int | None = None, method: str | None = None) -> MonoScenario:
    """The first ``frames`` frames of the separation of preset ``name`` (module docstring)."""
    from stereonav.montecarlo.separation import flight_objects, separation_frames
    from stereonav.sim.scenario import load_preset

    preset = load_preset(name)
    if "mono" not in preset:
        raise ValueError(f"scenario {name!r} has no [mono] section: not a separation (monocular-pose) preset")
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    seed = int(preset.get("montecarlo", {}).get("seed", 0)) if seed is None else int(seed)
    method = method or "fast"
    fr = separation_frames(preset, seed)
    K = min(int(frames), len(fr["t"]))
    de_seed = int(fr["seeds"]["measurements"]) % (2**63) + 1  # as separation.trial
    cfg, body, omega0 = flight_objects(preset, method, seed=de_seed)
    mo = preset["mono"]
    cam = fr["camera"]
    dt = float(preset["scenario"]["dt_s"])
    mc = MonoConfig(focal_px=cam.focal_px, cx_px=cam.cx_px, cy_px=cam.cy_px, markers_B=fr["markers_B"],
                    inertia_kgm2=tuple(body.inertia_kgm2), dt_s=dt, gg_rate2_s2=body.gg_rate2_s2,
                    r_hat_C=tuple(body.r_hat_C), omega_CN_C=tuple(body.omega_CN_C), omega0_TN_T=tuple(omega0),
                    prior0_rad=None, use_prior=True, rk4_steps=int(mo["rk4_steps"]),
                    de_population=int(mo["de_population"]), de_generations=int(mo["de_generations"]),
                    de_F=float(mo["de_F"]), de_CR=float(mo["de_CR"]), strategy=str(mo["de_strategy"]),
                    position=cfg.position, refine=cfg.refine,
                    prior_half_width_rad=math.radians(float(mo["prior_half_width_deg"])),
                    target_rms_px=float(mo["target_rms_px"]), min_depth_m=0.01, seed=de_seed)
    ref = {"camera": cam, "markers_B": fr["markers_B"], "config": cfg, "body": body, "omega0": omega0,
           "rk4_steps": int(mo["rk4_steps"]), "dt_s": dt}
    return MonoScenario(name, mc, np.arange(K, dtype=np.int64), np.asarray(fr["t"][:K], float), fr["uv"][:K],
                        fr["visible"][:K], fr["dcm_TC"][:K], fr["krylov_true"][:K], fr["truth"].r_TC_C[:K], ref)


def mono_telecommands(sc: MonoScenario, enc: TcEncoder | None = None) -> tuple[bytes, int]:
    """SET_MODE MONO_POSE, MONO_CONFIGURE, every MONO_FRAME, the REQUEST_HK barrier; returns
    (stream, barrier sequence count)."""
    enc = enc or TcEncoder()
    return enc.mode_run("MONO_POSE", enc.mono_configure(sc.config),
                        (enc.mono_frame(int(i), float(t), uv, vis) for i, t, uv, vis in
                         zip(sc.frame_id, sc.t_s, sc.uv, sc.visible)))


def estimate_separation_reference(sc: MonoScenario) -> dict:
    """stereonav.flight.estimate_separation on the same frames and configuration."""
    import stereonav.flight as fl

    r = sc.reference
    est = fl.MonoPoseEstimator(r["camera"], r["markers_B"], r["config"])
    return fl.estimate_separation(est, sc.uv, sc.visible, dt_s=r["dt_s"], body=r["body"], omega0_TN_T=r["omega0"],
                                  use_prior=True, rk4_steps=r["rk4_steps"])


def mono_errors(sc: MonoScenario, est: list) -> tuple[np.ndarray, np.ndarray]:
    """Per MONO_ESTIMATE: rotation error [deg] and centre-of-mass error [m] (NaN when failed)."""
    rot = np.full(len(est), np.nan)
    rce = np.full(len(est), np.nan)
    for j, t in enumerate(est):
        k = int(t.fields["frame_id"])
        if t.fields["status"] != 0 or k >= len(sc.t_s):
            continue
        d = np.asarray(t.fields["dcm_TC"])
        c = (np.trace(d @ sc.dcm_true[k].T) - 1.0) / 2.0
        rot[j] = math.degrees(math.acos(min(1.0, max(-1.0, c))))
        rce[j] = float(np.linalg.norm(np.asarray(t.fields["r_TC_C"]) - sc.r_true[k]))
    return rot, rce


def summarise_mono(sc: MonoScenario, tms, errors, info: dict, target: str, digest: str) -> dict:
    est = select(tms, "MONO_ESTIMATE")
    rot, rce = mono_errors(sc, est)
    return {
        **common_summary(tms, errors, info, target, sc.name, "MONO_POSE", len(sc.t_s), len(est), digest),
        "estimate_status": dict(collections.Counter(str(t.fields["status"]) for t in est)),
        "rot_err_deg": _stats(rot), "rc_err_m": _stats(rce),
        "generations": _stats(np.array([t.fields["generations"] for t in est], float)),
    }


def write_mono_outputs(out: Path, tc: bytes, tm: bytes, tms, sc: MonoScenario, summary: dict) -> None:
    write_common(out, tc, tm, tms, summary)
    est = select(tms, "MONO_ESTIMATE")
    rot, rce = mono_errors(sc, est)
    with open(out / "estimates.csv", "w") as f:
        f.write("frame_id,t_s,range_m,status,used_prior,generations,theta_rad,psi_rad,phi_rad,r_x,r_y,r_z,cost_px,"
                "true_theta_rad,true_psi_rad,true_phi_rad,true_r_x,true_r_y,true_r_z,rot_err_deg,rc_err_m\n")
        for j, t in enumerate(est):
            e = t.fields
            k = int(e["frame_id"])
            tk = sc.krylov_true[k] if k < len(sc.t_s) else [np.nan] * 3
            tr = sc.r_true[k] if k < len(sc.t_s) else [np.nan] * 3
            vals = [k, e["t_s"], float(np.linalg.norm(tr)), e["status"], int(e["used_prior"]), e["generations"],
                    *e["krylov_rad"], *e["r_TC_C"], e["cost_px"], *tk, *tr, rot[j], rce[j]]
            f.write(",".join(repr(float(v)) if isinstance(v, (float, np.floating)) else str(v) for v in vals) + "\n")
