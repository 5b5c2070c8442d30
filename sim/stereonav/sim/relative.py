"""Relative translational motion and the frames it is expressed in.

Frames (DESIGN.md section 3; all right-handed, orthonormal):

* **N** - Earth-centred inertial (ECI).
* **H** - Hill / LVLH frame of the chief (the inspector): x_H radial (along r, away from the
  Earth), z_H along the orbit normal h = r x v, y_H = z_H x x_H (along-track, the velocity
  direction for a circular orbit). It rotates with omega_HN.
* **B** - inspector body frame. Held inertially fixed during measurement (paper 000,
  assumption 2). Paper 000 section 2.1 (FCS): x_B along the longitudinal axis (the optical
  axes are collinear with it, optical assumption 1), y_B in the orbit plane pointing "up"
  (away from the Earth), z_B completes the right-handed set.
* **C** - left-camera frame (ICS), fixed in B: x_C along the boresight, y_C along the stereo
  baseline towards the right camera (image u), z_C = x_C x y_C (image v). With the paper's
  mounting (optical axis along x_B, baseline along y_B: alpha = 0, chi = 0, B_y = B) dcm_CB = I.

Because C is inertially fixed (omega_CN = 0), the time derivative of a relative position
seen in C equals the inertial one: v_TC_C = dcm_CN @ (v_T_N - v_C_N), with no transport term.
The LVLH-frame velocity, on the other hand, needs the transport theorem (S&J eq 1.20):
d/dt|_H rho = d/dt|_N rho - omega_HN x rho.

References: Clohessy & Wiltshire (1960); Schaub & Junkins (S&J) sections 14.3-14.6 (Hill
frame, CW equations); Vallado section 6.8; paper 002 (Yue, Su & Yuan) eq 4.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from .orbits import MU_EARTH

__all__ = [
    "dcm_HN",
    "omega_HN_N",
    "relative_from_orbits",
    "relative_to_inertial",
    "cw_propagate",
    "inertial_linear_rhs",
    "inertial_linear_propagate",
    "camera_dcm_from_pointing",
    "dcm_BN_from_lvlh",
    "dcm_CN_from_body",
    "inertial_to_camera",
    "DCM_CB_PAPER000",
]

DCM_CB_PAPER000 = np.eye(3)  # [-] camera (ICS) axes coincide with the body axes (paper 000 s. 2.1-2.2)


def _as_vec3(x, name: str) -> np.ndarray:
    """Return ``x`` as float64 with a trailing axis of length 3 (ValueError otherwise)."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    """Normalise along the last axis, refusing zero vectors."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n == 0.0):
        raise ValueError(f"{name} must be non-zero")
    return v / n


def dcm_HN(r_N, v_N) -> np.ndarray:
    """DCM [HN] of the Hill/LVLH frame (S&J eq 14.8): rows are x_H = r/|r|, y_H = z_H x x_H, z_H = h/|h|.

    ``r_N``, ``v_N`` (..., 3) chief ECI state -> (..., 3, 3), with rho_H = dcm_HN @ rho_N.
    """
    r = _as_vec3(r_N, "r_N")
    v = _as_vec3(v_N, "v_N")
    r, v = np.broadcast_arrays(r, v)
    x = _unit(r, "r_N")
    z = _unit(np.cross(r, v), "r_N x v_N")
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-2)


def omega_HN_N(r_N, v_N, a_pert_N=None) -> np.ndarray:
    """Angular velocity of the Hill frame relative to N, in N components (S&J eq 14.9, Vallado 6.8).

    omega_HN = (h / r^2) z_H for a Keplerian chief; with a perturbing acceleration a_pert
    (e.g. J2) the orbit plane also turns about x_H at rate r (a_pert . z_H) / h.
    """
    r = _as_vec3(r_N, "r_N")
    v = _as_vec3(v_N, "v_N")
    r, v = np.broadcast_arrays(r, v)
    h = np.cross(r, v)
    hn = np.linalg.norm(h, axis=-1, keepdims=True)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    om = h / rn**2
    if a_pert_N is not None:
        a = _as_vec3(a_pert_N, "a_pert_N")
        a_h = np.sum(a * h, axis=-1, keepdims=True) / hn
        om = om + (rn * a_h / hn) * (r / rn)
    return om


def relative_from_orbits(r_chief_N, v_chief_N, r_dep_N, v_dep_N, a_pert_chief_N=None):
    """Exact (nonlinear) relative state of a deputy in the chief's Hill frame (S&J eqs 14.8-14.10).

    rho_H = [HN] (r_dep - r_chief); rhodot_H = [HN] ((v_dep - v_chief) - omega_HN x (r_dep - r_chief))
    (transport theorem). ``a_pert_chief_N`` (the chief's non-Keplerian acceleration) makes the
    frame rate exact for perturbed orbits (see ``omega_HN_N``). All inputs (..., 3);
    returns (rho_H, rhodot_H), each (..., 3).
    """
    rc = _as_vec3(r_chief_N, "r_chief_N")
    vc = _as_vec3(v_chief_N, "v_chief_N")
    rd = _as_vec3(r_dep_N, "r_dep_N")
    vd = _as_vec3(v_dep_N, "v_dep_N")
    C = dcm_HN(rc, vc)
    rho_N = rd - rc
    om = omega_HN_N(rc, vc, a_pert_chief_N)
    rhodot_N = (vd - vc) - np.cross(om, rho_N)
    return np.einsum("...ij,...j->...i", C, rho_N), np.einsum("...ij,...j->...i", C, rhodot_N)


