// Relative translational dynamics in the inertial frame, paper 002 eq 4, and its discretisation:
// the closed-form state transition for a constant gravity-gradient matrix, the process noise of a
// white acceleration (Van Loan's integral, as a series in G), and the chief's two-body step.
// Header-only, fixed-size, no heap, no loops without a compile-time bound.
#pragma once

#include <cmath>

#include "stereonav/core/types.hpp"

namespace stereonav {

/// Gravity-gradient matrix of paper 002 eq 4: rho'' = G(r_c) rho with
/// G = -mu / r_c^3 (I - 3 r_c r_c^T / r_c^2) [1/s^2], r_c the chief's ECI position [m].
template <typename S>
inline Mat3<S> gravity_gradient(const Vec3<S>& r_chief_N, S mu) {
  const S r2 = r_chief_N.squaredNorm();
  const S r = std::sqrt(r2);
  const S k = mu / (r2 * r);
  return (Mat3<S>::Identity() - (S(3) / r2) * (r_chief_N * r_chief_N.transpose())) * (-k);
}

/// State transition over dt [s] of x = [rho, rho_dot] under eq 4 with G constant over the step,
/// in closed form: G = -n^2 P_perp + 2 n^2 P_par (n^2 = mu/r^3, P_par = u u^T along the chief's
/// radius), so Phi = [[C, S], [G S, C]] with C = cos(n dt) P_perp + cosh(sqrt2 n dt) P_par and
/// S = sin(n dt)/n P_perp + sinh(sqrt2 n dt)/(sqrt2 n) P_par. The "- 1" parts are formed as
/// -2 sin^2(x/2) and 2 sinh^2(y/2) so that the small gravity-gradient term is not lost.
template <typename S>
inline Mat6<S> relative_transition(const Vec3<S>& r_chief_N, S mu, S dt) {
  const S r2 = r_chief_N.squaredNorm();
  const S n = std::sqrt(mu / (r2 * std::sqrt(r2)));  // [rad/s]
  const Vec3<S> u = r_chief_N / std::sqrt(r2);
  const Mat3<S> Ppar = u * u.transpose();
  const Mat3<S> Pperp = Mat3<S>::Identity() - Ppar;
  const S a = n * dt, b = std::sqrt(S(2)) * n * dt;
  const S sa = std::sin(a / S(2)), sb = std::sinh(b / S(2));
  const S cos_m1 = -S(2) * sa * sa, cosh_m1 = S(2) * sb * sb;
  // sin(a)/n and sinh(b)/(sqrt2 n), written as dt * sinc to stay exact for n -> 0.
  const S sinc_a = a > S(1e-4) ? std::sin(a) / a : S(1) - a * a / S(6);
  const S sinhc_b = b > S(1e-4) ? std::sinh(b) / b : S(1) + b * b / S(6);
  const Mat3<S> C = Mat3<S>::Identity() + cos_m1 * Pperp + cosh_m1 * Ppar;
  const Mat3<S> Sm = (dt * sinc_a) * Pperp + (dt * sinhc_b) * Ppar;
  const Mat3<S> G = (-n * n) * Pperp + (S(2) * n * n) * Ppar;
  Mat6<S> Phi;
  Phi.template topLeftCorner<3, 3>() = C;
  Phi.template topRightCorner<3, 3>() = Sm;
  Phi.template bottomLeftCorner<3, 3>() = G * Sm;
  Phi.template bottomRightCorner<3, 3>() = C;
  return Phi;
}

/// Discrete process noise over dt [s] of a white acceleration of power spectral density q
/// [m^2/s^3] per axis acting on eq 4 (Van Loan's integral Q = q int_0^dt Phi(t) B B^T Phi(t)^T dt,
/// B = [0; I]), expanded to second order in G dt^2 (the next term is ~(G dt^2)^3 relative:
/// 1e-22 in MEO at 1 s, 3e-12 in LEO at 10 s):
///   Q_rr = q (dt^3/3 I + G dt^5/15 + 2 G^2 dt^7/315)
///   Q_rv = q (dt^2/2 I + G dt^4/6 + G^2 dt^6/45)
///   Q_vv = q (dt I + G dt^3/3 + G^2 dt^5/15).
template <typename S>
inline Mat6<S> relative_process_noise(const Vec3<S>& r_chief_N, S mu, S dt, S q) {
  const Mat3<S> G = gravity_gradient(r_chief_N, mu);
  const Mat3<S> G2 = G * G;
  const Mat3<S> I = Mat3<S>::Identity();
  const S t2 = dt * dt, t3 = t2 * dt, t4 = t3 * dt, t5 = t4 * dt, t6 = t5 * dt, t7 = t6 * dt;
  Mat6<S> Q;
  Q.template topLeftCorner<3, 3>() = q * (I * (t3 / S(3)) + G * (t5 / S(15)) + G2 * (S(2) * t7 / S(315)));
  Q.template topRightCorner<3, 3>() = q * (I * (t2 / S(2)) + G * (t4 / S(6)) + G2 * (t6 / S(45)));
  Q.template bottomLeftCorner<3, 3>() = Q.template topRightCorner<3, 3>().transpose();
  Q.template bottomRightCorner<3, 3>() = q * (I * dt + G * (t3 / S(3)) + G2 * (t5 / S(15)));
  return Q;
}

/// Two-body acceleration -mu r / |r|^3 [m/s^2] (the chief's own orbit between GNSS fixes).
template <typename S>
inline Vec3<S> two_body_acceleration(const Vec3<S>& r_N, S mu) {
  const S r2 = r_N.squaredNorm();
  return r_N * (-mu / (r2 * std::sqrt(r2)));
}

/// One classical Runge-Kutta 4 step of the chief's two-body orbit over h [s] (in place).
template <typename S>
inline void chief_rk4_step(Vec3<S>& r_N, Vec3<S>& v_N, S mu, S h) {
  const Vec3<S> k1r = v_N, k1v = two_body_acceleration(r_N, mu);
  const Vec3<S> k2r = v_N + k1v * (h / S(2)), k2v = two_body_acceleration<S>(r_N + k1r * (h / S(2)), mu);
  const Vec3<S> k3r = v_N + k2v * (h / S(2)), k3v = two_body_acceleration<S>(r_N + k2r * (h / S(2)), mu);
  const Vec3<S> k4r = v_N + k3v * h, k4v = two_body_acceleration<S>(r_N + k3r * h, mu);
  r_N += (k1r + S(2) * k2r + S(2) * k3r + k4r) * (h / S(6));
  v_N += (k1v + S(2) * k2v + S(2) * k3v + k4v) * (h / S(6));
}

/// J2 acceleration [m/s^2] in ECI with z the Earth's spin axis (Vallado eq 8-30):
/// a = -3/2 J2 mu R^2 / r^5 [x (1 - 5 z^2/r^2), y (1 - 5 z^2/r^2), z (3 - 5 z^2/r^2)].
template <typename S>
inline Vec3<S> j2_acceleration(const Vec3<S>& r_N, S mu, S j2, S r_eq_m) {
  const S r2 = r_N.squaredNorm();
  const S r = std::sqrt(r2);
  const S z2 = r_N(2) * r_N(2) / r2;
  const S fac = S(-1.5) * j2 * mu * r_eq_m * r_eq_m / (r2 * r2 * r);
  return Vec3<S>(r_N(0) * (S(1) - S(5) * z2), r_N(1) * (S(1) - S(5) * z2), r_N(2) * (S(3) - S(5) * z2)) * fac;
}

/// Gravity at r_N: two-body plus J2 (j2 = 0: two-body only) [m/s^2].
template <typename S>
inline Vec3<S> gravity_acceleration(const Vec3<S>& r_N, S mu, S j2, S r_eq_m) {
  Vec3<S> a = two_body_acceleration(r_N, mu);
  if (j2 != S(0)) a += j2_acceleration(r_N, mu, j2, r_eq_m);
  return a;
}

/// The nonlinear relative acceleration g(r_c + rho) - g(r_c) [m/s^2] of which eq 4 is the first-order
/// term. The two-body part without cancellation (Battin 1999, section 8.4, f(q)):
/// -mu / |r_d|^3 (rho - F r_c), q = (2 r_c.rho + rho.rho) / r_c^2,
/// F = (1 + q)^(3/2) - 1 = q (3 + 3q + q^2) / (1 + (1 + q)^(3/2)); plus the difference of J2.
template <typename S>
inline Vec3<S> relative_gravity(const Vec3<S>& r_chief_N, const Vec3<S>& rho_N, S mu, S j2, S r_eq_m) {
  const Vec3<S> r_d = r_chief_N + rho_N;
  const S q = (S(2) * r_chief_N.dot(rho_N) + rho_N.squaredNorm()) / r_chief_N.squaredNorm();
  const S s = std::sqrt(S(1) + q);
  const S F = q * (S(3) + S(3) * q + q * q) / (S(1) + (S(1) + q) * s);
  const S rd2 = r_d.squaredNorm();
  Vec3<S> a = (rho_N - F * r_chief_N) * (-mu / (rd2 * std::sqrt(rd2)));
  if (j2 != S(0)) a += j2_acceleration(r_d, mu, j2, r_eq_m) - j2_acceleration(r_chief_N, mu, j2, r_eq_m);
  return a;
}

/// One RK4 step over h [s] of the chief (r_c, v_c) and the relative state (rho, rho_dot) under
/// the nonlinear gravity (two-body + J2 per j2; both in place): the exact relative motion whose
/// linearisation is eq 4.
template <typename S>
inline void relative_rk4_step(Vec3<S>& rc, Vec3<S>& vc, Vec3<S>& rho, Vec3<S>& rhod, S mu, S j2, S r_eq_m, S h) {
  const S h2 = h / S(2);
  const Vec3<S> k1r = vc, k1v = gravity_acceleration(rc, mu, j2, r_eq_m);
  const Vec3<S> k1p = rhod, k1d = relative_gravity(rc, rho, mu, j2, r_eq_m);
  const Vec3<S> r2 = rc + k1r * h2, p2 = rho + k1p * h2;
  const Vec3<S> k2r = vc + k1v * h2, k2v = gravity_acceleration(r2, mu, j2, r_eq_m);
  const Vec3<S> k2p = rhod + k1d * h2, k2d = relative_gravity(r2, p2, mu, j2, r_eq_m);
  const Vec3<S> r3 = rc + k2r * h2, p3 = rho + k2p * h2;
  const Vec3<S> k3r = vc + k2v * h2, k3v = gravity_acceleration(r3, mu, j2, r_eq_m);
  const Vec3<S> k3p = rhod + k2d * h2, k3d = relative_gravity(r3, p3, mu, j2, r_eq_m);
  const Vec3<S> r4 = rc + k3r * h, p4 = rho + k3p * h;
  const Vec3<S> k4r = vc + k3v * h, k4v = gravity_acceleration(r4, mu, j2, r_eq_m);
  const Vec3<S> k4p = rhod + k3d * h, k4d = relative_gravity(r4, p4, mu, j2, r_eq_m);
  const S w = h / S(6);
  rc += (k1r + S(2) * k2r + S(2) * k3r + k4r) * w;
  vc += (k1v + S(2) * k2v + S(2) * k3v + k4v) * w;
  rho += (k1p + S(2) * k2p + S(2) * k3p + k4p) * w;
  rhod += (k1d + S(2) * k2d + S(2) * k3d + k4d) * w;
}

/// One RK4 step of the chief alone under two-body + J2 (j2 = 0: chief_rk4_step) [s] (in place).
template <typename S>
inline void chief_rk4_step_j2(Vec3<S>& r_N, Vec3<S>& v_N, S mu, S j2, S r_eq_m, S h) {
  const S h2 = h / S(2);
  const Vec3<S> k1r = v_N, k1v = gravity_acceleration(r_N, mu, j2, r_eq_m);
  const Vec3<S> k2r = v_N + k1v * h2, k2v = gravity_acceleration<S>(r_N + k1r * h2, mu, j2, r_eq_m);
  const Vec3<S> k3r = v_N + k2v * h2, k3v = gravity_acceleration<S>(r_N + k2r * h2, mu, j2, r_eq_m);
  const Vec3<S> k4r = v_N + k3v * h, k4v = gravity_acceleration<S>(r_N + k3r * h, mu, j2, r_eq_m);
  r_N += (k1r + S(2) * k2r + S(2) * k3r + k4r) * (h / S(6));
  v_N += (k1v + S(2) * k2v + S(2) * k3v + k4v) * (h / S(6));
}

}  // namespace stereonav
