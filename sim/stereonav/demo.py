"""End-to-end demonstration of the flight stages that exist: pixels -> triangulation -> cost.

Landmarks on the debris cylinder (paper 000, Table 1) at a chosen range are projected into the
debris-approach stereo camera, corrupted with pixel noise, triangulated by the flight code in
floating and fixed point, and moved by a known motion increment; the unit-vector cost L
(eq 13) is evaluated at the truth and at a perturbed motion. The range-error spread is compared
with the first-order depth error Delta z = z^2 Delta delta / (f B) of paper 002 eq 3.
"""
from __future__ import annotations

import numpy as np

import stereonav.flight as f

F_PX, CX, CY, B_M, SIGMA_PX = 6909.0, 1024.0, 1024.0, 0.3, 0.1


def _cylinder_landmarks(n: int, rng: np.random.Generator, length=0.6, radius=0.115) -> np.ndarray:
    """Points on the side of a cylinder whose axis is body x."""
    x = rng.uniform(-length / 2, length / 2, n)
    a = rng.uniform(0, 2 * np.pi, n)
    return np.c_[x, radius * np.cos(a), radius * np.sin(a)]


def _project(p: np.ndarray):
    uL = CX + F_PX * p[:, 1] / p[:, 0]
    vL = CY + F_PX * p[:, 2] / p[:, 0]
    uR = CX + F_PX * (p[:, 1] - B_M) / p[:, 0]
    return np.c_[uL, vL], np.c_[uR, vL]


def run_demo(ranges_m=(80.0, 40.0, 20.0, 10.0, 5.0), n=60, trials=200, seed=1) -> list[dict]:
    rng = np.random.default_rng(seed)
    cam = f.StereoCamera(F_PX, CX, CY, B_M)
    rows = []
    for rng_m in ranges_m:
        errs, errs_fixed = [], []
        for _ in range(trials):
            p = np.array([rng_m, 0.25 * rng_m, 0.06 * rng_m]) + _cylinder_landmarks(n, rng)
            uvl, uvr = _project(p)
            uvl = uvl + rng.normal(0, SIGMA_PX, uvl.shape)
            uvr = np.c_[uvr[:, 0] + rng.normal(0, SIGMA_PX, n), uvl[:, 1]]
            pts, st = f.triangulate(cam, uvl, uvr)
            ptq, stq = f.triangulate_fixed(cam, uvl, uvr)
            good = (st == 0) & (stq == 0)
            errs.append(pts[good, 0] - p[good, 0])
            errs_fixed.append(ptq[good, 0] - pts[good, 0])
        e = np.concatenate(errs)
        ef = np.concatenate(errs_fixed)
        analytic = rng_m ** 2 * np.sqrt(2) * SIGMA_PX / (F_PX * B_M)  # disparity noise sqrt(2) sigma
        # The motion model p_{t+1} = A(sigma)(p_t - r_c) and the cost L of eq 13 at and off truth.
        sigma = np.array([0.0, 0.0175, 0.0175]) / 4 * 0.1  # ~0.57 deg/s over 0.1 s, about y and z
        r_c = np.array([0.041, 0.001, 0.002])
        p1 = (p - r_c) @ f.mrp_to_dcm(sigma).T
        L_true = f.unit_vector_cost(sigma, r_c, p, p1)
        L_off = f.unit_vector_cost(sigma + [1e-4, 0, 0], r_c, p, p1)
        rows.append(dict(range_m=rng_m, depth_rms_m=float(np.sqrt(np.mean(e ** 2))),
                         depth_analytic_m=float(analytic), fixed_vs_float_max_m=float(np.abs(ef).max()),
                         L_truth=float(L_true), L_perturbed=float(L_off)))
    return rows


def main() -> int:
    rows = run_demo()
    print("stereonav demo: debris camera f = 6909 px, B = 0.3 m, sigma = 0.1 px, 60 landmarks")
    print(f"{'range [m]':>10} {'depth RMS [m]':>14} {'z^2 dd/(fB) [m]':>16} {'fixed-float [m]':>16} "
          f"{'L(truth)':>10} {'L(+1e-4)':>10}")
    for r in rows:
        print(f"{r['range_m']:10.1f} {r['depth_rms_m']:14.4f} {r['depth_analytic_m']:16.4f} "
              f"{r['fixed_vs_float_max_m']:16.2e} {r['L_truth']:10.1e} {r['L_perturbed']:10.1e}")
    return 0
