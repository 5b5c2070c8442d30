// Triangulation by direct photogrammetric intersection, paper 000 eqs 2-9: the general rig, the
// parallel-stereo fast path (eq 9) and its fixed-point variant.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/geometry/stereo_camera.hpp"

namespace stereonav {

/// Eqs 8-9 for a camera the caller has already validated (StereoCamera::validate() == kOk): the
/// pixel checks of triangulate_parallel -- finite, offsets within range::kMaxPixelOffsetPx,
/// disparity positive and within [kMinDisparityPx, kMaxDisparityPx] -- then
/// (x, y, z) = B/p (f, u_L - cx, v_L - cy). Inline, for per-point loops (MotionEstimator::prepare);
/// r_PC_C is untouched unless kOk.
template <typename S>
inline Status triangulate_parallel_valid_camera(const StereoCamera<S>& cam, const Vec2<S>& uvl,
                                                const Vec2<S>& uvr, Vec3<S>& r_PC_C) {
  if (!all_finite(uvl) || !all_finite(uvr)) return Status::kNonFinite;
  const S du = uvl(0) - cam.cx_px;
  const S dv = uvl(1) - cam.cy_px;
  const S lim = S(range::kMaxPixelOffsetPx);
  if (std::abs(du) > lim || std::abs(dv) > lim || std::abs(uvr(0) - cam.cx_px) > lim) return Status::kOutOfRange;
  const S p = uvl(0) - uvr(0);  // transverse parallax, eq 8
  if (!(p > S(0))) return Status::kNonPositiveDisparity;
  if (p < S(range::kMinDisparityPx) || p > S(range::kMaxDisparityPx)) return Status::kOutOfRange;
  const S h = cam.baseline_m / p;  // H = B / p, eq 8
  r_PC_C << h * cam.focal_px, h * du, h * dv;  // eq 9
  return Status::kOk;
}

/// Parallel-stereo triangulation of one landmark, paper 000 eqs 8-9 in the DESIGN.md section 3
/// convention: p = u_L - u_R, (x, y, z) = B/p (f, u_L - cx, v_L - cy).
/// Returns kNonFinite, kNonPositiveDisparity or kOutOfRange (offsets, disparity) and leaves
/// r_PC_C untouched unless kOk.
template <typename S>
Status triangulate_parallel(const StereoCamera<S>& cam, const Vec2<S>& uv_left,
                            const Vec2<S>& uv_right, Vec3<S>& r_PC_C);

/// Batch form over `count` landmarks (count <= cap::kMaxLandmarks): points_C[i] and status[i]
/// per landmark; returns kOk when the call itself was valid (per-point failures in status[]),
/// kCapacityExceeded, or the camera's validation status.
template <typename S>
Status triangulate_parallel_batch(const StereoCamera<S>& cam, const Vec2<S>* uv_left,
                                  const Vec2<S>* uv_right, std::size_t count, Vec3<S>* points_C,
                                  Status* status);

/// General direct photogrammetric intersection, paper 000 eqs 2-7: R1 = C1 (u1, v1, -f1),
/// R2 = C2 (u2, v2, -f2) (image coordinates relative to the principal points), base vector
/// B = centre2 - centre1, and the scale H of R = H R1 from H (R1 x R2) = B x R2 (eq 6).
/// Eq 7 reads H off one component of that vector equation; with noisy rays the three components
/// disagree, so we take their least-squares value H = (B x R2).(R1 x R2) / |R1 x R2|^2, which is
/// each of eq 7's ratios when the rays intersect and eq 8 (H = B/p) for the parallel rig.
/// Returns kDegenerate for (nearly) parallel rays and kOutOfRange for points behind camera 1.
template <typename S>
Status triangulate_general(const PhotoCamera<S>& cam1, const PhotoCamera<S>& cam2,
                           const Vec2<S>& uv1, const Vec2<S>& uv2, Vec3<S>& r_PC_C);

// ---------------------------------------------------------------------------------------------
// Fixed point. Pixels and disparity in Q23.8 (int32, 1/256 px), focal length in Q23.8, baseline
// in Q15.16 metres, output points in Q15.16 metres (int32, +-32768 m, 15.3 um). One integer
// reciprocal per point, then integer multiplies and shifts only: no floating point at all.
// ---------------------------------------------------------------------------------------------

namespace fixed {
constexpr int kPixelFracBits = 8;   //!< Q.8 pixels
constexpr int kMetreFracBits = 16;  //!< Q.16 metres
constexpr int kRecipShift = 38;     //!< r = 2^38 / p_Q8 = 2^30 / p_px
constexpr int kScaleFracBits = 30;  //!< s = B / p in Q.30 metres per pixel
}  // namespace fixed

/// Fixed-point parallel stereo camera (see fixed:: for the formats).
struct StereoCameraQ {
  std::int32_t focal_q8 = 0;     //!< [px, Q.8]
  std::int32_t cx_q8 = 0;        //!< [px, Q.8]
  std::int32_t cy_q8 = 0;        //!< [px, Q.8]
  std::int32_t baseline_q16 = 0; //!< [m, Q.16]
  Status validate() const;
};

struct PixelQ8 {
  std::int32_t u = 0;  //!< [px, Q.8]
  std::int32_t v = 0;  //!< [px, Q.8]
};

struct PointQ16 {
  std::int32_t x = 0;  //!< [m, Q.16]
  std::int32_t y = 0;  //!< [m, Q.16]
  std::int32_t z = 0;  //!< [m, Q.16]
};

/// Eq 9 in fixed point: r = round(2^38 / p_Q8); s = round(B_Q16 * r / 2^16) (Q.30 m/px);
/// (x, y, z) = round((f, u - cx, v - cy)_Q8 * s / 2^22). Error against the same formula in double
/// precision on the same (quantised) inputs, per coordinate with c in {f, u-cx, v-cy} [px]:
///   |err| <= 2^-17 m + |c| * 2^-31 * (1 + B_Q16 / 2^16)  [m]   (fixed_error_bound_m()).
Status triangulate_parallel_fixed(const StereoCameraQ& cam, const PixelQ8& left,
                                  std::int32_t u_right_q8, PointQ16& r_PC_C);

/// Batch form (count <= cap::kMaxLandmarks), per-point status as for the floating-point batch.
Status triangulate_parallel_fixed_batch(const StereoCameraQ& cam, const PixelQ8* left,
                                        const std::int32_t* u_right_q8, std::size_t count,
                                        PointQ16* points, Status* status);

/// Documented worst-case error [m] of one fixed-point coordinate against double precision on the
/// same quantised inputs: the rounding of r, of s and of the output (derivation in
/// docs/conventions.md, "Fixed-point triangulation"). c_px is f, u - cx or v - cy. Host-side helper (uses floating point); not part of the fixed-point path.
double fixed_error_bound_m(double c_px, std::int32_t baseline_q16);

/// Quantise a floating-point camera to the fixed formats (host/initialisation helper).
template <typename S>
Status quantise_camera(const StereoCamera<S>& cam, StereoCameraQ& out);

}  // namespace stereonav
