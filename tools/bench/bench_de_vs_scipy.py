#!/usr/bin/env python3
"""The flight DE against scipy.optimize.differential_evolution on the same cost, side by side.

Both optimisers minimise the unit-vector cost L of paper 000 eq 13,

    L(sigma, r_c) = 1/n sum_i | p_t1_i/|p_t1_i| - A(sigma)(p_t_i - r_c)/|p_t_i - r_c| |^2,

over x = [sigma, r_c] in the same box (truth +- 0.01 in sigma, +- 0.5 m in r_c), with the same
population NP, generations G, mutation F, crossover CR and strategy ('rand1bin' / 'best1bin').
scipy runs with polish=False, tol=0 and atol=0 (so it runs all G generations: NP (G + 1)
evaluations, as the flight DE) and a uniform random initial population (init='random' with
popsize = NP/6 when 6 divides NP; otherwise the same uniform draw passed as an (NP, 6) init array,
since scipy's popsize is a multiplier of the dimension).

scipy modes, all timed in the same run:
  * ``scipy``      updating='immediate' (as the flight DE), numpy cost of one member per call;
  * ``scipy_vec``  vectorized=True (updating='deferred', which scipy requires for it), numpy cost
                   of the whole population per call;
  * ``scipy_ccost``updating='immediate' with the flight C++ cost (stereonav.flight.unit_vector_cost)
                   per call: isolates the optimiser's own overhead from the cost's.

Data: n points (5 and 60) in a ball of 0.3 m about (20, 5, 1.25) m, moved by a 0.6 deg rotation
about the cloud centre plus a few cm translation, projected to pixels of StereoCamera(6909 px,
0, 0, 0.3 m), 0.1 px i.i.d. noise on u_L, v_L, u_R, triangulated with stereonav.flight.triangulate.

Wall time per call is the median over ``--reps`` calls (seeds 1..reps, the same seeds for every
optimiser); final costs are the medians over those calls. The speed ratio is
scipy time / flight time (> 1: the flight DE is faster). One JSON line per case on stdout, then a
markdown table.

    .venv/bin/python tools/bench/bench_de_vs_scipy.py [--reps 11] [--tiny]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
import warnings

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
import scipy  # noqa: E402
from scipy.optimize import differential_evolution  # noqa: E402

import stereonav.flight as fl  # noqa: E402

FOCAL_PX = 6909.0  # [px]
BASELINE_M = 0.3  # [m]
PIXEL_SIGMA_PX = 0.1  # [px]
CENTRE_M = np.array([20.0, 5.0, 1.25])  # [m]
CLOUD_RADIUS_M = 0.3  # [m]
ROTATION_DEG = 0.6  # [deg]
BOX_SIGMA = 0.01  # [-] half width of the MRP box
BOX_RC_M = 0.5  # [m] half width of the r_c box


# --------------------------------------------------------------------------- cost (numpy)
def mrp_to_dcm_np(s: np.ndarray) -> np.ndarray:
    """Passive DCM of paper 000 eq 12 for MRPs s (..., 3) -> (..., 3, 3)."""
    s = np.asarray(s, dtype=float)
    s2 = np.sum(s * s, axis=-1)[..., None, None]
    x, y, z = s[..., 0], s[..., 1], s[..., 2]
    o = np.zeros_like(x)
    S = np.stack([np.stack([o, -z, y], -1), np.stack([z, o, -x], -1), np.stack([-y, x, o], -1)], -2)
    eye = np.broadcast_to(np.eye(3), S.shape)
    return eye + (8.0 * S @ S - 4.0 * (1.0 - s2) * S) / (1.0 + s2) ** 2


def make_costs(p_t: np.ndarray, p_t1: np.ndarray):
    """(scalar cost of x (6,), vectorised cost of X (6, S) -> (S,)) for scipy; eq 13."""
    m1 = p_t1 / np.linalg.norm(p_t1, axis=1, keepdims=True)

    def cost(x):
        A = mrp_to_dcm_np(x[:3])
        d = p_t - x[3:]
        m = d / np.sqrt(np.einsum("ij,ij->i", d, d))[:, None]
        r = m1 - m @ A.T
        return float(np.einsum("ij,ij->", r, r) / len(p_t))

    def cost_vec(X):
        X = np.asarray(X).T  # (S, 6)
        A = mrp_to_dcm_np(X[:, :3])  # (S, 3, 3)
        d = p_t[None, :, :] - X[:, None, 3:]  # (S, n, 3)
        m = d / np.linalg.norm(d, axis=2, keepdims=True)
        r = m1[None] - np.einsum("sij,snj->sni", A, m)
        return np.einsum("snk,snk->s", r, r) / len(p_t)

    return cost, cost_vec


# --------------------------------------------------------------------------- data
def make_data(n: int, seed: int):
    """Noisy triangulated point pairs (n, 3) x 2 and the true x = [sigma, r_c]."""
    rng = np.random.default_rng(seed)
    cam = fl.StereoCamera(FOCAL_PX, 0.0, 0.0, BASELINE_M)
    d = rng.normal(size=(n, 3))
    d *= (CLOUD_RADIUS_M * rng.uniform(size=(n, 1)) ** (1 / 3)) / np.linalg.norm(d, axis=1, keepdims=True)
    P0 = CENTRE_M + d
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    sigma_true = np.tan(np.radians(ROTATION_DEG) / 4.0) * axis  # MRP of the passive DCM A
    A = fl.mrp_to_dcm(sigma_true)
    v = rng.uniform(-0.05, 0.05, size=3)  # [m] translation of the centre (a few cm)
    # Rigid motion about the cloud centre: p1 = c + v + A (p0 - c)  =>  p1 = A (p0 - r_c)
    P1 = CENTRE_M + v + (P0 - CENTRE_M) @ A.T
    r_c_true = CENTRE_M - A.T @ (CENTRE_M + v)

    def observe(P):
        uL = FOCAL_PX * P[:, 1:] / P[:, :1]
        uR = np.c_[FOCAL_PX * (P[:, 1] - BASELINE_M) / P[:, 0], uL[:, 1]]
        uL = uL + rng.normal(0.0, PIXEL_SIGMA_PX, uL.shape)
        uR = uR + rng.normal(0.0, PIXEL_SIGMA_PX, uR.shape)
        pts, st = fl.triangulate(cam, uL, uR)
        assert np.all(st == 0), st
        return pts

    return observe(P0), observe(P1), np.r_[sigma_true, r_c_true]


# --------------------------------------------------------------------------- runners
def run_flight(p_t, p_t1, lo, hi, NP, G, F, CR, strategy, seed):
    t0 = time.perf_counter()
    x, L, ev = fl.de_minimize_unit_vector_cost(p_t, p_t1, lo, hi, population=NP, generations=G, F=F, CR=CR,
                                               strategy=strategy, seed=seed)
    return time.perf_counter() - t0, float(L), int(ev), np.asarray(x)


def run_scipy(mode, costs, p_t, p_t1, lo, hi, NP, G, F, CR, strategy, seed):
    cost, cost_vec = costs
    rng = np.random.default_rng(seed)
    bounds = list(zip(lo, hi))
    if NP % 6 == 0:
        init, popsize = "random", NP // 6
    else:  # the same uniform draw as init='random', with exactly NP members
        init, popsize = lo + rng.uniform(size=(NP, 6)) * (hi - lo), 1
    kw = dict(strategy=strategy, maxiter=G, popsize=popsize, tol=0.0, atol=0.0, mutation=F, recombination=CR,
              rng=rng, polish=False, init=init)
    if mode == "scipy":
        fun, kw["updating"] = cost, "immediate"
    elif mode == "scipy_vec":
        members = [0]  # scipy's nfev counts calls here, not members: count the members evaluated

        def fun(X):
            members[0] += X.shape[1]
            return cost_vec(X)
        kw["updating"], kw["vectorized"] = "deferred", True
    elif mode == "scipy_ccost":
        def fun(x):
            return fl.unit_vector_cost(x[:3], x[3:], p_t, p_t1)
        kw["updating"] = "immediate"
    else:
        raise ValueError(mode)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = differential_evolution(fun, bounds, **kw)
    nfev = members[0] if mode == "scipy_vec" else int(res.nfev)
    return time.perf_counter() - t0, float(res.fun), nfev, np.asarray(res.x)


SCIPY_MODES = ("scipy", "scipy_vec", "scipy_ccost")


def bench_case(n, NP, G, F, CR, strategy, reps, data_seed):
    p_t, p_t1, x_true = make_data(n, data_seed)
    lo = x_true - np.r_[[BOX_SIGMA] * 3, [BOX_RC_M] * 3]
    hi = x_true + np.r_[[BOX_SIGMA] * 3, [BOX_RC_M] * 3]
    costs = make_costs(p_t, p_t1)
    # The numpy cost is the flight cost (same data, same x):
    ref = fl.unit_vector_cost(x_true[:3], x_true[3:], p_t, p_t1)
    assert np.isclose(costs[0](x_true), ref, rtol=1e-9, atol=1e-18)
    assert np.isclose(costs[1](x_true[:, None])[0], ref, rtol=1e-9, atol=1e-18)
    run_flight(p_t, p_t1, lo, hi, NP, 2, F, CR, strategy, 0)  # first-call costs off the clock
    out = {"bench": "de_vs_scipy", "n_points": n, "NP": NP, "generations": G, "F": F, "CR": CR,
           "strategy": strategy, "reps": reps, "cost_at_truth": float(ref)}
    runners = {"flight": lambda s: run_flight(p_t, p_t1, lo, hi, NP, G, F, CR, strategy, s)}
    for m in SCIPY_MODES:
        runners[m] = (lambda mm: lambda s: run_scipy(mm, costs, p_t, p_t1, lo, hi, NP, G, F, CR, strategy, s))(m)
    rows = {k: [] for k in runners}
    for s in range(1, reps + 1):  # interleaved, so drifts of the shared machine hit all alike
        for k, fn in runners.items():
            rows[k].append(fn(s))
    for k, r in rows.items():
        t = np.array([a[0] for a in r])
        L = np.array([a[1] for a in r])
        out[k] = {"time_s": float(np.median(t)), "time_s_min": float(t.min()), "cost_median": float(np.median(L)),
                  "cost_min": float(L.min()), "cost_max": float(L.max()), "evaluations": int(r[0][2])}
    for m in SCIPY_MODES:
        out[f"speed_ratio_{m}"] = out[m]["time_s"] / out["flight"]["time_s"]
        out[f"cost_ratio_{m}"] = out[m]["cost_median"] / out["flight"]["cost_median"]
    return out


def machine() -> dict:
    return {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "cpu": platform.processor() or platform.machine(), "cores": os.cpu_count()}


def markdown(results) -> str:
    lines = ["| N pts | NP x G | strategy | flight ms | scipy ms (ratio) | scipy vec ms (ratio) | "
             "scipy+C++ cost ms (ratio) | L flight | L scipy | L scipy vec | L truth | evals (flight / scipy / vec) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        ms = {k: 1e3 * r[k]["time_s"] for k in ("flight",) + SCIPY_MODES}
        lines.append(
            f"| {r['n_points']} | {r['NP']} x {r['generations']} | {r['strategy']} | {ms['flight']:.2f} | "
            f"{ms['scipy']:.1f} ({r['speed_ratio_scipy']:.0f}x) | {ms['scipy_vec']:.1f} "
            f"({r['speed_ratio_scipy_vec']:.0f}x) | {ms['scipy_ccost']:.1f} ({r['speed_ratio_scipy_ccost']:.0f}x) | "
            f"{r['flight']['cost_median']:.3g} | {r['scipy']['cost_median']:.3g} | "
            f"{r['scipy_vec']['cost_median']:.3g} | {r['cost_at_truth']:.3g} | "
            f"{r['flight']['evaluations']} / {r['scipy']['evaluations']} / {r['scipy_vec']['evaluations']} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=11, help="calls per optimiser and case (median time)")
    ap.add_argument("--points", type=int, nargs="+", default=[5, 60])
    ap.add_argument("--configs", nargs="+", default=["20x40", "60x100"], help="NPxG pairs")
    ap.add_argument("--strategies", nargs="+", default=["rand1bin", "best1bin"])
    ap.add_argument("--F", type=float, default=0.7)
    ap.add_argument("--CR", type=float, default=0.9)
    ap.add_argument("--data-seed", type=int, default=2024)
    ap.add_argument("--tiny", action="store_true", help="smoke mode: 1 case per strategy, NP 12, G 5, 2 reps")
    ap.add_argument("--markdown", default=None, help="also write the markdown table to this file")
    a = ap.parse_args(argv)
    if a.tiny:
        a.reps, a.points, a.configs = 2, [5], ["12x5"]
    results = []
    info = machine()
    for n in a.points:
        for cfg in a.configs:
            NP, G = (int(v) for v in cfg.lower().split("x"))
            for strategy in a.strategies:
                r = bench_case(n, NP, G, a.F, a.CR, strategy, a.reps, a.data_seed + n)
                r["machine"] = info
                results.append(r)
                print(json.dumps(r), flush=True)
    md = markdown(results)
    print()
    print(md)
    if a.markdown:
        with open(a.markdown, "w") as fh:
            fh.write(md + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
