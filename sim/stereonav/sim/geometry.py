"""Target shapes, surface landmarks and landmark visibility.

Body frame T has its origin at the target's centre of mass, with the long (symmetry) axis along
body x for both shapes:

* :class:`Cylinder` — the debris of paper 000 (Table 1: L = 0.6 m, 12 kg, I = (0.08, 0.4, 0.4)
  kg·m², the table's "kg/m³" being kg·m², DESIGN.md §5.2). For a solid cylinder I_x = m r²/2,
  so r = sqrt(2 I_x / m) ≈ 0.115 m, and I_y = I_z = m (3 r² + L²)/12 = 0.4 kg·m² checks.
* :class:`Cuboid` — the 3U CubeSat of paper 001: 0.3 × 0.1 × 0.1 m, long axis along body x.

A landmark ℓ_T with outward normal n_T is seen at p_C = r_TC_C + dcm_TCᵀ ℓ_T in the left camera's
ICS (dcm_TC maps C components to T components, DESIGN.md §3).

Visibility (:func:`visible`) of a point on a *convex* body: the point is seen from a camera
centre c iff its outward normal faces the camera, n·(c − p) > 0. For a convex body this is also
sufficient: the segment from c to a facing surface point cannot cross the body anywhere else
(the body lies in the half-space n·(x − p) ≤ 0 of its tangent plane, and the segment lies in the
open half-space n·(x − p) > 0 except at p). Hence no ray casting is needed for self-occlusion;
:meth:`Cylinder.first_hit` / :meth:`Cuboid.first_hit` do the exact ray cast and serve as an
independent check (and for callers with non-convex extensions).

Faces (:meth:`faces`) are planar polygons used by the renderer: the cuboid's six rectangles and,
for the cylinder, ``n_facets`` side quads (vertices on the true cylinder) plus two end-cap
polygons. Landmarks from :meth:`landmarks` lie on the *true* surface (the exact cylinder).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .camera import StereoRig, in_fov

__all__ = [
    "Face",
    "Cylinder",
    "Cuboid",
    "shape_from_preset",
    "body_to_camera",
    "visible",
    "visibility_and_points",
]


# --------------------------------------------------------------------------------------------
# Faces
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Face:
    """A planar face with a 2-D texture frame.

    A face point is ``origin_T + a·axis_u_T + b·axis_v_T`` with (a, b) ∈ [0, W] × [0, H] =
    ``extent_m``; the face itself is the convex polygon ``polygon_ab`` (M, 2) in that frame,
    counter-clockwise seen from outside. ``axis_u_T × axis_v_T = normal_T`` (outward), so a
    texture drawn with columns along u and rows along v appears unmirrored from outside.
    """

    origin_T: np.ndarray
    axis_u_T: np.ndarray
    axis_v_T: np.ndarray
    extent_m: tuple
    polygon_ab: np.ndarray
    normal_T: np.ndarray = field(init=False)
    corners_T: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal_T", np.cross(self.axis_u_T, self.axis_v_T))
        object.__setattr__(self, "corners_T", self.to_body(self.polygon_ab))   # (M, 3) [m]

    def to_body(self, ab) -> np.ndarray:
        """Map face coordinates (..., 2) [m] to body-frame points (..., 3) [m]."""
        ab = np.asarray(ab, dtype=np.float64)
        return self.origin_T + ab[..., :1] * self.axis_u_T + ab[..., 1:2] * self.axis_v_T


def _rect_face(centre, axis_u, axis_v, w, h) -> Face:
    centre, axis_u, axis_v = (np.asarray(a, dtype=np.float64) for a in (centre, axis_u, axis_v))
    origin = centre - 0.5 * w * axis_u - 0.5 * h * axis_v
    poly = np.array([[0.0, 0.0], [w, 0.0], [w, h], [0.0, h]])
    return Face(origin, axis_u, axis_v, (float(w), float(h)), poly)


# --------------------------------------------------------------------------------------------
# Landmark sampling helpers
# --------------------------------------------------------------------------------------------
def _as_rng(rng) -> np.random.Generator:
    if rng is None:
        raise ValueError("rng is required (an int seed or a np.random.Generator) for reproducibility")
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _farthest_point_subset(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Greedy farthest-point sampling: indices of ``n`` well-spread rows of ``points``.

    Starts from a random candidate, then repeatedly adds the candidate whose Euclidean distance to
    the chosen set is largest (a 2-approximation of the max-min-distance subset).
    """
    m = points.shape[0]
    chosen = np.empty(n, dtype=np.int64)
    chosen[0] = rng.integers(m)
    d2 = np.sum((points - points[chosen[0]]) ** 2, axis=1)
    for i in range(1, n):
        chosen[i] = int(np.argmax(d2))
        d2 = np.minimum(d2, np.sum((points - points[chosen[i]]) ** 2, axis=1))
    return chosen


