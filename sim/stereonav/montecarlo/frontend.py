"""Image mode of the campaigns: rendered stereo frames through the flight image front-end.

The front-end is the flight C++ one (``flight/vision``, bound as ``stereonav.flight.FrontEnd``;
method in docs/frontend.md). For every trial:

1. **Window.** Every frame is rendered (``stereonav.sim.render.render_stereo``: textured target,
   Lambert shading, 0.7 px optics blur, 2 DN read noise) in a window of one fixed size for the
   whole trial (the largest auto ROI of the trial's frames, at most the preset's
   ``camera.roi_width_px`` x ``roi_height_px``), centred on the target's auto ROI of that frame.
   The window's origin (its sensor pixel (0, 0)) goes to ``FrontEnd.process(origin=...)``, so
   the front-end tracks across a moving window and returns sensor pixels. A frame whose auto ROI
   does not fit, or whose target is behind the camera, is not rendered and breaks the track.
2. **Front-end.** ``FrontEnd.process`` links frame k - s to frame k (s = key_frame_spacing; one
   front-end per residue class k mod s, so each links exactly the pairs (k - s, k)).
3. **Truth** of each row (:func:`surface_truth`): the left point at t is back-projected onto the
   true target surface (ray cast, ``shape.first_hit``); that body point is projected with the true
   poses into the right image at t and both images at t + s. The row is a true correspondence if
   the three measured positions are within 1.5 px of those predictions (a feature need not be a
   texture corner: at 80 m the 1.5 cm texture cells are barely resolved). ``p_t_C`` of a true row is
   the surface point at t. The pixel noise used for the Cramér–Rao bound is the measured RMS
   residual per image coordinate of the true rows.
"""
from __future__ import annotations

import numpy as np

__all__ = ["image_frame_pairs", "surface_truth", "trial_windows", "flight_front_end", "ASSOC_PX"]

ASSOC_PX = 1.5     # truth association tolerance [px]
RENDER = {"noise_sigma": 2.0, "blur_sigma": 0.7}


def flight_front_end(rig, **overrides):
    """A ``stereonav.flight.FrontEnd`` for the rig (default FrontEndConfig plus ``overrides``)."""
    import stereonav.flight as fl

    cam = fl.StereoCamera(rig.focal_px, rig.cx_px, rig.cy_px, rig.baseline_m)
    return fl.FrontEnd(cam, fl.FrontEndConfig(**overrides))


def surface_truth(rig, shape, r0, C0, r1, C1, uvL0, uvR0, uvL1, uvR1):
    """(is_true (n,), p_t_C (n,3), residuals (n,4)) of rows by back-projection (module docstring).

    Residuals: measured minus predicted u_R(t), u_L(t+1), v_L(t+1), u_R(t+1) [px] (NaN where the
    ray misses the target)."""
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
    res[~hit] = np.nan
    ok = hit & np.all(np.abs(np.nan_to_num(res, nan=np.inf)) <= ASSOC_PX, axis=1)
    return ok, np.where(ok[:, None], p0, np.nan), res


def trial_windows(truth, rig, shape, preset: dict):
    """Fixed window size (w, h) of a trial and the window origin (u0, v0) per frame (None: skip)."""
    from stereonav.sim.mrp import mrp_to_dcm
    from stereonav.sim.render import auto_roi

    cam = preset["camera"]
    max_w, max_h = int(cam.get("roi_width_px", 2048)), int(cam.get("roi_height_px", 2048))
    C = mrp_to_dcm(truth.sigma_TC)
    rois = []
    for k in range(truth.t.size):
        try:
            roi = auto_roi(rig, shape, truth.r_TC_C[k], C[k])
            rois.append(roi if roi[2] <= max_w and roi[3] <= max_h else None)
        except ValueError:
            rois.append(None)
    fit = [r for r in rois if r is not None]
    if not fit:
        return (0, 0), [None] * len(rois)
    w = int(max(r[2] for r in fit))
    h = int(max(r[3] for r in fit))
    w, h = max(w, 64), max(h, 64)
    origins = []
    for r in rois:
        if r is None:
            origins.append(None)
            continue
        u0 = int(np.clip(r[0] + r[2] // 2 - w // 2, 0, rig.width_px - w))
        v0 = int(np.clip(r[1] + r[3] // 2 - h // 2, 0, rig.height_px - h))
        origins.append((u0, v0))
    return (w, h), origins


def image_frame_pairs(truth, rig, shape, preset: dict, seed: int) -> dict:
    """Frame pairs from rendered images (module docstring); the same keys as measurement mode."""
    from stereonav.sim.measurements import motion_truth
    from stereonav.sim.mrp import mrp_to_dcm
    from stereonav.sim.render import make_texture, render_stereo

    cam = preset["camera"]
    s = int(preset["measurements"]["key_frame_spacing"])
    n_max = 256
    tex = make_texture(shape)
    rng = np.random.default_rng(seed)
    K = truth.t.size
    C = mrp_to_dcm(truth.sigma_TC)
    (w, h), origins = trial_windows(truth, rig, shape, preset)
    k0 = np.arange(K - s)
    k1 = k0 + s
    P = k0.size
    arr = {name: np.full((P, n_max, 2), np.nan) for name in ("uvL_t", "uvR_t", "uvL_t1", "uvR_t1")}
    count = np.zeros(P, np.int64)
    is_inl = np.zeros((P, n_max), bool)
    p_t = np.full((P, n_max, 3), np.nan)
    loc_err = []
    fronts = [flight_front_end(rig) for _ in range(s)]
    for k in range(K):
        fe = fronts[k % s]
        if origins[k] is None:
            fe.reset()
            continue
        roi = (origins[k][0], origins[k][1], w, h)
        left, right, _ = render_stereo(rig, shape, truth.r_TC_C[k], C[k], roi=roi, rng=rng, texture=tex, **RENDER)
        res = fe.process(left, right, origin=origins[k])
        n = int(res.count)
        if n == 0 or k < s:
            continue
        p = k - s
        rows = [res.uvL_t, res.uvR_t, res.uvL_t1, res.uvR_t1]
        same, pc, r = surface_truth(rig, shape, truth.r_TC_C[k0[p]], C[k0[p]], truth.r_TC_C[k1[p]], C[k1[p]], *rows)
        loc_err.append(r[same].ravel())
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
