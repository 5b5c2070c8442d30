"""Rigid-body attitude truth: Euler's equations, gravity-gradient torque, MRP kinematics.

State: sigma_BN (MRP of body B relative to inertial N, short set) and omega_BN_B (angular
velocity of B relative to N, B components). Conventions of ``mrp.py`` (passive DCMs,
Basilisk-compatible). References: Schaub & Junkins (S&J) eq 4.34 (Euler's equations),
eq 4.163 (gravity gradient), eq 3.163 (MRP kinematics), eq 3.104 (Euler-parameter kinematics,
used inside ``propagate``), section 4.4.3 (axisymmetric torque-free motion); paper 001
(Simakov & Ustyugov) eq 1 and the torque expressions above it.
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from .mrp import mrp_short, mrp_to_dcm, mrp_to_quat, quat_to_mrp
from .orbits import MU_EARTH

__all__ = [
    "inertia_matrix",
    "gravity_gradient_torque",
    "euler_rhs",
    "propagate",
    "TRUTH_RTOL",
    "TRUTH_ATOL",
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


# Tolerances of the truth simulation (``scenario.simulate_truth``), chosen by an accuracy
# budget (docs/montecarlo.md, "Truth accuracy budget"): over the 200 s debris-approach run the
# attitude differs from the rtol = atol = 1e-12 solution by < 1e-8 rad (measured ~1e-9 rad at
# most over dispersed tumbles) and the rate by < 1e-9 rad/s, i.e. 4-5 orders of magnitude below
# the best per-pair estimator error (~2.4e-4 rad at 10-20 m) and below what 0.1 px of pixel noise
# can resolve; tested in tests/python/test_sim_dynamics.py. ``propagate`` itself defaults to 1e-12.
TRUTH_RTOL = 1e-10
TRUTH_ATOL = 1e-12


def _fast_position(r_of_t):
    """r_N(t) -> (x, y, z) Python floats, cheap enough for the ODE right-hand side.

    A ``CubicSpline`` (what ``_position_function`` builds from sampled positions) is evaluated
    from its own piecewise-polynomial coefficients with Horner's rule on plain floats: the same
    spline (identical coefficients, agreement to rounding), without scipy's per-call overhead
    (~20 us). On a uniform grid the interval is found by division, otherwise by bisection.
    """
    if r_of_t is None:
        return None
    if isinstance(r_of_t, CubicSpline) and r_of_t.c.ndim == 3 and r_of_t.c.shape[0] == 4 and r_of_t.c.shape[2] == 3:
        xs = r_of_t.x.tolist()
        c = r_of_t.c  # (4, n_intervals, 3): c[m, i, j] multiplies (t - x_i)^(3 - m)
        coef = np.ascontiguousarray(c.transpose(1, 2, 0)).reshape(c.shape[1], 12).tolist()  # [i][4 j + m]
        n = len(coef)
        x0 = xs[0]
        h = (xs[-1] - xs[0]) / n
        uniform = bool(np.all(np.abs(np.diff(r_of_t.x) - h) <= 1e-9 * abs(h)))

        def r_fast(t):
            if uniform:
                i = int((t - x0) / h)
                i = 0 if i < 0 else (n - 1 if i > n - 1 else i)
                if i > 0 and t < xs[i]:
                    i -= 1
                elif i < n - 1 and t >= xs[i + 1]:
                    i += 1
            else:
                i = bisect.bisect_right(xs, t) - 1
                i = 0 if i < 0 else (n - 1 if i > n - 1 else i)
            d = t - xs[i]
            a0, a1, a2, a3, b0, b1, b2, b3, c0, c1, c2, c3 = coef[i]
            return (((a0 * d + a1) * d + a2) * d + a3, ((b0 * d + b1) * d + b2) * d + b3,
                    ((c0 * d + c1) * d + c2) * d + c3)

        return r_fast

    def r_call(t):
        v = np.asarray(r_of_t(t), dtype=float).reshape(3)
        return (float(v[0]), float(v[1]), float(v[2]))

    return r_call


def _make_rhs(I: np.ndarray, r_of_t, mu: float):
    """ODE right-hand side for y = [beta_BN (scalar-first Euler parameters), omega_BN_B].

    Kinematics beta' = 1/2 [B(beta)] omega (S&J eq 3.104), Euler's equations with the
    gravity-gradient torque (eqs 4.34, 4.163), with r_B = [BN(beta)] r_N (eq 3.97, divided by
    |beta|^2 so a slightly unnormalised beta still gives a rotation). Written out on Python
    floats with the inertia and its inverse precomputed: a 3x3 np.cross/matmul costs more in
    call overhead than the arithmetic, and this is called ~10^3 times per trial.
    """
    (I11, I12, I13), (I21, I22, I23), (I31, I32, I33) = I.tolist()
    (J11, J12, J13), (J21, J22, J23), (J31, J32, J33) = np.linalg.inv(I).tolist()
    rpos = _fast_position(r_of_t)
    k3 = 3.0 * mu

    def rhs(t, y):
        b0, b1, b2, b3, w1, w2, w3 = y.tolist()
        h1 = I11 * w1 + I12 * w2 + I13 * w3
        h2 = I21 * w1 + I22 * w2 + I23 * w3
        h3 = I31 * w1 + I32 * w2 + I33 * w3
        L1 = h2 * w3 - h3 * w2  # -omega x (I omega)
        L2 = h3 * w1 - h1 * w3
        L3 = h1 * w2 - h2 * w1
        if rpos is not None:
            x, yy, z = rpos(t)
            q00, q11, q22, q33 = b0 * b0, b1 * b1, b2 * b2, b3 * b3
            q01, q02, q03, q12, q13, q23 = b0 * b1, b0 * b2, b0 * b3, b1 * b2, b1 * b3, b2 * b3
            n2 = q00 + q11 + q22 + q33
            rx = ((q00 + q11 - q22 - q33) * x + 2.0 * (q12 + q03) * yy + 2.0 * (q13 - q02) * z) / n2
            ry = (2.0 * (q12 - q03) * x + (q00 - q11 + q22 - q33) * yy + 2.0 * (q23 + q01) * z) / n2
            rz = (2.0 * (q13 + q02) * x + 2.0 * (q23 - q01) * yy + (q00 - q11 - q22 + q33) * z) / n2
            R2 = rx * rx + ry * ry + rz * rz
            k = k3 / (R2 * R2 * math.sqrt(R2))  # 3 mu / R^5
            g1 = I11 * rx + I12 * ry + I13 * rz
            g2 = I21 * rx + I22 * ry + I23 * rz
            g3 = I31 * rx + I32 * ry + I33 * rz
            L1 += k * (ry * g3 - rz * g2)
            L2 += k * (rz * g1 - rx * g3)
            L3 += k * (rx * g2 - ry * g1)
        return np.array((0.5 * (-b1 * w1 - b2 * w2 - b3 * w3), 0.5 * (b0 * w1 - b3 * w2 + b2 * w3),
                         0.5 * (b3 * w1 + b0 * w2 - b1 * w3), 0.5 * (-b2 * w1 + b1 * w2 + b0 * w3),
                         J11 * L1 + J12 * L2 + J13 * L3, J21 * L1 + J22 * L2 + J23 * L3,
                         J31 * L1 + J32 * L2 + J33 * L3))

    return rhs


def propagate(sigma0_BN, omega0_BN_B, inertia_B, t, r_N=None, mu: float = MU_EARTH, rtol: float = 1e-12, atol: float = 1e-12):
    """Propagate a rigid body's attitude with Euler's equations (DOP853); MRPs in and out.

    I omega' = -omega x I omega + L (S&J eq 4.34). With ``r_N`` (len(t), 3) [m] (the body's ECI
    position at the times ``t``, interpolated with a cubic spline) or a callable r_N(t) -> (3,),
    the gravity-gradient torque of ``gravity_gradient_torque`` is applied; otherwise the motion
    is torque-free.

    The attitude is integrated as Euler parameters (beta' = 1/2 B(beta) omega, S&J eq 3.104),
    which have no singularity: one integration over the whole span, no shadow-set events and
    restarts as an MRP state needs. The outputs are converted to the short MRP set
    (``quat_to_mrp`` normalises beta, so the constraint drift of order rtol never enters), which
    is the MRP solution d sigma/dt = 1/4 B(sigma) omega (eq 3.163) with shadow switches at
    |sigma| = 1.

    Arguments: ``sigma0_BN`` (3,), ``omega0_BN_B`` (3,) [rad/s] at t[0]; ``inertia_B`` (3,) or
    (3, 3) [kg m^2]; ``t`` (K,) strictly increasing [s]; ``rtol``/``atol`` of DOP853 (the truth
    simulation uses ``TRUTH_RTOL``/``TRUTH_ATOL``). Returns (sigma_BN, omega_BN_B), (K, 3).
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
    y0 = np.concatenate([mrp_to_quat(mrp_short(s0)), w0])
    if t.size == 1:
        return mrp_short(s0)[None].copy(), w0[None].copy()
    rhs = _make_rhs(I, r_of_t, mu)
    sol = solve_ivp(rhs, (t[0], t[-1]), y0, method="DOP853", t_eval=t, rtol=rtol, atol=atol)
    if sol.status != 0 or sol.t.size != t.size:
        raise RuntimeError(f"attitude propagation failed: {sol.message}")
    return quat_to_mrp(sol.y[:4].T), np.ascontiguousarray(sol.y[4:].T)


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
