#!/usr/bin/env python3
"""End-to-end Monte Carlo throughput: simulation + flight estimator/tracker, frames per second.

What is timed is exactly what a ``stereonav run`` worker does for one trial:
``stereonav.montecarlo.campaign.execute_trial`` with the default trial function
(``stereonav.montecarlo.trials.debris_trial``), the debris-approach preset, measurement mode,
the fast method, the full 200 s (2000 frame pairs per trial): the truth simulation (orbits,
attitude), the injected measurements (visibility, noise, outliers), the flight estimator and
motion tracker (``stereonav.flight.track_sequence``, C++), the scoring, the per-pair
Cramér–Rao bound (on its every-10th-pair subsample) and the transfer of the result arrays back
to the driver process. Not included: the SQLite commit and the summary/report at the end of a
campaign (see ``timing.json`` of a campaign for those). A "frame" is one estimator frame pair;
no frame is dropped.

Runs the same seeded trials (campaign seed 0, trials 0..N-1) with 1 and 2 local worker processes
(``spawn``, one BLAS thread each, warmed up before the clock starts; best of ``--repeats`` runs,
since the cores are shared; the 1- and 2-worker runs alternate so that both meet the same host
load) and prints one JSON line: frames/s for each (best and median), the scaling ratio, the stage
split, the CPU share the workers got, and the goals (>= 10,000 frames/s with 2 workers, >= 1.7x
scaling).

    .venv/bin/python tools/bench/bench_throughput.py [--trials-per-worker 8] [--repeats 5] [--frames N]
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import platform
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

GOAL_FPS = 10_000
GOAL_SCALING = 1.7
STAGES = ("time_truth_s", "time_measurements_s", "time_estimator_s", "time_crb_s", "time_tracker_s")
_PRESET: dict | None = None


def _preset() -> dict:
    global _PRESET
    if _PRESET is None:
        from stereonav.sim.scenario import load_preset

        _PRESET = load_preset("debris-approach")
    return _PRESET


def _warm(i: int) -> int:
    """Imports and first-call costs off the clock; sleep so that every worker gets one."""
    bench_trial(10_000 + i, 20)
    time.sleep(0.5)
    return os.getpid()


def bench_trial(index: int, frames: int | None) -> tuple[int, dict, float, float]:
    """One campaign trial as a worker runs it; returns (frame pairs, stage seconds, trial wall
    seconds, trial CPU seconds of the worker process)."""
    from stereonav.montecarlo.campaign import DEFAULT_TRIAL_FN, execute_trial
    from stereonav.montecarlo.seeds import trial_seed

    c0 = time.process_time()
    res = execute_trial(DEFAULT_TRIAL_FN, _preset(), index, trial_seed(0, index), "fast", "measurements", frames)
    cpu = time.process_time() - c0
    if res["status"] != "ok":
        raise RuntimeError(f"trial {index} failed:\n{res['traceback']}")
    pairs = int(res["arrays"]["status"].size)
    return pairs, {k: float(res["scalars"].get(k, 0.0)) for k in STAGES}, float(res["elapsed_s"]), cpu


def run(workers: int, n_trials: int, frames: int | None) -> dict:
    ctx = mp.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        list(pool.map(_warm, range(workers)))
        t0 = time.perf_counter()
        res = list(pool.map(bench_trial, range(n_trials), [frames] * n_trials))
        wall = time.perf_counter() - t0
    pairs = sum(r[0] for r in res)
    stage = {k[5:-2]: round(sum(r[1][k] for r in res) / len(res), 4) for k in STAGES}
    est = sum(r[1]["time_estimator_s"] for r in res)
    trial_s = sum(r[2] for r in res)
    cpu_s = sum(r[3] for r in res)
    return {"workers": workers, "trials": n_trials, "frames": pairs, "wall_s": round(wall, 3),
            "frames_per_s": round(pairs / wall, 1), "mean_trial_s": round(trial_s / len(res), 4),
            # CPU seconds the workers got per trial-second: < 1 means the shared cores were taken by
            # other processes (then the run measures the machine's load, not the code)
            "cpu_share": round(cpu_s / trial_s, 3) if trial_s > 0 else None,
            "loadavg_1min_after": round(os.getloadavg()[0], 2),
            "mean_stage_s": stage,
            "flight_share": round(est / trial_s, 3) if trial_s > 0 else None,
            "flight_frames_per_s_per_worker": round(pairs / est, 1) if est > 0 else None}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials-per-worker", type=int, default=8)
    ap.add_argument("--repeats", type=int, default=5, help="best of this many timed runs per worker count")
    ap.add_argument("--frames", type=int, default=None, help="frames per trial (default: the preset's 2001)")
    args = ap.parse_args(argv)
    # 1- and 2-worker runs interleaved, so that both see the same (shared, noisy) host; best of each
    runs: dict[int, list[dict]] = {1: [], 2: []}
    for _ in range(args.repeats):
        for w in (1, 2):
            runs[w].append(run(w, w * args.trials_per_worker, args.frames))
    one, two = (max(runs[w], key=lambda r: r["frames_per_s"]) for w in (1, 2))
    scaling = two["frames_per_s"] / one["frames_per_s"]
    med = {w: statistics.median(r["frames_per_s"] for r in runs[w]) for w in (1, 2)}
    out = {"bench": "throughput", "preset": "debris-approach", "mode": "measurements", "method": "fast",
           "path": "campaign.execute_trial(debris_trial): truth + measurements + flight track_sequence + scoring + CRB",
           "frames_per_s_1_worker": one["frames_per_s"], "frames_per_s_2_workers": two["frames_per_s"],
           "scaling_2_over_1": round(scaling, 3), "goal_frames_per_s_2_workers": GOAL_FPS, "goal_scaling": GOAL_SCALING,
           "meets_goal_fps": two["frames_per_s"] >= GOAL_FPS, "meets_goal_scaling": scaling >= GOAL_SCALING,
           "median_frames_per_s": {"1_worker": med[1], "2_workers": med[2],
                                   "scaling": round(med[2] / med[1], 3)},
           "all_frames_per_s": {str(w): [r["frames_per_s"] for r in runs[w]] for w in (1, 2)},
           "runs": [one, two], "cpus": os.cpu_count(), "host": platform.node()}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
