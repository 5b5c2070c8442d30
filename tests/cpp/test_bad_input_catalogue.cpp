// The bad-input catalogue of the flight entry points (docs/robustness.md, one test per case; the
// names here are the catalogue's). Every case states the expected status, and checks that no
// output or state holds a NaN, that the last good estimate is kept, and that nothing crashes.
// Packet-interface cases live with the packet codec's tests; the filter's with the filter's.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include <Eigen/Eigenvalues>

#include "stereonav/estimation/differential_evolution.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "support/synthetic_pairs.hpp"
#include "support/tracker_increments.hpp"

using namespace stereonav;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

const StereoCamera<double> kCam = bench::debris_camera();

// An estimator that has made one good estimate (its prior), and the pair it used.
struct Primed {
  std::unique_ptr<MotionEstimator<double>> est = std::make_unique<MotionEstimator<double>>();
  std::unique_ptr<bench::PairData> pair = std::make_unique<bench::PairData>();
  std::unique_ptr<EstimateResult<double>> res = std::make_unique<EstimateResult<double>>();
  Vec3<double> prior_sigma, prior_r_c;
  explicit Primed(double range_m = 20.0, double w = 0.75) {
    EXPECT_EQ(est->configure(kCam, EstimatorConfig<double>{}), Status::kOk);
    Prng rng(11);
    bench::make_pair(rng, range_m, 60, w, *pair);
    EXPECT_EQ(run(), Status::kOk);
    EXPECT_TRUE(est->prior(prior_sigma, prior_r_c));
  }
  Status run(std::size_t count = static_cast<std::size_t>(-1)) {
    return est->estimate(pair->l0, pair->r0, pair->l1, pair->r1, count == static_cast<std::size_t>(-1) ? pair->n : count,
                         *res);
  }
  // The stored prior is still the last good estimate.
  void expect_prior_kept() const {
    Vec3<double> s, r;
    ASSERT_TRUE(est->prior(s, r));
    EXPECT_EQ(s, prior_sigma);
    EXPECT_EQ(r, prior_r_c);
  }
  void expect_result_finite() const {
    EXPECT_TRUE(all_finite(res->sigma) && all_finite(res->r_c) && all_finite(res->covariance));
  }
};

using testing_support::good_increment;

struct PrimedTracker {
  MotionTracker<double> t;
  PrimedTracker() {
    EXPECT_EQ(t.configure(TrackerConfig<double>{}), Status::kOk);
    for (int k = 1; k <= 5; ++k) t.update(good_increment(), 0.1 * k);
    EXPECT_TRUE(t.state().rate_initialised);
  }
  void expect_state_finite() const {
    const auto& s = t.state();
    EXPECT_TRUE(all_finite(s.omega_TC_C) && all_finite(s.omega_cov) && all_finite(s.sigma_acc) &&
                all_finite(s.r_centroid_C) && all_finite(s.v_centroid_C) && all_finite(s.centroid_cov));
  }
};

bool spd(const Mat3<double>& M) { return Eigen::SelfAdjointEigenSolver<Mat3<double>>(M).eigenvalues().minCoeff() > 0; }
}  // namespace

