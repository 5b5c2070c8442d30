"""Synthetic stereo images of the textured target (exact pinhole rendering of planar faces).

Method
------
* **Texture.** Every face (:meth:`Cylinder.faces` / :meth:`Cuboid.faces`) carries a grid of
  square-ish cells of side ≈ ``cell_m``, each bright or dark (``pattern="random"``: random
  blocks, distinctive for descriptor matching; ``"checker"``: a checkerboard). The texture is a
  deterministic function of (shape, cell_m, pattern, seed): it is painted on the body and does
  not change from frame to frame. The **landmarks** are the grid vertices strictly inside a face
  whose four cells all lie inside the face polygon and form a corner (not a flat patch or a
  straight edge: one or three of the four cells differ, or a diagonal X). Their body-frame
  positions and outward normals (:attr:`TexturedShape.points_T` / ``normals_T``) can be fed to
  :func:`stereonav.sim.measurements.frame_pairs`, so image mode and measurement mode share
  landmarks.
* **Projection.** A face point o + a·e_u + b·e_v (body frame) is seen at
  p_C = r_TC_C + dcm_TCᵀ (o + a e_u + b e_v), and the pixel is (u, v, 1) ∝ M p_C with
  M = K·dcm_cv_from_ics = [[cx, f, 0], [cy, 0, f], [1, 0, 0]] (u = cx + f y/x, v = cy + f z/x,
  DESIGN.md §3). Hence the face-to-image map is the exact homography
  H = M [dcm_TCᵀ e_u | dcm_TCᵀ e_v | r_TC_C + dcm_TCᵀ o]; the right camera uses r_TC_C − (0, B, 0).
  Each face's texture is drawn with ``cv2.warpPerspective`` (bilinear) into the face's bounding
  box only, premultiplied by its coverage (1 inside, anti-aliased at the edges). Faces whose
  outward normal points away from the camera are culled (their textures are never built). The
  body is convex, so the remaining faces do not overlap in the image and are composited
  *additively* onto the black background:
  at an edge shared by two visible faces their partial coverages add up to one, whereas
  painter's "over" compositing (far to near) would let the background leak through as a dark
  seam along every such edge. (A non-convex body would need depth ordering; none exists here.)
  The cylinder is rendered as ``n_facets`` planar side quads plus two polygonal caps; its texture
  corners lie on those facets, at most r·(1 − cos(π/n_facets)) inside the exact cylinder.
* **Sampling.** Texels are half a pixel (2 texels per pixel at the face's nearest vertex, 4…64
  texels per cell; texel (i, j) centres at texture coordinates (i, j), OpenCV convention, i.e.
  face coordinate a = (i + 0.5)·cell_u/s), and the texture is pre-filtered with a Gaussian of
  one texel (≈ 0.5 px, about the pixel-area integration plus a diffraction-limited lens), so
  that bilinear sampling neither aliases nor shifts edges: X-junction corners are found by
  ``cv2.cornerSubPix`` within ≈ 0.05 px (median) of their true projections. L-corners (most
  corners of the random pattern) are found ≈ 0.2 px inside the bright/dark cell — a bias of the
  gradient-based detector on blurred L-corners, not of the rendering; ``is_x_corner`` tells them
  apart. ``supersample`` = S renders at S× and box-averages down (exact pixel integration).
* **Shading.** Lambert per face from a fixed sun direction (camera frame): intensity =
  albedo·(ambient + diffuse·max(0, n·s)); background 0 (dark space). Then optional Gaussian
  optics blur (``blur_sigma`` [px]) and Gaussian read noise (``noise_sigma`` [DN]), rounded and
  clipped to uint8.
* **Region of interest.** The debris camera (f = 6909 px, 170°) implies a ~158 000 px wide virtual
  sensor, so images are rendered in a window ``roi = (u0, v0, w, h)`` of the full sensor (the
  same window for both cameras, so rows stay rectified and u_L − u_R is the true disparity);
  ``"auto"`` fits the window to both projections of the target plus a margin. Pixel (i, j) of
  the returned images is full-sensor pixel (u0 + i, v0 + j); all positions in :class:`RenderInfo`
  are full-sensor coordinates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np

from .camera import StereoRig, project
from .geometry import Cuboid, Cylinder, Face, _as_pose_arrays

__all__ = ["FaceTexture", "TexturedShape", "make_texture", "RenderInfo", "render_stereo", "auto_roi"]

_ALBEDO_BRIGHT = 0.9
_ALBEDO_DARK = 0.2
_MAX_ROI_PIXELS = 64_000_000
_TEXELS_PER_PIXEL = 2.0
_TEXTURE_BLUR_TEXELS = 1.0
_PATTERNS = ("random", "checker")


# --------------------------------------------------------------------------------------------
# Texture and texture-corner landmarks
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FaceTexture:
    """Cell pattern of one face: ``cells`` (n_v, n_u) bool (True = bright), their ``albedo``
    (n_v, n_u) in [0, 1], cell size ``cell_ab`` (along u, along v) [m], the face coordinates
    ``corner_ab`` (M, 2) [m] of its corner landmarks, and ``corner_is_x`` (M,): X-junction
    (diagonal cells equal, a saddle point) rather than an L-corner."""

    face: Face
    cells: np.ndarray
    albedo: np.ndarray
    cell_ab: tuple
    corner_ab: np.ndarray
    corner_is_x: np.ndarray


@dataclass(frozen=True)
class TexturedShape:
    """A shape with its painted texture; landmarks = texture corners (ids 0 … M−1).

    ``points_T``/``normals_T`` (M, 3) body frame; ``face_index`` (M,) into ``faces``;
    ``is_x_corner`` (M,) X-junction (saddle) vs L-corner — see :func:`make_texture`.
    """

    shape: object
    faces: tuple
    points_T: np.ndarray
    normals_T: np.ndarray
    face_index: np.ndarray
    is_x_corner: np.ndarray


def _point_in_convex_polygon(pts: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """True where 2-D points (..., 2) are inside (or on) a CCW convex polygon (M, 2)."""
    e = np.roll(poly, -1, axis=0) - poly
    d = pts[..., None, :] - poly
    cross = e[:, 0] * d[..., 1] - e[:, 1] * d[..., 0]
    return np.all(cross >= -1e-12, axis=-1)


def _face_texture(face: Face, cell_m: float, pattern: str, rng: np.random.Generator) -> FaceTexture:
    """Cell grid of one face (n_u × n_v cells fitted exactly to its extent) and its corners."""
    W, H = face.extent_m
    nu, nv = max(1, round(W / cell_m)), max(1, round(H / cell_m))
    cu, cv_ = W / nu, H / nv
    if pattern == "random":
        cells = rng.random((nv, nu)) < 0.5
    else:
        cells = (np.add.outer(np.arange(nv), np.arange(nu)) % 2) == 0
    albedo = np.where(cells, _ALBEDO_BRIGHT, _ALBEDO_DARK)
    # Cells entirely inside the (convex) face polygon: all four cell corners inside.
    ga, gb = np.meshgrid(np.arange(nu + 1) * cu, np.arange(nv + 1) * cv_)
    vin = _point_in_convex_polygon(np.stack([ga, gb], axis=-1), face.polygon_ab)
    cin = vin[:-1, :-1] & vin[1:, :-1] & vin[:-1, 1:] & vin[1:, 1:]
    # Interior vertices (i, j), 1 ≤ i < nv, 1 ≤ j < nu, with four inside cells forming a corner.
    q00, q01, q10, q11 = cells[:-1, :-1], cells[:-1, 1:], cells[1:, :-1], cells[1:, 1:]
    inside = cin[:-1, :-1] & cin[:-1, 1:] & cin[1:, :-1] & cin[1:, 1:]
    n_bright = q00.astype(int) + q01 + q10 + q11
    diagonal = (n_bright == 2) & (q00 == q11)
    is_corner = inside & ((n_bright == 1) | (n_bright == 3) | diagonal)
    jj, ii = np.nonzero(is_corner)                                     # row (v) index, column (u)
    corner_ab = np.stack([(ii + 1) * cu, (jj + 1) * cv_], axis=1)
    return FaceTexture(face, cells, albedo, (cu, cv_), corner_ab, diagonal[jj, ii])


def _default_cell(shape) -> float:
    if isinstance(shape, Cylinder):
        return shape.radius_m * math.sin(math.pi / shape.n_facets)   # half a facet width
    if isinstance(shape, Cuboid):
        return min(shape.size_m) / 4.0
    raise ValueError(f"unsupported shape {type(shape).__name__}: expected Cylinder or Cuboid")


def make_texture(shape, *, cell_m: float | None = None, pattern: str = "random", seed: int = 0) -> TexturedShape:
    """Paint ``shape``: per-face cell grids (side ≈ ``cell_m`` [m]) and their corner landmarks.

    Defaults: cell = min(size)/4 for a cuboid, half a facet width for a cylinder. ``pattern`` is
    ``"random"`` (random blocks, seeded by ``seed``) or ``"checker"``. Deterministic.
    """
    if pattern not in _PATTERNS:
        raise ValueError(f"pattern must be one of {_PATTERNS}, got {pattern!r}")
    cell = _default_cell(shape) if cell_m is None else float(cell_m)
    if not cell > 0:
        raise ValueError(f"cell_m must be positive, got {cell_m!r}")
    rng = np.random.default_rng(seed)
    faces = tuple(_face_texture(f, cell, pattern, rng) for f in shape.faces())
    pts = [ft.face.to_body(ft.corner_ab) for ft in faces]
    nrm = [np.broadcast_to(ft.face.normal_T, p.shape) for ft, p in zip(faces, pts)]
    idx = [np.full(len(p), i) for i, p in enumerate(pts)]
    return TexturedShape(shape, faces, np.concatenate(pts), np.concatenate(nrm).copy(), np.concatenate(idx),
                         np.concatenate([ft.corner_is_x for ft in faces]))


# --------------------------------------------------------------------------------------------
# Projection helpers
# --------------------------------------------------------------------------------------------
def _ics_to_pixel(rig: StereoRig) -> np.ndarray:
    """M with (u, v, 1) ∝ M p_C: u = cx + f y/x, v = cy + f z/x (K·dcm_cv_from_ics)."""
    f, cx, cy = rig.focal_px, rig.cx_px, rig.cy_px
    return np.array([[cx, f, 0.0], [cy, 0.0, f], [1.0, 0.0, 0.0]])


def _face_homography(rig, face: Face, r_cam_C, dcm_TC) -> np.ndarray:
    """H = M [Cᵀe_u | Cᵀe_v | r + Cᵀo]: face coordinates (a, b, 1) [m] → full-sensor pixels."""
    cols = np.stack([dcm_TC.T @ face.axis_u_T, dcm_TC.T @ face.axis_v_T, r_cam_C + dcm_TC.T @ face.origin_T], axis=1)
    return _ics_to_pixel(rig) @ cols

def auto_roi(rig: StereoRig, shape, r_TC_C, dcm_TC, margin_px: int = 16) -> tuple[int, int, int, int]:
    """Smallest window (u0, v0, w, h) holding both projections of all face vertices, plus a
    margin (``margin_px`` + 5 % of the size), clipped to the sensor."""
    r, C = _as_pose_arrays(r_TC_C, dcm_TC)
    verts = np.concatenate([f.corners_T for f in shape.faces()])
    p_C = r[0] + verts @ C[0]
    if np.any(p_C[:, 0] <= 0):
        raise ValueError("the target is not entirely in front of the camera: cannot fit an ROI")
    uvL, uvR = project(rig, p_C)
    uv = np.concatenate([uvL, uvR])
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    pad = margin_px + 0.05 * (hi - lo)
    lo = np.maximum(np.floor(lo - pad), 0).astype(int)
    hi = np.minimum(np.ceil(hi + pad), [rig.width_px - 1, rig.height_px - 1]).astype(int)
    if np.any(hi < lo):
        raise ValueError("the target projects outside the sensor")
    return int(lo[0]), int(lo[1]), int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)


def _resolve_roi(rig, shape, r, C, roi):
    if roi is None:
        roi = (0, 0, rig.width_px, rig.height_px)
    elif isinstance(roi, str):
        if roi != "auto":
            raise ValueError(f"roi must be None, 'auto' or (u0, v0, w, h), got {roi!r}")
        roi = auto_roi(rig, shape, r, C)
    roi = tuple(int(v) for v in roi)
    if len(roi) != 4 or roi[2] <= 0 or roi[3] <= 0:
        raise ValueError(f"roi must be (u0, v0, w, h) with w, h > 0, got {roi!r}")
    if roi[2] * roi[3] > _MAX_ROI_PIXELS:
        raise ValueError(f"roi of {roi[2]}x{roi[3]} px is too large to render; use roi='auto' or a window")
    return roi


# --------------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RenderInfo:
    """Ground truth of a rendered stereo pair (positions in full-sensor pixels).

    ``roi`` (u0, v0, w, h): image pixel (i, j) is sensor pixel (u0 + i, v0 + j). For every texture
    corner landmark seen by at least one camera: ``landmark_id`` (M,) (index into
    ``TexturedShape.points_T``), ``points_T`` (M, 3), ``uvL``/``uvR`` (M, 2) true projections (NaN
    where that camera does not see it), ``visible_L``/``visible_R`` (M,) — on a face turned
    towards that camera and inside the ROI; ``cos_incidence_L/R`` (M,) cosine of the angle between
    the face normal and the line of sight (small = grazing view, where detectors fail).
    """

    roi: tuple
    landmark_id: np.ndarray
    points_T: np.ndarray
    uvL: np.ndarray
    uvR: np.ndarray
    visible_L: np.ndarray
    visible_R: np.ndarray
    cos_incidence_L: np.ndarray
    cos_incidence_R: np.ndarray


def _texture_image(ft: FaceTexture, texels_per_cell: int):
    """Premultiplied texture albedo·coverage (float32) and the map T: texel coordinates
    (i, j, 1) → face coordinates (a, b, 1), texel centres at integers (OpenCV convention).

    Rectangular faces cover their whole texture (the warp's zero border gives the anti-aliased
    edge); polygonal faces (end caps) get a sub-texel anti-aliased polygon coverage."""
    s = texels_per_cell
    tex = np.repeat(np.repeat(ft.albedo.astype(np.float32), s, axis=0), s, axis=1)
    if _TEXTURE_BLUR_TEXELS > 0:
        tex = cv2.GaussianBlur(tex, (0, 0), _TEXTURE_BLUR_TEXELS, borderType=cv2.BORDER_REPLICATE)
    cu, cv_ = ft.cell_ab
    T = np.array([[cu / s, 0.0, 0.5 * cu / s], [0.0, cv_ / s, 0.5 * cv_ / s], [0.0, 0.0, 1.0]])
    W, H = ft.face.extent_m
    poly = ft.face.polygon_ab
    if len(poly) == 4 and np.allclose(poly, [[0, 0], [W, 0], [W, H], [0, H]]):
        return tex, T
    shift = 4
    pts = (poly / np.array([cu / s, cv_ / s]) - 0.5) * (1 << shift)
    cov8 = np.zeros(tex.shape, np.uint8)
    cv2.fillPoly(cov8, [np.round(pts).astype(np.int32)], 255, lineType=cv2.LINE_AA, shift=shift)
    return tex * (cov8.astype(np.float32) * np.float32(1.0 / 255.0)), T


def _draw_face(img, face: Face, premult, T, H_full, roi, shade):
    """Warp one face's premultiplied texture (albedo·coverage) into its bounding box of ``img``
    and add it: img += shade·warp(albedo·coverage) (additive compositing, see the module docstring)."""
    u0, v0, w, h = roi
    H = np.array([[1.0, 0, -u0], [0, 1.0, -v0], [0, 0, 1.0]]) @ H_full
    uv = cv2.perspectiveTransform(face.polygon_ab[None].astype(np.float64), H)[0]
    x0, y0 = np.maximum(np.floor(uv.min(axis=0)).astype(int) - 2, 0)
    x1, y1 = np.minimum(np.ceil(uv.max(axis=0)).astype(int) + 3, [w, h])
    if x1 <= x0 or y1 <= y0:
        return
    Hl = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1.0]]) @ H @ T
    warped = cv2.warpPerspective(premult, Hl, (int(x1 - x0), int(y1 - y0)), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    img[y0:y1, x0:x1] += np.float32(shade) * warped


def _texels_per_cell(rig, ft: FaceTexture, r_cam, C) -> int:
    """About 2 texels per pixel at the face's nearest vertex, 4 … 64 texels per cell."""
    depth = (r_cam + ft.face.corners_T @ C)[:, 0].min()
    cell_px = rig.focal_px * max(ft.cell_ab) / max(depth, 1e-6)
    return int(np.clip(math.ceil(_TEXELS_PER_PIXEL * cell_px), 4, 64))


