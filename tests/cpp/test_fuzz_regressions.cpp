// Regression tests of the defects the libFuzzer harnesses (tests/fuzz) found, one test each, so
// that they stay fixed in every build (host, aarch64, ASan + UBSan). docs/robustness.md lists them.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
#include "stereonav/geometry/stereo_covariance.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "support/synthetic_pairs.hpp"
#include "support/tracker_increments.hpp"

using namespace stereonav;

namespace {
using testing_support::good_increment;
}  // namespace

// Found: f = denorm_min passed validation and x = f B / p underflowed to 0 with status kOk.
TEST(FuzzRegression, CameraRefusesTinyFocalLengthAndBaseline) {
  StereoCamera<double> cam{6909.0, 1024.0, 1024.0, 0.3};
  ASSERT_EQ(cam.validate(), Status::kOk);
  cam.focal_px = std::numeric_limits<double>::denorm_min();
  EXPECT_EQ(cam.validate(), Status::kOutOfRange);
  cam.focal_px = 0.5;
  EXPECT_EQ(cam.validate(), Status::kOutOfRange);
  cam.focal_px = 6909.0;
  cam.baseline_m = 1e-4;
  EXPECT_EQ(cam.validate(), Status::kOutOfRange);
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_parallel(cam, Vec2<double>(1100, 1000), Vec2<double>(1000, 1000), p), Status::kOutOfRange);
  EXPECT_EQ(p, Vec3<double>(1, 2, 3));
}

// Found: triangulate_general wrote a non-finite point into its output before reporting failure.
TEST(FuzzRegression, GeneralTriangulationLeavesOutputUntouchedOnFailure) {
  PhotoCamera<double> c1, c2;
  c1.C = c2.C = image_orientation_matrix(0.0, M_PI / 2, 0.0);
  c1.focal_px = c2.focal_px = 1000.0;
  c2.centre_m << 0.0, 1e308, 0.0;  // overflows B x R2
  const Vec3<double> sentinel(7, 8, 9);
  Vec3<double> p = sentinel;
  EXPECT_FALSE(ok(triangulate_general(c1, c2, Vec2<double>(10, 5), Vec2<double>(-10, 5), p)));
  EXPECT_EQ(p, sentinel);
  c2.centre_m << 0.0, 0.3, 0.0;
  c1.cx_px = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(triangulate_general(c1, c2, Vec2<double>(10, 5), Vec2<double>(-10, 5), p), Status::kNonFinite);
  EXPECT_EQ(p, sentinel);
}

// Found: an increment flagged kOk with a NaN field returned kOk from the tracker, updating nothing.
TEST(FuzzRegression, TrackerRefusesNonFiniteOkIncrement) {
  MotionTracker<double> t;
  ASSERT_EQ(t.configure(TrackerConfig<double>{}), Status::kOk);
  ASSERT_EQ(t.update(good_increment(), 0.1), Status::kOk);
  EstimateResult<double> bad = good_increment();
  bad.centroid_cov(1, 1) = std::numeric_limits<double>::quiet_NaN();
  const std::uint32_t accepted = t.state().accepted;
  EXPECT_EQ(t.update(bad, 0.2), Status::kNonFinite);
  EXPECT_EQ(t.state().accepted, accepted);
  EXPECT_TRUE(all_finite(t.state().centroid_cov));
  EXPECT_TRUE(all_finite(t.state().omega_TC_C));
}

// Found: an increment covariance with the largest double below the diagonal (finite, and its upper
// triangle positive definite) passed the tracker's checks, overflowed R = C K / dt^2 to Inf and
// turned the rate covariance into NaN with OK. The covariances are read from their upper
// triangles, as the 3x3 inverses read them: such a lower triangle changes nothing.
TEST(FuzzRegression, TrackerIgnoresTheCovarianceLowerTriangle) {
  MotionTracker<double> a, b;
  ASSERT_EQ(a.configure(TrackerConfig<double>{}), Status::kOk);
  ASSERT_EQ(b.configure(TrackerConfig<double>{}), Status::kOk);
  for (int k = 1; k <= 20; ++k) {
    const EstimateResult<double> clean = good_increment();
    EstimateResult<double> skew = clean;
    skew.covariance(2, 1) = std::numeric_limits<double>::max();
    skew.centroid_cov(1, 0) = std::numeric_limits<double>::max();
    EXPECT_EQ(a.update(clean, 0.1 * k), b.update(skew, 0.1 * k)) << k;
    EXPECT_TRUE(all_finite(b.state().omega_cov)) << k;
    EXPECT_EQ(a.state().omega_cov, b.state().omega_cov) << k;
    EXPECT_EQ(a.state().centroid_cov, b.state().centroid_cov) << k;
  }
}

// Found: a frame 1e308 s after the last overflowed the centroid covariance to Inf.
TEST(FuzzRegression, TrackerRefusesGapLongerThanMaxGapAndKeepsState) {
  MotionTracker<double> t;
  ASSERT_EQ(t.configure(TrackerConfig<double>{}), Status::kOk);
  for (int k = 1; k <= 5; ++k) ASSERT_TRUE(ok(t.update(good_increment(), 0.1 * k)) || t.state().status == Status::kRejected);
  const TrackerState<double> before = t.state();
  EXPECT_EQ(t.update(good_increment(), 1e308), Status::kBadTime);
  EXPECT_EQ(t.update(good_increment(), before.t_s + 10.5), Status::kBadTime);  // default max_gap_s = 10
  EXPECT_EQ(t.state().frames, before.frames);
  EXPECT_EQ(t.state().centroid_cov, before.centroid_cov);
  EXPECT_EQ(t.state().omega_TC_C, before.omega_TC_C);
  EXPECT_TRUE(ok(t.update(good_increment(), before.t_s + 9.0)) || t.state().status == Status::kRejected);
  EXPECT_TRUE(all_finite(t.state().centroid_cov));
}

