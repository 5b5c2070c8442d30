"""Which corner detector for the front-end: Shi-Tomasi (GFTT), Harris, FAST and ORB measured on
rendered debris-approach frames with known texture-corner projections (docs/frontend.md).

For each range, one rendered left image (image-mode window, 0.7 px blur, 2 DN noise); each
detector keeps its strongest ``--max`` points in the target ROI, all refined by cornerSubPix
(7x7). Reported: detections, the fraction within 1 px of a true corner projection (precision),
the fraction of the visible true corners found (recall), the median error of those found [px],
and the detection time (cv2, one thread, min of 5 runs) [ms].

    .venv/bin/python tools/bench/bench_detectors.py [--max 200]
"""
from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np


def detectors(maxn):
    fast = cv2.FastFeatureDetector_create(threshold=20, nonmaxSuppression=True)
    orb = cv2.ORB_create(nfeatures=maxn, scaleFactor=1.2, nlevels=1, edgeThreshold=8, patchSize=15)

    def kp_pts(kps):
        kps = sorted(kps, key=lambda k: -k.response)[:maxn]
        return np.array([k.pt for k in kps], np.float32).reshape(-1, 2)

    return {
        "GFTT (Shi-Tomasi)": lambda im: (lambda c: np.zeros((0, 2), np.float32) if c is None else c.reshape(-1, 2))(
            cv2.goodFeaturesToTrack(im, maxn, 0.05, 4, blockSize=5)),
        "Harris": lambda im: (lambda c: np.zeros((0, 2), np.float32) if c is None else c.reshape(-1, 2))(
            cv2.goodFeaturesToTrack(im, maxn, 0.05, 4, blockSize=5, useHarrisDetector=True, k=0.04)),
        "FAST-9 (t=20)": lambda im: kp_pts(fast.detect(im)),
        "ORB (1 level)": lambda im: kp_pts(orb.detect(im)),
    }


def main(argv=None):
    from stereonav.frontend_study import render_sequence
    from stereonav.sim.scenario import load_preset

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max", type=int, default=200)
    a = ap.parse_args(argv)
    cv2.setNumThreads(1)
    base = load_preset("debris-approach")
    r0 = np.asarray(base["relative"]["r0_m"], float)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, 0.01)
    rows = []
    for rng_m in (80.0, 50.0, 30.0, 15.0):
        p = load_preset("debris-approach", {"relative.r0_m": list(map(float, r0 / np.linalg.norm(r0) * rng_m))})
        _, _, _, fr = render_sequence(p, 3, 2)
        left, _, origin, info = fr[0]
        true = info.uvL[info.visible_L] - np.asarray(origin, float)
        for name, det in detectors(a.max).items():
            ts = []
            for _ in range(5):
                t0 = time.perf_counter()
                pts = det(left)
                ts.append(time.perf_counter() - t0)
            if len(pts):
                q = pts.reshape(-1, 1, 2).copy()
                cv2.cornerSubPix(left, q, (3, 3), (-1, -1), crit)
                pts = q.reshape(-1, 2).astype(float)
            d = np.linalg.norm(pts[:, None] - true[None], axis=2) if len(pts) and len(true) else np.zeros((len(pts), 0))
            near = d.min(axis=1) <= 1.0 if d.size else np.zeros(len(pts), bool)
            found = d.min(axis=0) <= 1.0 if d.size else np.zeros(len(true), bool)
            row = {"range_m": rng_m, "detector": name, "detections": int(len(pts)),
                   "precision": float(near.mean()) if len(pts) else 0.0,
                   "recall": float(found.mean()) if len(true) else 0.0, "true_corners": int(len(true)),
                   "median_err_px": float(np.median(d.min(axis=1)[near])) if near.any() else float("nan"),
                   "ms": 1e3 * min(ts)}
            print(json.dumps(row), flush=True)
            rows.append(row)
    print("| range [m] | detector | detections | precision (<= 1 px of a true corner) | recall of visible corners "
          "| median error [px] | detect ms |\n|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['range_m']:g} | {r['detector']} | {r['detections']} | {r['precision']:.2f} | {r['recall']:.2f} "
              f"(of {r['true_corners']}) | {r['median_err_px']:.3f} | {r['ms']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
