// Modified Rodrigues parameters (MRP): DCM conversions, composition, shadow set, kinematics.
// Conventions follow Schaub & Junkins, "Analytical Mechanics of Space Systems" (cited by paper 000
// as Schaub et al. 2009) and Basilisk's rigidBodyKinematics: C(sigma) is the passive DCM, and
// C(compose(s1, s2)) = C(s2) * C(s1).
#pragma once

#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"

namespace stereonav {

/// Cross-product (skew) matrix [v x], paper 000 text under eq 12.
template <typename S>
inline Mat3<S> skew(const Vec3<S>& v) {
  Mat3<S> m;
  m << S(0), -v(2), v(1),
       v(2), S(0), -v(0),
       -v(1), v(0), S(0);
  return m;
}

/// Passive DCM of an MRP, paper 000 eq 12: A = I + (8[s x]^2 - 4(1 - s^T s)[s x]) / (1 + s^T s)^2.
/// No input checks: for inner loops whose inputs are already validated.
/// Entry by entry, with [s x]^2 = s s^T - s^T s I: the same operations as the matrix form
/// I + (8 [s x] [s x] - 4 (1 - s^T s) [s x]) / (1 + s^T s)^2 (bit for bit where the compiler does
/// not fuse multiply-adds), without the 3x3 product and its 18 zero terms.
template <typename S>
inline Mat3<S> dcm_from_mrp(const Vec3<S>& sigma) {
  const S x = sigma(0), y = sigma(1), z = sigma(2);
  const S s2 = sigma.squaredNorm();
  const S den = (S(1) + s2) * (S(1) + s2);
  const S c = S(4) * (S(1) - s2);
  const S xy = S(8) * (x * y), xz = S(8) * (x * z), yz = S(8) * (y * z);
  Mat3<S> A;
  A(0, 0) = S(1) + (S(-8) * (z * z + y * y)) / den;
  A(1, 1) = S(1) + (S(-8) * (z * z + x * x)) / den;
  A(2, 2) = S(1) + (S(-8) * (y * y + x * x)) / den;
  A(0, 1) = (xy + c * z) / den;
  A(1, 0) = (xy - c * z) / den;
  A(0, 2) = (xz - c * y) / den;
  A(2, 0) = (xz + c * y) / den;
  A(1, 2) = (yz + c * x) / den;
  A(2, 1) = (yz - c * x) / den;
  return A;
}

/// Quaternion (Euler parameters, scalar first: beta0, beta1..3) of a passive DCM by Sheppard's
/// method (Schaub & Junkins eq 3.94-3.95), picking the largest of the four squares for stability.
template <typename S>
inline Vec4<S> quat_from_dcm(const Mat3<S>& C) {
  const S tr = C.trace();
  const S b2[4] = {(S(1) + tr) / S(4), (S(1) + S(2) * C(0, 0) - tr) / S(4),
                   (S(1) + S(2) * C(1, 1) - tr) / S(4), (S(1) + S(2) * C(2, 2) - tr) / S(4)};
  int k = 0;
  for (int i = 1; i < 4; ++i) {
    if (b2[i] > b2[k]) k = i;
  }
  Vec4<S> b;
  const S bk = std::sqrt(b2[k] > S(0) ? b2[k] : S(0));
  const S q = S(4) * bk;
  switch (k) {
    case 0:
      b << bk, (C(1, 2) - C(2, 1)) / q, (C(2, 0) - C(0, 2)) / q, (C(0, 1) - C(1, 0)) / q;
      break;
    case 1:
      b << (C(1, 2) - C(2, 1)) / q, bk, (C(0, 1) + C(1, 0)) / q, (C(2, 0) + C(0, 2)) / q;
      break;
    case 2:
      b << (C(2, 0) - C(0, 2)) / q, (C(0, 1) + C(1, 0)) / q, bk, (C(1, 2) + C(2, 1)) / q;
      break;
    default:
      b << (C(0, 1) - C(1, 0)) / q, (C(2, 0) + C(0, 2)) / q, (C(1, 2) + C(2, 1)) / q, bk;
      break;
  }
  if (b(0) < S(0)) b = -b;  // short way round: beta0 >= 0
  return b;
}

/// Passive DCM of a unit quaternion (scalar first), Schaub & Junkins eq 3.90.
template <typename S>
inline Mat3<S> dcm_from_quat(const Vec4<S>& b) {
  Mat3<S> C;
  const S b0 = b(0), b1 = b(1), b2 = b(2), b3 = b(3);
  C << b0 * b0 + b1 * b1 - b2 * b2 - b3 * b3, S(2) * (b1 * b2 + b0 * b3), S(2) * (b1 * b3 - b0 * b2),
       S(2) * (b1 * b2 - b0 * b3), b0 * b0 - b1 * b1 + b2 * b2 - b3 * b3, S(2) * (b2 * b3 + b0 * b1),
       S(2) * (b1 * b3 + b0 * b2), S(2) * (b2 * b3 - b0 * b1), b0 * b0 - b1 * b1 - b2 * b2 + b3 * b3;
  return C;
}

/// MRP of a unit quaternion: sigma = beta_{1..3} / (1 + beta0) (Schaub & Junkins eq 3.144).
/// With beta0 >= 0 this gives the short set, |sigma| <= 1.
template <typename S>
inline Vec3<S> mrp_from_quat(const Vec4<S>& b) {
  const Vec4<S> q = (b(0) < S(0)) ? Vec4<S>(-b) : b;
  return q.template tail<3>() / (S(1) + q(0));
}

/// Unit quaternion (scalar first) of an MRP, Schaub & Junkins eq 3.145.
template <typename S>
inline Vec4<S> quat_from_mrp(const Vec3<S>& s) {
  const S s2 = s.squaredNorm();
  Vec4<S> b;
  b(0) = (S(1) - s2) / (S(1) + s2);
  b.template tail<3>() = S(2) * s / (S(1) + s2);
  return b;
}

/// Short-set MRP (|sigma| <= 1) of a passive DCM: the inverse of eq 12, via the quaternion.
template <typename S>
inline Vec3<S> mrp_from_dcm(const Mat3<S>& C) {
  return mrp_from_quat(quat_from_dcm(C));
}

/// Shadow set sigma_s = -sigma / |sigma|^2: the same attitude, the other way round.
/// Undefined at sigma = 0 (returns kDegenerate and leaves out unchanged).
template <typename S>
inline Status mrp_shadow(const Vec3<S>& sigma, Vec3<S>& out) {
  if (!all_finite(sigma)) return Status::kNonFinite;
  const S s2 = sigma.squaredNorm();
  if (!(s2 > S(0))) return Status::kDegenerate;
  out = -sigma / s2;
  return Status::kOk;
}

/// Switch to the shadow set when |sigma| > 1, so the result always has |sigma| <= 1.
template <typename S>
inline Vec3<S> mrp_short(const Vec3<S>& sigma) {
  const S s2 = sigma.squaredNorm();
  return (s2 > S(1)) ? Vec3<S>(-sigma / s2) : sigma;
}

/// MRP composition with C(result) = C(s2) * C(s1) (first s1, then s2), Schaub & Junkins eq 3.152,
/// as in Basilisk's addMRP: if the denominator is near zero, s1 is replaced by its shadow set; the
/// result is mapped to the short set. No checks: see the Status overload for entry points.
template <typename S>
inline Vec3<S> mrp_compose_unchecked(const Vec3<S>& s1_in, const Vec3<S>& s2) {
  Vec3<S> s1 = s1_in;
  S n1 = s1.squaredNorm();
  const S n2 = s2.squaredNorm();
  S den = S(1) + n1 * n2 - S(2) * s1.dot(s2);
  if (std::abs(den) < S(0.1) && n1 > S(0)) {
    s1 = -s1 / n1;
    n1 = s1.squaredNorm();
    den = S(1) + n1 * n2 - S(2) * s1.dot(s2);
  }
  const Vec3<S> num = (S(1) - n1) * s2 + (S(1) - n2) * s1 - S(2) * s2.cross(s1);
  return mrp_short<S>(num / den);
}

/// Checked composition entry point: C(out) = C(s2) * C(s1).
template <typename S>
inline Status mrp_compose(const Vec3<S>& s1, const Vec3<S>& s2, Vec3<S>& out) {
  if (!all_finite(s1) || !all_finite(s2)) return Status::kNonFinite;
  const Vec3<S> r = mrp_compose_unchecked(s1, s2);
  if (!all_finite(r)) return Status::kDegenerate;
  out = r;
  return Status::kOk;
}

/// Checked MRP -> DCM entry point (eq 12).
template <typename S>
inline Status mrp_to_dcm(const Vec3<S>& sigma, Mat3<S>& C) {
  if (!all_finite(sigma)) return Status::kNonFinite;
  C = dcm_from_mrp(sigma);
  return Status::kOk;
}

/// Checked DCM -> MRP entry point: C must be a rotation (orthonormal, det +1) within tol.
template <typename S>
inline Status dcm_to_mrp(const Mat3<S>& C, Vec3<S>& sigma, S tol = S(1e-4)) {
  if (!all_finite(C)) return Status::kNonFinite;
  const S orth = (C * C.transpose() - Mat3<S>::Identity()).cwiseAbs().maxCoeff();
  if (orth > tol || C.determinant() < S(0)) return Status::kOutOfRange;
  sigma = mrp_from_dcm(C);
  return Status::kOk;
}

/// B(sigma) of the MRP kinematics d(sigma)/dt = 1/4 B(sigma) omega (Schaub & Junkins eq 3.161):
/// B = (1 - s^T s) I + 2 [s x] + 2 s s^T.
template <typename S>
inline Mat3<S> mrp_bmat(const Vec3<S>& s) {
  return (S(1) - s.squaredNorm()) * Mat3<S>::Identity() + S(2) * skew(s) +
         S(2) * s * s.transpose();
}

/// MRP kinematics d(sigma_BN)/dt = 1/4 B(sigma_BN) omega_BN_B  [1/s].
template <typename S>
inline Vec3<S> mrp_rate(const Vec3<S>& sigma, const Vec3<S>& omega) {
  return S(0.25) * mrp_bmat(sigma) * omega;
}

/// Principal rotation angle [rad] of an MRP: Phi = 4 atan|sigma| (of the short set).
template <typename S>
inline S mrp_principal_angle(const Vec3<S>& sigma) {
  return S(4) * std::atan(mrp_short(sigma).norm());
}

}  // namespace stereonav
