"""Two-body + J2 orbits: Keplerian elements <-> Cartesian, and a tight numerical propagator.

Frame: N = Earth-centred inertial (ECI), z along the Earth's spin axis (the J2 symmetry axis).
Angles in radians, SI units. References: Vallado, *Fundamentals of Astrodynamics and
Applications* (4th ed.), algorithms 9 (RV2COE) and 10 (COE2RV), eq 8-30 (J2 acceleration),
eq 9-41 (secular RAAN rate); Schaub & Junkins (S&J) chapter 9 and 11.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

__all__ = [
    "MU_EARTH",
    "R_EARTH",
    "J2",
    "solve_kepler",
    "elements_to_rv",
    "rv_to_elements",
    "j2_acceleration",
    "two_body_j2_acceleration",
    "propagate",
    "circular_orbit_rv",
    "mean_motion",
    "raan_rate_j2",
]

MU_EARTH = 3.986004418e14  # [m^3/s^2] Earth gravitational parameter (EGM96 / WGS-84)
R_EARTH = 6378137.0  # [m] Earth equatorial radius (WGS-84)
J2 = 1.08262668e-3  # [-] Earth second zonal harmonic (EGM96 unnormalised)

_KEPLER_MAX_ITER = 50  # bounded Newton loop (converges in < 6 iterations for e < 0.9)
_KEPLER_TOL = 1e-14  # [rad]


def _as_vec3(x, name: str) -> np.ndarray:
    """Return ``x`` as float64 with a trailing axis of length 3 (ValueError otherwise)."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3), got {a.shape}")
    return a


