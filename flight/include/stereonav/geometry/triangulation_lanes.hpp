// Eqs 8-9 of paper 000 and the factored stereo covariance for two pixel sets at once, one per lane
// (math/lanes.hpp): the motion estimator triangulates a landmark's frame t in lane 0 and its frame
// t + 1 in lane 1. Each lane evaluates exactly the operations of triangulate_parallel_valid_camera
// and triangulation_covariance_factors, in the same order (tests/cpp/test_lanes.cpp compares them).
#pragma once

#include "stereonav/config/capacities.hpp"
#include "stereonav/geometry/stereo_camera.hpp"
#include "stereonav/math/lanes.hpp"

namespace stereonav {

/// Per lane: the point r = (x, y, z) [m] (eq 9) and the covariance factors t [m/px], hsq [m^2]
/// (stereo_covariance.hpp: Sigma = hsq diag(0, 1/2, 1) + t t^T / 2 for unit pixel noise).
template <typename S>
struct TriangulatedLanes {
  lanes::V2<S> r[3];
  lanes::V2<S> t[3];
  lanes::V2<S> hsq;
};

/// Triangulate (u_L, v_L, u_R) per lane for a camera validated by StereoCamera::validate(); v_R
/// is only checked to be finite (as triangulate_parallel_valid_camera does). The mask marks the
/// lanes that pass triangulate_parallel_valid_camera's checks (finite pixels, offsets within
/// range::kMaxPixelOffsetPx, disparity in [kMinDisparityPx, kMaxDisparityPx]); the values of a
/// lane that fails are unspecified (possibly Inf or NaN: no trap, IEEE default).
template <typename S>
inline lanes::M2<S> triangulate_lanes(const StereoCamera<S>& cam, lanes::V2<S> uL, lanes::V2<S> vL,
                                      lanes::V2<S> uR, lanes::V2<S> vR, TriangulatedLanes<S>& out) {
  typedef lanes::V2<S> V;
  const V lim = lanes::splat(S(range::kMaxPixelOffsetPx)), nlim = -lim;
  const V cx = lanes::splat(cam.cx_px), cy = lanes::splat(cam.cy_px);
  const V du = uL - cx, dv = vL - cy, dr = uR - cx;
  const V p = uL - uR;  // transverse parallax, eq 8
  // u_L, v_L and u_R are finite when their offsets are within the range (a comparison with NaN is
  // false, an infinite offset is out of range); v_R is read nowhere else. The disparity's lower
  // bound is positive, so p >= kMinDisparityPx also says p > 0.
  static_assert(range::kMinDisparityPx > 0.0, "the disparity test implies p > 0");
  lanes::M2<S> ok = lanes::finite<S>(vR);
  ok &= (lanes::M2<S>)(du <= lim) & (lanes::M2<S>)(du >= nlim) & (lanes::M2<S>)(dv <= lim) &
        (lanes::M2<S>)(dv >= nlim) & (lanes::M2<S>)(dr <= lim) & (lanes::M2<S>)(dr >= nlim);
  ok &= (lanes::M2<S>)(p >= lanes::splat(S(range::kMinDisparityPx))) &
        (lanes::M2<S>)(p <= lanes::splat(S(range::kMaxDisparityPx)));
  const V h = lanes::splat(cam.baseline_m) / p;  // H = B / p, eq 8
  const V f = lanes::splat(cam.focal_px);
  out.r[0] = h * f;  // eq 9
  out.r[1] = h * du;
  out.r[2] = h * dv;
  const V h2 = lanes::splat(S(2)) * h / p;  // the covariance factors (triangulation_covariance_factors)
  out.t[0] = f * h2;
  out.t[1] = du * h2 - h;
  out.t[2] = dv * h2;
  out.hsq = h * h;
  return ok;
}

}  // namespace stereonav