// ---- triangulation --------------------------------------------------------------------------
TEST(BadInput, TriangulateNanPixel) {
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_parallel(kCam, Vec2<double>(kNaN, 1000), Vec2<double>(900, 1000), p), Status::kNonFinite);
  EXPECT_EQ(p, Vec3<double>(1, 2, 3));
}
TEST(BadInput, TriangulateInfPixel) {
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_parallel(kCam, Vec2<double>(1100, 1000), Vec2<double>(-kInf, 1000), p), Status::kNonFinite);
  EXPECT_EQ(p, Vec3<double>(1, 2, 3));
}
TEST(BadInput, TriangulateZeroDisparity) {
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_parallel(kCam, Vec2<double>(1100, 1000), Vec2<double>(1100, 1000), p),
            Status::kNonPositiveDisparity);
  EXPECT_EQ(p, Vec3<double>(1, 2, 3));
}
TEST(BadInput, TriangulateNegativeDisparity) {
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_parallel(kCam, Vec2<double>(1100, 1000), Vec2<double>(1130, 1000), p),
            Status::kNonPositiveDisparity);
}
TEST(BadInput, TriangulateHugeCoordinates) {
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_parallel(kCam, Vec2<double>(1e9, 1000), Vec2<double>(1e9 - 50, 1000), p), Status::kOutOfRange);
  EXPECT_EQ(p, Vec3<double>(1, 2, 3));
}
TEST(BadInput, TriangulateBatchOverCapacity) {
  static Vec2<double> l[cap::kMaxLandmarks + 1], r[cap::kMaxLandmarks + 1];
  static Vec3<double> pts[cap::kMaxLandmarks + 1];
  static Status st[cap::kMaxLandmarks + 1];
  EXPECT_EQ(triangulate_parallel_batch(kCam, l, r, cap::kMaxLandmarks + 1, pts, st), Status::kCapacityExceeded);
}
TEST(BadInput, TriangulateGeneralParallelRays) {
  PhotoCamera<double> c1, c2;
  c1.C = c2.C = image_orientation_matrix(0.0, M_PI / 2, 0.0);
  c1.focal_px = c2.focal_px = 1000.0;
  c2.centre_m << 0.0, 0.3, 0.0;
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_general(c1, c2, Vec2<double>(10, 5), Vec2<double>(10, 5), p), Status::kDegenerate);
  EXPECT_EQ(p, Vec3<double>(1, 2, 3));
}
TEST(BadInput, TriangulateFixedZeroDisparity) {
  StereoCameraQ q;
  ASSERT_EQ(quantise_camera(kCam, q), Status::kOk);
  PointQ16 p;
  p.x = 5;
  EXPECT_EQ(triangulate_parallel_fixed(q, PixelQ8{1100 * 256, 1000 * 256}, 1100 * 256, p), Status::kNonPositiveDisparity);
  EXPECT_EQ(p.x, 5);
}
TEST(BadInput, CameraNonFinite) {
  StereoCamera<double> c = kCam;
  c.cx_px = kNaN;
  EXPECT_EQ(c.validate(), Status::kNonFinite);
  Vec3<double> p(1, 2, 3);
  EXPECT_EQ(triangulate_parallel(c, Vec2<double>(1100, 1000), Vec2<double>(1000, 1000), p), Status::kNonFinite);
}
TEST(BadInput, CameraNonPositiveFocalOrBaseline) {
  StereoCamera<double> c = kCam;
  c.focal_px = 0;
  EXPECT_EQ(c.validate(), Status::kInvalidArgument);
  c = kCam;
  c.baseline_m = -0.3;
  EXPECT_EQ(c.validate(), Status::kInvalidArgument);
  auto est = std::make_unique<MotionEstimator<double>>();
  EXPECT_EQ(est->configure(c, EstimatorConfig<double>{}), Status::kInvalidArgument);
}

