// Triangulation (paper 000 eqs 2-9): parallel path against projection, the general rig against
// the parallel path, fixed point against double within the documented bound, bad inputs.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "stereonav/geometry/triangulation.hpp"
#include "stereonav/math/prng.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;

namespace {

using bench::debris_camera;

/// Pinhole projection of DESIGN.md section 3 for both cameras.
void project(const StereoCamera<double>& c, const Vec3<double>& p, Vec2<double>& l, Vec2<double>& r) {
  l << c.cx_px + c.focal_px * p(1) / p(0), c.cy_px + c.focal_px * p(2) / p(0);
  r << c.cx_px + c.focal_px * (p(1) - c.baseline_m) / p(0), l(1);
}

}  // namespace

TEST(Triangulation, ParallelInvertsProjection) {
  const auto cam = debris_camera();
  Prng rng(11);
  for (int k = 0; k < 500; ++k) {
    const Vec3<double> p(rng.uniform(2.0, 300.0), rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0));
    Vec2<double> l, r;
    project(cam, p, l, r);
    Vec3<double> q;
    ASSERT_EQ(triangulate_parallel(cam, l, r, q), Status::kOk);
    EXPECT_LT((q - p).norm(), 1e-9 * p.norm());
  }
}

TEST(Triangulation, GeneralRigReducesToParallel) {
  // Paper 000: alpha = 0, omega = 90 deg, chi = 0 and B = (0, B, 0) give eq 9.
  const auto cam = debris_camera();
  PhotoCamera<double> c1, c2;
  c1.C = c2.C = image_orientation_matrix(0.0, M_PI / 2, 0.0);
  c1.focal_px = c2.focal_px = cam.focal_px;
  c1.cx_px = c2.cx_px = cam.cx_px;
  c1.cy_px = c2.cy_px = cam.cy_px;
  c2.centre_m = Vec3<double>(0, cam.baseline_m, 0);
  Mat3<double> expected;
  expected << 0, 0, -1, 1, 0, 0, 0, 1, 0;
  EXPECT_LT((c1.C - expected).norm(), 1e-15);
  Prng rng(12);
  for (int k = 0; k < 200; ++k) {
    const Vec3<double> p(rng.uniform(2.0, 100.0), rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0));
    Vec2<double> l, r;
    project(cam, p, l, r);
    Vec3<double> a, b;
    ASSERT_EQ(triangulate_parallel(cam, l, r, a), Status::kOk);
    ASSERT_EQ(triangulate_general(c1, c2, l, r, b), Status::kOk);
    EXPECT_LT((a - b).norm(), 1e-9 * p.norm());
  }
}

TEST(Triangulation, ImageOrientationMatrixIsOrthogonal) {
  // The corrected matrix (the printed c21, c22 are not orthogonal): C C^T = I, det C = -1.
  Prng rng(13);
  for (int k = 0; k < 100; ++k) {
    const Mat3<double> C = image_orientation_matrix(rng.uniform(-1.0, 1.0), rng.uniform(-2.0, 2.0),
                                                    rng.uniform(-3.0, 3.0));
    EXPECT_LT((C * C.transpose() - Mat3<double>::Identity()).norm(), 1e-12);
    EXPECT_NEAR(C.determinant(), -1.0, 1e-12);
  }
}

TEST(Triangulation, BadInputsReturnStatus) {
  const auto cam = debris_camera();
  Vec3<double> q(1, 2, 3);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(triangulate_parallel(cam, Vec2<double>(nan, 0), Vec2<double>(0, 0), q), Status::kNonFinite);
  EXPECT_EQ(triangulate_parallel(cam, Vec2<double>(0, inf), Vec2<double>(0, 0), q), Status::kNonFinite);
  EXPECT_EQ(triangulate_parallel(cam, Vec2<double>(100, 0), Vec2<double>(100, 0), q),
            Status::kNonPositiveDisparity);
  EXPECT_EQ(triangulate_parallel(cam, Vec2<double>(100, 0), Vec2<double>(120, 0), q),
            Status::kNonPositiveDisparity);
  EXPECT_EQ(triangulate_parallel(cam, Vec2<double>(100.2, 0), Vec2<double>(100, 0), q),
            Status::kOutOfRange);  // disparity below 0.5 px
  EXPECT_EQ(triangulate_parallel(cam, Vec2<double>(1e7, 0), Vec2<double>(1e7 - 10, 0), q),
            Status::kOutOfRange);
  EXPECT_EQ(q, Vec3<double>(1, 2, 3));  // untouched on failure
  StereoCamera<double> bad = cam;
  bad.baseline_m = -0.3;
  EXPECT_EQ(triangulate_parallel(bad, Vec2<double>(110, 0), Vec2<double>(100, 0), q),
            Status::kInvalidArgument);
  bad.baseline_m = nan;
  EXPECT_EQ(triangulate_parallel(bad, Vec2<double>(110, 0), Vec2<double>(100, 0), q), Status::kNonFinite);
  // The batch call reports per point and refuses more than the capacity.
  Vec2<double> l[3] = {{1100, 1000}, {1100, 1000}, {nan, 1}}, r[3] = {{1090, 1000}, {1101, 1000}, {1, 1}};
  Vec3<double> pts[3];
  Status st[3];
  ASSERT_EQ(triangulate_parallel_batch(cam, l, r, 3, pts, st), Status::kOk);
  EXPECT_EQ(st[0], Status::kOk);
  EXPECT_EQ(st[1], Status::kNonPositiveDisparity);
  EXPECT_EQ(st[2], Status::kNonFinite);
  EXPECT_EQ(triangulate_parallel_batch(cam, l, r, 100000, pts, st), Status::kCapacityExceeded);
  // Parallel rays in the general rig are degenerate.
  PhotoCamera<double> c1, c2;
  c1.C = c2.C = image_orientation_matrix(0.0, M_PI / 2, 0.0);
  c1.focal_px = c2.focal_px = 1000;
  c2.centre_m = Vec3<double>(0, 0.3, 0);
  EXPECT_EQ(triangulate_general(c1, c2, Vec2<double>(5, 5), Vec2<double>(5, 5), q), Status::kDegenerate);
}