def _check_landmark_args(n, edge_margin_m, min_half_extent) -> None:
    if not (isinstance(n, (int, np.integer)) and n >= 1):
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if not (0.0 <= edge_margin_m < min_half_extent):
        raise ValueError(f"edge_margin_m must be in [0, {min_half_extent:g}) m, got {edge_margin_m!r}")


def _spread(cand_p, cand_n, n, rng, spread) -> tuple[np.ndarray, np.ndarray]:
    idx = _farthest_point_subset(cand_p, n, rng) if spread else np.arange(n)
    return cand_p[idx].copy(), cand_n[idx].copy()


# --------------------------------------------------------------------------------------------
# Shapes
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Cylinder:
    """Solid circular cylinder, axis along body x, centred on the centre of mass.

    Attributes: ``length_m`` L [m], ``radius_m`` r [m], ``n_facets`` number of side facets used by
    :meth:`faces` (rendering only; landmarks and ray casts use the exact cylinder).
    """

    length_m: float
    radius_m: float
    n_facets: int = 24
    is_convex: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not (self.length_m > 0 and self.radius_m > 0):
            raise ValueError(f"cylinder length and radius must be positive, got {self.length_m!r}, {self.radius_m!r}")
        if not (isinstance(self.n_facets, (int, np.integer)) and self.n_facets >= 3):
            raise ValueError(f"n_facets must be an integer >= 3, got {self.n_facets!r}")

    @classmethod
    def from_mass_properties(cls, length_m: float, mass_kg: float, inertia_axial_kgm2: float,
                             n_facets: int = 24) -> "Cylinder":
        """Solid cylinder whose axial inertia is I_x = m r²/2, i.e. r = sqrt(2 I_x / m)."""
        if not (mass_kg > 0 and inertia_axial_kgm2 > 0):
            raise ValueError("mass_kg and inertia_axial_kgm2 must be positive")
        return cls(length_m, math.sqrt(2.0 * inertia_axial_kgm2 / mass_kg), n_facets)

    @property
    def bounding_radius_m(self) -> float:
        """Radius of the smallest sphere about the centre of mass containing the body [m]."""
        return math.hypot(0.5 * self.length_m, self.radius_m)

    def inertia_kgm2(self, mass_kg: float) -> np.ndarray:
        """Principal inertia (I_x, I_y, I_z) [kg·m²]: (m r²/2, m(3r² + L²)/12, same)."""
        r, L = self.radius_m, self.length_m
        it = mass_kg * (3 * r * r + L * L) / 12.0
        return np.array([0.5 * mass_kg * r * r, it, it])

    def landmarks(self, n: int, rng, *, edge_margin_m: float = 0.0, spread: bool = True,
                  candidates_per_landmark: int = 20) -> tuple[np.ndarray, np.ndarray]:
        """``n`` surface points and outward unit normals (each (n, 3), body frame).

        Candidates are drawn uniformly by area on the side (x ∈ [−L/2 + m, L/2 − m]) and the
        two end caps (ρ ≤ r − m), m = ``edge_margin_m``; with ``spread`` the ``n`` landmarks are
        picked from ``candidates_per_landmark·n`` candidates by farthest-point sampling, which
        spreads them evenly. Side normals are radial (0, y, z)/r, cap normals (±1, 0, 0).
        Reproducible for a given ``rng`` seed.
        """
        L, r = self.length_m, self.radius_m
        _check_landmark_args(n, edge_margin_m, min(0.5 * L, r))
        rng = _as_rng(rng)
        m = n * (candidates_per_landmark if spread else 1)
        half = 0.5 * L - edge_margin_m
        rc = r - edge_margin_m
        a_side, a_cap = 2.0 * math.pi * r * 2.0 * half, math.pi * rc * rc
        part = rng.choice(3, size=m, p=np.array([a_side, a_cap, a_cap]) / (a_side + 2 * a_cap))
        theta = rng.uniform(0.0, 2.0 * math.pi, m)
        # Side points.
        x = rng.uniform(-half, half, m)
        rho = np.where(part == 0, r, rc * np.sqrt(rng.random(m)))        # uniform on the disc
        cap_sign = np.where(part == 1, 1.0, -1.0)
        x = np.where(part == 0, x, cap_sign * 0.5 * L)
        p = np.stack([x, rho * np.cos(theta), rho * np.sin(theta)], axis=1)
        nrm = np.where((part == 0)[:, None],
                       np.stack([np.zeros(m), np.cos(theta), np.sin(theta)], axis=1),
                       np.stack([cap_sign, np.zeros(m), np.zeros(m)], axis=1))
        return _spread(p, nrm, n, rng, spread)

    def faces(self) -> list[Face]:
        """``n_facets`` side quads (vertices at radius r) then the +x and −x end-cap polygons."""
        L, r, nf = self.length_m, self.radius_m, self.n_facets
        th = 2.0 * math.pi * np.arange(nf + 1) / nf
        ring = np.stack([np.cos(th), np.sin(th)], axis=1) * r               # (nf+1, 2) in (y, z)
        width = 2.0 * r * math.sin(math.pi / nf)
        out = []
        for i in range(nf):
            p0 = np.array([-0.5 * L, ring[i, 0], ring[i, 1]])
            tang = np.array([0.0, ring[i + 1, 0] - ring[i, 0], ring[i + 1, 1] - ring[i, 1]]) / width
            poly = np.array([[0.0, 0.0], [width, 0.0], [width, L], [0.0, L]])
            out.append(Face(p0, tang, np.array([1.0, 0.0, 0.0]), (width, L), poly))
        ring_ab = ring[:-1] + r                    # in [0, 2r]², CCW in (a, b) for both caps
        ex, ey, ez = np.eye(3)
        out.append(Face(np.array([0.5 * L, -r, -r]), ey, ez, (2 * r, 2 * r), ring_ab))
        out.append(Face(np.array([-0.5 * L, -r, -r]), ez, ey, (2 * r, 2 * r), ring_ab.copy()))
        return out

    def first_hit(self, origin_T, dirs_T) -> np.ndarray:
        """Distance along each ray to its first intersection with the exact solid cylinder.

        ``origin_T`` (..., 3) and ``dirs_T`` (..., 3) broadcast; directions need not be unit (the
        result is the ray parameter t of o + t·d). Rays that miss, or start inside, give +inf.
        Side: |(o + t d)_yz|² = r² with |x| ≤ L/2; caps: x = ±L/2 with ρ ≤ r.
        """
        o, d = np.broadcast_arrays(np.asarray(origin_T, float), np.asarray(dirs_T, float))
        L, r = self.length_m, self.radius_m
        with np.errstate(divide="ignore", invalid="ignore"):
            a = d[..., 1] ** 2 + d[..., 2] ** 2
            b = 2.0 * (o[..., 1] * d[..., 1] + o[..., 2] * d[..., 2])
            c = o[..., 1] ** 2 + o[..., 2] ** 2 - r * r
            disc = b * b - 4 * a * c
            t_side = (-b - np.sqrt(disc)) / (2 * a)                          # entering root
            ok = (disc >= 0) & (a > 0) & (t_side > 0) & (np.abs(o[..., 0] + t_side * d[..., 0]) <= 0.5 * L)
            best = np.where(ok, t_side, np.inf)
            for sgn in (1.0, -1.0):
                t_cap = (sgn * 0.5 * L - o[..., 0]) / d[..., 0]
                y = o[..., 1] + t_cap * d[..., 1]
                z = o[..., 2] + t_cap * d[..., 2]
                ok = np.isfinite(t_cap) & (t_cap > 0) & (y * y + z * z <= r * r) & (sgn * o[..., 0] > 0.5 * L)
                best = np.minimum(best, np.where(ok, t_cap, np.inf))
        return best


