// Rectified parallel stereo camera (DESIGN.md section 3) and the paper's general rig (paper 000
// eqs 2-3): the intrinsics and the base vector that the triangulation needs.
#pragma once

#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"

namespace stereonav {

/// Working range of pixel coordinates and disparities accepted by the triangulation entry points.
/// Inputs outside it return Status::kOutOfRange. The 170-degree debris camera (DESIGN.md 5.1)
/// puts a target 85 degrees off axis at |u - cx| = f * tan(85 deg) ~ 8e4 px, well inside.
namespace range {
constexpr double kMaxPixelOffsetPx = 524288.0;  //!< [px] |u - cx|, |v - cy| (2^19)
constexpr double kMinDisparityPx = 0.5;         //!< [px] below this the range is not observable
constexpr double kMaxDisparityPx = 16384.0;     //!< [px] (2^14)
constexpr double kMaxBaselineM = 8.0;           //!< [m]
constexpr double kMinFocalPx = 1.0;             //!< [px] below it x = f B / p underflows (found by fuzzing)
constexpr double kMinBaselineM = 1.0e-3;        //!< [m] 1 mm
constexpr double kMaxFocalBaselinePxM = 32768.0;//!< [px m] f * B (fixed-point headroom)
}  // namespace range

/// Rectified parallel stereo pair: left camera at the origin of the camera frame C (x boresight,
/// y towards the right camera = image u, z = image v), right camera at (0, B, 0).
template <typename S>
struct StereoCamera {
  S focal_px = S(0);    //!< [px] focal length f
  S cx_px = S(0);       //!< [px] principal point, u
  S cy_px = S(0);       //!< [px] principal point, v
  S baseline_m = S(0);  //!< [m] B, left to right camera along +y

  /// kOk when all are finite, f >= kMinFocalPx, kMinBaselineM <= B <= kMaxBaselineM and
  /// f*B <= kMaxFocalBaselinePxM; kInvalidArgument for f or B <= 0, kOutOfRange otherwise.
  Status validate() const {
    if (!is_finite(focal_px) || !is_finite(cx_px) || !is_finite(cy_px) || !is_finite(baseline_m))
      return Status::kNonFinite;
    if (!(focal_px > S(0)) || !(baseline_m > S(0))) return Status::kInvalidArgument;
    if (focal_px < S(range::kMinFocalPx) || baseline_m < S(range::kMinBaselineM) ||
        baseline_m > S(range::kMaxBaselineM) ||
        focal_px * baseline_m > S(range::kMaxFocalBaselinePxM))
      return Status::kOutOfRange;
    return Status::kOk;
  }
};

/// One camera of a general (non-parallel) rig in the paper's photogrammetric form (eqs 2-3):
/// image orientation matrix C (from the exterior angles alpha, omega, chi), focal length and
/// principal point; the camera centre is `centre_m` in the left camera's frame (ICS).
template <typename S>
struct PhotoCamera {
  Mat3<S> C = Mat3<S>::Identity();  //!< [-] image -> ICS matrix of eq 3
  S focal_px = S(0);                //!< [px]
  S cx_px = S(0);                   //!< [px]
  S cy_px = S(0);                   //!< [px]
  Vec3<S> centre_m = Vec3<S>::Zero();  //!< [m] projection centre in ICS (left camera: 0)
};

/// The image orientation matrix C of paper 000 (after eq 3) from the exterior orientation angles
/// alpha (longitudinal inclination), omega (transverse inclination), chi (rotation) [rad].
/// The paper prints c21 and c22 with cos(chi) and sin(chi) swapped in their second terms; as
/// printed C is not orthogonal (C C^T != I for generic angles). This is the corrected matrix:
///   c21 = cos a cos x - sin a sin w sin x,   c22 = -cos a sin x - sin a sin w cos x.
/// It has det C = -1 because it maps the left-handed photo triple (u, v, -f) into the ICS.
/// At (0, 90 deg, 0) it is the paper's C = [[0,0,-1],[1,0,0],[0,1,0]].
template <typename S>
inline Mat3<S> image_orientation_matrix(S alpha, S omega, S chi) {
  const S ca = std::cos(alpha), sa = std::sin(alpha);
  const S cw = std::cos(omega), sw = std::sin(omega);
  const S cx = std::cos(chi), sx = std::sin(chi);
  Mat3<S> c;
  c << cw * sx, cw * cx, -sw,
       ca * cx - sa * sw * sx, -ca * sx - sa * sw * cx, -sa * cw,
       sa * cx + ca * sw * sx, -sa * sx + ca * sw * cx, ca * cw;
  return c;
}

}  // namespace stereonav
