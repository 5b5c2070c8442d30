"""Rectified parallel stereo camera: intrinsics, projection, field of view, triangulation.

Conventions (DESIGN.md §3):

* Camera frame C is the paper's instrumental coordinate system (ICS) of the *left* camera:
  x along the boresight, y along the baseline towards the right camera (image u direction),
  z = x × y (image v direction, down). The right camera sits at (0, B, 0) with the same axes.
* Pixels follow OpenCV: u to the right, v down, origin at the centre of the top-left pixel.
* Pinhole projection (paper 000 eq 9 inverted)::

      u_L = cx + f·y/x,          v_L = cy + f·z/x,
      u_R = cx + f·(y − B)/x,    v_R = v_L,

  so the disparity p = u_L − u_R = f·B/x > 0 for every point in front of the rig.
* Triangulation is the paper's direct photogrammetric intersection for parallel stereo,
  eqs 8–9: H = B/p, (x, y, z) = H·(f, u_L − cx, v_L − cy).

All functions are vectorised over leading axes (``p_C`` of shape (..., 3)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "StereoRig",
    "dcm_cv_from_ics",
    "project",
    "in_fov",
    "triangulate",
]


def dcm_cv_from_ics() -> np.ndarray:
    """Rotation from the ICS (x fwd, y right, z down) to OpenCV's camera frame (z fwd, x right, y down).

    Returns the DCM ``dcm_VC`` (3, 3) with ``p_V = dcm_VC @ p_C``: p_V = (y, z, x). It is a cyclic
    permutation, so det = +1 (a proper rotation, usable as ``rvec`` via ``cv2.Rodrigues``).
    """
    return np.array([[0.0, 1.0, 0.0],
                     [0.0, 0.0, 1.0],
                     [1.0, 0.0, 0.0]])


def _require_positive(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class StereoRig:
    """Intrinsics and geometry of a rectified parallel stereo pair (both cameras identical).

    Attributes
    ----------
    focal_px : focal length f [px]
    cx_px, cy_px : principal point [px] (OpenCV convention, top-left pixel centre = (0, 0))
    baseline_m : baseline B [m], right camera at (0, B, 0) in the left camera's ICS
    width_px, height_px : sensor size [px]; valid pixel centres are u ∈ [0, width−1], v ∈ [0, height−1]
    fov_deg : full apex angle of the circular view cone about the boresight [deg]
    """

    focal_px: float
    cx_px: float
    cy_px: float
    baseline_m: float
    width_px: int
    height_px: int
    fov_deg: float

    def __post_init__(self) -> None:
        _require_positive("focal_px", self.focal_px)
        _require_positive("baseline_m", self.baseline_m)
        _require_positive("width_px", self.width_px)
        _require_positive("height_px", self.height_px)
        if not (0.0 < self.fov_deg < 180.0):
            raise ValueError(f"fov_deg must be in (0, 180) for a pinhole camera, got {self.fov_deg!r}")
        if not (np.isfinite(self.cx_px) and np.isfinite(self.cy_px)):
            raise ValueError(f"principal point must be finite, got ({self.cx_px!r}, {self.cy_px!r})")

    @classmethod
    def from_preset(cls, camera_section: dict) -> "StereoRig":
        """Build a rig from a preset's ``camera`` section.

        Keys: ``focal_length_mm``, ``pixel_pitch_um``, ``baseline_m`` (required); ``width_px``,
        ``height_px``, ``cx_px``, ``cy_px``, ``fov_deg`` (optional). f [px] = focal_length_mm /
        pixel_pitch_um · 1000. Missing values are derived so that the sensor and the view cone agree:
        cx, cy default to the sensor centre ((w − 1)/2, (h − 1)/2); a missing fov_deg is the
        angle subtended by the sensor diagonal half-width, 2·atan(hypot(w, h)/2 / f); a missing
        sensor size is the square that contains the cone, w = h = 2·ceil(f·tan(fov/2)) + 1.
        """
        try:
            f_mm = float(camera_section["focal_length_mm"])
            pitch_um = float(camera_section["pixel_pitch_um"])
            baseline = float(camera_section["baseline_m"])
        except KeyError as exc:
            raise ValueError(f"camera section lacks required key {exc.args[0]!r}") from None
        _require_positive("focal_length_mm", f_mm)
        _require_positive("pixel_pitch_um", pitch_um)
        f_px = f_mm / pitch_um * 1000.0
        fov = camera_section.get("fov_deg")
        w = camera_section.get("width_px")
        h = camera_section.get("height_px")
        if (w is None) != (h is None):
            raise ValueError("give both width_px and height_px, or neither")
        if w is None:
            if fov is None:
                raise ValueError("camera section needs width_px/height_px or fov_deg")
            half = math.ceil(f_px * math.tan(math.radians(float(fov)) / 2.0))
            w = h = 2 * half + 1
        w, h = int(w), int(h)
        if fov is None:
            fov = 2.0 * math.degrees(math.atan(math.hypot(w, h) / 2.0 / f_px))
        cx = float(camera_section.get("cx_px", (w - 1) / 2.0))
        cy = float(camera_section.get("cy_px", (h - 1) / 2.0))
        return cls(focal_px=f_px, cx_px=cx, cy_px=cy, baseline_m=baseline,
                   width_px=w, height_px=h, fov_deg=float(fov))

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix [[f, 0, cx], [0, f, cy], [0, 0, 1]] acting on OpenCV-frame points."""
        return np.array([[self.focal_px, 0.0, self.cx_px],
                         [0.0, self.focal_px, self.cy_px],
                         [0.0, 0.0, 1.0]])

    @property
    def r_RC_C(self) -> np.ndarray:
        """Position of the right camera relative to the left one, ICS components [m]: (0, B, 0)."""
        return np.array([0.0, self.baseline_m, 0.0])

    @property
    def half_fov_rad(self) -> float:
        """Half apex angle of the view cone [rad]."""
        return math.radians(self.fov_deg) / 2.0


