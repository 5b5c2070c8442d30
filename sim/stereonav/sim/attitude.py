"""Rigid-body attitude truth: Euler's equations, gravity-gradient torque, MRP kinematics.

State: sigma_BN (MRP of body B relative to inertial N, short set) and omega_BN_B (angular
velocity of B relative to N, B components). Conventions of ``mrp.py`` (passive DCMs,
Basilisk-compatible). References: Schaub & Junkins (S&J) eq 4.34 (Euler's equations),
eq 4.163 (gravity gradient), eq 3.163 (MRP kinematics), section 4.4.3 (axisymmetric
torque-free motion); paper 001 (Simakov & Ustyugov) eq 1 and the torque expressions above it.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from .mrp import mrp_short, mrp_to_dcm
from .orbits import MU_EARTH

__all__ = [
    "inertia_matrix",
    "gravity_gradient_torque",
    "euler_rhs",
    "propagate",
    "kinetic_energy",
    "angular_momentum_N",
    "axisymmetric_torque_free",
]


def inertia_matrix(inertia) -> np.ndarray:
    """Return a (3, 3) symmetric positive-definite inertia matrix [kg m^2] from (3,) principal moments or (3, 3)."""
    I = np.asarray(inertia, dtype=float)
    if I.shape == (3,):
        I = np.diag(I)
    if I.shape != (3, 3):
        raise ValueError(f"inertia must be (3,) principal moments or (3, 3), got {I.shape}")
    if not np.allclose(I, I.T, rtol=0.0, atol=1e-12 * np.max(np.abs(I))):
        raise ValueError("inertia matrix must be symmetric")
    if np.any(np.linalg.eigvalsh(I) <= 0.0):
        raise ValueError("inertia matrix must be positive definite")
    return I


def gravity_gradient_torque(r_B, inertia_B, mu: float = MU_EARTH) -> np.ndarray:
    """Gravity-gradient torque L = 3 mu / R^5 * r_B x (I r_B) = 3 mu / R^3 r_hat x (I r_hat) (S&J eq 4.163).

    ``r_B`` (..., 3): position of the body's centre of mass relative to the Earth's centre, in
    body components [m]. Returns (..., 3) [N m].

    For principal axes this reads L_x = 3 mu/R^3 (I_z - I_y) r_y r_z (cyclic), which is paper
    001's expression with a_i3 = r_hat components. Paper 001 prints 5 mu/R^3 on the x axis:
    that is a typo (DESIGN.md section 5.6); the factor is 3 on every axis, as implemented here.
    """
    r = np.asarray(r_B, dtype=float)
    if r.ndim == 0 or r.shape[-1] != 3:
        raise ValueError(f"r_B must have shape (..., 3), got {r.shape}")
    I = inertia_matrix(inertia_B)
    rn = np.linalg.norm(r, axis=-1, keepdims=True)
    if np.any(rn == 0.0):
        raise ValueError("r_B must be non-zero")
    return 3.0 * mu / rn**5 * np.cross(r, r @ I.T)


def euler_rhs(omega_B, inertia_B, torque_B=None) -> np.ndarray:
    """Euler's rotational equations I omega' = -omega x (I omega) + L (S&J eq 4.34; paper 001 eq 1)."""
    w = np.asarray(omega_B, dtype=float)
    I = inertia_matrix(inertia_B)
    L = np.zeros_like(w) if torque_B is None else np.asarray(torque_B, dtype=float)
    return np.linalg.solve(I, (-np.cross(w, w @ I.T) + L)[..., None])[..., 0]


def _make_rhs(I: np.ndarray, r_of_t, mu: float):
    """Build the ODE right-hand side for y = [sigma_BN, omega_BN_B] (S&J eqs 3.163, 4.34, 4.163)."""
    I_inv = np.linalg.inv(I)

    def rhs(t, y):
        s, w = y[:3], y[3:]
        s2 = s @ s
        # B(s) omega written out (mrp_bmat) to keep the per-call overhead low.
        sdot = 0.25 * ((1.0 - s2) * w + 2.0 * np.cross(s, w) + 2.0 * (s @ w) * s)
        torque = -np.cross(w, I @ w)
        if r_of_t is not None:
            r_B = mrp_to_dcm(s) @ r_of_t(t)
            rn = np.sqrt(r_B @ r_B)
            torque = torque + 3.0 * mu / rn**5 * np.cross(r_B, I @ r_B)
        return np.concatenate([sdot, I_inv @ torque])

    return rhs


def _shadow_event(_t, y):
    """Event function |sigma|^2 - 1: crosses zero upwards when the MRP leaves the short set."""
    return y[:3] @ y[:3] - 1.0


_shadow_event.terminal = True
_shadow_event.direction = 1.0


def propagate(sigma0_BN, omega0_BN_B, inertia_B, t, r_N=None, mu: float = MU_EARTH, rtol: float = 1e-12, atol: float = 1e-12, max_switches: int = 100000):
    """Propagate a rigid body's attitude with Euler's equations and MRP kinematics (DOP853).

    d sigma/dt = 1/4 B(sigma) omega (S&J eq 3.163), I omega' = -omega x I omega + L (eq 4.34).
    With ``r_N`` (len(t), 3) [m] (the body's ECI position at the times ``t``, interpolated with a
    cubic spline) or a callable r_N(t) -> (3,), the gravity-gradient torque of
    ``gravity_gradient_torque`` is applied; otherwise the motion is torque-free.

    Shadow switch: a terminal event stops the integration when |sigma| reaches 1, sigma is
    replaced by its shadow -sigma/|sigma|^2 (S&J eq 3.148; same attitude, continuous omega)
    and the integration restarts, so every output is the short set (|sigma| <= 1).

    Arguments: ``sigma0_BN`` (3,), ``omega0_BN_B`` (3,) [rad/s] at t[0]; ``inertia_B`` (3,) or
    (3, 3) [kg m^2]; ``t`` (K,) strictly increasing [s]. Returns (sigma_BN, omega_BN_B), (K, 3).
    """
    s0 = np.asarray(sigma0_BN, dtype=float)
    w0 = np.asarray(omega0_BN_B, dtype=float)
    if s0.shape != (3,) or w0.shape != (3,):
        raise ValueError(f"sigma0_BN and omega0_BN_B must have shape (3,), got {s0.shape}, {w0.shape}")
    I = inertia_matrix(inertia_B)
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 1 or (t.size > 1 and np.any(np.diff(t) <= 0.0)):
        raise ValueError("t must be a non-empty, strictly increasing 1-D array")
    r_of_t = _position_function(r_N, t)
    rhs = _make_rhs(I, r_of_t, mu)
    y = np.concatenate([mrp_short(s0), w0])
    out = np.empty((t.size, 6))
    out[0] = y
    t_now, k = t[0], 1
    for _ in range(max_switches):
        if k >= t.size:
            break
        sol = solve_ivp(rhs, (t_now, t[-1]), y, method="DOP853", t_eval=t[k:], rtol=rtol, atol=atol, events=_shadow_event)
        if sol.status == -1:
            raise RuntimeError(f"attitude propagation failed: {sol.message}")
        n_out = sol.t.size
        out[k : k + n_out] = sol.y.T
        k += n_out
        if sol.status != 1:
            break
        t_now = sol.t_events[0][0]
        y = sol.y_events[0][0].copy()
        y[:3] = -y[:3] / (y[:3] @ y[:3])
    else:
        raise RuntimeError("attitude propagation: too many shadow switches")
    if k < t.size:
        raise RuntimeError("attitude propagation stopped before the last output time")
    return mrp_short(out[:, :3]), out[:, 3:]


def _position_function(r_N, t: np.ndarray):
    """Return None, the given callable, or a cubic spline r(t) through samples r_N (len(t), 3)."""
    if r_N is None:
        return None
    if callable(r_N):
        return r_N
    r = np.asarray(r_N, dtype=float)
    if r.shape != (t.size, 3):
        raise ValueError(f"r_N must have shape (len(t), 3) = ({t.size}, 3), got {r.shape}")
    if t.size < 2:
        return lambda _tt: r[0]
    return CubicSpline(t, r, axis=0)


def kinetic_energy(omega_B, inertia_B) -> np.ndarray:
    """Rotational kinetic energy T = 1/2 omega^T I omega [J] (S&J eq 4.40), (..., 3) -> (...)."""
    w = np.asarray(omega_B, dtype=float)
    I = inertia_matrix(inertia_B)
    return 0.5 * np.sum(w * (w @ I.T), axis=-1)


def angular_momentum_N(sigma_BN, omega_BN_B, inertia_B) -> np.ndarray:
    """Angular momentum in inertial components H_N = [BN]^T I omega_B [kg m^2/s] (S&J eq 4.9)."""
    C = mrp_to_dcm(sigma_BN)
    I = inertia_matrix(inertia_B)
    H_B = np.asarray(omega_BN_B, dtype=float) @ I.T
    return np.einsum("...ji,...j->...i", C, H_B)


def _symmetry_axis(moments: np.ndarray, rtol: float = 1e-9) -> int:
    """Index of the symmetry axis of principal moments with two equal values (ValueError otherwise)."""
    for k in range(3):
        a, b = [j for j in range(3) if j != k]
        if abs(moments[a] - moments[b]) <= rtol * max(moments[a], moments[b]):
            return k
    raise ValueError(f"inertia {moments.tolist()} is not axisymmetric (no two equal principal moments)")


def axisymmetric_torque_free(omega0_B, inertia, t) -> np.ndarray:
    """Analytic omega_B(t) of a torque-free axisymmetric body (S&J section 4.4.3, eqs 4.57-4.60).

    With symmetry axis k (moment I_a), transverse moment I_t and the transverse axes (i, j) in
    cyclic order (i, j, k): omega_k is constant and the transverse component rotates in the
    body: with lambda = (I_t - I_a)/I_t * omega_k, Euler's equations give
    omega_i' = lambda omega_j and omega_j' = -lambda omega_i, hence
        omega_i(t) = omega_i0 cos(lambda t) + omega_j0 sin(lambda t)
        omega_j(t) = -omega_i0 sin(lambda t) + omega_j0 cos(lambda t).
    ``inertia`` must be (3,) principal moments with two equal values; ``t`` (K,) from the epoch
    of ``omega0_B`` (3,). Returns (K, 3) [rad/s]. (For the debris cylinder I = (0.08, 0.4, 0.4)
    the symmetry axis is x; with omega_x = 0 the body spins uniformly about a fixed transverse axis.)
    """
    moments = np.asarray(inertia, dtype=float)
    if moments.shape != (3,):
        raise ValueError(f"inertia must be (3,) principal moments, got {moments.shape}")
    w0 = np.asarray(omega0_B, dtype=float)
    if w0.shape != (3,):
        raise ValueError(f"omega0_B must have shape (3,), got {w0.shape}")
    k = _symmetry_axis(moments)
    i, j = (k + 1) % 3, (k + 2) % 3
    lam = (moments[i] - moments[k]) / moments[i] * w0[k]
    ph = lam * np.asarray(t, dtype=float)
    c, s = np.cos(ph), np.sin(ph)
    out = np.empty(np.shape(ph) + (3,))
    out[..., k] = w0[k]
    out[..., i] = w0[i] * c + w0[j] * s
    out[..., j] = -w0[i] * s + w0[j] * c
    return out