@dataclass(frozen=True)
class Cuboid:
    """Solid rectangular box centred on the centre of mass; ``size_m`` = (Lx, Ly, Lz) [m].

    The 3U CubeSat is ``Cuboid((0.3, 0.1, 0.1))``: long axis along body x.
    """

    size_m: tuple
    is_convex: ClassVar[bool] = True

    def __post_init__(self) -> None:
        s = np.asarray(self.size_m, dtype=np.float64)
        if s.shape != (3,) or not np.all(s > 0):
            raise ValueError(f"size_m must be three positive lengths, got {self.size_m!r}")
        object.__setattr__(self, "size_m", tuple(float(v) for v in s))

    @property
    def half_m(self) -> np.ndarray:
        return 0.5 * np.asarray(self.size_m)

    @property
    def bounding_radius_m(self) -> float:
        return float(np.linalg.norm(self.half_m))

    def faces(self) -> list[Face]:
        """The six rectangles, in the order +x, −x, +y, −y, +z, −z (u × v = outward normal)."""
        h = self.half_m
        ex, ey, ez = np.eye(3)
        spec = [(ex, ey, ez), (-ex, ez, ey), (ey, ez, ex), (-ey, ex, ez), (ez, ex, ey), (-ez, ey, ex)]
        out = []
        for n, u, v in spec:
            centre = n * h
            out.append(_rect_face(centre, u, v, float(np.dot(np.abs(u), self.size_m)),
                                  float(np.dot(np.abs(v), self.size_m))))
        return out

    def landmarks(self, n: int, rng, *, edge_margin_m: float = 0.0, spread: bool = True,
                  candidates_per_landmark: int = 20) -> tuple[np.ndarray, np.ndarray]:
        """``n`` surface points and outward unit normals (each (n, 3), body frame).

        Candidates uniform by area over the six faces (each shrunk by ``edge_margin_m`` from its
        edges), then farthest-point sampling as for :meth:`Cylinder.landmarks`.
        """
        _check_landmark_args(n, edge_margin_m, float(np.min(self.half_m)))
        rng = _as_rng(rng)
        faces = self.faces()
        m = n * (candidates_per_landmark if spread else 1)
        areas = np.array([(f.extent_m[0] - 2 * edge_margin_m) * (f.extent_m[1] - 2 * edge_margin_m) for f in faces])
        which = rng.choice(6, size=m, p=areas / areas.sum())
        ab01 = rng.random((m, 2))
        p = np.empty((m, 3))
        nrm = np.empty((m, 3))
        for i, f in enumerate(faces):
            sel = which == i
            ext = np.asarray(f.extent_m)
            p[sel] = f.to_body(edge_margin_m + ab01[sel] * (ext - 2 * edge_margin_m))
            nrm[sel] = f.normal_T
        return _spread(p, nrm, n, rng, spread)

    def first_hit(self, origin_T, dirs_T) -> np.ndarray:
        """Ray parameter t of the first intersection with the box (slab method); +inf if none."""
        o, d = np.broadcast_arrays(np.asarray(origin_T, float), np.asarray(dirs_T, float))
        h = self.half_m
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-h - o) / d
            t2 = (h - o) / d
            lo = np.where(np.isnan(t1), -np.inf, np.minimum(t1, t2))      # d = 0 inside slab: no bound
            hi = np.where(np.isnan(t1), np.inf, np.maximum(t1, t2))
        t_near = lo.max(axis=-1)
        t_far = hi.min(axis=-1)
        return np.where((t_near <= t_far) & (t_near > 0), t_near, np.inf)


