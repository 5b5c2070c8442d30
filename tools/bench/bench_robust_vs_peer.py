#!/usr/bin/env python3
"""The robust frame-pair estimator against robust rigid-motion estimators of well-kept libraries.

Same data for all, in one run: stereo frame pairs of a tumbling cylinder-like target (60 landmarks
on the camera-facing surface of a 0.6 m x 0.115 m-radius cylinder), centred at range x_c =
10 / 20 / 40 m along the boresight (centre x_c (1, 0.25, 0.0625), as the debris cloud of
(20, 5, 1.25) m), tumbling at omega = (0, 4, 4) deg/s in the body frame over dt = 0.1 s (0.57 deg
per pair) and drifting by (-0.041, -0.001, -0.002) m. Camera: StereoCamera(6909 px, 0, 0, 0.3 m);
i.i.d. 0.1 px noise on u_L, v_L, u_R, v_R. Outliers replace (1 - w) of the 60 rows (w = 0.75 and
0.5), half of them (rounded up) wrong temporal correspondences (the t+1 rows of those landmarks
cyclically shifted among them), the rest wrong stereo matches (u_R at t or at t+1 moved so that the
disparity is off by 10-50 %, either sign).

Estimators (rows of the table):
  * ``stereonav_fast``, ``stereonav_paper``: stereonav.flight.MotionEstimator on the pixels
    (method "fast" / "paper", use_previous_as_prior=False, every other setting at its default).
  * ``cv2_affine_svd``: OpenCV cv2.estimateAffine3D (RANSAC, confidence 0.999) on the triangulated
    3-D point pairs. It estimates an affine map p' = M p + b: R is the nearest rotation to M (SVD,
    det +1) and t = mean(q) - R mean(p) over its inliers (keeping b with the projected R would
    leave an error (M - R) mean(p) at 20 m range).
  * ``cv2_affine_umeyama``: the same RANSAC inlier set, then OpenCV's rigid least squares
    (cv2.estimateAffine3D(src, dst, force_rotation=True), Umeyama) on those inliers; t re-fitted
    from the centroids with unit scale.
  * ``open3d_ransac``: Open3D registration_ransac_based_on_correspondence (point-to-point, 3-point
    samples, RANSACConvergenceCriteria(1000, 0.999): Open3D's default cap of 100000 iterations cost
    ~20 ms a pair for no accuracy gain) on the same pairs, as returned.
  * ``open3d_ransac_refit``: the same, then Open3D's TransformationEstimationPointToPoint on its
    inlier correspondence set.
  * ``ref_kabsch_true_inliers``: a reference, not a peer: Kabsch on the true inliers (an oracle
    that knows the outliers; the best a 3-D Euclidean fit can do, DESIGN.md section 5.4).

Each peer's rigid motion p' = R p + t is converted to the project's form A = R, r_c = -R^T t.
Peer thresholds are 3-D distances scaled with range: thr = k * sigma_x(x_c), sigma_x = x_c^2
sqrt(2) sigma_px / (f B) the depth noise of one triangulated point. k is tuned per peer on separate
seeds (grid K_GRID; minimises the mean over the (range, w) cells of log RMS rotation error, a
failure counted as 5 deg) and reported.

Scores per (range, w, estimator): RMS and median rotation error (principal angle of
A_est A_true^T) [deg], RMS and median |r_c error| [m], failure rate (no estimate returned, i.e.
status != OK / RANSAC found nothing), median wall time per pair (the peers' time includes the two
flight triangulations and the conversion, so every row goes from pixels to a motion). Errors are
over the pairs that returned an estimate. One JSON line per cell and estimator, then a markdown table.

Threads: OMP_NUM_THREADS=1 by default (so Open3D runs on one core, like the flight code) and
cv2.setNumThreads(1); --threads N to change.

    .venv/bin/python tools/bench/bench_robust_vs_peer.py [--pairs 100] [--tune-pairs 20] [--tiny]
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time


def _threads_from_argv(argv) -> int:
    for i, a in enumerate(argv):
        if a == "--threads" and i + 1 < len(argv):
            return int(argv[i + 1])
        if a.startswith("--threads="):
            return int(a.split("=", 1)[1])
    return 1


_THREADS = _threads_from_argv(sys.argv[1:])
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, str(_THREADS))

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import stereonav.flight as fl  # noqa: E402

try:
    import cv2  # noqa: E402
except ImportError:  # pragma: no cover
    cv2 = None
try:
    import open3d as o3d  # noqa: E402
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
except ImportError:  # pragma: no cover
    o3d = None

FOCAL_PX = 6909.0  # [px]
BASELINE_M = 0.3  # [m]
PIXEL_SIGMA_PX = 0.1  # [px]
N_LANDMARKS = 60
CYL_LENGTH_M = 0.6  # [m]
CYL_RADIUS_M = 0.115  # [m]
OMEGA_B_DEG_S = np.array([0.0, 4.0, 4.0])  # [deg/s] body rate
DT_S = 0.1  # [s]
DRIFT_M = np.array([-0.041, -0.001, -0.002])  # [m] centre drift over dt
CENTRE_DIR = np.array([1.0, 0.25, 0.0625])  # centre = x_c * CENTRE_DIR
RANGES_M = (10.0, 20.0, 40.0)
INLIER_RATIOS = (0.75, 0.5)
K_GRID = (0.05, 0.1, 0.15, 0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
FAIL_DEG = 5.0  # [deg] a failure's rotation error in the tuning score
TUNE_SEED_OFFSET = 1_000_000
# Open3D's default cap is 100000 iterations; with it a pair took ~20 ms at no accuracy gain on the
# tuning seeds over a cap of 1000, OpenCV's own RANSAC cap, which is used here (--o3d-max-iteration).
O3D_MAX_ITERATION = 1000


# --------------------------------------------------------------------------- data
def _cylinder_points(rng, n):
    """n points on the surface (mantle and caps, area-weighted) of the body-frame cylinder, normals."""
    a_mantle = 2 * np.pi * CYL_RADIUS_M * CYL_LENGTH_M
    a_caps = 2 * np.pi * CYL_RADIUS_M**2
    on_mantle = rng.uniform(size=n) < a_mantle / (a_mantle + a_caps)
    phi = rng.uniform(0, 2 * np.pi, n)
    x = rng.uniform(-CYL_LENGTH_M / 2, CYL_LENGTH_M / 2, n)
    rho = CYL_RADIUS_M * np.sqrt(rng.uniform(size=n))
    sgn = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0)
    pts = np.where(on_mantle[:, None],
                   np.c_[x, CYL_RADIUS_M * np.cos(phi), CYL_RADIUS_M * np.sin(phi)],
                   np.c_[sgn * CYL_LENGTH_M / 2, rho * np.cos(phi), rho * np.sin(phi)])
    nrm = np.where(on_mantle[:, None], np.c_[np.zeros(n), np.cos(phi), np.sin(phi)],
                   np.c_[sgn, np.zeros(n), np.zeros(n)])
    return pts, nrm


def _pixels(P, rng):
    uL = FOCAL_PX * P[:, 1:] / P[:, :1]
    uR = np.c_[FOCAL_PX * (P[:, 1] - BASELINE_M) / P[:, 0], uL[:, 1]]
    return (uL + rng.normal(0.0, PIXEL_SIGMA_PX, uL.shape), uR + rng.normal(0.0, PIXEL_SIGMA_PX, uR.shape))


def make_pair(range_m: float, w: float, seed: int) -> dict:
    """One frame pair: pixels (N,2) x 4, true A, r_c, sigma and the true inlier mask."""
    rng = np.random.default_rng(seed)
    c0 = range_m * CENTRE_DIR
    R_CB = Rotation.random(random_state=rng).as_matrix()  # body -> camera (active) at t
    dR = Rotation.from_rotvec(R_CB @ np.radians(OMEGA_B_DEG_S) * DT_S).as_matrix()  # in the camera frame
    c1 = c0 + DRIFT_M
    # Landmarks facing the camera at t and t+1.
    keep_b = np.empty((0, 3))
    while len(keep_b) < N_LANDMARKS:
        b, nb = _cylinder_points(rng, 4 * N_LANDMARKS)
        p0, p1 = c0 + b @ R_CB.T, c1 + b @ (dR @ R_CB).T
        n0, n1 = nb @ R_CB.T, nb @ (dR @ R_CB).T
        vis = (np.einsum("ij,ij->i", n0, p0) < 0) & (np.einsum("ij,ij->i", n1, p1) < 0)
        keep_b = np.vstack([keep_b, b[vis]])
    b = keep_b[:N_LANDMARKS]
    P0 = c0 + b @ R_CB.T
    P1 = c1 + (P0 - c0) @ dR.T  # = dR P0 + (c1 - dR c0)
    A = dR
    r_c = c0 - dR.T @ c1  # p1 = A (p0 - r_c)
    uL0, uR0 = _pixels(P0, rng)
    uL1, uR1 = _pixels(P1, rng)
    # Outliers: (1 - w) N rows, ceil(half) temporal (cyclic shift of their t+1 rows), rest stereo.
    n_out = int(round((1.0 - w) * N_LANDMARKS))
    rows = rng.permutation(N_LANDMARKS)[:n_out]
    n_temp = (n_out + 1) // 2
    if n_temp == 1:
        n_temp = 2 if n_out >= 2 else 0
    temp, stereo = rows[:n_temp], rows[n_temp:]
    if n_temp:
        shifted = np.roll(temp, 1)
        uL1[temp], uR1[temp] = uL1[shifted].copy(), uR1[shifted].copy()
    for i in stereo:
        uL, uR = (uL0, uR0) if rng.uniform() < 0.5 else (uL1, uR1)
        disp = uL[i, 0] - uR[i, 0]
        s = rng.uniform(0.1, 0.5) * (1.0 if rng.uniform() < 0.5 else -1.0)
        uR[i, 0] = uL[i, 0] - disp * (1.0 + s)
    inl = np.ones(N_LANDMARKS, bool)
    inl[rows] = False
    return {"uvL_t": uL0, "uvR_t": uR0, "uvL_t1": uL1, "uvR_t1": uR1, "A": A, "r_c": r_c,
            "sigma": fl.dcm_to_mrp(A), "inliers": inl, "range_m": range_m}


def depth_sigma_m(range_m: float) -> float:
    """[m] depth noise of one triangulated point at range x (disparity noise sqrt(2) sigma_px)."""
    return range_m**2 * np.sqrt(2.0) * PIXEL_SIGMA_PX / (FOCAL_PX * BASELINE_M)


# --------------------------------------------------------------------------- estimators
CAMERA = fl.StereoCamera(FOCAL_PX, 0.0, 0.0, BASELINE_M)


def _triangulated(pair):
    p, s0 = fl.triangulate(CAMERA, pair["uvL_t"], pair["uvR_t"])
    q, s1 = fl.triangulate(CAMERA, pair["uvL_t1"], pair["uvR_t1"])
    ok = (s0 == 0) & (s1 == 0)
    return np.ascontiguousarray(p[ok]), np.ascontiguousarray(q[ok])


def _nearest_rotation(M):
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


def _kabsch(p, q):
    mp, mq = p.mean(0), q.mean(0)
    R = _nearest_rotation((q - mq).T @ (p - mp))
    return R, mq - R @ mp


def _to_project(R, t):
    return R, -R.T @ t


class StereonavEstimator:
    def __init__(self, method: str, seed: int = 1):
        self.est = fl.MotionEstimator(CAMERA, fl.EstimatorConfig(method=method, use_previous_as_prior=False,
                                                                 seed=seed))

    def __call__(self, pair):
        r = self.est.estimate(pair["uvL_t"], pair["uvR_t"], pair["uvL_t1"], pair["uvR_t1"])
        if r.status != fl.Status.OK:
            return None
        return fl.mrp_to_dcm(np.asarray(r.sigma)), np.asarray(r.r_c)


class Cv2Affine:
    def __init__(self, k: float, umeyama: bool):
        self.k, self.umeyama = k, umeyama

    def __call__(self, pair):
        p, q = _triangulated(pair)
        if len(p) < 4:
            return None
        ok, M, inl = cv2.estimateAffine3D(p, q, ransacThreshold=self.k * depth_sigma_m(pair["range_m"]),
                                          confidence=0.999)
        if not ok or M is None or inl is None:
            return None
        m = inl.ravel().astype(bool)
        if m.sum() < 3:
            return None
        if self.umeyama:
            T, _scale = cv2.estimateAffine3D(p[m], q[m], force_rotation=True)
            if T is None or not np.all(np.isfinite(T)):
                return None
            R = _nearest_rotation(T[:, :3])  # strips Umeyama's scale (R itself does not depend on it)
        else:
            R = _nearest_rotation(M[:, :3])
        t = q[m].mean(0) - R @ p[m].mean(0)
        return _to_project(R, t)


class Open3dRansac:
    def __init__(self, k: float, refit: bool):
        self.k, self.refit = k, refit
        self.est = o3d.pipelines.registration.TransformationEstimationPointToPoint(False)
        self.crit = o3d.pipelines.registration.RANSACConvergenceCriteria(O3D_MAX_ITERATION, 0.999)

    def __call__(self, pair):
        reg = o3d.pipelines.registration
        p, q = _triangulated(pair)
        if len(p) < 3:
            return None
        src = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
        dst = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(q))
        idx = np.repeat(np.arange(len(p), dtype=np.int32)[:, None], 2, axis=1)
        corres = o3d.utility.Vector2iVector(idx)
        res = reg.registration_ransac_based_on_correspondence(
            src, dst, corres, self.k * depth_sigma_m(pair["range_m"]), self.est, 3, [], self.crit)
        inl = np.asarray(res.correspondence_set)
        if res.fitness <= 0.0 or len(inl) < 3:
            return None
        T = np.asarray(res.transformation)
        if self.refit:
            T = self.est.compute_transformation(src, dst, o3d.utility.Vector2iVector(inl))
            T = np.asarray(T)
        return _to_project(T[:3, :3], T[:3, 3])


def oracle_kabsch(pair):
    p, s0 = fl.triangulate(CAMERA, pair["uvL_t"], pair["uvR_t"])
    q, s1 = fl.triangulate(CAMERA, pair["uvL_t1"], pair["uvR_t1"])
    m = pair["inliers"] & (s0 == 0) & (s1 == 0)
    return _to_project(*_kabsch(p[m], q[m]))


PEERS = {}  # name -> factory(k) (only the libraries that imported)
if cv2 is not None:
    PEERS["cv2_affine_svd"] = lambda k: Cv2Affine(k, umeyama=False)
    PEERS["cv2_affine_umeyama"] = lambda k: Cv2Affine(k, umeyama=True)
if o3d is not None:
    PEERS["open3d_ransac"] = lambda k: Open3dRansac(k, refit=False)
    PEERS["open3d_ransac_refit"] = lambda k: Open3dRansac(k, refit=True)


# --------------------------------------------------------------------------- scoring
def errors(est, pair):
    if est is None:
        return None
    A, r_c = est
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(r_c))):
        return None
    c = np.clip((np.trace(A @ pair["A"].T) - 1.0) / 2.0, -1.0, 1.0)
    return np.degrees(np.arccos(c)), float(np.linalg.norm(r_c - pair["r_c"]))


def run_cell(estimators: dict, pairs) -> dict:
    """Scores of every estimator on the same pairs; the estimators take turns pair by pair, so
    drifts of the shared machine's speed hit all of them alike."""
    acc = {name: ([], [], [], 0) for name in estimators}
    for pair in pairs:
        for name, est in estimators.items():
            rot, rc, times, fails = acc[name]
            t0 = time.perf_counter()
            res = est(pair)
            times.append(time.perf_counter() - t0)
            e = errors(res, pair)
            if e is None:
                acc[name] = (rot, rc, times, fails + 1)
            else:
                rot.append(e[0])
                rc.append(e[1])
    nan = float("nan")
    out = {}
    for name, (rot, rc, times, fails) in acc.items():
        rot, rc = np.array(rot), np.array(rc)
        out[name] = {"pairs": len(pairs), "failures": fails, "failure_rate": fails / len(pairs),
                     "rot_rms_deg": float(np.sqrt(np.mean(rot**2))) if rot.size else nan,
                     "rot_median_deg": float(np.median(rot)) if rot.size else nan,
                     "rot_p95_deg": float(np.percentile(rot, 95)) if rot.size else nan,
                     "rc_rms_m": float(np.sqrt(np.mean(rc**2))) if rc.size else nan,
                     "rc_median_m": float(np.median(rc)) if rc.size else nan,
                     "time_median_ms": 1e3 * float(np.median(times))}
    return out


