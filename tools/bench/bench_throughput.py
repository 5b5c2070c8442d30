#!/usr/bin/env python3
"""End-to-end Monte Carlo throughput: simulation + flight estimator, frames per second.

What one "frame" costs here: the debris-approach truth (orbits, attitude), the injected
measurements of the frame pair (measurement mode: visibility, noise, outliers) and the flight
estimator (``stereonav.flight.estimate_sequence``, method "fast") on that pair. Scoring, the
Cramér–Rao bound and storage are not included (see timing.json of a campaign for those).

Runs the same seeded trials with 1 and 2 local worker processes (spawned and warmed up before the
clock starts; best of ``--repeats`` runs, since the cores are shared) and prints one JSON line: frames/s for each, the scaling ratio and the goals
(>= 10,000 frames/s with 2 workers, >= 1.7x scaling).

    .venv/bin/python tools/bench/bench_throughput.py [--trials-per-worker 3] [--frames N]
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

GOAL_FPS = 10_000
GOAL_SCALING = 1.7


def _warm(i: int) -> int:
    """Imports and first-call costs (preset parse, caches) off the clock; sleep so every worker gets one."""
    bench_trial(10_000 + i, 20)
    time.sleep(0.5)
    return os.getpid()


def bench_trial(seed: int, frames: int | None) -> tuple[int, dict]:
    """One trial: truth + measurements + flight estimator; returns (frame pairs, stage seconds)."""
    import numpy as np

    import stereonav.flight as fl
    from stereonav.montecarlo.trials import estimator_config, flight_camera, trial_setup
    from stereonav.sim.measurements import frame_pairs
    from stereonav.sim.scenario import load_preset

    preset = load_preset("debris-approach")
    t0 = time.perf_counter()
    truth, rig, shape, lm, nm, seeds = trial_setup(preset, seed, frames)
    cam, m = preset["camera"], preset["measurements"]
    fp = frame_pairs(truth, shape, lm, nm, rig, pixel_noise_px=cam["pixel_noise_px"],
                     matching_noise_px=cam["matching_noise_px"], inlier_ratio=m["inlier_ratio"],
                     outlier_temporal_fraction=m["outlier_temporal_fraction"], p_lost=m["p_lost_per_frame"],
                     key_spacing=m["key_frame_spacing"], rng=np.random.default_rng(seeds["measurements"]))
    t1 = time.perf_counter()
    fl.estimate_sequence(flight_camera(rig), estimator_config(preset, "fast", seeds["estimator"]),
                         fp.uvL_t, fp.uvR_t, fp.uvL_t1, fp.uvR_t1, fp.count.astype(np.int64))
    t2 = time.perf_counter()
    return int(fp.n_pairs), {"sim_s": t1 - t0, "estimator_s": t2 - t1}


def run(workers: int, n_trials: int, frames: int | None) -> dict:
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        list(pool.map(_warm, range(workers)))
        t0 = time.perf_counter()
        res = list(pool.map(bench_trial, range(n_trials), [frames] * n_trials))
        wall = time.perf_counter() - t0
    pairs = sum(r[0] for r in res)
    sim = sum(r[1]["sim_s"] for r in res)
    est = sum(r[1]["estimator_s"] for r in res)
    return {"workers": workers, "trials": n_trials, "frames": pairs, "wall_s": round(wall, 3),
            "frames_per_s": round(pairs / wall, 1), "sim_share": round(sim / (sim + est), 3),
            "estimator_frames_per_s_per_worker": round(pairs / est, 1) if est > 0 else None,
            "sim_frames_per_s_per_worker": round(pairs / sim, 1) if sim > 0 else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials-per-worker", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=2, help="best of this many timed runs per worker count")
    ap.add_argument("--frames", type=int, default=None, help="frames per trial (default: the preset's 2001)")
    args = ap.parse_args(argv)
    best = lambda w: max((run(w, w * args.trials_per_worker, args.frames) for _ in range(args.repeats)),  # noqa: E731
                         key=lambda r: r["frames_per_s"])
    one = best(1)
    two = best(2)
    scaling = two["frames_per_s"] / one["frames_per_s"]
    out = {"bench": "throughput", "preset": "debris-approach", "mode": "measurements", "method": "fast",
           "frames_per_s_1_worker": one["frames_per_s"], "frames_per_s_2_workers": two["frames_per_s"],
           "scaling_2_over_1": round(scaling, 3), "goal_frames_per_s_2_workers": GOAL_FPS, "goal_scaling": GOAL_SCALING,
           "meets_goal_fps": two["frames_per_s"] >= GOAL_FPS, "meets_goal_scaling": scaling >= GOAL_SCALING,
           "runs": [one, two], "cpus": os.cpu_count(), "host": platform.node()}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
