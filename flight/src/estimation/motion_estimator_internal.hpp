// Helpers shared by the motion estimator's translation units (motion_estimator.cpp and
// motion_estimator_weights.cpp); not part of the public interface.
#pragma once

#include <cstddef>

#include "stereonav/config/capacities.hpp"

namespace stereonav {
namespace estimator_detail {

/// Row and column of the six distinct entries of a symmetric 3x3 matrix, in the order of
/// lanes::inverse_factor_spd3's w: 00 01 02 11 12 22.
inline constexpr int kSymRow[6] = {0, 0, 0, 1, 1, 2};
inline constexpr int kSymCol[6] = {0, 1, 2, 1, 2, 2};

/// Rows the four-lane passes touch (the inlier metric, the weights): n rounded up to a multiple of four.
constexpr std::size_t metric_rows(std::size_t n) { return (n + 3) & ~std::size_t(3); }
static_assert(cap::kMaxLandmarks % 4 == 0, "the four-lane passes read four rows at a time");

}  // namespace estimator_detail
}  // namespace stereonav