def tune(name, factory, cells, grid):
    """k of the grid minimising the mean over cells of log RMS rotation error (failures: FAIL_DEG)."""
    scores = {}
    for k in grid:
        est = factory(k)
        s = []
        for pairs in cells.values():
            errs = []
            for pair in pairs:
                e = errors(est(pair), pair)
                errs.append(FAIL_DEG if e is None else e[0])
            s.append(np.log(np.sqrt(np.mean(np.square(errs)))))
        scores[k] = float(np.mean(s))
    best = min(scores, key=scores.get)
    return best, scores


def markdown(rows) -> str:
    lines = ["| range m | w | estimator | rot RMS deg | rot median deg | r_c RMS m | r_c median m | fail % | "
             "median ms/pair |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['range_m']:.0f} | {r['w']} | {r['estimator']}"
                     f"{' (k=%g)' % r['k'] if r.get('k') is not None else ''} | {r['rot_rms_deg']:.4f} | "
                     f"{r['rot_median_deg']:.4f} | {r['rc_rms_m']:.4f} | {r['rc_median_m']:.4f} | "
                     f"{100 * r['failure_rate']:.1f} | {r['time_median_ms']:.3f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    global O3D_MAX_ITERATION
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--pairs", type=int, default=100, help="frame pairs per (range, w) cell")
    ap.add_argument("--tune-pairs", type=int, default=20, help="pairs per cell on the tuning seeds")
    ap.add_argument("--ranges", type=float, nargs="+", default=list(RANGES_M))
    ap.add_argument("--w", type=float, nargs="+", default=list(INLIER_RATIOS))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1, help="OMP threads (read before the imports)")
    ap.add_argument("--o3d-max-iteration", type=int, default=O3D_MAX_ITERATION)
    ap.add_argument("--estimators", nargs="+", default=None,
                    help="run only these (e.g. stereonav_fast open3d_ransac); default all")
    ap.add_argument("--tiny", action="store_true", help="smoke mode: one range, one w, 3 pairs, grid (2, 4)")
    ap.add_argument("--markdown", default=None, help="also write the markdown table to this file")
    a = ap.parse_args(argv)
    grid = K_GRID
    O3D_MAX_ITERATION = a.o3d_max_iteration
    if a.tiny:
        a.pairs, a.tune_pairs, a.ranges, a.w, grid = 3, 2, [20.0], [0.75], (2.0, 4.0)
    if cv2 is not None:
        cv2.setNumThreads(a.threads)
        cv2.setRNGSeed(a.seed)
    if o3d is not None:
        o3d.utility.random.seed(a.seed)  # Open3D's RANSAC draws from its own global generator
    cells = [(R, w) for R in a.ranges for w in a.w]

    def pairs_of(R, w, n, base):
        return [make_pair(R, w, base + 100_000 * ci + j) for ci, (RR, ww) in enumerate(cells)
                if (RR, ww) == (R, w) for j in range(n)]

    tune_cells = {c: pairs_of(*c, a.tune_pairs, a.seed + TUNE_SEED_OFFSET) for c in cells}
    eval_cells = {c: pairs_of(*c, a.pairs, a.seed) for c in cells}
    info = {"python": platform.python_version(), "numpy": np.__version__, "threads": a.threads,
            "o3d_max_iteration": O3D_MAX_ITERATION,
            "cv2": getattr(cv2, "__version__", None), "open3d": getattr(o3d, "__version__", None),
            "cores": os.cpu_count()}
    wanted = (lambda n: True) if a.estimators is None else (lambda n: n in a.estimators)
    peers = {n: f for n, f in PEERS.items() if wanted(n)}
    tuned = {}
    for name, factory in peers.items():
        k, scores = tune(name, factory, tune_cells, grid)
        tuned[name] = k
        print(json.dumps({"bench": "robust_vs_peer_tuning", "estimator": name, "k": k,
                          "scores": {str(kk): v for kk, v in scores.items()}}), flush=True)
    if cv2 is None:
        print(json.dumps({"bench": "robust_vs_peer_note", "note": "cv2 not importable: OpenCV peers skipped"}))
    if o3d is None:
        print(json.dumps({"bench": "robust_vs_peer_note", "note": "open3d not importable: Open3D peers skipped"}))
    estimators = {"stereonav_fast": (StereonavEstimator("fast", a.seed), None),
                  "stereonav_paper": (StereonavEstimator("paper", a.seed), None)}
    for name, factory in peers.items():
        estimators[name] = (factory(tuned[name]), tuned[name])
    estimators["ref_kabsch_true_inliers"] = (oracle_kabsch, None)
    estimators = {n: e for n, e in estimators.items() if wanted(n)}
    warm = make_pair(20.0, 0.75, 999_999)
    for est, _ in estimators.values():  # first-call costs off the clock
        est(warm)
    rows = []
    for (R, w), pairs in eval_cells.items():
        scores = run_cell({name: est for name, (est, _) in estimators.items()}, pairs)
        for name, (est, k) in estimators.items():
            r = {"bench": "robust_vs_peer", "range_m": R, "w": w, "estimator": name, "k": k,
                 "threshold_m": None if k is None else k * depth_sigma_m(R)}
            r.update(scores[name])
            r["machine"] = info
            rows.append(r)
            print(json.dumps(r), flush=True)
    md = markdown(rows)
    print()
    print(md)
    if a.markdown:
        with open(a.markdown, "w") as fh:
            fh.write(md + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
