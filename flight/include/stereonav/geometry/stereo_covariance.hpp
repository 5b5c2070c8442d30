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

/// The same covariance in factored form (the parallelogram identity on the u_L and u_R columns of
/// J, whose sum is (0, B/p, 0) and whose difference t is the depth direction):
///   Sigma = hsq * diag(0, 1/2, 1) + t t^T / 2,  hsq = (B/p)^2,
///   t = d(x, y, z)/du_R - d(x, y, z)/du_L = (2 f B/p^2, 2 (u_L - cx) B/p^2 - B/p, 2 (v_L - cy) B/p^2).
/// The lateral part hsq * diag(0, 1/2, 1) rotates with the camera axes only, so A Sigma A^T costs
/// one rank-one term per point once the axes' term is formed (MotionEstimator::compute_weights).
template <typename S>
inline void triangulation_covariance_factors(const StereoCamera<S>& cam, const Vec2<S>& uv_left, S u_right,
                                             Vec3<S>& t, S& hsq) {
  const S p = uv_left(0) - u_right;
  const S h = cam.baseline_m / p;
  const S h2 = S(2) * h / p;
  t << cam.focal_px * h2, (uv_left(0) - cam.cx_px) * h2 - h, (uv_left(1) - cam.cy_px) * h2;
  hsq = h * h;
}

/// Sigma from its factors (symmetric 3x3, [m^2] for unit pixel noise).
template <typename S>
inline Mat3<S> covariance_from_factors(const Vec3<S>& t, S hsq) {
  Mat3<S> C;
  C(0, 0) = S(0.5) * t(0) * t(0);
  C(0, 1) = C(1, 0) = S(0.5) * t(0) * t(1);
  C(0, 2) = C(2, 0) = S(0.5) * t(0) * t(2);
  C(1, 1) = S(0.5) * (t(1) * t(1) + hsq);
  C(1, 2) = C(2, 1) = S(0.5) * t(1) * t(2);
  C(2, 2) = S(0.5) * t(2) * t(2) + hsq;
  return C;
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
  // The six distinct entries, written element by element (no comma initialiser and temporary on
  // this per-point path). One finiteness test on their sum: an Inf or NaN entry makes it
  // non-finite (a finite sum that overflows refuses, never accepts).
  const S r00 = A * inv, r01 = B * inv, r02 = C * inv;
  const S r11 = (a * f - c * c) * inv, r12 = (b * c - a * e) * inv, r22 = (a * d - b * b) * inv;
  if (!is_finite(r00 + r01 + r02 + r11 + r12 + r22)) return false;
  out(0, 0) = r00;
  out(0, 1) = r01;
  out(0, 2) = r02;
  out(1, 0) = r01;
  out(1, 1) = r11;
  out(1, 2) = r12;
  out(2, 0) = r02;
  out(2, 1) = r12;
  out(2, 2) = r22;
  return true;
}

/// Squared distance of two triangulated points a, b with the first two moments of its noise.
/// With the factored covariances (unit pixel noise) Sigma = Sigma_a + Sigma_b = s diag(0, 1/2, 1) +
/// (t_a t_a^T + t_b t_b^T) / 2, s = hsq_a + hsq_b, and the separation v = p_a - p_b measured with
/// noise delta ~ N(0, sigma^2 Sigma): |v + delta|^2 has mean |v|^2 + sigma^2 tr Sigma and variance
/// 4 sigma^2 v^T Sigma v + 2 sigma^4 tr(Sigma^2) (a Gaussian quadratic form). The second term keeps
/// the moments right when the depth noise is as large as the separation (tens of metres of range).
template <typename S>
struct Distance2Moments {
  S d2{};   //!< [m^2] measured |v|^2 minus the noise mean sigma^2 tr Sigma
  S var{};  //!< [m^4] its variance (moments evaluated at the measured v)
};

/// The moments above on plain arrays of T = S, or of two lanes of S (math/lanes.hpp; the
/// estimator's pre-test forms a pair's moments at t and at t + 1 in one pass).
template <typename S, typename T>
inline Distance2Moments<T> distance2_moments_of(const T (&pa)[3], const T (&pb)[3], const T (&ta)[3], const T (&tb)[3],
                                                T hsq_a, T hsq_b, T sigma2) {
  const T v0 = pa[0] - pb[0], v1 = pa[1] - pb[1], v2 = pa[2] - pb[2];
  const T s = hsq_a + hsq_b;
  const T va = v0 * ta[0] + v1 * ta[1] + v2 * ta[2], vb = v0 * tb[0] + v1 * tb[1] + v2 * tb[2];
  const T half = T{} + S(0.5), quarter = T{} + S(0.25);
  const T vSv = s * (half * v1 * v1 + v2 * v2) + half * (va * va + vb * vb);
  const T tDa = half * ta[1] * ta[1] + ta[2] * ta[2], tDb = half * tb[1] * tb[1] + tb[2] * tb[2];
  const T naa = ta[0] * ta[0] + ta[1] * ta[1] + ta[2] * ta[2];
  const T nbb = tb[0] * tb[0] + tb[1] * tb[1] + tb[2] * tb[2];
  const T nab = ta[0] * tb[0] + ta[1] * tb[1] + ta[2] * tb[2];
  // tr(Sigma^2) = s^2 tr(D^2) + s (t_a^T D t_a + t_b^T D t_b) + (|t_a|^4 + |t_b|^4 + 2 (t_a . t_b)^2) / 4
  const T two = T{} + S(2);
  const T trSS = s * s * (T{} + S(1.25)) + s * (tDa + tDb) + quarter * (naa * naa + nbb * nbb + two * nab * nab);
  const T trS = (T{} + S(1.5)) * s + half * (naa + nbb);
  Distance2Moments<T> m;
  m.d2 = v0 * v0 + v1 * v1 + v2 * v2 - sigma2 * trS;
  m.var = (T{} + S(4)) * sigma2 * vSv + two * sigma2 * sigma2 * trSS;
  return m;
}

template <typename S>
inline Distance2Moments<S> distance2_moments(const Vec3<S>& pa, const Vec3<S>& pb, const Vec3<S>& ta,
                                             const Vec3<S>& tb, S hsq_a, S hsq_b, S sigma2) {
  const S a[3] = {pa(0), pa(1), pa(2)}, b[3] = {pb(0), pb(1), pb(2)};
  const S u[3] = {ta(0), ta(1), ta(2)}, w[3] = {tb(0), tb(1), tb(2)};
  return distance2_moments_of<S, S>(a, b, u, w, hsq_a, hsq_b, sigma2);
}

/// Rigidity: the squared distances of one pair of landmarks at two times agree within k standard
/// deviations of their difference. False when the difference or its variance is not finite.
template <typename S>
inline bool distances_agree(S d2_0, S var_0, S d2_1, S var_1, S k) {
  const S dd = d2_1 - d2_0;
  const S var = var_0 + var_1;
  if (!is_finite(dd) || !is_finite(var)) return false;
  return dd * dd <= k * k * var;
}

template <typename S>
inline bool distances_agree(const Distance2Moments<S>& m0, const Distance2Moments<S>& m1, S k) {
  return distances_agree(m0.d2, m0.var, m1.d2, m1.var, k);
}

}  // namespace stereonav
