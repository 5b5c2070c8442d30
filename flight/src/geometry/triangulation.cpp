// Triangulation, paper 000 eqs 2-9. See the header for the conventions and the error bound.
#include "stereonav/geometry/triangulation.hpp"

#include "stereonav/config/capacities.hpp"

namespace stereonav {


template <typename S>
Status triangulate_parallel(const StereoCamera<S>& cam, const Vec2<S>& uv_left,
                            const Vec2<S>& uv_right, Vec3<S>& r_PC_C) {
  const Status cs = cam.validate();
  if (!ok(cs)) return cs;
  return triangulate_parallel_valid_camera(cam, uv_left, uv_right, r_PC_C);
}

template <typename S>
Status triangulate_parallel_batch(const StereoCamera<S>& cam, const Vec2<S>* uv_left,
                                  const Vec2<S>* uv_right, std::size_t count, Vec3<S>* points_C,
                                  Status* status) {
  if (count > cap::kMaxLandmarks) return Status::kCapacityExceeded;
  if (count > 0 && (uv_left == nullptr || uv_right == nullptr || points_C == nullptr ||
                    status == nullptr))
    return Status::kInvalidArgument;
  const Status cs = cam.validate();
  if (!ok(cs)) return cs;
  for (std::size_t i = 0; i < count; ++i) {
    status[i] = triangulate_parallel(cam, uv_left[i], uv_right[i], points_C[i]);
    if (!ok(status[i])) points_C[i].setZero();
  }
  return Status::kOk;
}

template <typename S>
Status triangulate_general(const PhotoCamera<S>& cam1, const PhotoCamera<S>& cam2,
                           const Vec2<S>& uv1, const Vec2<S>& uv2, Vec3<S>& r_PC_C) {
  if (!all_finite(uv1) || !all_finite(uv2) || !all_finite(cam1.C) || !all_finite(cam2.C) ||
      !all_finite(cam1.centre_m) || !all_finite(cam2.centre_m) || !is_finite(cam1.focal_px) ||
      !is_finite(cam2.focal_px) || !is_finite(cam1.cx_px) || !is_finite(cam1.cy_px) ||
      !is_finite(cam2.cx_px) || !is_finite(cam2.cy_px))
    return Status::kNonFinite;
  if (!(cam1.focal_px > S(0)) || !(cam2.focal_px > S(0))) return Status::kInvalidArgument;
  // Eq 3: auxiliary coordinates R_j = C_j (u_j, v_j, -f_j), pixel offsets from the principal point.
  const Vec3<S> r1 = cam1.C * Vec3<S>(uv1(0) - cam1.cx_px, uv1(1) - cam1.cy_px, -cam1.focal_px);
  const Vec3<S> r2 = cam2.C * Vec3<S>(uv2(0) - cam2.cx_px, uv2(1) - cam2.cy_px, -cam2.focal_px);
  const Vec3<S> base = cam2.centre_m - cam1.centre_m;  // B of eq 6
  const Vec3<S> n = r1.cross(r2);                      // R1 x R2, eq 5-6
  const S nn = n.squaredNorm();
  // Rays closer than ~1e-6 rad to parallel give no depth.
  if (!(nn > S(1e-12) * r1.squaredNorm() * r2.squaredNorm())) return Status::kDegenerate;
  const S h = base.cross(r2).dot(n) / nn;  // least-squares eq 7
  if (!(h > S(0))) return Status::kOutOfRange;  // behind camera 1
  const Vec3<S> r = cam1.centre_m + h * r1;  // eq 2 / eq 4: R = H R1
  // Written only when finite: a failed call leaves the output untouched (found by fuzzing).
  if (!all_finite(r)) return Status::kOutOfRange;
  r_PC_C = r;
  return Status::kOk;
}

// ---------------------------------------------------------------------------------------------
// Fixed point
// ---------------------------------------------------------------------------------------------

namespace {

/// Round-half-away-from-zero of a / 2^k for signed a (portable: no shift of a negative value).
inline std::int64_t round_shift(std::int64_t a, int k) {
  const std::int64_t half = std::int64_t(1) << (k - 1);
  if (a >= 0) return (a + half) >> k;
  return -((-a + half) >> k);
}

constexpr std::int64_t kQ8 = std::int64_t(1) << fixed::kPixelFracBits;
constexpr std::int64_t kMaxOffsetQ8 = static_cast<std::int64_t>(range::kMaxPixelOffsetPx) * kQ8;
constexpr std::int64_t kMinDispQ8 = static_cast<std::int64_t>(range::kMinDisparityPx * kQ8);
constexpr std::int64_t kMaxDispQ8 = static_cast<std::int64_t>(range::kMaxDisparityPx) * kQ8;
constexpr std::int64_t kInt32Max = 2147483647;

inline bool fits_i32(std::int64_t v) { return v <= kInt32Max && v >= -kInt32Max; }

}  // namespace

Status StereoCameraQ::validate() const {
  if (focal_q8 <= 0 || baseline_q16 <= 0) return Status::kInvalidArgument;
  const std::int64_t b_max = static_cast<std::int64_t>(range::kMaxBaselineM) << fixed::kMetreFracBits;
  if (baseline_q16 > b_max) return Status::kOutOfRange;
  // f * B <= kMaxFocalBaselinePxM, compared in Q.24 (Q.8 * Q.16) without overflow.
  const std::int64_t fb = static_cast<std::int64_t>(focal_q8) * baseline_q16;
  const std::int64_t fb_max = static_cast<std::int64_t>(range::kMaxFocalBaselinePxM) << 24;
  if (fb > fb_max) return Status::kOutOfRange;
  return Status::kOk;
}

Status triangulate_parallel_fixed(const StereoCameraQ& cam, const PixelQ8& left,
                                  std::int32_t u_right_q8, PointQ16& r_PC_C) {
  const Status cs = cam.validate();
  if (!ok(cs)) return cs;
  const std::int64_t du = static_cast<std::int64_t>(left.u) - cam.cx_q8;
  const std::int64_t dv = static_cast<std::int64_t>(left.v) - cam.cy_q8;
  const std::int64_t dr = static_cast<std::int64_t>(u_right_q8) - cam.cx_q8;
  if (du > kMaxOffsetQ8 || du < -kMaxOffsetQ8 || dv > kMaxOffsetQ8 || dv < -kMaxOffsetQ8 ||
      dr > kMaxOffsetQ8 || dr < -kMaxOffsetQ8)
    return Status::kOutOfRange;
  const std::int64_t p = static_cast<std::int64_t>(left.u) - u_right_q8;  // eq 8, Q.8
  if (p <= 0) return Status::kNonPositiveDisparity;
  if (p < kMinDispQ8 || p > kMaxDispQ8) return Status::kOutOfRange;
  // The one reciprocal: r = 2^38 / p_Q8 = 2^30 / p_px, at most 2^31.
  const std::int64_t r = ((std::int64_t(1) << fixed::kRecipShift) + p / 2) / p;
  // s = B / p in Q.30 metres per pixel: B_Q16 * r / 2^16 (<= 2^50 before the shift).
  const std::int64_t s = round_shift(static_cast<std::int64_t>(cam.baseline_q16) * r, 16);
  // Eq 9: (x, y, z) = s * (f, u - cx, v - cy); Q.8 * Q.30 = Q.38 -> Q.16 is a shift by 22.
  const int sh = fixed::kPixelFracBits + fixed::kScaleFracBits - fixed::kMetreFracBits;
  const std::int64_t x = round_shift(static_cast<std::int64_t>(cam.focal_q8) * s, sh);
  const std::int64_t y = round_shift(du * s, sh);
  const std::int64_t z = round_shift(dv * s, sh);
  if (!fits_i32(x) || !fits_i32(y) || !fits_i32(z)) return Status::kOutOfRange;
  r_PC_C.x = static_cast<std::int32_t>(x);
  r_PC_C.y = static_cast<std::int32_t>(y);
  r_PC_C.z = static_cast<std::int32_t>(z);
  return Status::kOk;
}

Status triangulate_parallel_fixed_batch(const StereoCameraQ& cam, const PixelQ8* left,
                                        const std::int32_t* u_right_q8, std::size_t count,
                                        PointQ16* points, Status* status) {
  if (count > cap::kMaxLandmarks) return Status::kCapacityExceeded;
  if (count > 0 && (left == nullptr || u_right_q8 == nullptr || points == nullptr ||
                    status == nullptr))
    return Status::kInvalidArgument;
  const Status cs = cam.validate();
  if (!ok(cs)) return cs;
  for (std::size_t i = 0; i < count; ++i) {
    status[i] = triangulate_parallel_fixed(cam, left[i], u_right_q8[i], points[i]);
    if (!ok(status[i])) points[i] = PointQ16{};
  }
  return Status::kOk;
}

double fixed_error_bound_m(double c_px, std::int32_t baseline_q16) {
  // |r - 2^38/P| <= 1/2 and |s - s*| <= B_Q16/2^17 + 1/2 (Q.30); the output rounding adds half a
  // Q.16 unit: |err| <= 2^-17 + |c_Q8| (B_Q16/2^17 + 1/2) / 2^38 = 2^-17 + |c| 2^-31 (1 + B_Q16/2^16).
  const double c = c_px < 0 ? -c_px : c_px;
  return 1.0 / 131072.0 + c * (1.0 / 2147483648.0) * (1.0 + baseline_q16 / 65536.0);
}

template <typename S>
Status quantise_camera(const StereoCamera<S>& cam, StereoCameraQ& out) {
  const Status cs = cam.validate();
  if (!ok(cs)) return cs;
  const double lim = 2147483647.0 / 256.0;
  if (std::abs(double(cam.cx_px)) > lim || std::abs(double(cam.cy_px)) > lim ||
      double(cam.focal_px) > lim)
    return Status::kOutOfRange;
  StereoCameraQ q;
  q.focal_q8 = static_cast<std::int32_t>(std::llround(double(cam.focal_px) * 256.0));
  q.cx_q8 = static_cast<std::int32_t>(std::llround(double(cam.cx_px) * 256.0));
  q.cy_q8 = static_cast<std::int32_t>(std::llround(double(cam.cy_px) * 256.0));
  q.baseline_q16 = static_cast<std::int32_t>(std::llround(double(cam.baseline_m) * 65536.0));
  const Status qs = q.validate();
  if (!ok(qs)) return qs;
  out = q;
  return Status::kOk;
}

#define STEREONAV_INSTANTIATE(S)                                                               \
  template Status triangulate_parallel<S>(const StereoCamera<S>&, const Vec2<S>&, const Vec2<S>&, \
                                          Vec3<S>&);                                           \
  template Status triangulate_parallel_batch<S>(const StereoCamera<S>&, const Vec2<S>*,        \
                                                const Vec2<S>*, std::size_t, Vec3<S>*, Status*); \
  template Status triangulate_general<S>(const PhotoCamera<S>&, const PhotoCamera<S>&,         \
                                         const Vec2<S>&, const Vec2<S>&, Vec3<S>&);            \
  template Status quantise_camera<S>(const StereoCamera<S>&, StereoCameraQ&);
STEREONAV_INSTANTIATE(float)
STEREONAV_INSTANTIATE(double)
#undef STEREONAV_INSTANTIATE

}  // namespace stereonav
