"""HIL scenarios: the telecommand stream of a simulated run and its truth.

``debris-approach`` (and any stereo preset with a cylinder/cuboid target): the truth, rig,
landmarks and injected measurements of trial seed ``seed`` exactly as the Monte Carlo's
:func:`stereonav.montecarlo.trials.debris_trial` builds them (``trial_setup`` + ``frame_pairs``),
the estimator configured from the preset as there (``estimator_config``), the tracker with the
preset's frame interval and key-frame spacing.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .packets import FswConfig, TcEncoder


@dataclasses.dataclass
class Scenario:
    name: str
    config: FswConfig
    frame_id: np.ndarray   # (P,) k0 of each pair
    t_s: np.ndarray        # (P,) [s] time of each pair's later frame
    rows: list             # P arrays (count_i, 8) [px]: uL_t vL_t uR_t vR_t uL_t1 vL_t1 uR_t1 vR_t1
    sigma_true: np.ndarray  # (P, 3) MRP of the true increment
    r_c_true: np.ndarray    # (P, 3) [m]
    range_m: np.ndarray     # (P,) [m]
    padded: dict            # the padded arrays for stereonav.flight.track_sequence (tests)


def _point_budget(est: dict) -> int:
    """CONFIGURE's max_points field: the preset's budget, 0 for none (the capacity kMaxLandmarks)."""
    import stereonav.flight as fl

    max_points = int(est.get("max_points", 0))
    return 0 if max_points >= fl.packet_constants()["max_landmarks"] else max_points


def load_scenario(name: str, frames: int, *, seed: int | None = None, method: str | None = None,
                  hk_period_frames: int = 0) -> Scenario:
    """The first ``frames`` frames of preset ``name`` as a HIL scenario (module docstring)."""
    from stereonav.montecarlo.trials import trial_setup
    from stereonav.sim.measurements import frame_pairs
    from stereonav.sim.scenario import load_preset

    preset = load_preset(name)
    if preset["target"].get("shape") not in ("cylinder", "cuboid"):
        raise ValueError(f"scenario {name!r}: the HIL driver runs stereo presets with a cylinder/cuboid target")
    if frames < 2:
        raise ValueError(f"frames must be >= 2, got {frames}")
    seed = int(preset.get("montecarlo", {}).get("seed", 0)) if seed is None else int(seed)
    truth, rig, shape, lm, nm, seeds = trial_setup(preset, seed, frames)
    cam, meas, est = preset["camera"], preset["measurements"], preset.get("estimator", {})
    K = int(meas["key_frame_spacing"])
    fp = frame_pairs(truth, shape, lm, nm, rig, pixel_noise_px=float(cam["pixel_noise_px"]),
                     matching_noise_px=float(cam["matching_noise_px"]), inlier_ratio=float(meas["inlier_ratio"]),
                     outlier_temporal_fraction=float(meas["outlier_temporal_fraction"]),
                     p_lost=float(meas["p_lost_per_frame"]), key_spacing=K,
                     rng=np.random.default_rng(seeds["measurements"]))
    cfg = FswConfig(focal_px=float(rig.focal_px), cx_px=float(rig.cx_px), cy_px=float(rig.cy_px),
                    baseline_m=float(rig.baseline_m), method=method or str(est.get("method", "fast")),
                    key_frame_spacing=K, sample_size=int(est.get("sample_size", 5)),
                    max_iterations=int(est.get("max_iterations", 1000)), confidence=float(est.get("confidence", 0.999)),
                    inlier_threshold_px=float(est.get("inlier_threshold_px", 0.5)),
                    pixel_sigma_px=float(cam.get("pixel_noise_px", 0.1)) or 0.1,
                    de_population=int(est.get("de_population", 30)), de_generations=int(est.get("de_generations", 100)),
                    de_F=float(est.get("de_F", 0.7)), de_CR=float(est.get("de_CR", 0.9)), seed=int(seeds["estimator"]),
                    dt_s=float(preset["scenario"]["dt_s"]), hk_period_frames=int(hk_period_frames),
                    max_points=_point_budget(est),
                    min_inlier_ratio=float(est.get("min_inlier_ratio", 0.0)))
    rows = []
    for i in range(fp.count.size):
        n = int(fp.count[i])
        rows.append(np.concatenate([fp.uvL_t[i, :n], fp.uvR_t[i, :n], fp.uvL_t1[i, :n], fp.uvR_t1[i, :n]], axis=1))
    padded = {"uvL_t": fp.uvL_t, "uvR_t": fp.uvR_t, "uvL_t1": fp.uvL_t1, "uvR_t1": fp.uvR_t1,
              "count": fp.count.astype(np.int64), "t": truth.t[fp.k1]}
    return Scenario(name, cfg, fp.k0.astype(np.int64), truth.t[fp.k1].astype(np.float64), rows,
                    np.asarray(fp.sigma), np.asarray(fp.r_c), np.asarray(fp.range_m), padded)


def telecommands(sc: Scenario, enc: TcEncoder | None = None) -> tuple[bytes, int]:
    """CONFIGURE, every FRAME, then the REQUEST_HK barrier; returns (stream, barrier sequence count)."""
    enc = enc or TcEncoder()
    parts = [enc.configure(sc.config)]
    for fid, t, r in zip(sc.frame_id, sc.t_s, sc.rows):
        parts.append(enc.frame(int(fid), float(t), r))
    return enc.with_barrier(parts)
