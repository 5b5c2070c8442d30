"""Small synthetic Monte Carlo trial functions for the campaign tests (not collected by pytest).

They return the per-pair arrays of stereonav.montecarlo.summary with errors that grow with range,
a few estimator failures and a few frames without data, all drawn from the trial seed only, so a
campaign of them is as deterministic as a real one but takes milliseconds per trial.
Environment knobs (read in the worker): MC_TEST_SLEEP_S (seconds per trial, to make a campaign
slow enough to kill mid-way).
"""
from __future__ import annotations

import os
import time

import numpy as np


def synthetic_trial(preset, seed, *, method="fast", mode="measurements", frames=None):
    """Per-pair arrays like a debris trial: range from 82 m down to 20 m."""
    time.sleep(float(os.environ.get("MC_TEST_SLEEP_S", "0")))
    rng = np.random.default_rng(seed)
    dt = float(preset["scenario"]["dt_s"])
    n_frames = frames or int(round(preset["scenario"]["duration_s"] / dt)) + 1
    P = min(n_frames - 1, 400)
    t = dt * np.arange(P)
    rng_m = np.linspace(82.0, 20.0, P) + rng.normal(0, 0.5)
    crb_rot = 0.15 * (rng_m / 80.0) ** 2
    crb_rc = 0.19 * (rng_m / 80.0) ** 2
    status = np.where(rng.random(P) < 0.02, 3, 0).astype(np.uint8)
    has_data = rng.random(P) > 0.01
    ok = status == 0
    rot = np.where(ok, np.abs(crb_rot * rng.standard_normal(P) * 1.2), np.nan)
    rc = np.where(ok, np.abs(crb_rc * rng.standard_normal(P) * 1.3), np.nan)
    w_true = np.clip(0.75 + 0.02 * rng.standard_normal(P), 0, 1)
    seen = np.where(ok, w_true - np.abs(0.01 * rng.standard_normal(P)), np.nan)
    return {"arrays": {"t_s": t, "range_m": rng_m, "status": status, "has_data": has_data, "rot_err_deg": rot,
                       "rc_err_m": rc, "crb_rot_deg": crb_rot, "crb_rc_m": crb_rc,
                       "omega_err_deg_s": np.abs(0.05 * rng.standard_normal(P)),
                       "centroid_err_m": np.abs(0.2 * (rng_m / 80) * rng.standard_normal(P)),
                       "inlier_ratio_true": w_true, "inlier_ratio_seen": seen},
            "scalars": {"time_synthetic_s": 0.0}}


def failing_trial(preset, seed, *, method="fast", mode="measurements", frames=None):
    """Like synthetic_trial, but every trial whose seed is divisible by 3 raises."""
    if seed % 3 == 0:
        raise RuntimeError(f"synthetic failure for seed {seed}")
    return synthetic_trial(preset, seed, method=method, mode=mode, frames=frames)


def crashing_trial(preset, seed, *, method="fast", mode="measurements", frames=None):
    """Like synthetic_trial, but a trial whose seed is 1 mod 4 kills its process (like a segfault)."""
    if seed % 4 == 1:
        os._exit(70)
    return synthetic_trial(preset, seed, method=method, mode=mode, frames=frames)
