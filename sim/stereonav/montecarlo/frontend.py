"""Image mode of the campaigns: rendered stereo frames through an OpenCV feature front-end.

The flight image front-end (``flight/vision``, ``stereonav_vision``) is not bound to Python yet,
so image mode uses this reference front-end, written with the same OpenCV primitives a flight
front-end would use. For every frame pair (k, k + s):

1. **Render** both frames with ``stereonav.sim.render.render_stereo`` (textured target, Lambert
   shading, 0.7 px optics blur, 2 DN read noise) in one shared region of interest, the union of
   the two frames' auto ROIs (so that pixel coordinates are the same sensor pixels in both).
   A frame whose ROI would exceed the preset's ``camera.roi_width_px`` x ``roi_height_px``
   window (the target far off axis, where the 170° pinhole stretches it) or that has the target
   behind the camera yields no rows.
2. **Detect** corners in the left image at t (``cv2.goodFeaturesToTrack`` + ``cornerSubPix``).
3. **Stereo-match** each along its row in the right image (rectified pair): normalised
   cross-correlation of an 11 x 11 patch over positive disparities, parabolic sub-pixel peak,
   ``cornerSubPix`` refinement, accepted if NCC > 0.8.
4. **Track** left and right points to t + s with pyramidal Lucas–Kanade
   (``cv2.calcOpticalFlowPyrLK``), refine with ``cornerSubPix``; a row survives if both tracks
   converge and the tracked left/right points stay on one row (|Δv| < 1.5 px) with positive
   disparity. Nothing else is filtered: remaining wrong matches are the estimator's outliers.
5. **Truth** of each row: the left detection at t is back-projected onto the true target surface
   (ray cast, ``shape.first_hit``); that body point is projected with the true poses into the
   right image at t and both images at t + s. The row is a true correspondence if the three
   measured positions are within 1.5 px of those predictions (a feature need not be a texture
   corner: at 80 m the 1.5 cm texture cells are barely resolved, and the detector finds blob
   corners that still move rigidly with the target). ``p_t_C`` of a true row is the surface point
   at t. The pixel noise used for the Cramér–Rao bound is the measured RMS residual per image
   coordinate of the true rows.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

__all__ = ["image_frame_pairs", "detect_and_match"]

_PATCH = 5          # half size of the NCC patch [px]
_NCC_MIN = 0.8
_ASSOC_PX = 1.5     # truth association tolerance [px]
_TERM = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 20, 0.01)


def _refine(img: np.ndarray, pts: np.ndarray) -> np.ndarray:
    if pts.size == 0:
        return pts
    p = pts.astype(np.float32).reshape(-1, 1, 2).copy()
    h, w = img.shape
    inside = (p[:, 0, 0] > 3) & (p[:, 0, 0] < w - 4) & (p[:, 0, 1] > 3) & (p[:, 0, 1] < h - 4)
    if inside.any():
        q = p[inside]
        cv2.cornerSubPix(img, q, (3, 3), (-1, -1), _TERM)
        p[inside] = q
    return p.reshape(-1, 2).astype(np.float64)


def _stereo_match(left: np.ndarray, right: np.ndarray, pts: np.ndarray, max_disp: int):
    """Right-image u of each left point along its row (NaN if no good match)."""
    h, w = left.shape
    out = np.full(len(pts), np.nan)
    r = _PATCH
    L = left.astype(np.float32)
    R = right.astype(np.float32)
    for i, (u, v) in enumerate(pts):
        ui, vi = int(round(u)), int(round(v))
        if ui - r < 0 or ui + r >= w or vi - r < 0 or vi + r >= h:
            continue
        tmpl = L[vi - r:vi + r + 1, ui - r:ui + r + 1]
        if tmpl.std() < 2.0:
            continue
        lo = max(r, ui - max_disp)
        hi = ui - 1
        if hi - lo < 2:
            continue
        strip = R[vi - r:vi + r + 1, lo - r:hi + r + 1]
        ncc = cv2.matchTemplate(strip, tmpl, cv2.TM_CCOEFF_NORMED)[0]
        j = int(np.argmax(ncc))
        if ncc[j] < _NCC_MIN:
            continue
        sub = 0.0
        if 0 < j < ncc.size - 1:
            den = ncc[j - 1] - 2 * ncc[j] + ncc[j + 1]
            if den < 0:
                sub = 0.5 * (ncc[j - 1] - ncc[j + 1]) / den
        out[i] = lo + j + sub + (u - ui)
    return out


def detect_and_match(left: np.ndarray, right: np.ndarray, max_corners: int, max_disp: int):
    """Corners of the left image and their stereo matches: (uvL (M,2), uvR (M,2)), ROI pixels."""
    c = cv2.goodFeaturesToTrack(left, maxCorners=max_corners, qualityLevel=0.05, minDistance=4, blockSize=5)
    if c is None:
        return np.zeros((0, 2)), np.zeros((0, 2))
    uvL = _refine(left, c.reshape(-1, 2))
    uR = _stereo_match(left, right, uvL, max_disp)
    ok = np.isfinite(uR)
    uvL = uvL[ok]
    uvR = _refine(right, np.stack([uR[ok], uvL[:, 1]], axis=1))
    keep = (np.abs(uvR[:, 1] - uvL[:, 1]) < 1.5) & (uvL[:, 0] - uvR[:, 0] > 0.5)
    uvR[:, 1] = uvL[:, 1]
    return uvL[keep], uvR[keep]


def _track(img0, img1, pts):
    if len(pts) == 0:
        return pts, np.zeros(0, bool)
    p1, st, _ = cv2.calcOpticalFlowPyrLK(img0, img1, pts.astype(np.float32).reshape(-1, 1, 2), None,
                                         winSize=(11, 11), maxLevel=3, criteria=_TERM)
    return p1.reshape(-1, 2).astype(np.float64), st.reshape(-1).astype(bool)


def _surface_truth(rig, shape, r0, C0, r1, C1, uvL0, uvR0, uvL1, uvR1):
    """(is_true (n,), p_t_C (n,3), residuals (m,)) of rows by back-projection (module docstring)."""
    from stereonav.sim.camera import project

    n = len(uvL0)
    d_C = np.stack([np.ones(n), (uvL0[:, 0] - rig.cx_px) / rig.focal_px, (uvL0[:, 1] - rig.cy_px) / rig.focal_px], 1)
    o_T = -(C0 @ r0)
    d_T = d_C @ C0.T
    t = shape.first_hit(np.broadcast_to(o_T, d_T.shape), d_T)
    hit = np.isfinite(t)
    pT = o_T + np.where(hit, t, 0.0)[:, None] * d_T
    p0 = r0 + pT @ C0
    p1 = r1 + pT @ C1
    _, pr0 = project(rig, p0)
    pl1, pr1 = project(rig, p1)
    res = np.stack([uvR0[:, 0] - pr0[:, 0], uvL1[:, 0] - pl1[:, 0], uvL1[:, 1] - pl1[:, 1], uvR1[:, 0] - pr1[:, 0]], 1)
    ok = hit & np.all(np.abs(res) <= _ASSOC_PX, axis=1)
    return ok, np.where(ok[:, None], p0, np.nan), res[ok].ravel()


def _paste(img, roi, canvas_roi):
    u0, v0, w, h = canvas_roi
    out = np.zeros((h, w), np.uint8)
    x, y = roi[0] - u0, roi[1] - v0
    out[y:y + img.shape[0], x:x + img.shape[1]] = img
    return out


def image_frame_pairs(truth, rig, shape, preset: dict, seed: int) -> dict:
    """Frame pairs from rendered images (module docstring); the same keys as measurement mode."""
    from stereonav.sim.measurements import motion_truth
    from stereonav.sim.mrp import mrp_to_dcm
    from stereonav.sim.render import auto_roi, make_texture, render_stereo

    cam = preset["camera"]
    s = int(preset["measurements"]["key_frame_spacing"])
    max_w, max_h = int(cam.get("roi_width_px", 2048)), int(cam.get("roi_height_px", 2048))
    n_max = 200
    tex = make_texture(shape)
    rng = np.random.default_rng(seed)
    K = truth.t.size
    C = mrp_to_dcm(truth.sigma_TC)
    rois = []
    for k in range(K):
        try:
            roi = auto_roi(rig, shape, truth.r_TC_C[k], C[k])
            rois.append(roi if roi[2] <= max_w and roi[3] <= max_h else None)
        except ValueError:
            rois.append(None)
    k0 = np.arange(K - s)
    k1 = k0 + s
    P = k0.size
    arr = {name: np.full((P, n_max, 2), np.nan) for name in ("uvL_t", "uvR_t", "uvL_t1", "uvR_t1")}
    count = np.zeros(P, np.int64)
    is_inl = np.zeros((P, n_max), bool)
    p_t = np.full((P, n_max, 3), np.nan)
    loc_err = []
    cache: dict = {}

    def frame(k, croi):
        key = (k, croi)
        if key not in cache:
            cache.clear() if len(cache) > 4 else None
            l, r, info = render_stereo(rig, shape, truth.r_TC_C[k], C[k], roi=croi, noise_sigma=2.0, blur_sigma=0.7,
                                       rng=rng, texture=tex)
            cache[key] = (l, r, info)
        return cache[key]

    for p in range(P):
        a, b = rois[k0[p]], rois[k1[p]]
        if a is None or b is None:
            continue
        u0, v0 = min(a[0], b[0]), min(a[1], b[1])
        u1, v1 = max(a[0] + a[2], b[0] + b[2]), max(a[1] + a[3], b[1] + b[3])
        croi = (int(u0), int(v0), int(u1 - u0), int(v1 - v0))
        if croi[2] > max_w or croi[3] > max_h:
            continue
        l0, r0, i0 = frame(int(k0[p]), croi)
        l1, r1, i1 = frame(int(k1[p]), croi)
        disp_max = int(math.ceil(rig.focal_px * rig.baseline_m / max(truth.r_TC_C[k0[p], 0] - 1.0, 0.5))) + 20
        uvL, uvR = detect_and_match(l0, r0, n_max, disp_max)
        tL, okL = _track(l0, l1, uvL)
        tR, okR = _track(r0, r1, uvR)
        good = okL & okR
        if good.any():
            tL[good] = _refine(l1, tL[good])
            tR[good] = _refine(r1, tR[good])
        good &= (np.abs(tL[:, 1] - tR[:, 1]) < 1.5) & (tL[:, 0] - tR[:, 0] > 0.5) if len(tL) else good
        n = int(good.sum())
        if n == 0:
            continue
        off = np.array([croi[0], croi[1]], dtype=np.float64)
        rows = [uvL[good] + off, uvR[good] + off, tL[good] + off, tR[good] + off]
        rows[3][:, 1] = rows[2][:, 1]
        same, pc, res = _surface_truth(rig, shape, truth.r_TC_C[k0[p]], C[k0[p]], truth.r_TC_C[k1[p]], C[k1[p]],
                                       *rows)
        loc_err.append(res)
        for name, val in zip(("uvL_t", "uvR_t", "uvL_t1", "uvR_t1"), rows):
            arr[name][p, :n] = val
        count[p] = n
        is_inl[p, :n] = same
        p_t[p, :n] = pc
    sigma, r_c = motion_truth(truth.r_TC_C[k0], C[k0], truth.r_TC_C[k1], C[k1])
    e = np.concatenate(loc_err) if loc_err else np.zeros(0)
    # RMS per image coordinate of the true rows' residuals (each a difference of two noisy
    # positions, except through the ray: take the residual RMS / sqrt 2 as the per-position noise)
    pix = float(np.sqrt(np.mean(e ** 2) / 2.0)) if e.size else float(cam["pixel_noise_px"])
    nm = max(1, int(count.max()))
    return {"uvL_t": arr["uvL_t"][:, :nm], "uvR_t": arr["uvR_t"][:, :nm], "uvL_t1": arr["uvL_t1"][:, :nm],
            "uvR_t1": arr["uvR_t1"][:, :nm], "count": count, "is_inlier": is_inl[:, :nm], "k0": k0, "k1": k1,
            "sigma": sigma, "r_c": r_c, "range_m": np.linalg.norm(truth.r_TC_C[k0], axis=1), "p_t_C": p_t[:, :nm],
            "pixel_sigma_px": pix}
