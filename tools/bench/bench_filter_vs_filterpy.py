#!/usr/bin/env python3
"""The flight relative-navigation filter (paper 002) against filterpy, per filter step, same run.

Both run the same filter on the same measurements (the close formation preset, 100 m, f = 125 mm,
B = 1 m): each step is predict(1 s) + step 1 (line of sight) + step 2 (decorrelated depth).

* ``flight``  -- ``stereonav.flight.RelativeNavFilter`` (C++, double) driven from Python: three
  bound calls per step (the Python call overhead is included, as in a Monte Carlo).
* ``filterpy`` -- ``stereonav.filter_reference.FilterpyRelativeNav``: filterpy's
  ``ExtendedKalmanFilter`` predict and Joseph-form update, with the discretisation by Van Loan's
  ``scipy.linalg.expm`` and the measurement models in numpy.
* ``filterpy_F`` -- the same, but with Phi and Q handed over from the flight code's closed form,
  so that only filterpy's Kalman algebra is timed against the whole flight step.

Runs are interleaved (``--reps`` rounds of: flight run, filterpy run, filterpy_F run), each over
``--steps`` steps; time per step is the median over the rounds. ``speed_ratio`` = peer time /
flight time (> 1: the flight filter is faster). Also printed: the largest relative differences of
x and P between flight and filterpy over the run (the tests require < 1e-9). One JSON line, then
a markdown table.

    .venv/bin/python tools/bench/bench_filter_vs_filterpy.py [--steps 200] [--reps 7] [--tiny]
"""
from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np


def _setup(steps: int):
    import stereonav.flight as fl
    from stereonav.montecarlo import formation
    from stereonav.sim.camera import StereoRig
    from stereonav.sim.scenario import _chief_state, load_preset, simulate_truth

    preset = load_preset("formation-flying-close", {"scenario.duration_s": float(steps)})
    truth = simulate_truth(preset)
    rig = StereoRig.from_preset(preset["camera"])
    left, right = formation.pixel_measurements(rig, truth.r_TC_C, 0.5, 0.5, np.random.default_rng(1))
    rc0, vc0 = _chief_state(preset)
    x_true0 = np.concatenate([truth.dcm_CN.T @ truth.r_TC_C[0], truth.dcm_CN.T @ truth.v_TC_C[0]])
    x0 = x_true0 + np.array([5.0, -4.0, 6.0, 0.1, -0.2, 0.15])
    P0 = np.diag([49.0] * 3 + [0.04] * 3)
    cfg = fl.RelativeNavFilterConfig(fl.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m),
                                     pixel_sigma_px=0.5, match_sigma_px=0.5, accel_psd=1e-10,
                                     gate_bearing_chi2=1e12, gate_depth_chi2=1e12, bearing_iterations=1)
    return fl, cfg, rig, truth, left, right, rc0, vc0, x0, P0


def run_flight(ctx):
    fl, cfg, rig, truth, left, right, rc0, vc0, x0, P0 = ctx
    f = fl.RelativeNavFilter(cfg)
    f.initialise(x0, P0, rc0, vc0, truth.dcm_CN)
    xs, Ps = [], []
    t0 = time.perf_counter()
    for k in range(1, left.shape[0]):
        f.predict(1.0)
        f.update_bearing(left[k])
        f.update_stereo(left[k], right[k])
    dt = time.perf_counter() - t0
    return dt, f


def run_peer(ctx, handed_model: bool):
    from stereonav.filter_reference import FilterpyRelativeNav, chief_rk4_step

    fl, cfg, rig, truth, left, right, rc0, vc0, x0, P0 = ctx
    ref = FilterpyRelativeNav((rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m), 0.5, 0.5, 1e-10, x0, P0, rc0, vc0,
                              truth.dcm_CN)
    t0 = time.perf_counter()
    for k in range(1, left.shape[0]):
        if handed_model:
            ref.rc, ref.vc = chief_rk4_step(ref.rc, ref.vc, 0.5)
            ref.ekf.F, ref.ekf.Q = fl.RelativeNavFilter.discrete_model(ref.rc, 3.986004418e14, 1.0, 1e-10)
            ref.rc, ref.vc = chief_rk4_step(ref.rc, ref.vc, 0.5)
            ref.ekf.predict()
        else:
            ref.predict(1.0)
        ref.update_bearing(left[k])
        ref.update_stereo(left[k], right[k])
    return time.perf_counter() - t0, ref


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--tiny", action="store_true", help="smoke mode: 20 steps, 2 rounds")
    a = ap.parse_args(argv)
    steps, reps = (20, 2) if a.tiny else (a.steps, a.reps)
    ctx = _setup(steps)
    t_fl, t_fp, t_fpF = [], [], []
    for _ in range(reps):
        d, f = run_flight(ctx)
        t_fl.append(d / steps)
        d, ref = run_peer(ctx, False)
        t_fp.append(d / steps)
        d, _ = run_peer(ctx, True)
        t_fpF.append(d / steps)
    dx = float(np.max(np.abs(f.x - ref.x) / (np.abs(ref.x) + 1e-3)))
    dP = float(np.max(np.abs(f.P - ref.P)) / np.max(np.abs(ref.P)))
    fl_s, fp_s, fpF_s = (float(np.median(v)) for v in (t_fl, t_fp, t_fpF))
    row = {"bench": "filter_vs_filterpy", "steps": steps, "reps": reps,
           "flight": {"time_per_step_s": fl_s}, "filterpy": {"time_per_step_s": fp_s, "speed_ratio": fp_s / fl_s},
           "filterpy_F": {"time_per_step_s": fpF_s, "speed_ratio": fpF_s / fl_s},
           "max_rel_diff_x": dx, "max_rel_diff_P": dP,
           "machine": f"{platform.machine()} python {platform.python_version()}"}
    print(json.dumps(row))
    print("| filter | time per step [us] | peer / flight |\n|---|---|---|")
    print(f"| flight (C++ via pybind11) | {fl_s * 1e6:.1f} | 1 |")
    print(f"| filterpy EKF + scipy expm Van Loan | {fp_s * 1e6:.1f} | {fp_s / fl_s:.1f} |")
    print(f"| filterpy EKF, Phi and Q handed over | {fpF_s * 1e6:.1f} | {fpF_s / fl_s:.1f} |")
    print(f"\nlargest relative difference flight vs filterpy after {steps} steps: x {dx:.2e}, P {dP:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