// ---- motion estimator -----------------------------------------------------------------------
TEST(BadInput, EstimatorNotConfigured) {
  auto est = std::make_unique<MotionEstimator<double>>();
  auto res = std::make_unique<EstimateResult<double>>();
  Vec2<double> a[3];
  EXPECT_EQ(est->estimate(a, a, a, a, 3, *res), Status::kNotInitialised);
}
TEST(BadInput, EstimatorNullPointers) {
  Primed p;
  EXPECT_EQ(p.est->estimate(nullptr, p.pair->r0, p.pair->l1, p.pair->r1, p.pair->n, *p.res), Status::kInvalidArgument);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorZeroPoints) {
  Primed p;
  EXPECT_EQ(p.run(0), Status::kTooFewPoints);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorFewerThanMinimalSample) {
  Primed p;
  EXPECT_EQ(p.run(2), Status::kTooFewPoints);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorCountOverCapacity) {
  Primed p;
  EXPECT_EQ(p.run(cap::kMaxLandmarks + 1), Status::kCapacityExceeded);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorSomeNanPixelsAreOutliers) {
  Primed p;
  for (std::size_t i = 0; i < 5; ++i) p.pair->l1[i](0) = kNaN;
  ASSERT_EQ(p.run(), Status::kOk);
  for (std::size_t i = 0; i < 5; ++i) EXPECT_FALSE(p.res->inliers[i]);
  p.expect_result_finite();
}
TEST(BadInput, EstimatorAllPixelsNanOrInf) {
  Primed p;
  for (std::size_t i = 0; i < p.pair->n; ++i) p.pair->r0[i](0) = (i % 2) ? kNaN : kInf;
  EXPECT_EQ(p.run(), Status::kTooFewPoints);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorZeroOrNegativeDisparityRows) {
  Primed p;
  for (std::size_t i = 0; i < p.pair->n; ++i) p.pair->r1[i](0) = p.pair->l1[i](0) + (i % 2 ? 0.0 : 3.0);
  EXPECT_EQ(p.run(), Status::kTooFewPoints);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorHugeCoordinates) {
  Primed p;
  for (std::size_t i = 0; i < p.pair->n; ++i) {
    p.pair->l0[i](0) += 1e12;
    p.pair->r0[i](0) += 1e12;
  }
  EXPECT_EQ(p.run(), Status::kTooFewPoints);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorAllOutliers) {
  Primed p;
  Prng rng(5);
  const std::size_t n = p.pair->n;
  for (std::size_t i = 0; i < n; ++i) {  // t+1 rows of other landmarks, shifted: no rigid motion fits
    const std::size_t j = (i * 7 + 3) % n;
    p.pair->l1[i] = p.pair->l1[j] + Vec2<double>(rng.uniform(-40.0, 40.0), rng.uniform(-40.0, 40.0));
    p.pair->r1[i] = p.pair->l1[i] - Vec2<double>(p.pair->l1[j](0) - p.pair->r1[j](0), 0.0) * rng.uniform(0.5, 1.5);
  }
  EXPECT_EQ(p.run(), Status::kNoConsensus);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorDuplicatedLandmarks) {
  Primed p;
  for (std::size_t i = 1; i < p.pair->n; ++i) {
    p.pair->l0[i] = p.pair->l0[0];
    p.pair->r0[i] = p.pair->r0[0];
    p.pair->l1[i] = p.pair->l1[0];
    p.pair->r1[i] = p.pair->r1[0];
  }
  const Status s = p.run();
  EXPECT_TRUE(s == Status::kDegenerate || s == Status::kNoConsensus) << to_string(s);
  p.expect_prior_kept();
}
// Landmarks on one 3-D line, seen at t and (moved rigidly) at t+1; `plane_z` != 0 puts them on a
// plane x = 10 m instead (the coplanar case). 40 rows, 0.1 px noise.
struct LineScene {
  Vec2<double> l0[40], r0[40], l1[40], r1[40];
  Mat3<double> A = dcm_from_mrp(Vec3<double>(0.001, 0.002, -0.001));
  Vec3<double> r_c = Vec3<double>(0.05, -0.02, 0.01);
  explicit LineScene(bool plane, double noise_px = 0.1) {
    Prng rng(3);
    auto project = [&](const Vec3<double>& q, Vec2<double>& l, Vec2<double>& r) {
      l << kCam.cx_px + kCam.focal_px * q(1) / q(0) + noise_px * rng.normal<double>(),
          kCam.cy_px + kCam.focal_px * q(2) / q(0) + noise_px * rng.normal<double>();
      r << kCam.cx_px + kCam.focal_px * (q(1) - kCam.baseline_m) / q(0) + noise_px * rng.normal<double>(), l(1);
    };
    const Vec3<double> c(10.0, 0.1, -0.2), d = Vec3<double>(0.3, 1.0, 0.5).normalized();
    for (int i = 0; i < 40; ++i) {
      const Vec3<double> q0 = plane ? Vec3<double>(10.0, rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5))
                                    : Vec3<double>(c + d * rng.uniform(-0.5, 0.5));
      project(q0, l0[i], r0[i]);
      project(A * (q0 - r_c), l1[i], r1[i]);
    }
  }
};

TEST(BadInput, EstimatorCollinearLandmarks) {
  // Exactly collinear (noise-free): the rotation about the line is unobservable, the normal matrix
  // singular: kDegenerate (or no consensus), and the prior is kept.
  Primed p;
  const LineScene exact(false, 0.0);
  const Status s = p.est->estimate(exact.l0, exact.r0, exact.l1, exact.r1, 40, *p.res);
  EXPECT_TRUE(s == Status::kDegenerate || s == Status::kNoConsensus) << to_string(s);
  p.expect_prior_kept();
  // With pixel noise the triangulated "line" has the thickness of the depth noise, which makes the
  // rotation about it weakly observable: the estimate is kOk, finite, and its error is within the
  // 4-sigma envelope of its own covariance (the covariance carries the weakness to the tracker).
  const LineScene noisy(false, 0.1);
  auto est = std::make_unique<MotionEstimator<double>>();
  ASSERT_EQ(est->configure(kCam, EstimatorConfig<double>{}), Status::kOk);
  auto r_line = std::make_unique<EstimateResult<double>>();
  ASSERT_EQ(est->estimate(noisy.l0, noisy.r0, noisy.l1, noisy.r1, 40, *r_line), Status::kOk);
  EXPECT_TRUE(all_finite(r_line->covariance) && all_finite(r_line->sigma));
  const double sd_line = std::sqrt(r_line->covariance.topLeftCorner<3, 3>().trace());
  const double err = mrp_principal_angle(
      Vec3<double>(mrp_from_dcm(Mat3<double>(dcm_from_mrp(r_line->sigma) * noisy.A.transpose()))));
  EXPECT_LT(err, 4 * sd_line);
}