TEST(TriangulationFixed, WithinDocumentedBoundOverWorkingRange) {
  // Over the working range of disparities (0.5 px .. 4096 px) and offsets, the fixed-point result
  // differs from eq 9 in double on the same quantised inputs by at most fixed_error_bound_m().
  const auto cam = debris_camera();
  StereoCameraQ q;
  ASSERT_EQ(quantise_camera(cam, q), Status::kOk);
  StereoCamera<double> cq;  // the quantised camera, in double
  cq.focal_px = q.focal_q8 / 256.0;
  cq.cx_px = q.cx_q8 / 256.0;
  cq.cy_px = q.cy_q8 / 256.0;
  cq.baseline_m = q.baseline_q16 / 65536.0;
  Prng rng(14);
  double worst_ratio = 0;
  for (int k = 0; k < 20000; ++k) {
    const double p = std::exp(rng.uniform(std::log(0.5), std::log(4096.0)));
    const PixelQ8 l{static_cast<std::int32_t>(std::lround(rng.uniform(-90000.0, 90000.0) * 256)),
                    static_cast<std::int32_t>(std::lround(rng.uniform(-90000.0, 90000.0) * 256))};
    const std::int32_t ur = l.u - std::max<std::int32_t>(128, static_cast<std::int32_t>(std::lround(p * 256)));
    PointQ16 out;
    const Status s = triangulate_parallel_fixed(q, l, ur, out);
    Vec3<double> ref;
    const Status sr = triangulate_parallel(cq, Vec2<double>(l.u / 256.0, l.v / 256.0),
                                           Vec2<double>(ur / 256.0, l.v / 256.0), ref);
    ASSERT_EQ(sr, Status::kOk);
    if (s == Status::kOutOfRange) {  // only when a coordinate leaves the Q15.16 range
      EXPECT_GT(ref.cwiseAbs().maxCoeff(), 32767.0);
      continue;
    }
    ASSERT_EQ(s, Status::kOk);
    const double c[3] = {cq.focal_px, l.u / 256.0 - cq.cx_px, l.v / 256.0 - cq.cy_px};
    const double got[3] = {out.x / 65536.0, out.y / 65536.0, out.z / 65536.0};
    for (int i = 0; i < 3; ++i) {
      const double bound = fixed_error_bound_m(c[i], q.baseline_q16);
      const double err = std::abs(got[i] - ref(i));
      EXPECT_LE(err, bound) << "coordinate " << i << " p=" << p;
      worst_ratio = std::max(worst_ratio, err / bound);
    }
  }
  // The bound is not vacuous: the worst case uses a good part of it.
  EXPECT_GT(worst_ratio, 0.2);
}

TEST(TriangulationFixed, BadInputs) {
  const auto cam = debris_camera();
  StereoCameraQ q;
  ASSERT_EQ(quantise_camera(cam, q), Status::kOk);
  PointQ16 out{1, 2, 3};
  EXPECT_EQ(triangulate_parallel_fixed(q, PixelQ8{1000, 0}, 1000, out), Status::kNonPositiveDisparity);
  EXPECT_EQ(triangulate_parallel_fixed(q, PixelQ8{1000, 0}, 2000, out), Status::kNonPositiveDisparity);
  EXPECT_EQ(triangulate_parallel_fixed(q, PixelQ8{1000, 0}, 990, out), Status::kOutOfRange);
  EXPECT_EQ(triangulate_parallel_fixed(q, PixelQ8{2000000000, 0}, 1999990000, out), Status::kOutOfRange);
  EXPECT_EQ(out.x, 1);
  StereoCameraQ bad = q;
  bad.baseline_q16 = 0;
  EXPECT_EQ(triangulate_parallel_fixed(bad, PixelQ8{1000, 0}, 0, out), Status::kInvalidArgument);
  bad.baseline_q16 = 9 << 16;
  EXPECT_EQ(triangulate_parallel_fixed(bad, PixelQ8{1000, 0}, 0, out), Status::kOutOfRange);
}