def _render_one(rig, tshape, r_cam, C, roi, sun_C, ambient, diffuse, textures):
    """One camera's float image (camera at the origin, target at ``r_cam``): front faces only."""
    u0, v0, w, h = roi
    img = np.zeros((h, w), np.float32)
    for ft, tex in zip(tshape.faces, textures):
        if tex is None or not _front_facing(ft.face, r_cam, C):         # back face: culled
            continue
        if np.any(r_cam[0] + ft.face.corners_T @ C[:, 0] <= 1e-6):
            raise ValueError("a visible face reaches behind the camera: the target is too close")
        n_C = C.T @ ft.face.normal_T
        shade = 255.0 * (ambient + diffuse * max(0.0, float(np.dot(n_C, sun_C))))
        _draw_face(img, ft.face, tex[0], tex[1], _face_homography(rig, ft.face, r_cam, C), roi, shade)
    return img


def _front_facing(face: Face, r_cam, C) -> bool:
    """n·(camera − p) > 0 for a camera at the origin, target at r_cam (C = dcm_TC)."""
    return float(np.dot(C.T @ face.normal_T, -(r_cam + C.T @ face.origin_T))) > 0.0


def _finish(img, blur_sigma, noise_sigma, rng):
    """Optics blur, read noise, rounding to uint8."""
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    if noise_sigma > 0:
        img = img + np.float32(noise_sigma) * _gaussian_image(img.shape, rng)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _gaussian_image(shape, rng: np.random.Generator) -> np.ndarray:
    """Standard normal float32 image by the Box–Muller transform of float32 uniforms (about twice
    as fast as ``Generator.standard_normal`` here; tails truncated beyond ≈ 5.6 σ)."""
    n = int(np.prod(shape))
    u = rng.random((2, (n + 1) // 2), dtype=np.float32)
    rad = np.sqrt(np.float32(-2.0) * np.log1p(-u[0]))
    ang = np.float32(2.0 * np.pi) * u[1]
    return np.concatenate([rad * np.cos(ang), rad * np.sin(ang)])[:n].reshape(shape)


def _corner_truth(rig, tshape, r, C, roi):
    """True projections and per-camera visibility of every texture corner."""
    p_C = r + tshape.points_T @ C
    n_C = tshape.normals_T @ C
    uvL, uvR = project(rig, p_C)
    u0, v0, w, h = roi
    vis, cos_inc = [], []
    for uv, cam in ((uvL, np.zeros(3)), (uvR, rig.r_RC_C)):
        los = cam - p_C
        c = np.einsum("ni,ni->n", n_C, los) / np.linalg.norm(los, axis=1)
        inside = ((uv[:, 0] >= u0) & (uv[:, 0] <= u0 + w - 1) & (uv[:, 1] >= v0) & (uv[:, 1] <= v0 + h - 1))
        vis.append((c > 0.0) & inside & (p_C[:, 0] > 0))
        cos_inc.append(c)
    return uvL, uvR, vis, cos_inc


def render_stereo(rig: StereoRig, shape, r_TC_C, dcm_TC, roi=None, noise_sigma: float = 0.0,
                  blur_sigma: float = 0.0, rng=None, *, texture: TexturedShape | None = None,
                  supersample: int = 1, sun_dir_C=(-1.0, -0.4, -0.6), ambient: float = 0.3,
                  diffuse: float = 0.7):
    """Render the left and right images of the textured target at one pose.

    ``shape`` is a :class:`Cylinder` or :class:`Cuboid` (painted with ``make_texture(shape)``
    unless ``texture`` is given); ``r_TC_C`` (3,) [m], ``dcm_TC`` (3, 3) (C → T components);
    ``roi`` is None (full sensor), ``"auto"`` or (u0, v0, w, h) [px]; ``noise_sigma`` [DN] Gaussian
    read noise (needs ``rng``: seed or Generator); ``blur_sigma`` [px] Gaussian optics blur;
    ``supersample`` S: render at S× resolution (f·S, c·S + (S − 1)/2) and box-average down
    (``cv2.INTER_AREA``), i.e. integrate over the pixel area (S = 2 halves the sub-pixel error of
    X-corners, at 4× the cost); ``sun_dir_C``: direction from the target to the sun, camera
    components; ``ambient``, ``diffuse``: Lambert shading weights.
    Returns ``(left uint8 (h, w), right uint8 (h, w), RenderInfo)``. Method: module docstring.
    """
    r = np.asarray(r_TC_C, dtype=np.float64)
    C = np.asarray(dcm_TC, dtype=np.float64)
    if r.shape != (3,) or C.shape != (3, 3):
        raise ValueError(f"render_stereo takes one pose: r_TC_C (3,) and dcm_TC (3, 3), got {r.shape}, {C.shape}")
    if noise_sigma < 0 or blur_sigma < 0:
        raise ValueError("noise_sigma and blur_sigma must be >= 0")
    if noise_sigma > 0 and rng is None:
        raise ValueError("noise_sigma > 0 needs rng (an int seed or a np.random.Generator)")
    sun = np.asarray(sun_dir_C, dtype=np.float64)
    if sun.shape != (3,) or not np.linalg.norm(sun) > 0:
        raise ValueError(f"sun_dir_C must be a non-zero 3-vector, got {sun_dir_C!r}")
    sun = sun / np.linalg.norm(sun)
    tshape = make_texture(shape) if texture is None else texture
    if tshape.shape != shape:
        raise ValueError("texture was made for a different shape")
    if not (isinstance(supersample, (int, np.integer)) and 1 <= supersample <= 8):
        raise ValueError(f"supersample must be an integer in [1, 8], got {supersample!r}")
    roi = _resolve_roi(rig, shape, r, C, roi)
    gen = None if rng is None else (rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng))
    S = int(supersample)
    rig_s = rig if S == 1 else replace(rig, focal_px=S * rig.focal_px, cx_px=S * rig.cx_px + 0.5 * (S - 1),
                                       cy_px=S * rig.cy_px + 0.5 * (S - 1), width_px=S * rig.width_px,
                                       height_px=S * rig.height_px)
    roi_s = tuple(S * v for v in roi)
    seen = [_front_facing(ft.face, r, C) or _front_facing(ft.face, r - rig.r_RC_C, C) for ft in tshape.faces]
    textures = [_texture_image(ft, _texels_per_cell(rig_s, ft, r, C)) if ok else None
                for ft, ok in zip(tshape.faces, seen)]
    images = []
    for r_cam in (r, r - rig.r_RC_C):
        img = _render_one(rig_s, tshape, r_cam, C, roi_s, sun, ambient, diffuse, textures)
        if S > 1:
            img = cv2.resize(img, (roi[2], roi[3]), interpolation=cv2.INTER_AREA)
        images.append(_finish(img, blur_sigma, noise_sigma, gen))
    uvL, uvR, (visL, visR), (cosL, cosR) = _corner_truth(rig, tshape, r, C, roi)
    keep = np.flatnonzero(visL | visR)
    nan2 = np.full(2, np.nan)
    info = RenderInfo(roi=roi, landmark_id=keep, points_T=tshape.points_T[keep],
                      uvL=np.where(visL[keep, None], uvL[keep], nan2),
                      uvR=np.where(visR[keep, None], uvR[keep], nan2),
                      visible_L=visL[keep], visible_R=visR[keep],
                      cos_incidence_L=cosL[keep], cos_incidence_R=cosR[keep])
    return images[0], images[1], info