TEST(BadInput, EstimatorCoplanarLandmarksAreFine) {
  // A flat face is not degenerate for a 3-D motion: the estimate is good.
  auto est = std::make_unique<MotionEstimator<double>>();
  ASSERT_EQ(est->configure(kCam, EstimatorConfig<double>{}), Status::kOk);
  auto res = std::make_unique<EstimateResult<double>>();
  const LineScene sc(true);
  ASSERT_EQ(est->estimate(sc.l0, sc.r0, sc.l1, sc.r1, 40, *res), Status::kOk);
  // Face-on at 10 m the tilt of the plane rests on 7 mm of depth noise: the error is judged by
  // the estimate's own covariance (4 sigma), and the in-plane rotation (about the boresight x)
  // is sharp: its sigma is below 0.01 deg.
  const double sd = std::sqrt(res->covariance.topLeftCorner<3, 3>().trace());
  EXPECT_LT(mrp_principal_angle(Vec3<double>(mrp_from_dcm(Mat3<double>(dcm_from_mrp(res->sigma) * sc.A.transpose())))),
            4 * sd);
  EXPECT_LT(std::sqrt(res->covariance(0, 0)), 0.01 * M_PI / 180);
}
TEST(BadInput, EstimatorNonFinitePrior) {
  Primed p;
  const Vec3<double> bad(kNaN, 0, 0);
  EXPECT_EQ(p.est->estimate(p.pair->l0, p.pair->r0, p.pair->l1, p.pair->r1, p.pair->n, *p.res, &bad), Status::kNonFinite);
  p.expect_prior_kept();
}
TEST(BadInput, EstimatorConfigOutOfRange) {
  auto est = std::make_unique<MotionEstimator<double>>();
  EstimatorConfig<double> c;
  c.sample_size = cap::kMaxSampleSize + 1;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  c = {};
  c.max_iterations = 0;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  c = {};
  c.max_iterations = cap::kMaxRansacIterations + 1;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  c = {};
  c.confidence = 1.5;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  c = {};
  c.inlier_threshold_px = -1;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  c = {};
  c.pixel_sigma_px = kNaN;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  // Pixel quantities outside [1e-6, 1e4] px: sigma^4 and (threshold / sigma)^2 of the rigidity
  // pre-test would underflow or overflow (refusing or accepting every sample).
  c = {};
  c.pixel_sigma_px = 1e-25;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  c = {};
  c.inlier_threshold_px = 1e30;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
  c = {};
  c.pixel_sigma_px = 1e-6;
  c.inlier_threshold_px = 1e4;
  EXPECT_EQ(est->configure(kCam, c), Status::kOk);
  c = {};
  c.method = EstimatorMethod::kPaper;
  c.de.population = cap::kMaxDePopulation + 1;
  EXPECT_EQ(est->configure(kCam, c), Status::kOutOfRange);
}
TEST(BadInput, EstimatorBadConfigKeepsPreviousConfiguration) {
  Primed p;
  EstimatorConfig<double> c;
  c.sample_size = 0;
  EXPECT_EQ(p.est->configure(kCam, c), Status::kOutOfRange);
  EXPECT_EQ(p.est->config().sample_size, EstimatorConfig<double>{}.sample_size);
  EXPECT_EQ(p.run(), Status::kOk);
}