def shape_from_preset(target: dict):
    """Shape from a preset's ``target`` section.

    ``{"shape": "cylinder", "length_m": L, "radius_m": r}`` or, without ``radius_m``, with
    ``"mass_kg"`` and ``"inertia_kgm2": [Ix, Iy, Iz]`` (r = sqrt(2 Ix/m));
    ``{"shape": "cuboid", "size_m": [Lx, Ly, Lz]}``.
    """
    kind = str(target.get("shape", "")).lower()
    if kind == "cylinder":
        if "radius_m" in target:
            return Cylinder(float(target["length_m"]), float(target["radius_m"]))
        return Cylinder.from_mass_properties(float(target["length_m"]), float(target["mass_kg"]),
                                             float(np.asarray(target["inertia_kgm2"])[0]))
    if kind in ("cuboid", "box"):
        return Cuboid(tuple(target["size_m"]))
    raise ValueError(f"unknown target shape {target.get('shape')!r}: expected 'cylinder' or 'cuboid'")


# --------------------------------------------------------------------------------------------
# Frames and visibility
# --------------------------------------------------------------------------------------------
def _as_pose_arrays(r_TC_C, dcm_TC) -> tuple[np.ndarray, np.ndarray]:
    r = np.asarray(r_TC_C, dtype=np.float64)
    C = np.asarray(dcm_TC, dtype=np.float64)
    if r.shape[-1:] != (3,) or r.ndim > 2:
        raise ValueError(f"r_TC_C must have shape (3,) or (K, 3), got {r.shape}")
    if C.shape[-2:] != (3, 3) or C.ndim > 3:
        raise ValueError(f"dcm_TC must have shape (3, 3) or (K, 3, 3), got {C.shape}")
    r2 = r.reshape(-1, 3)
    C2 = C.reshape(-1, 3, 3)
    if r2.shape[0] != C2.shape[0]:
        raise ValueError(f"r_TC_C and dcm_TC disagree on the number of frames: {r2.shape[0]} vs {C2.shape[0]}")
    return r2, C2


def _as_landmarks(points_T, name="landmarks_T") -> np.ndarray:
    lm = np.asarray(points_T, dtype=np.float64)
    if lm.ndim != 2 or lm.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {lm.shape}")
    return lm