def relative_to_inertial(rho_H, rhodot_H, r_chief_N, v_chief_N):
    """Inverse of ``relative_from_orbits`` for a Keplerian chief: deputy ECI state (r_dep_N, v_dep_N)."""
    rho = _as_vec3(rho_H, "rho_H")
    rhod = _as_vec3(rhodot_H, "rhodot_H")
    rc = _as_vec3(r_chief_N, "r_chief_N")
    vc = _as_vec3(v_chief_N, "v_chief_N")
    CT = np.swapaxes(dcm_HN(rc, vc), -1, -2)
    rho_N = np.einsum("...ij,...j->...i", CT, rho)
    v_rel = np.einsum("...ij,...j->...i", CT, rhod) + np.cross(omega_HN_N(rc, vc), rho_N)
    return rc + rho_N, vc + v_rel


def cw_propagate(x0_H, v0_H, n: float, t):
    """Clohessy-Wiltshire closed-form solution in the Hill frame (S&J eq 14.22; Vallado eq 6-66).

    Axes: x radial (outward), y along-track, z orbit normal; velocities are derivatives seen
    in the rotating Hill frame. Valid for a circular chief orbit of mean motion ``n`` [rad/s]
    and |rho| << r. ``t`` (K,) [s] is measured from the epoch of (x0_H, v0_H) (3,).
    Returns (x_H, v_H), each (K, 3).

        x  = (4 - 3c) x0 + s/n xd0 + 2/n (1 - c) yd0
        y  = 6 (s - nt) x0 + y0 - 2/n (1 - c) xd0 + (4 s - 3 n t)/n yd0
        z  = c z0 + s/n zd0
        xd = 3 n s x0 + c xd0 + 2 s yd0
        yd = -6 n (1 - c) x0 - 2 s xd0 + (4 c - 3) yd0
        zd = -n s z0 + c zd0,      with c = cos nt, s = sin nt.
    """
    x0 = _as_vec3(x0_H, "x0_H")
    v0 = _as_vec3(v0_H, "v0_H")
    if x0.shape != (3,) or v0.shape != (3,):
        raise ValueError("x0_H and v0_H must have shape (3,)")
    if not n > 0.0:
        raise ValueError(f"n = {n}: mean motion must be > 0")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {t.shape}")
    nt = n * t
    c, s = np.cos(nt), np.sin(nt)
    X, Y, Z = x0
    U, V, W = v0
    x = (4.0 - 3.0 * c) * X + s / n * U + 2.0 / n * (1.0 - c) * V
    y = 6.0 * (s - nt) * X + Y - 2.0 / n * (1.0 - c) * U + (4.0 * s - 3.0 * nt) / n * V
    z = c * Z + s / n * W
    xd = 3.0 * n * s * X + c * U + 2.0 * s * V
    yd = -6.0 * n * (1.0 - c) * X - 2.0 * s * U + (4.0 * c - 3.0) * V
    zd = -n * s * Z + c * W
    return np.stack([x, y, z], axis=-1), np.stack([xd, yd, zd], axis=-1)


def inertial_linear_rhs(x_rel_N, r_chief_N, mu: float = MU_EARTH, f_N=None) -> np.ndarray:
    """Linearised relative dynamics in the inertial frame, paper 002 eq 4.

    With x_rel = [rho, rhodot] (..., 6) (deputy minus chief, ECI components) and the chief
    position r_c (..., 3):  rho' = rhodot,
    rhodot' = -mu/r_c^3 (rho - 3 (rho . r_c)/r_c^2 r_c) + f,
    where f (..., 3) is the differential disturbance/thrust acceleration (default 0).
    Returns d x_rel / dt (..., 6).
    """
    x = np.asarray(x_rel_N, dtype=float)
    if x.ndim == 0 or x.shape[-1] != 6:
        raise ValueError(f"x_rel_N must have shape (..., 6), got {x.shape}")
    rc = _as_vec3(r_chief_N, "r_chief_N")
    rho = x[..., :3]
    rc2 = np.sum(rc * rc, axis=-1, keepdims=True)
    acc = -mu / rc2**1.5 * (rho - 3.0 * np.sum(rho * rc, axis=-1, keepdims=True) / rc2 * rc)
    if f_N is not None:
        acc = acc + _as_vec3(f_N, "f_N")
    return np.concatenate([x[..., 3:], acc], axis=-1)


