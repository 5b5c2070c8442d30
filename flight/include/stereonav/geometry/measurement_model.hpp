// Measurement model of paper 000 (eqs 10-13): unit vectors of the landmarks at t + 1, the same
// unit vectors predicted from frame t through the motion x = [sigma, r_c], and the cost L.
// Motion model (DESIGN.md section 3): p_{t+1} = A(sigma) (p_t - r_c), A from eq 12.
#pragma once

#include <cstddef>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/math/mrp.hpp"

namespace stereonav {

/// Eq 10: m_i = r2 / |r2|, the unit vector of a landmark at t + 1. Caller guarantees r2 != 0.
template <typename S>
inline Vec3<S> unit_vector(const Vec3<S>& r_PC_C) {
  return r_PC_C / r_PC_C.norm();
}

/// Eq 11: the same measurement predicted from frame t: A(sigma) r_i with
/// r_i = (r1 - r_c) / |r1 - r_c|. A is passed in so a caller evaluating many points builds it once.
template <typename S>
inline Vec3<S> predicted_unit_vector(const Mat3<S>& A, const Vec3<S>& r_c, const Vec3<S>& r1) {
  const Vec3<S> d = r1 - r_c;
  return A * (d / d.norm());
}

/// Squared residual of one landmark under eq 13: |m_i(M2) - m_i(M1 | x)|^2.
template <typename S>
inline S unit_vector_residual2(const Mat3<S>& A, const Vec3<S>& r_c, const Vec3<S>& r1,
                               const Vec3<S>& r2) {
  return (unit_vector(r2) - predicted_unit_vector(A, r_c, r1)).squaredNorm();
}

/// Eq 13 over the landmarks idx[0..n) (or 0..n when idx is null):
/// L = 1/n sum_i |m_i(M2) - m_i(M1 | x)|^2, with x = [sigma, r_c]. No checks: inner-loop form.
template <typename S>
inline S unit_vector_cost_unchecked(const Vec3<S>& sigma, const Vec3<S>& r_c, const Vec3<S>* r1,
                                    const Vec3<S>* r2, const std::uint32_t* idx, std::size_t n) {
  const Mat3<S> A = dcm_from_mrp(sigma);
  S sum = S(0);
  for (std::size_t k = 0; k < n; ++k) {
    const std::size_t i = idx ? idx[k] : k;
    sum += unit_vector_residual2(A, r_c, r1[i], r2[i]);
  }
  return sum / S(n);
}

/// Checked entry point of eq 13 over n <= cap::kMaxLandmarks points r1[i] (frame t) and r2[i]
/// (frame t + 1) in the camera frame [m]. Zero-length vectors (a landmark at the camera, or at
/// r_c) give kDegenerate; NaN/Inf give kNonFinite; L is written only when kOk.
template <typename S>
inline Status unit_vector_cost(const Vec3<S>& sigma, const Vec3<S>& r_c, const Vec3<S>* r1,
                               const Vec3<S>* r2, std::size_t n, S& L) {
  if (n == 0) return Status::kTooFewPoints;
  if (n > cap::kMaxLandmarks) return Status::kCapacityExceeded;
  if (r1 == nullptr || r2 == nullptr) return Status::kInvalidArgument;
  if (!all_finite(sigma) || !all_finite(r_c)) return Status::kNonFinite;
  for (std::size_t i = 0; i < n; ++i) {
    if (!all_finite(r1[i]) || !all_finite(r2[i])) return Status::kNonFinite;
    if (!(r2[i].squaredNorm() > S(0)) || !((r1[i] - r_c).squaredNorm() > S(0)))
      return Status::kDegenerate;
  }
  L = unit_vector_cost_unchecked<S>(sigma, r_c, r1, r2, nullptr, n);
  return Status::kOk;
}

}  // namespace stereonav