def body_to_camera(points_T, r_TC_C, dcm_TC) -> np.ndarray:
    """p_C = r_TC_C + dcm_TCᵀ ℓ_T for every frame k and point n: (K, N, 3) [m].

    Also rotates free vectors (normals) when ``r_TC_C`` is zero. Single-pose inputs give K = 1.
    """
    lm = _as_landmarks(points_T, "points_T")
    r, C = _as_pose_arrays(r_TC_C, dcm_TC)
    return r[:, None, :] + lm @ C            # (lm @ C_k)[n, i] = Σ_j C_k[j, i] ℓ[n, j] = (C_kᵀ ℓ_n)_i


def _facing(n_c, p_c, cam, cos_max) -> np.ndarray:
    """n·(c − p) > |c − p|·cos_max on component-major arrays n_c, p_c (3, K, N) → (K, N)."""
    lx, ly, lz = cam[0] - p_c[0], cam[1] - p_c[1], cam[2] - p_c[2]
    dot = n_c[0] * lx + n_c[1] * ly + n_c[2] * lz
    if cos_max == 0.0:
        return dot > 0.0
    return dot > cos_max * np.sqrt(lx * lx + ly * ly + lz * lz)


def visibility_and_points(shape, landmarks_T, normals_T, r_TC_C, dcm_TC, rig: StereoRig, *,
                          max_incidence_deg: float = 90.0) -> tuple[np.ndarray, np.ndarray]:
    """(mask (K, N), p_C (K, N, 3)): :func:`visible` plus the landmark positions it computed.

    ``p_C`` is a view of a component-major (3, K, N) array (``np.moveaxis(p_C, -1, 0)`` gives the
    contiguous components back without a copy).
    """
    if not getattr(shape, "is_convex", False):
        raise ValueError("visible() uses the convex-body facing test; the shape must be convex")
    if not (0.0 < max_incidence_deg <= 90.0):
        raise ValueError(f"max_incidence_deg must be in (0, 90], got {max_incidence_deg!r}")
    lm = _as_landmarks(landmarks_T)
    nrm = _as_landmarks(normals_T, "normals_T")
    if nrm.shape != lm.shape:
        raise ValueError(f"normals_T shape {nrm.shape} differs from landmarks_T shape {lm.shape}")
    r, C = _as_pose_arrays(r_TC_C, dcm_TC)
    Ct = np.ascontiguousarray(np.moveaxis(C, 2, 0))          # Ct[i, k, j] = C_k[j, i]
    p_c = Ct @ lm.T + r.T[:, :, None]                         # (3, K, N): r + C_kᵀ ℓ_n
    n_c = Ct @ nrm.T
    cos_max = math.cos(math.radians(max_incidence_deg)) if max_incidence_deg < 90.0 else 0.0
    p_C = np.moveaxis(p_c, 0, -1)
    ok = in_fov(rig, p_C, "both")
    ok &= _facing(n_c, p_c, np.zeros(3), cos_max)
    ok &= _facing(n_c, p_c, rig.r_RC_C, cos_max)
    return ok, p_C


def visible(shape, landmarks_T, normals_T, r_TC_C, dcm_TC, rig: StereoRig, *,
            max_incidence_deg: float = 90.0) -> np.ndarray:
    """Landmarks seen by *both* cameras of the rig: bool mask (K, N) ((N,) for a single pose).

    A landmark is visible when (i) it faces each camera centre c ∈ {0, (0, B, 0)}:
    n_C·(c − p_C) > |c − p_C|·cos(max_incidence), which for the default 90° is the plain
    facing test n·(c − p) > 0, with n_C = dcm_TCᵀ n_T; (ii) it is not hidden by the body — for a
    convex body (i) implies (ii) (see the module docstring), so only convex shapes are accepted;
    and (iii) it is inside both cameras' fields of view (:func:`stereonav.sim.camera.in_fov`).
    The cylinder's side and end caps need no special case: each landmark carries its own exact
    normal (radial on the side, ±x on the caps), and a cap landmark is seen only from beyond its
    cap plane (n·(c − p) = ±(c_x − p_x) > 0). ``max_incidence_deg`` < 90 drops grazing views that
    a detector would miss.
    """
    ok, _ = visibility_and_points(shape, landmarks_T, normals_T, r_TC_C, dcm_TC, rig,
                                  max_incidence_deg=max_incidence_deg)
    single = np.ndim(r_TC_C) == 1 and np.ndim(dcm_TC) == 2
    return ok[0] if single else ok
