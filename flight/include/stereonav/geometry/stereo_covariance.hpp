// First-order covariance of a parallel-stereo triangulated point (paper 000 eq 9 linearised):
// the Jacobian of (x, y, z) with respect to the measured pixels (u_L, v_L, u_R).
#pragma once

#include "stereonav/core/types.hpp"
#include "stereonav/geometry/stereo_camera.hpp"

namespace stereonav {

/// d(x, y, z)/d(u_L, v_L, u_R) of eq 9, x = fB/p, y = (u_L - cx)B/p, z = (v_L - cy)B/p,
/// p = u_L - u_R. Units m/px. Caller guarantees p > 0.
template <typename S>
inline Mat3<S> triangulation_jacobian(const StereoCamera<S>& cam, const Vec2<S>& uv_left, S u_right) {
  const S p = uv_left(0) - u_right;
  const S h = cam.baseline_m / p;  // B/p
  const S h2 = h / p;              // B/p^2
  const S du = uv_left(0) - cam.cx_px, dv = uv_left(1) - cam.cy_px;
  Mat3<S> J;
  J << -cam.focal_px * h2, S(0), cam.focal_px * h2,
       h - du * h2, S(0), du * h2,
       -dv * h2, h, dv * h2;
  return J;
}

/// Covariance [m^2] of the triangulated point for unit i.i.d. pixel noise (1 px^2 on each of
/// u_L, v_L, u_R): Sigma = J J^T. Multiply by sigma_px^2 for the physical covariance.
template <typename S>
inline Mat3<S> triangulation_covariance_unit(const StereoCamera<S>& cam, const Vec2<S>& uv_left, S u_right) {
  const Mat3<S> J = triangulation_jacobian(cam, uv_left, u_right);
  return J * J.transpose();
}

/// Inverse of a symmetric positive-definite 3x3 matrix by the adjugate; false (out untouched)
/// when it is not positive definite or not finite.
template <typename S>
inline bool inverse_spd3(const Mat3<S>& M, Mat3<S>& out) {
  const S a = M(0, 0), b = M(0, 1), c = M(0, 2), d = M(1, 1), e = M(1, 2), f = M(2, 2);
  const S A = d * f - e * e, B = c * e - b * f, C = b * e - c * d;
  const S det = a * A + b * B + c * C;
  if (!(a > S(0)) || !(a * d - b * b > S(0)) || !(det > S(0)) || !is_finite(det)) return false;
  const S inv = S(1) / det;
  if (!is_finite(inv)) return false;  // det denormal: 1/det overflows (found by fuzzing)
  Mat3<S> r;
  r << A * inv, B * inv, C * inv,
       B * inv, (a * f - c * c) * inv, (b * c - a * e) * inv,
       C * inv, (b * c - a * e) * inv, (a * d - b * b) * inv;
  if (!all_finite(r)) return false;
  out = r;
  return true;
}

}  // namespace stereonav