def _as_time(t) -> np.ndarray:
    """Return ``t`` as a 1-D, strictly increasing float64 array (ValueError otherwise)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 1:
        raise ValueError(f"t must be a non-empty 1-D array, got shape {t.shape}")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise ValueError("t must be strictly increasing")
    return t


def mean_motion(a, mu: float = MU_EARTH):
    """Keplerian mean motion n = sqrt(mu / a^3) [rad/s] (Vallado eq 2-76)."""
    a = np.asarray(a, dtype=float)
    if np.any(a <= 0.0):
        raise ValueError("semi-major axis a must be > 0")
    return np.sqrt(mu / a**3)


def solve_kepler(M, e):
    """Eccentric anomaly E from Kepler's equation M = E - e sin E (Vallado algorithm 2).

    Newton iteration E <- E - (E - e sin E - M)/(1 - e cos E), started at E = M + e sin M,
    bounded to ``_KEPLER_MAX_ITER`` iterations; elliptic orbits only (0 <= e < 1).
    Vectorised over broadcastable M and e.
    """
    M = np.asarray(M, dtype=float)
    e = np.asarray(e, dtype=float)
    if np.any((e < 0.0) | (e >= 1.0)):
        raise ValueError("eccentricity must satisfy 0 <= e < 1 (elliptic orbits only)")
    Mw = np.mod(M + np.pi, 2.0 * np.pi) - np.pi
    E = Mw + e * np.sin(Mw)
    for _ in range(_KEPLER_MAX_ITER):
        dE = (E - e * np.sin(E) - Mw) / (1.0 - e * np.cos(E))
        E = E - dE
        if np.all(np.abs(dE) < _KEPLER_TOL):
            break
    return E + (M - Mw)


def _rot_pqw_to_n(raan, i, argp):
    """DCM columns: perifocal (P, Q, W) unit vectors in N, R3(-raan) R1(-i) R3(-argp) (Vallado eq 2-101)."""
    cO, sO = np.cos(raan), np.sin(raan)
    ci, si = np.cos(i), np.sin(i)
    cw, sw = np.cos(argp), np.sin(argp)
    P = np.stack([cO * cw - sO * sw * ci, sO * cw + cO * sw * ci, sw * si], axis=-1)
    Q = np.stack([-cO * sw - sO * cw * ci, -sO * sw + cO * cw * ci, cw * si], axis=-1)
    W = np.stack([sO * si, -cO * si, ci], axis=-1)
    return P, Q, W


def elements_to_rv(a, e, i, raan, argp, M, mu: float = MU_EARTH):
    """Cartesian ECI state from classical elements (Vallado algorithm 10, COE2RV).

    Arguments (broadcastable): semi-major axis a [m], eccentricity e (0 <= e < 1),
    inclination i, right ascension of the ascending node raan, argument of perigee argp,
    mean anomaly M [rad]. Returns (r_N, v_N), each (..., 3) [m], [m/s].
    """
    a, e, i, raan, argp, M = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (a, e, i, raan, argp, M)))
    if np.any(a <= 0.0):
        raise ValueError("semi-major axis a must be > 0")
    E = solve_kepler(M, e)
    p = a * (1.0 - e**2)
    nu = 2.0 * np.arctan2(np.sqrt(1.0 + e) * np.sin(E / 2.0), np.sqrt(1.0 - e) * np.cos(E / 2.0))
    r = p / (1.0 + e * np.cos(nu))
    P, Q, _ = _rot_pqw_to_n(raan, i, argp)
    vfac = np.sqrt(mu / p)
    r_N = (r * np.cos(nu))[..., None] * P + (r * np.sin(nu))[..., None] * Q
    v_N = (-vfac * np.sin(nu))[..., None] * P + (vfac * (e + np.cos(nu)))[..., None] * Q
    return r_N, v_N


def rv_to_elements(r_N, v_N, mu: float = MU_EARTH):
    """Osculating classical elements from an ECI state (Vallado algorithm 9, RV2COE).

    Returns a tuple (a, e, i, raan, argp, M) with angles in [0, 2 pi) (i in [0, pi]).
    Degenerate cases, documented: for i == 0 the node is undefined and raan = 0 (the node
    line is taken along N x); for e == 0 the perigee is undefined and argp = 0 (M is then the
    argument of latitude). Elliptic orbits only (raises ValueError otherwise).
    """
    r = _as_vec3(r_N, "r_N")
    v = _as_vec3(v_N, "v_N")
    r, v = np.broadcast_arrays(r, v)
    rn = np.linalg.norm(r, axis=-1)
    vn2 = np.sum(v * v, axis=-1)
    h = np.cross(r, v)
    hn = np.linalg.norm(h, axis=-1)
    if np.any(rn == 0.0) or np.any(hn == 0.0):
        raise ValueError("r_N and v_N must be non-zero and not parallel")
    energy = vn2 / 2.0 - mu / rn
    if np.any(energy >= 0.0):
        raise ValueError("state is not elliptic (specific energy >= 0)")
    a = -mu / (2.0 * energy)
    evec = ((vn2 - mu / rn)[..., None] * r - np.sum(r * v, axis=-1)[..., None] * v) / mu
    e = np.linalg.norm(evec, axis=-1)
    inc = np.arccos(np.clip(h[..., 2] / hn, -1.0, 1.0))
    nvec = np.stack([-h[..., 1], h[..., 0], np.zeros_like(hn)], axis=-1)  # z x h
    nn = np.linalg.norm(nvec, axis=-1)
    eq = nn < 1e-12 * hn
    nhat = np.where(eq[..., None], np.array([1.0, 0.0, 0.0]), nvec / np.where(eq, 1.0, nn)[..., None])
    raan = np.where(eq, 0.0, np.mod(np.arctan2(nhat[..., 1], nhat[..., 0]), 2.0 * np.pi))
    hhat = h / hn[..., None]
    # In-plane angles measured from the node line, positive about h.
    mhat = np.cross(hhat, nhat)
    circ = e < 1e-11
    ehat = np.where(circ[..., None], nhat, evec / np.where(circ, 1.0, e)[..., None])
    argp = np.mod(np.arctan2(np.sum(ehat * mhat, axis=-1), np.sum(ehat * nhat, axis=-1)), 2.0 * np.pi)
    fhat = np.cross(hhat, ehat)
    nu = np.arctan2(np.sum(r * fhat, axis=-1), np.sum(r * ehat, axis=-1))
    E = 2.0 * np.arctan2(np.sqrt(1.0 - e) * np.sin(nu / 2.0), np.sqrt(1.0 + e) * np.cos(nu / 2.0))
    M = np.mod(E - e * np.sin(E), 2.0 * np.pi)
    return tuple(np.asarray(x)[()] for x in (a, e, inc, raan, argp, M))


def j2_acceleration(r_N, mu: float = MU_EARTH, j2: float = J2, r_eq: float = R_EARTH) -> np.ndarray:
    """J2 perturbing acceleration in ECI (Vallado eq 8-30), (..., 3) -> (..., 3) [m/s^2].

    a = -3/2 J2 mu R^2 / r^5 * [x (1 - 5 z^2/r^2), y (1 - 5 z^2/r^2), z (3 - 5 z^2/r^2)].
    """
    r = _as_vec3(r_N, "r_N")
    rn2 = np.sum(r * r, axis=-1, keepdims=True)
    rn = np.sqrt(rn2)
    z2 = r[..., 2:3] ** 2 / rn2
    fac = -1.5 * j2 * mu * r_eq**2 / rn**5
    return fac * np.concatenate([r[..., 0:1] * (1.0 - 5.0 * z2), r[..., 1:2] * (1.0 - 5.0 * z2), r[..., 2:3] * (3.0 - 5.0 * z2)], axis=-1)


def two_body_j2_acceleration(r_N, j2: bool = True, mu: float = MU_EARTH) -> np.ndarray:
    """Point-mass gravity -mu r / r^3 (Vallado eq 1-14) plus optionally the J2 term (eq 8-30)."""
    r = _as_vec3(r_N, "r_N")
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    acc = -mu * r / rn**3
    if j2:
        acc = acc + j2_acceleration(r, mu=mu)
    return acc


def propagate(r0_N, v0_N, t, j2: bool = True, mu: float = MU_EARTH, rtol: float = 1e-12, atol_m: float = 1e-6):
    """Propagate one or several ECI states under two-body (+J2) gravity with DOP853.

    Equations of motion r'' = -mu r/r^3 + a_J2(r) (Vallado eqs 1-14, 8-30), integrated with
    scipy ``solve_ivp(method="DOP853", rtol=rtol, atol)`` where atol is ``atol_m`` [m] on
    positions and ``atol_m * 1e-3`` [m/s] on velocities; outputs at t_eval = t.

    ``r0_N``, ``v0_N``: (3,) or (M, 3) states at time t[0] (several states are integrated in
    one call, sharing the step sequence so that their differences are consistent).
    ``t``: (K,) strictly increasing times [s]. Returns (r_N, v_N) of shape (K, 3), or
    (K, M, 3) for stacked input.
    """
    r0 = _as_vec3(r0_N, "r0_N")
    v0 = _as_vec3(v0_N, "v0_N")
    if r0.shape != v0.shape or r0.ndim > 2:
        raise ValueError(f"r0_N and v0_N must both be (3,) or (M, 3), got {r0.shape} and {v0.shape}")
    t = _as_time(t)
    single = r0.ndim == 1
    r0m = r0.reshape(-1, 3)
    v0m = v0.reshape(-1, 3)
    m = r0m.shape[0]
    y0 = np.concatenate([r0m.ravel(), v0m.ravel()])
    atol = np.concatenate([np.full(3 * m, atol_m), np.full(3 * m, atol_m * 1e-3)])

    def rhs(_t, y):
        r = y[: 3 * m].reshape(m, 3)
        return np.concatenate([y[3 * m :], two_body_j2_acceleration(r, j2=j2, mu=mu).ravel()])

    if t.size == 1:
        y = y0[:, None]
    else:
        sol = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", t_eval=t, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"orbit propagation failed: {sol.message}")
        y = sol.y
    r = y[: 3 * m].T.reshape(t.size, m, 3)
    v = y[3 * m :].T.reshape(t.size, m, 3)
    if single:
        return r[:, 0, :], v[:, 0, :]
    return r, v


def circular_orbit_rv(altitude_m: float, inclination_rad: float = 0.0, raan_rad: float = 0.0, arg_lat_rad: float = 0.0, mu: float = MU_EARTH, r_eq: float = R_EARTH):
    """ECI state on a circular orbit of radius R_EARTH + altitude (Vallado algorithm 10 with e = 0).

    ``arg_lat_rad`` is the argument of latitude u = argp + nu at the epoch. Returns (r_N, v_N), (3,).
    """
    if altitude_m <= -r_eq:
        raise ValueError(f"altitude_m = {altitude_m}: orbit radius must be > 0")
    return elements_to_rv(r_eq + altitude_m, 0.0, inclination_rad, raan_rad, 0.0, arg_lat_rad, mu=mu)


def raan_rate_j2(a, e, i, mu: float = MU_EARTH, j2: float = J2, r_eq: float = R_EARTH):
    """Secular J2 node regression dRAAN/dt = -3/2 n J2 (R/p)^2 cos i [rad/s] (Vallado eq 9-41)."""
    p = np.asarray(a, dtype=float) * (1.0 - np.asarray(e, dtype=float) ** 2)
    return -1.5 * mean_motion(a, mu) * j2 * (r_eq / p) ** 2 * np.cos(i)