def _as_points(p_C, name: str = "p_C") -> np.ndarray:
    p = np.asarray(p_C, dtype=np.float64)
    if p.ndim < 1 or p.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {p.shape}")
    return p


def project(rig: StereoRig, p_C) -> tuple[np.ndarray, np.ndarray]:
    """Project points given in the left camera's ICS into both images.

    Implements u_L = cx + f·y/x, v_L = cy + f·z/x, u_R = cx + f·(y − B)/x, v_R = v_L
    (DESIGN.md §3; the inverse of paper 000 eq 9). Points with x ≤ 0 (behind or on the image
    plane of the rig) give NaN. No sensor-bound or view-cone test here: see :func:`in_fov`.

    Returns ``(uvL, uvR)``, each of shape (..., 2) [px].
    """
    p = _as_points(p_C)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x = np.where(x > 0.0, rig.focal_px / x, np.nan)
    uL = rig.cx_px + y * inv_x
    v = rig.cy_px + z * inv_x
    uR = rig.cx_px + (y - rig.baseline_m) * inv_x
    return np.stack([uL, v], axis=-1), np.stack([uR, v], axis=-1)


def _in_cone_and_sensor(rig: StereoRig, x, y, z) -> np.ndarray:
    """Cone test x > |p|·cos(fov/2) (implies x > 0) and sensor test on the projected pixel."""
    cos_h = math.cos(rig.half_fov_rad)
    in_cone = (x > 0.0) & (x * x > (x * x + y * y + z * z) * (cos_h * cos_h))
    with np.errstate(divide="ignore", invalid="ignore"):
        inv_x = rig.focal_px / x
        u = rig.cx_px + y * inv_x
        v = rig.cy_px + z * inv_x
    return in_cone & (u >= -0.5) & (u <= rig.width_px - 0.5) & (v >= -0.5) & (v <= rig.height_px - 0.5)


def in_fov(rig: StereoRig, p_C, camera: str = "both") -> np.ndarray:
    """True where a point (left-camera ICS, shape (..., 3)) is seen by the chosen camera(s).

    A point is in the field of view of a camera when it lies in front of it, inside its circular
    view cone of apex angle ``fov_deg`` about the boresight (x > |p|·cos(fov/2)), and its projection
    falls on the sensor (u ∈ [−0.5, w − 0.5], v ∈ [−0.5, h − 0.5], the outer edges of the edge
    pixels). ``camera`` is ``"left"``, ``"right"`` (apex at (0, B, 0)) or ``"both"`` (default: a
    stereo measurement needs both).
    """
    p = _as_points(p_C)
    if camera not in ("left", "right", "both"):
        raise ValueError(f"camera must be 'left', 'right' or 'both', got {camera!r}")
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    ok = np.ones(p.shape[:-1], dtype=bool)
    if camera in ("left", "both"):
        ok &= _in_cone_and_sensor(rig, x, y, z)
    if camera in ("right", "both"):
        ok &= _in_cone_and_sensor(rig, x, y - rig.baseline_m, z)
    return ok


def triangulate(rig: StereoRig, uvL, uvR) -> np.ndarray:
    """Direct photogrammetric intersection for parallel stereo (paper 000 eqs 8–9).

    H = B/p with p = u_L − u_R, then (x, y, z) = H·(f, u_L − cx, v_L − cy) in the left ICS [m].
    ``uvL``, ``uvR`` have shape (..., 2); v_R is not used (rectified rows). Non-positive
    disparities give NaN.
    """
    uvL = np.asarray(uvL, dtype=np.float64)
    uvR = np.asarray(uvR, dtype=np.float64)
    if uvL.shape != uvR.shape or uvL.shape[-1:] != (2,):
        raise ValueError(f"uvL and uvR must have the same shape (..., 2), got {uvL.shape} and {uvR.shape}")
    p = uvL[..., 0] - uvR[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        H = np.where(p > 0.0, rig.baseline_m / p, np.nan)
    return np.stack([H * rig.focal_px, H * (uvL[..., 0] - rig.cx_px), H * (uvL[..., 1] - rig.cy_px)], axis=-1)
