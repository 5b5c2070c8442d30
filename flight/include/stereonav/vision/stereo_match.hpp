// Stereo matching along the epipolar row of a rectified pair (docs/frontend.md, step 2): zero-mean
// normalised cross-correlation (NCC) of a square patch over a bounded disparity window, a
// uniqueness test, a parabolic sub-pixel peak. Plain C++ over 8-bit images (no OpenCV, no heap).
#pragma once

#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"

namespace stereonav {
namespace vision {

/// A read-only view of an 8-bit single-channel image (row-major, `stride` bytes between rows).
struct GrayView {
  const std::uint8_t* data = nullptr;
  int width = 0;   //!< [px]
  int height = 0;  //!< [px]
  int stride = 0;  //!< [bytes]
  std::uint8_t at(int u, int v) const { return data[static_cast<long>(v) * stride + u]; }
};

/// Settings of one row search.
struct RowMatchConfig {
  int patch_half_px = 5;          //!< [px] patch = (2 h + 1)^2, h <= cap::kMaxPatchHalfPx
  float ncc_min = 0.8f;           //!< [-] best NCC must reach this
  float uniqueness = 0.8f;        //!< [-] accept if (1 - best) <= uniqueness * (1 - second best)
  float min_texture_dn = 2.0f;    //!< [DN] template standard deviation below this: flat, refused
};

/// Result of one row search: the matched column (sub-pixel) in the other image and its NCC.
struct RowMatch {
  float u_px = 0.0f;      //!< [px] matched column in `dst`
  float ncc = 0.0f;       //!< [-] NCC at the integer peak
  float second = -1.0f;   //!< [-] best NCC at least 2 px away from the peak (uniqueness test)
};

/// Search `dst` along row v for the patch of `src` centred at integer (u, v). Candidates are
/// the columns u - sign * d for d = d_min .. d_max (sign = +1: left image -> right image, where
/// the disparity d = u_L - u_R > 0; sign = -1: right -> left, the left-right check).
/// The peak is refined with a parabola through the NCC at d-1, d, d+1 (sub-pixel disparity).
/// Returns kOk; kInvalidArgument (bad window or config), kOutOfRange (patch leaves an image or no
/// candidate inside `dst`), kDegenerate (flat template), kRejected (NCC or uniqueness test failed).
Status match_along_row(const GrayView& src, const GrayView& dst, int u, int v, int d_min, int d_max, int sign,
                       const RowMatchConfig& cfg, RowMatch* out);

}  // namespace vision
}  // namespace stereonav
