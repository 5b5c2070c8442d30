// Scalar and small fixed-size Eigen types. Flight code is templated on the scalar: float is the
// default on the target, double is available for tests and the ground tools (DESIGN.md section 3).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>

namespace stereonav {

#ifndef STEREONAV_REAL
#define STEREONAV_REAL double
#endif
/// The scalar the flight executable is built with (float on Cortex-M7, double on the host).
using real_t = STEREONAV_REAL;

template <typename S> using Vec2 = Eigen::Matrix<S, 2, 1>;
template <typename S> using Vec3 = Eigen::Matrix<S, 3, 1>;
template <typename S> using Vec4 = Eigen::Matrix<S, 4, 1>;
template <typename S> using Vec6 = Eigen::Matrix<S, 6, 1>;
template <typename S> using Mat3 = Eigen::Matrix<S, 3, 3>;
template <typename S> using Mat6 = Eigen::Matrix<S, 6, 6>;

/// True when every coefficient is finite (no NaN, no Inf).
template <typename Derived>
inline bool all_finite(const Eigen::MatrixBase<Derived>& m) {
  // (m - m) is zero for finite entries and NaN otherwise; one pass, no branches per entry.
  return ((m - m).array() == (m - m).array()).all();
}

template <typename S>
inline bool is_finite(S x) {
  return std::isfinite(x);
}

}  // namespace stereonav
