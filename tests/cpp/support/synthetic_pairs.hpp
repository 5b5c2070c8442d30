// Synthetic debris frame pairs generated in C++ (for instruction counting and the no-heap test,
// which must not depend on Python): landmarks on the visible half of the debris cylinder
// (paper 000 Table 1: L = 0.6 m, r = 0.115 m), the debris-approach camera (f = 6909 px,
// B = 0.3 m), a tumble of (0, 4, 4) deg/s over dt = 0.1 s, i.i.d. 0.1 px noise, and outliers
// (wrong temporal correspondences and wrong stereo matches) at inlier ratio w.
#pragma once

#include <cmath>
#include <cstddef>

#include "stereonav/core/types.hpp"
#include "stereonav/geometry/stereo_camera.hpp"
#include "stereonav/math/mrp.hpp"
#include "stereonav/math/prng.hpp"

namespace stereonav {
namespace bench {

struct PairData {
  static constexpr std::size_t kMax = 256;
  Vec2<double> l0[kMax], r0[kMax], l1[kMax], r1[kMax];
  bool inlier[kMax];
  std::size_t n = 0;
  Vec3<double> sigma, r_c;  // truth
};

inline StereoCamera<double> debris_camera() {
  StereoCamera<double> c;
  c.focal_px = 6909.0;
  c.cx_px = 1024.0;
  c.cy_px = 1024.0;
  c.baseline_m = 0.3;
  return c;
}

/// One frame pair at range `range_m` with `n_landmarks` true correspondences and inlier ratio w.
inline void make_pair(Prng& rng, double range_m, std::size_t n_landmarks, double w, PairData& out,
                      double sigma_px = 0.1) {
  const StereoCamera<double> cam = debris_camera();
  const Vec3<double> dir = Vec3<double>(80, 20, 5).normalized();
  const Vec3<double> c0 = dir * range_m;
  const Vec3<double> vel(-0.41, -0.01, -0.02);
  const double dt = 0.1;
  const Vec3<double> c1 = c0 + vel * dt;
  // Target attitude: random; body rate (0, 4, 4) deg/s -> rotation of the points in C.
  Vec3<double> s0(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5));
  const Mat3<double> C0 = dcm_from_mrp(s0);  // dcm_TC at t
  const Vec3<double> w_T = Vec3<double>(0, 4, 4) * (M_PI / 180.0);
  const Vec3<double> phi = w_T * dt;
  const Vec3<double> sig_rot = phi.normalized() * std::tan(phi.norm() / 4);
  const Mat3<double> C1 = dcm_from_mrp(sig_rot) * C0;  // body rotates by phi
  const Mat3<double> A = C1.transpose() * C0;           // p1 = A (p0 - r_c)
  out.sigma = mrp_from_dcm(A);
  out.r_c = c0 - A.transpose() * c1;
  auto project = [&](const Vec3<double>& p, Vec2<double>& l, Vec2<double>& r) {
    l << cam.cx_px + cam.focal_px * p(1) / p(0) + sigma_px * rng.normal<double>(),
        cam.cy_px + cam.focal_px * p(2) / p(0) + sigma_px * rng.normal<double>();
    r << cam.cx_px + cam.focal_px * (p(1) - cam.baseline_m) / p(0) + sigma_px * rng.normal<double>(), l(1);
  };
  std::size_t n = 0;
  std::size_t tries = 0;
  while (n < n_landmarks && n < PairData::kMax && tries < 100 * PairData::kMax) {  // bounded
    ++tries;
    const double x = rng.uniform(-0.3, 0.3), a = rng.uniform(0.0, 2 * M_PI);
    const Vec3<double> lT(x, 0.115 * std::cos(a), 0.115 * std::sin(a));
    const Vec3<double> nT(0, std::cos(a), std::sin(a));
    const Vec3<double> p0 = c0 + C0.transpose() * lT, p1 = c1 + C1.transpose() * lT;
    if ((C0.transpose() * nT).dot(-p0) <= 0 || (C1.transpose() * nT).dot(-p1) <= 0) continue;  // facing both
    project(p0, out.l0[n], out.r0[n]);
    project(p1, out.l1[n], out.r1[n]);
    out.inlier[n] = true;
    ++n;
  }
  const std::size_t n_in = n;
  const std::size_t n_out = static_cast<std::size_t>(std::lround(n_in * (1 - w) / w));
  for (std::size_t k = 0; k < n_out && n < PairData::kMax; ++k, ++n) {
    const std::size_t a = rng.below(static_cast<std::uint32_t>(n_in));
    out.l0[n] = out.l0[a];
    out.r0[n] = out.r0[a];
    if (k % 2 == 0) {  // wrong temporal correspondence: another landmark's t+1 measurement
      const std::size_t b = (a + 1 + rng.below(static_cast<std::uint32_t>(n_in - 1))) % n_in;
      out.l1[n] = out.l1[b];
      out.r1[n] = out.r1[b];
    } else {  // wrong stereo match at t+1: disparity off by 10..50 %
      out.l1[n] = out.l1[a];
      out.r1[n] = out.r1[a];
      const double p = out.l1[a](0) - out.r1[a](0);
      out.r1[n](0) = out.l1[n](0) - p * (1.0 + rng.uniform(0.1, 0.5));
    }
    out.inlier[n] = false;
  }
  out.n = n;
  // Shuffle rows (bounded Fisher-Yates).
  for (std::size_t i = n; i > 1; --i) {
    const std::size_t j = rng.below(static_cast<std::uint32_t>(i));
    std::swap(out.l0[i - 1], out.l0[j]);
    std::swap(out.r0[i - 1], out.r0[j]);
    std::swap(out.l1[i - 1], out.l1[j]);
    std::swap(out.r1[i - 1], out.r1[j]);
    std::swap(out.inlier[i - 1], out.inlier[j]);
  }
}

}  // namespace bench
}  // namespace stereonav
