"""The peer of the flight front-end: the same pipeline assembled from plain ``cv2`` calls (pip's
opencv-python-headless), for ``bench_frontend_vs_cv2.py``.

Same detector and matcher family, same settings as ``stereonav.flight.FrontEndConfig()``:
ROI = bounding box of pixels > 12 DN (every 2nd pixel) + 8 px; ``cv2.goodFeaturesToTrack``
(Shi-Tomasi, quality 0.05, spacing 4 px, block 5) + ``cv2.cornerSubPix`` (7x7); stereo:
``cv2.matchTemplate(TM_CCOEFF_NORMED)`` of the 11x11 patch along the row over the disparity window,
NCC >= 0.8, uniqueness (1 - best) <= 0.8 (1 - second best beyond +-1 px), parabolic peak,
left-right check by ``matchTemplate`` back along the row (1 px), ``cornerSubPix`` in the right
image (moves <= 1 px); temporal: ``cv2.calcOpticalFlowPyrLK`` (11x11, 3 levels; on images: the Python API
cannot pass prebuilt pyramids) forward and backward for left and right, round trip <= 0.5 px, rows within
1.5 px, positive disparity.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import cv2
import numpy as np

_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, 0.01)
_KLT = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, 0.01)


class Cv2FrontEnd:
    def __init__(self, focal_px, baseline_m, min_range_m=10.0, max_range_m=150.0, max_features=200):
        fb = focal_px * baseline_m
        self.d_min = max(1, int(math.floor(fb / max_range_m)) - 2)
        self.d_max = int(math.ceil(fb / min_range_m)) + 2
        self.max_features = max_features
        self.h = 5
        self.win = (11, 11)
        self.levels = 3
        self.prev = None

    def reset(self):
        self.prev = None

    def _roi(self, img):
        ys, xs = np.nonzero(img[::2, ::2] > 12)
        if xs.size == 0:
            return None
        m = 9
        u0, v0 = max(0, 2 * xs.min() - m), max(0, 2 * ys.min() - m)
        u1, v1 = min(img.shape[1], 2 * xs.max() + m + 1), min(img.shape[0], 2 * ys.max() + m + 1)
        return u0, v0, u1 - u0, v1 - v0

    def _row_match(self, src, dst, u, v, sign):
        h = self.h
        H, W = src.shape
        if u - h < 0 or u + h >= W or v - h < 0 or v + h >= H:
            return None
        # candidate columns c = u - sign * d, d in [d_min, d_max], patch inside dst
        cs = u - sign * np.array([self.d_min, self.d_max])
        c_lo, c_hi = max(int(cs.min()), h), min(int(cs.max()), W - 1 - h)
        if c_hi - c_lo < 2:
            return None
        tmpl = src[v - h:v + h + 1, u - h:u + h + 1]
        if tmpl.std() < 2.0:
            return None
        strip = dst[v - h:v + h + 1, c_lo - h:c_hi + h + 1]
        ncc = cv2.matchTemplate(strip, tmpl, cv2.TM_CCOEFF_NORMED)[0]
        j = int(np.argmax(ncc))
        best = ncc[j]
        rest = np.concatenate([ncc[:max(j - 1, 0)], ncc[j + 2:]])
        second = rest.max() if rest.size else -1.0
        if best < 0.8 or (1 - best) > 0.8 * (1 - second):
            return None
        off = 0.0
        if 0 < j < ncc.size - 1:
            den = ncc[j - 1] - 2 * ncc[j] + ncc[j + 1]
            if den < 0:
                off = float(np.clip(0.5 * (ncc[j - 1] - ncc[j + 1]) / den, -0.5, 0.5))
        return c_lo + j + off

    def _stereo(self, left, right, pts):
        outL, outR = [], []
        for u, v in pts:
            ui, vi = int(round(u)), int(round(v))
            uR = self._row_match(left, right, ui, vi, +1)
            if uR is None:
                continue
            rr = int(round(uR))
            back = self._row_match(right, left, rr, vi, -1)
            if back is None or abs(back - (ui + (rr - uR))) > 1.0:
                continue
            outL.append((u, v))
            outR.append((uR + (u - ui), v))
        if not outL:
            return np.zeros((0, 2), np.float32), np.zeros((0, 2), np.float32)
        L = np.asarray(outL, np.float32)
        R0 = np.asarray(outR, np.float32)
        R = R0.reshape(-1, 1, 2).copy()
        cv2.cornerSubPix(right, R, (3, 3), (-1, -1), _SUBPIX)
        R = R.reshape(-1, 2)
        keep = (np.sum((R - R0) ** 2, axis=1) <= 1.0) & (L[:, 0] - R[:, 0] > 0.5)
        R[:, 1] = L[:, 1]
        return L[keep], R[keep]

    def process(self, left, right, origin=(0.0, 0.0)):
        empty = np.zeros((0, 2))
        res = SimpleNamespace(status="ok", count=0, uvL_t=empty, uvR_t=empty, uvL_t1=empty, uvR_t1=empty,
                              features_left=empty, features_right=empty)
        roi = self._roi(left)
        pts = None
        if roi is not None:
            u0, v0, w, h = roi
            c = cv2.goodFeaturesToTrack(left[v0:v0 + h, u0:u0 + w], maxCorners=self.max_features, qualityLevel=0.05,
                                        minDistance=4, blockSize=5)
            if c is not None:
                pts = c.reshape(-1, 1, 2) + np.array([u0, v0], np.float32)
                cv2.cornerSubPix(left, pts, (3, 3), (-1, -1), _SUBPIX)
                pts = pts.reshape(-1, 2)
        L, R = self._stereo(left, right, pts) if pts is not None else (np.zeros((0, 2)),) * 2
        if len(L) < 8:
            self.prev = None
            res.status = "too_few_points"
            return res
        # cv2's Python API takes images, not pyramids, in calcOpticalFlowPyrLK (its InputArray
        # cannot be a list), so each call builds the two pyramids it needs itself.
        pyrL, pyrR = left, right
        o = np.asarray(origin, np.float64)
        if self.prev is not None:
            pL, pR, ppyrL, ppyrR, po = self.prev
            shift = (po - o).astype(np.float32)
            tracks = []
            good = np.ones(len(pL), bool)
            for p0, pp, cp in ((pL, ppyrL, pyrL), (pR, ppyrR, pyrR)):
                p0r = p0.reshape(-1, 1, 2)
                p1, st1, _ = cv2.calcOpticalFlowPyrLK(pp, cp, p0r, p0r + shift, winSize=self.win, maxLevel=self.levels,
                                                      criteria=_KLT, flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
                pb, st2, _ = cv2.calcOpticalFlowPyrLK(cp, pp, p1, p0r.copy(), winSize=self.win, maxLevel=self.levels,
                                                      criteria=_KLT, flags=cv2.OPTFLOW_USE_INITIAL_FLOW)
                good &= st1.ravel().astype(bool) & st2.ravel().astype(bool)
                good &= np.sum((pb.reshape(-1, 2) - p0) ** 2, axis=1) <= 0.25
                tracks.append(p1.reshape(-1, 2))
            tL, tR = tracks
            good &= (np.abs(tL[:, 1] - tR[:, 1]) <= 1.5) & (tL[:, 0] - tR[:, 0] > 0.5)
            if good.sum() >= 8:
                res.uvL_t = pL[good] + po
                res.uvR_t = np.stack([pR[good, 0], pL[good, 1]], 1) + po
                res.uvL_t1 = tL[good] + o
                res.uvR_t1 = np.stack([tR[good, 0], tL[good, 1]], 1) + o
                res.count = int(good.sum())
            else:
                res.status = "too_few_points"
        res.features_left, res.features_right = L + o, R + o
        self.prev = (L, R, pyrL, pyrR, o)
        return res
