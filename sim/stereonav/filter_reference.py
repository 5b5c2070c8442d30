"""An independent reference of the flight relative-navigation filter, built on filterpy.

:class:`FilterpyRelativeNav` runs paper 002's filter as the flight code does (docs/filter.md) --
eq 4 discretised by Van Loan's matrix exponential (``scipy.linalg.expm``, not the flight code's
closed form), the chief carried by the same two-body RK4, step 1 the line of sight, step 2 the
depth decorrelated from the bearing -- with every Kalman operation done by
``filterpy.kalman.ExtendedKalmanFilter`` (its ``predict`` and its Joseph-form ``update``). The
tests require the flight filter to agree with it to 1e-9, and ``tools/bench/
bench_filter_vs_filterpy.py`` times both per step. filterpy is imported when the class is built.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import expm

__all__ = ["van_loan", "gravity_gradient", "chief_rk4_step", "FilterpyRelativeNav", "MU_EARTH"]

MU_EARTH = 3.986004418e14  # [m^3/s^2]


def gravity_gradient(r_chief_N: np.ndarray, mu: float = MU_EARTH) -> np.ndarray:
    """Paper 002 eq 4: G = -mu/r^3 (I - 3 r r^T / r^2) [1/s^2]."""
    r = np.asarray(r_chief_N, dtype=float)
    rn = np.linalg.norm(r)
    return -mu / rn**3 * (np.eye(3) - 3.0 * np.outer(r, r) / rn**2)


def van_loan(r_chief_N: np.ndarray, dt: float, q: float, mu: float = MU_EARTH) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Q) of x' = A x + B w, A = [[0, I], [G, 0]], B = [0; I], E[w w^T] = q I delta (Van Loan 1978)."""
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, :3] = gravity_gradient(r_chief_N, mu)
    W = np.zeros((6, 6))
    W[3:, 3:] = q * np.eye(3)
    M = np.zeros((12, 12))
    M[:6, :6] = -A * dt
    M[:6, 6:] = W * dt
    M[6:, 6:] = A.T * dt
    E = expm(M)
    Phi = E[6:, 6:].T
    return Phi, Phi @ E[:6, 6:]


def chief_rk4_step(r: np.ndarray, v: np.ndarray, h: float, mu: float = MU_EARTH) -> tuple[np.ndarray, np.ndarray]:
    """One RK4 step of the two-body orbit over h [s]."""
    def acc(x):
        return -mu * x / np.linalg.norm(x) ** 3

    k1r, k1v = v, acc(r)
    k2r, k2v = v + k1v * h / 2, acc(r + k1r * h / 2)
    k3r, k3v = v + k2v * h / 2, acc(r + k2r * h / 2)
    k4r, k4v = v + k3v * h, acc(r + k3r * h)
    return r + (k1r + 2 * k2r + 2 * k3r + k4r) * h / 6, v + (k1v + 2 * k2v + 2 * k3v + k4v) * h / 6


class FilterpyRelativeNav:
    """The filter of docs/filter.md on filterpy's EKF (no gating: the comparison keeps every update;
    one linearisation per bearing: compare with ``bearing_iterations=1``).

    ``camera``: (focal_px, cx_px, cy_px, baseline_m); sigmas [px]; ``q`` [m^2/s^3]; state and
    covariance as ``x`` (6,) and ``P`` (6, 6).
    """

    def __init__(self, camera, pixel_sigma_px: float, match_sigma_px: float, q: float, x0, P0, r_chief_N, v_chief_N,
                 dcm_CN, max_substep_s: float = 10.0, mu: float = MU_EARTH):
        from filterpy.kalman import ExtendedKalmanFilter

        self.f, self.cx, self.cy, self.B = (float(c) for c in camera)
        self.sp, self.sm, self.q, self.mu, self.hmax = float(pixel_sigma_px), float(match_sigma_px), float(q), mu, max_substep_s
        self.ekf = ExtendedKalmanFilter(dim_x=6, dim_z=2)
        self.ekf.x = np.asarray(x0, dtype=float).copy()
        self.ekf.P = np.asarray(P0, dtype=float).copy()
        self.rc, self.vc = np.asarray(r_chief_N, float).copy(), np.asarray(v_chief_N, float).copy()
        self.dcm = np.asarray(dcm_CN, dtype=float)

    @property
    def x(self) -> np.ndarray:
        return self.ekf.x

    @property
    def P(self) -> np.ndarray:
        return self.ekf.P

    def predict(self, dt: float) -> None:
        n = max(1, int(np.ceil(dt / self.hmax)))
        h = dt / n
        for _ in range(n):
            self.rc, self.vc = chief_rk4_step(self.rc, self.vc, h / 2, self.mu)
            self.ekf.F, self.ekf.Q = van_loan(self.rc, h, self.q, self.mu)
            self.rc, self.vc = chief_rk4_step(self.rc, self.vc, h / 2, self.mu)
            self.ekf.predict()

    def _r_C(self, x):
        return self.dcm @ x[:3]

    def _bearing_h(self, x):
        r = self._r_C(x)
        return np.array([r[1] / r[0], r[2] / r[0]])

    def _bearing_H(self, x):
        r = self._r_C(x)
        dh = np.array([[-r[1] / r[0] ** 2, 1 / r[0], 0.0], [-r[2] / r[0] ** 2, 0.0, 1 / r[0]]])
        return np.hstack([dh @ self.dcm, np.zeros((2, 3))])

    def _bearing_z(self, uv_left):
        return np.array([(uv_left[0] - self.cx) / self.f, (uv_left[1] - self.cy) / self.f])

    def update_bearing(self, uv_left) -> None:
        """Step 1: the line of sight (y/x, z/x), R = (sigma_p / f)^2 I."""
        R = np.eye(2) * (self.sp / self.f) ** 2
        x_lin = self.ekf.x.copy()
        self._lin = (x_lin, self._bearing_h(x_lin), self._bearing_H(x_lin), self._bearing_z(uv_left))
        self.ekf.update(self._lin[3], self._bearing_H, self._bearing_h, R=R)

    def update_stereo(self, uv_left, uv_right) -> None:
        """Step 2: the depth f B / p decorrelated from this epoch's bearing (docs/filter.md)."""
        x_hat = self._r_C(self.ekf.x)[0]
        p_hat = self.f * self.B / x_hat
        Jx = np.array([-self.f * self.B / p_hat**2, 0.0, self.f * self.B / p_hat**2])
        Jb = np.array([[1 / self.f, 0.0, 0.0], [0.0, 1 / self.f, 0.0]])
        Sig = np.diag([self.sp**2, self.sp**2, self.sm**2])
        C21 = Jx @ Sig @ Jb.T
        W = C21 @ np.linalg.inv(Jb @ Sig @ Jb.T)
        R2 = Jx @ Sig @ Jx - W @ C21
        depth = self.f * self.B / (uv_left[0] - uv_right[0])
        x_lin, h1, H1, z1 = self._lin  # the bearing part at step 1's linearisation (docs/filter.md)
        z = np.array([depth - W @ z1])
        e1 = np.hstack([self.dcm[0], np.zeros(3)])
        self.ekf.update(z, lambda x: (e1 - W @ H1)[None, :],
                        lambda x: np.array([self._r_C(x)[0] - W @ (h1 + H1 @ (x - x_lin))]), R=np.array([[R2]]))