// ---- differential evolution -----------------------------------------------------------------
TEST(BadInput, DeNonFiniteCostEverywhere) {
  DeConfig<double> c;
  auto ws = std::make_unique<DeWorkspace<double>>();
  DeResult<double> out;
  out.x[0] = 42.0;
  Prng rng(1);
  const double lo[2] = {-1, -1}, hi[2] = {1, 1};
  EXPECT_EQ(differential_evolution(c, 2, lo, hi, nullptr, rng, [](const double*) { return kNaN; }, *ws, out),
            Status::kNonFinite);
  EXPECT_EQ(out.x[0], 42.0);
}
TEST(BadInput, DeBadBox) {
  DeConfig<double> c;
  auto ws = std::make_unique<DeWorkspace<double>>();
  DeResult<double> out;
  Prng rng(1);
  const double lo[1] = {-std::numeric_limits<double>::max()}, hi[1] = {std::numeric_limits<double>::max()};
  auto cost = [](const double* x) { return x[0] * x[0]; };
  EXPECT_EQ(differential_evolution(c, 1, lo, hi, nullptr, rng, cost, *ws, out), Status::kInvalidArgument);
  const double lo2[1] = {1}, hi2[1] = {-1};
  EXPECT_EQ(differential_evolution(c, 1, lo2, hi2, nullptr, rng, cost, *ws, out), Status::kInvalidArgument);
  const double lo3[1] = {-1}, hi3[1] = {1}, seed[1] = {kNaN};
  EXPECT_EQ(differential_evolution(c, 1, lo3, hi3, seed, rng, cost, *ws, out), Status::kNonFinite);
  c.population = 2;
  EXPECT_EQ(differential_evolution(c, 1, lo3, hi3, nullptr, rng, cost, *ws, out), Status::kOutOfRange);
}

// ---- motion tracker -------------------------------------------------------------------------
TEST(BadInput, TrackerNotConfigured) {
  MotionTracker<double> t;
  EXPECT_EQ(t.update(good_increment(), 0.1), Status::kNotInitialised);
}
TEST(BadInput, TrackerTimeBackwards) {
  PrimedTracker p;
  const auto before = p.t.state();
  EXPECT_EQ(p.t.update(good_increment(), before.t_s - 0.05), Status::kBadTime);
  EXPECT_EQ(p.t.state().frames, before.frames);
  EXPECT_EQ(p.t.state().omega_TC_C, before.omega_TC_C);
}
TEST(BadInput, TrackerZeroDt) {
  PrimedTracker p;
  const auto before = p.t.state();
  EXPECT_EQ(p.t.update(good_increment(), before.t_s), Status::kBadTime);
  EXPECT_EQ(p.t.state().frames, before.frames);
}
TEST(BadInput, TrackerNanTime) {
  PrimedTracker p;
  const auto before = p.t.state();
  EXPECT_EQ(p.t.update(good_increment(), kNaN), Status::kBadTime);
  EXPECT_EQ(p.t.state().t_s, before.t_s);
  p.expect_state_finite();
}
TEST(BadInput, TrackerFailedIncrementPropagates) {
  PrimedTracker p;
  EstimateResult<double> failed;
  failed.status = Status::kNoConsensus;
  failed.sigma << kNaN, kNaN, kNaN;  // whatever a failed result holds is not read
  const auto before = p.t.state();
  EXPECT_EQ(p.t.update(failed, before.t_s + 0.1), Status::kNoConsensus);
  EXPECT_EQ(p.t.state().frames, before.frames + 1);
  EXPECT_EQ(p.t.state().omega_TC_C, before.omega_TC_C);  // the rate is kept
  EXPECT_EQ(p.t.state().confidence, 0.0);
  p.expect_state_finite();
}
TEST(BadInput, TrackerIndefiniteIncrementCovariance) {
  PrimedTracker p;
  EstimateResult<double> inc = good_increment();
  inc.covariance(0, 0) = -1e-6;  // not a covariance
  const auto before = p.t.state();
  EXPECT_EQ(p.t.update(inc, before.t_s + 0.1), Status::kNotPositiveDefinite);
  EXPECT_TRUE(spd(p.t.state().omega_cov));
  EXPECT_EQ(p.t.state().accepted, before.accepted);
  p.expect_state_finite();
}
TEST(BadInput, TrackerNonFiniteOkIncrement) {
  PrimedTracker p;
  EstimateResult<double> inc = good_increment();
  inc.sigma(2) = kInf;
  const auto before = p.t.state();
  EXPECT_EQ(p.t.update(inc, before.t_s + 0.1), Status::kNonFinite);
  EXPECT_EQ(p.t.state().accepted, before.accepted);
  p.expect_state_finite();
}
TEST(BadInput, TrackerConfigOutOfRange) {
  MotionTracker<double> t;
  TrackerConfig<double> c;
  c.key_frame_spacing = 0;
  EXPECT_EQ(t.configure(c), Status::kOutOfRange);
  c = {};
  c.key_frame_spacing = cap::kMaxKeyFrameSpacing + 1;
  EXPECT_EQ(t.configure(c), Status::kOutOfRange);
  c = {};
  c.dt_s = 0;
  EXPECT_EQ(t.configure(c), Status::kBadTime);
  c = {};
  c.gate_chi2 = -1;
  EXPECT_EQ(t.configure(c), Status::kOutOfRange);
}
