// Rotational dynamics of the observed body for the next-frame prediction of paper 001:
// Euler's equations with the gravity-gradient torque (paper 001 eq 1 and the torque above it)
// and the relative-attitude kinematics with the rate of the observer's frame (eq 2), integrated
// by classical RK4 with a bounded step count. Header-only, no heap, no exceptions.
#pragma once

#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"

namespace stereonav {

/// Mass properties and environment of the observed body T, seen from the observer frame C
/// (paper 001: frame 2 = T, frame 1 = C). Principal axes of T are its body axes.
template <typename S>
struct RigidBodyParams {
  Vec3<S> inertia_kgm2 = Vec3<S>::Ones();  //!< [kg m^2] principal moments (I_x, I_y, I_z) of T
  S gg_rate2_s2 = S(0);                    //!< [1/s^2] mu / R^3 (0 disables the gravity gradient)
  Vec3<S> r_hat_C = Vec3<S>(S(0), S(1), S(0));  //!< [-] unit vector Earth centre -> T, C components
  Vec3<S> omega_CN_C = Vec3<S>::Zero();    //!< [rad/s] rate of C relative to inertial N (paper: omega0)

  /// kOk when the moments are positive and satisfy the triangle inequality, r_hat is a unit
  /// vector (to 1e-3) and everything is finite.
  Status validate() const {
    if (!all_finite(inertia_kgm2) || !is_finite(gg_rate2_s2) || !all_finite(r_hat_C) || !all_finite(omega_CN_C))
      return Status::kNonFinite;
    const S a = inertia_kgm2(0), b = inertia_kgm2(1), c = inertia_kgm2(2);
    if (!(a > S(0) && b > S(0) && c > S(0))) return Status::kInvalidArgument;
    const S slack = S(1e-6) * (a + b + c);
    if (a > b + c + slack || b > a + c + slack || c > a + b + slack) return Status::kInvalidArgument;
    if (!(gg_rate2_s2 >= S(0))) return Status::kInvalidArgument;
    if (std::abs(r_hat_C.norm() - S(1)) > S(1e-3)) return Status::kInvalidArgument;
    return Status::kOk;
  }
};

/// Attitude and rate of T: dcm_TC (passive, v_T = dcm_TC v_C; the Krylov matrix A of paper 001)
/// and omega_TN_T, the inertial angular velocity of T in T components (omega of eq 1).
template <typename S>
struct RigidBodyState {
  Mat3<S> dcm_TC = Mat3<S>::Identity();  //!< [-]
  Vec3<S> omega_TN_T = Vec3<S>::Zero();  //!< [rad/s]
};

/// Gravity-gradient torque on T in T components, paper 001 (the expressions above eq 1):
/// M_x = 3 mu/R^3 (I_z - I_y) a_y a_z (cyclic), with a = dcm_TC r_hat_C the local vertical in T
/// (the paper's a_i3 for r_hat_C = z_C). The paper prints 5 mu/R^3 on x: a typo (DESIGN.md 5.6);
/// the factor is 3 on every axis (Schaub & Junkins eq 4.163).  [N m]
template <typename S>
inline Vec3<S> gravity_gradient_torque(const RigidBodyParams<S>& p, const Mat3<S>& dcm_TC) {
  const Vec3<S> a = dcm_TC * p.r_hat_C;
  const Vec3<S>& I = p.inertia_kgm2;
  const S k = S(3) * p.gg_rate2_s2;
  return Vec3<S>(k * (I(2) - I(1)) * a(1) * a(2), k * (I(0) - I(2)) * a(2) * a(0), k * (I(1) - I(0)) * a(0) * a(1));
}

/// Euler's dynamic equations, paper 001 eq 1: I_x w_x' + (I_z - I_y) w_y w_z = M_x (cyclic).
/// Returns omega' [rad/s^2].
template <typename S>
inline Vec3<S> euler_rates(const RigidBodyParams<S>& p, const Vec3<S>& w, const Vec3<S>& M) {
  const Vec3<S>& I = p.inertia_kgm2;
  return Vec3<S>((M(0) - (I(2) - I(1)) * w(1) * w(2)) / I(0), (M(1) - (I(0) - I(2)) * w(2) * w(0)) / I(1),
                 (M(2) - (I(1) - I(0)) * w(0) * w(1)) / I(2));
}

namespace rb_detail {
/// Passive DCM of scalar-first Euler parameters b (S&J eq 3.97), normalised by |b|^2.
template <typename S>
inline Mat3<S> dcm_from_beta(const Vec4<S>& b) {
  const S n2 = b.squaredNorm();
  const S b0 = b(0), b1 = b(1), b2 = b(2), b3 = b(3);
  Mat3<S> c;
  c << b0 * b0 + b1 * b1 - b2 * b2 - b3 * b3, S(2) * (b1 * b2 + b0 * b3), S(2) * (b1 * b3 - b0 * b2),
      S(2) * (b1 * b2 - b0 * b3), b0 * b0 - b1 * b1 + b2 * b2 - b3 * b3, S(2) * (b2 * b3 + b0 * b1),
      S(2) * (b1 * b3 + b0 * b2), S(2) * (b2 * b3 - b0 * b1), b0 * b0 - b1 * b1 - b2 * b2 + b3 * b3;
  return c / n2;
}

/// Scalar-first Euler parameters of a passive DCM (Sheppard's method, S&J eq 3.95), b0 >= 0.
template <typename S>
inline Vec4<S> beta_from_dcm(const Mat3<S>& c) {
  const S tr = c.trace();
  const S q[4] = {(S(1) + tr) / S(4), (S(1) + S(2) * c(0, 0) - tr) / S(4), (S(1) + S(2) * c(1, 1) - tr) / S(4),
                  (S(1) + S(2) * c(2, 2) - tr) / S(4)};
  int k = 0;
  for (int i = 1; i < 4; ++i)
    if (q[i] > q[k]) k = i;
  Vec4<S> b;
  const S bk = std::sqrt(q[k] > S(0) ? q[k] : S(0));
  const S d = S(4) * bk;
  if (k == 0) b << bk, (c(1, 2) - c(2, 1)) / d, (c(2, 0) - c(0, 2)) / d, (c(0, 1) - c(1, 0)) / d;
  if (k == 1) b << (c(1, 2) - c(2, 1)) / d, bk, (c(0, 1) + c(1, 0)) / d, (c(2, 0) + c(0, 2)) / d;
  if (k == 2) b << (c(2, 0) - c(0, 2)) / d, (c(0, 1) + c(1, 0)) / d, bk, (c(1, 2) + c(2, 1)) / d;
  if (k == 3) b << (c(0, 1) - c(1, 0)) / d, (c(2, 0) + c(0, 2)) / d, (c(1, 2) + c(2, 1)) / d, bk;
  return b(0) < S(0) ? Vec4<S>(-b) : b;
}

/// Time derivative of y = [beta_TC, omega_TN_T]: kinematics of the relative attitude
/// beta' = 1/2 B(beta) omega_TC_T with omega_TC_T = omega_TN_T - dcm_TC omega_CN_C (paper 001
/// eq 2, written singularity-free; S&J eq 3.104) and Euler's equations with GG torque (eq 1).
template <typename S>
inline void rhs(const RigidBodyParams<S>& p, const Vec4<S>& b, const Vec3<S>& w, Vec4<S>& db, Vec3<S>& dw) {
  const Mat3<S> A = dcm_from_beta(b);
  const Vec3<S> wr = w - A * p.omega_CN_C;
  db << S(0.5) * (-b(1) * wr(0) - b(2) * wr(1) - b(3) * wr(2)), S(0.5) * (b(0) * wr(0) - b(3) * wr(1) + b(2) * wr(2)),
      S(0.5) * (b(3) * wr(0) + b(0) * wr(1) - b(1) * wr(2)), S(0.5) * (-b(2) * wr(0) + b(1) * wr(1) + b(0) * wr(2));
  dw = euler_rates(p, w, gravity_gradient_torque(p, A));
}
}  // namespace rb_detail

/// Propagate (dcm_TC, omega_TN_T) over dt_s [s] with `steps` classical RK4 steps
/// (1..cap::kMaxRk4Steps; dt_s may be negative to run backwards, not zero). The attitude is
/// carried as Euler parameters and renormalised after every step. `out` is written only on kOk.
template <typename S>
inline Status propagate_rk4(const RigidBodyParams<S>& p, const RigidBodyState<S>& in, S dt_s, std::uint32_t steps,
                            RigidBodyState<S>& out) {
  const Status ps = p.validate();
  if (!ok(ps)) return ps;
  if (!is_finite(dt_s) || dt_s == S(0)) return Status::kBadTime;
  if (steps < 1 || steps > cap::kMaxRk4Steps) return Status::kOutOfRange;
  if (!all_finite(in.dcm_TC) || !all_finite(in.omega_TN_T)) return Status::kNonFinite;
  if ((in.dcm_TC * in.dcm_TC.transpose() - Mat3<S>::Identity()).cwiseAbs().maxCoeff() > S(1e-3))
    return Status::kInvalidArgument;
  const S h = dt_s / static_cast<S>(steps);
  Vec4<S> b = rb_detail::beta_from_dcm(in.dcm_TC);
  Vec3<S> w = in.omega_TN_T;
  for (std::uint32_t k = 0; k < steps; ++k) {
    Vec4<S> k1b, k2b, k3b, k4b;
    Vec3<S> k1w, k2w, k3w, k4w;
    rb_detail::rhs(p, b, w, k1b, k1w);
    rb_detail::rhs<S>(p, b + S(0.5) * h * k1b, w + S(0.5) * h * k1w, k2b, k2w);
    rb_detail::rhs<S>(p, b + S(0.5) * h * k2b, w + S(0.5) * h * k2w, k3b, k3w);
    rb_detail::rhs<S>(p, b + h * k3b, w + h * k3w, k4b, k4w);
    b += (h / S(6)) * (k1b + S(2) * k2b + S(2) * k3b + k4b);
    w += (h / S(6)) * (k1w + S(2) * k2w + S(2) * k3w + k4w);
    b.normalize();
  }
  if (!all_finite(b) || !all_finite(w)) return Status::kNonFinite;
  out.dcm_TC = rb_detail::dcm_from_beta(b);
  out.omega_TN_T = w;
  return Status::kOk;
}

}  // namespace stereonav