// Found: finite but huge noise densities passed validation and overflowed the propagation.
TEST(FuzzRegression, TrackerConfigRefusesHugeNoiseAndGap) {
  TrackerConfig<double> c;
  c.omega_noise = std::numeric_limits<double>::max();
  EXPECT_EQ(c.validate(), Status::kOutOfRange);
  c = TrackerConfig<double>{};
  c.initial_velocity_sigma = std::numeric_limits<double>::infinity();
  EXPECT_EQ(c.validate(), Status::kOutOfRange);
  c = TrackerConfig<double>{};
  c.max_gap_s = 1e5;
  EXPECT_EQ(c.validate(), Status::kBadTime);
  c.max_gap_s = 0.05;  // shorter than one frame interval
  EXPECT_EQ(c.validate(), Status::kBadTime);
}

// Found: a positive but denormal determinant gave an Inf "inverse" of a 3x3 covariance.
TEST(FuzzRegression, InverseSpd3RefusesDenormalDeterminant) {
  const Mat3<double> M = Mat3<double>::Identity() * 1e-110;  // det = 1e-330: denormal
  Mat3<double> out = Mat3<double>::Constant(5.0);
  EXPECT_FALSE(inverse_spd3(M, out));
  EXPECT_EQ(out, Mat3<double>::Constant(5.0));
  Mat3<double> inv;
  ASSERT_TRUE(inverse_spd3(Mat3<double>(Mat3<double>::Identity() * 4.0), inv));
  EXPECT_NEAR(inv(0, 0), 0.25, 1e-15);
}

// Found: an initial covariance with an entry at the largest double is finite and positive
// definite, but initialise symmetrised it as (P0 + P0^T) / 2, which overflowed to Inf; the filter
// then held a non-finite covariance with status kOk.
TEST(FuzzRegression, FilterInitialiseKeepsAFiniteCovarianceAtTheEdgeOfTheDoubleRange) {
  RelativeNavConfig<double> cfg;
  cfg.camera = StereoCamera<double>{125e-3 / 7.4e-6, 1023.5, 1023.5, 1.0};
  RelativeNavFilter<double> f;
  ASSERT_EQ(f.configure(cfg), Status::kOk);
  Mat6<double> P0 = Mat6<double>::Identity() * 0.04;
  P0(0, 0) = std::numeric_limits<double>::max();
  const Vec6<double> x0 = (Vec6<double>() << 100, 2, -0.5, -0.1, -0.09, -0.07).finished();
  const Vec3<double> rc(1.2e7, -1.4e7, 7.0e6), vc(2500, 2800, 1400);
  ASSERT_EQ(f.initialise(x0, P0, rc, vc, Mat3<double>::Identity()), Status::kOk);
  EXPECT_TRUE(all_finite(f.P()));
  EXPECT_EQ(f.P(), P0);  // already symmetric: kept exactly
  // The prediction of such a covariance overflows: refused, the state kept bit for bit.
  EXPECT_FALSE(ok(f.predict(1.0)));
  EXPECT_EQ(f.P(), P0);
  EXPECT_EQ(f.x(), x0);
}

// Found: after the paper method's refinement rounds (always run to the end: DE sets no normal
// matrix), the estimator took the inlier list of the round before the last, with the last one's
// count: the covariance was formed on a stale list and the mask disagreed with num_inliers.
TEST(FuzzRegression, PaperMethodReportsTheInliersOfItsLastRefinement) {
  auto est = std::make_unique<MotionEstimator<double>>();
  auto res = std::make_unique<EstimateResult<double>>();
  auto pair = std::make_unique<bench::PairData>();
  EstimatorConfig<double> cfg;
  cfg.method = EstimatorMethod::kPaper;
  cfg.de.population = 11;  // a small DE at 120 m: the estimate is rough, so the rounds' inlier lists grow
  cfg.de.generations = 6;
  cfg.de_refine_generations = 8;
  cfg.max_iterations = 8;
  cfg.sample_size = 6;
  std::size_t checked = 0;
  for (std::uint64_t seed = 1; seed <= 60; ++seed) {
    cfg.seed = seed;
    ASSERT_EQ(est->configure(bench::debris_camera(), cfg), Status::kOk);
    Prng rng(seed);
    bench::make_pair(rng, 120.0, 67, 1.0, *pair);
    if (!ok(est->estimate(pair->l0, pair->r0, pair->l1, pair->r1, pair->n, *res))) continue;
    std::uint32_t n_in = 0;
    for (std::size_t i = 0; i < pair->n; ++i) n_in += res->inliers[i] ? 1u : 0u;
    EXPECT_EQ(n_in, res->num_inliers) << "seed " << seed;
    ++checked;
  }
  EXPECT_GE(checked, 30u);
}