def inertial_linear_propagate(x0_rel_N, r_chief_N, t, mu: float = MU_EARTH, rtol: float = 1e-12, atol: float = 1e-9):
    """Integrate paper 002 eq 4 (``inertial_linear_rhs``) with DOP853 along a given chief path.

    ``x0_rel_N`` (6,) relative state at t[0]; ``r_chief_N`` (K, 3) chief ECI positions sampled at
    ``t`` (K,), interpolated with a cubic spline (K >= 4 recommended). Returns (rho_N, rhodot_N),
    each (K, 3).
    """
    x0 = np.asarray(x0_rel_N, dtype=float)
    if x0.shape != (6,):
        raise ValueError(f"x0_rel_N must have shape (6,), got {x0.shape}")
    t = np.asarray(t, dtype=float)
    rc = _as_vec3(r_chief_N, "r_chief_N")
    if t.ndim != 1 or t.size < 2 or rc.shape != (t.size, 3):
        raise ValueError(f"need 1-D t with >= 2 samples and r_chief_N of shape (len(t), 3); got {t.shape}, {rc.shape}")
    spline = CubicSpline(t, rc, axis=0)
    sol = solve_ivp(lambda tt, y: inertial_linear_rhs(y, spline(tt), mu), (t[0], t[-1]), x0, method="DOP853", t_eval=t, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"relative propagation failed: {sol.message}")
    return sol.y[:3].T, sol.y[3:].T


def camera_dcm_from_pointing(boresight_N, up_hint_N) -> np.ndarray:
    """DCM [FN] of a frame with x along ``boresight_N`` and y along ``up_hint_N`` made orthogonal.

    Gram-Schmidt: x = b/|b|, y = unit(u - (u . x) x), z = x x y. Used for the inspector
    body B (and hence the camera C): paper 000 FCS has x along the optical axis and y "up" in
    the orbit plane. Raises ValueError if the hint is (nearly) parallel to the boresight.
    """
    b = _unit(_as_vec3(boresight_N, "boresight_N"), "boresight_N")
    u = _as_vec3(up_hint_N, "up_hint_N")
    y = u - np.sum(u * b, axis=-1, keepdims=True) * b
    if np.any(np.linalg.norm(y, axis=-1) < 1e-6 * np.linalg.norm(u, axis=-1)):
        raise ValueError("up_hint_N is parallel to the boresight; choose another hint")
    y = _unit(y, "up_hint_N")
    return np.stack([b, y, np.cross(b, y)], axis=-2)


def dcm_BN_from_lvlh(r_N, v_N, pointing: str = "along_track", target_N=None) -> np.ndarray:
    """Inspector body attitude [BN] at an epoch, frozen thereafter (paper 000 assumption 2).

    pointing = "along_track": x_B = +y_H (looking ahead along the velocity), y_B = +x_H (radial,
    "up", paper 000 FCS), z_B = x_B x y_B = -z_H (minus orbit normal).
    pointing = "target": x_B along ``target_N`` (the relative position of the target, N
    components), y_B = the radial direction made orthogonal to it (orbit normal if the target
    is straight above/below).
    """
    C_HN = dcm_HN(r_N, v_N)
    x_H, y_H, z_H = C_HN[..., 0, :], C_HN[..., 1, :], C_HN[..., 2, :]
    if pointing == "along_track":
        return camera_dcm_from_pointing(y_H, x_H)
    if pointing == "target":
        if target_N is None:
            raise ValueError('pointing = "target" needs target_N')
        tgt = _as_vec3(target_N, "target_N")
        try:
            return camera_dcm_from_pointing(tgt, x_H)
        except ValueError:
            return camera_dcm_from_pointing(tgt, z_H)
    raise ValueError(f'pointing = "{pointing}": must be "along_track" or "target"')


def dcm_CN_from_body(dcm_BN, dcm_CB=DCM_CB_PAPER000) -> np.ndarray:
    """Camera attitude [CN] = [CB][BN] (camera rigidly mounted in the inspector body)."""
    BN = np.asarray(dcm_BN, dtype=float)
    CB = np.asarray(dcm_CB, dtype=float)
    if BN.shape[-2:] != (3, 3) or CB.shape != (3, 3):
        raise ValueError("dcm_BN must be (..., 3, 3) and dcm_CB (3, 3)")
    return CB @ BN


def inertial_to_camera(dcm_CN, rho_N, rhodot_N):
    """Relative state in the inertially fixed camera frame: r_C = [CN] rho_N, v_C = [CN] rhodot_N.

    No transport term: omega_CN = 0 (paper 000 assumption 2). ``rho_N``, ``rhodot_N`` (..., 3).
    """
    C = np.asarray(dcm_CN, dtype=float)
    if C.shape != (3, 3):
        raise ValueError(f"dcm_CN must be (3, 3), got {C.shape}")
    return _as_vec3(rho_N, "rho_N") @ C.T, _as_vec3(rhodot_N, "rhodot_N") @ C.T
