// The bad-input catalogue (docs/robustness.md), the cases of the paper 002 filter
// (RelativeNavFilter) and of the paper 001 mono pose (MonoPoseEstimator): one test per case, the
// catalogue's names. Every case states the expected status and checks that the state holds no
// NaN and that the last good estimate is kept, bit for bit (and that the filter's uncertainty
// still grows -- is inflated -- by the next prediction after a refused measurement).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include <Eigen/Cholesky>

#include "stereonav/estimation/mono_pose.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
#include "stereonav/math/krylov.hpp"

using namespace stereonav;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
const Vec3<double> kChief(1.2e7, -1.4e7, 7.0e6);  // paper 002's MEO chief, off the axes
const Vec3<double> kChiefV(2500, 2800, 1400);

RelativeNavConfig<double> filter_config() {  // paper 002's camera: f = 12.5 cm, 7.4 um pixels, B = 1 m
  RelativeNavConfig<double> c;
  c.camera.focal_px = 125e-3 / 7.4e-6;
  c.camera.cx_px = 1023.5;
  c.camera.cy_px = 1023.5;
  c.camera.baseline_m = 1.0;
  return c;
}

// A filter 100 m from its target (C = N), one prediction made: the last good estimate.
struct Started {
  RelativeNavConfig<double> cfg = filter_config();
  RelativeNavFilter<double> f;
  Vec6<double> x;
  Mat6<double> P;
  Started() {
    EXPECT_EQ(f.configure(cfg), Status::kOk);
    Mat6<double> P0 = Mat6<double>::Zero();
    P0.topLeftCorner<3, 3>() = Mat3<double>::Identity() * 49.0;
    P0.bottomRightCorner<3, 3>() = Mat3<double>::Identity() * 0.04;
    const Vec6<double> x0 = (Vec6<double>() << 100, 2, -1, 0.01, 0.02, -0.01).finished();
    EXPECT_EQ(f.initialise(x0, P0, kChief, kChiefV, Mat3<double>::Identity()), Status::kOk);
    EXPECT_EQ(f.predict(1.0), Status::kOk);
    x = f.x();
    P = f.P();
  }
  // The pixels of the predicted target (no noise).
  void pixels(Vec2<double>& l, Vec2<double>& r) const {
    const Vec3<double> p = f.predicted_r_TC_C();
    const auto& c = cfg.camera;
    l << c.cx_px + c.focal_px * p(1) / p(0), c.cy_px + c.focal_px * p(2) / p(0);
    r << l(0) - c.focal_px * c.baseline_m / p(0), l(1);
  }
  // State and covariance bit for bit as the last good estimate; finite; P positive definite.
  void expect_kept() const {
    EXPECT_EQ(f.x(), x);
    EXPECT_EQ(f.P(), P);
    EXPECT_TRUE(all_finite(f.x()) && all_finite(f.P()));
  }
  // After the refusal the filter still runs: the next prediction inflates the covariance.
  void expect_inflated_by_next_predict() {
    const double tr = f.P().trace();
    ASSERT_EQ(f.predict(10.0), Status::kOk);
    EXPECT_GT(f.P().trace(), tr);
    EXPECT_EQ(Eigen::LLT<Mat6<double>>(f.P()).info(), Eigen::Success);
    EXPECT_TRUE(all_finite(f.x()));
  }
};
}  // namespace

// ---------------------------------------------------------------- RelativeNavFilter (paper 002)

TEST(BadInput, FilterNotInitialised) {
  RelativeNavFilter<double> f;
  EXPECT_EQ(f.predict(1.0), Status::kNotInitialised);
  EXPECT_EQ(f.update_bearing(Vec2<double>(1000, 1000)), Status::kNotInitialised);
  EXPECT_EQ(f.update_stereo(Vec2<double>(1000, 1000), Vec2<double>(900, 1000)), Status::kNotInitialised);
  EXPECT_EQ(f.set_chief(kChief, kChiefV), Status::kNotInitialised);
  // configured but not initialised
  ASSERT_EQ(f.configure(filter_config()), Status::kOk);
  EXPECT_EQ(f.predict(1.0), Status::kNotInitialised);
  EXPECT_TRUE(all_finite(f.x()));
}

TEST(BadInput, FilterConfigOutOfRange) {
  const auto good = filter_config();
  RelativeNavFilter<double> f;
  auto c = good;
  c.bearing_iterations = 0;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.bearing_iterations = cap::kMaxFilterIterations + 1;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.pixel_sigma_px = kNaN;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.accel_psd = -1e-10;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.max_substep_s = 0.0;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.gate_bearing_chi2 = kInf;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.r_camera_C(1) = kNaN;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.stereo_model = static_cast<StereoModel>(7);
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.camera.focal_px = 0.0;
  EXPECT_EQ(f.configure(c), Status::kInvalidArgument);
  c = good;
  c.camera.cx_px = kNaN;
  EXPECT_EQ(f.configure(c), Status::kNonFinite);
  EXPECT_EQ(f.predict(1.0), Status::kNotInitialised);  // nothing was configured
}

TEST(BadInput, FilterBadConfigKeepsTheRunningFilter) {
  Started s;
  auto c = s.cfg;
  c.bearing_iterations = 0;
  EXPECT_EQ(s.f.configure(c), Status::kInvalidArgument);
  s.expect_kept();
  EXPECT_TRUE(s.f.initialised());
  s.expect_inflated_by_next_predict();
}

TEST(BadInput, FilterInitialiseBadCovariance) {
  RelativeNavFilter<double> f;
  ASSERT_EQ(f.configure(filter_config()), Status::kOk);
  const Vec6<double> x0 = (Vec6<double>() << 100, 0, 0, 0, 0, 0).finished();
  Mat6<double> P0 = Mat6<double>::Identity();
  P0(2, 2) = -1e-3;  // indefinite
  EXPECT_EQ(f.initialise(x0, P0, kChief, kChiefV, Mat3<double>::Identity()), Status::kNotPositiveDefinite);
  P0 = Mat6<double>::Identity();
  P0(0, 1) = 0.5;  // not symmetric
  EXPECT_EQ(f.initialise(x0, P0, kChief, kChiefV, Mat3<double>::Identity()), Status::kInvalidArgument);
  P0 = Mat6<double>::Identity();
  P0(4, 4) = kNaN;
  EXPECT_EQ(f.initialise(x0, P0, kChief, kChiefV, Mat3<double>::Identity()), Status::kNonFinite);
  Vec6<double> xn = x0;
  xn(3) = kInf;
  EXPECT_EQ(f.initialise(xn, Mat6<double>::Identity(), kChief, kChiefV, Mat3<double>::Identity()), Status::kNonFinite);
  EXPECT_EQ(f.initialise(x0, Mat6<double>::Identity(), Vec3<double>::Zero(), kChiefV, Mat3<double>::Identity()),
            Status::kInvalidArgument);  // chief at the Earth's centre
  EXPECT_FALSE(f.initialised());
}

TEST(BadInput, FilterPredictZeroDt) {
  Started s;
  EXPECT_EQ(s.f.predict(0.0), Status::kBadTime);
  EXPECT_EQ(s.f.info().last_predict, Status::kBadTime);
  s.expect_kept();
  s.expect_inflated_by_next_predict();
}

TEST(BadInput, FilterPredictNegativeDt) {
  Started s;
  EXPECT_EQ(s.f.predict(-1.0), Status::kBadTime);
  EXPECT_EQ(s.f.predict(-std::numeric_limits<double>::denorm_min()), Status::kBadTime);
  s.expect_kept();
  EXPECT_EQ(s.f.info().steps, 1u);
}

TEST(BadInput, FilterPredictNanOrInfDt) {
  Started s;
  EXPECT_EQ(s.f.predict(kNaN), Status::kBadTime);
  EXPECT_EQ(s.f.predict(kInf), Status::kBadTime);
  EXPECT_EQ(s.f.predict(-kInf), Status::kBadTime);
  s.expect_kept();
}

TEST(BadInput, FilterPredictHugeDt) {
  Started s;
  // more than kMaxFilterSubsteps substeps of max_substep_s: refused before any work
  EXPECT_EQ(s.f.predict(s.cfg.max_substep_s * (cap::kMaxFilterSubsteps + 1)), Status::kOutOfRange);
  EXPECT_EQ(s.f.predict(1e300), Status::kOutOfRange);
  EXPECT_EQ(s.f.predict(std::numeric_limits<double>::max()), Status::kOutOfRange);
  s.expect_kept();
  s.expect_inflated_by_next_predict();
}

TEST(BadInput, FilterPredictTinyDt) {
  Started s;  // a denormal step is a valid (if useless) step: OK and finite
  EXPECT_EQ(s.f.predict(std::numeric_limits<double>::denorm_min()), Status::kOk);
  EXPECT_TRUE(all_finite(s.f.x()) && all_finite(s.f.P()));
  EXPECT_EQ(Eigen::LLT<Mat6<double>>(s.f.P()).info(), Eigen::Success);
}

TEST(BadInput, FilterBearingNanOrInfPixel) {
  Started s;
  EXPECT_EQ(s.f.update_bearing(Vec2<double>(kNaN, 1000)), Status::kNonFinite);
  EXPECT_EQ(s.f.update_bearing(Vec2<double>(1000, -kInf)), Status::kNonFinite);
  EXPECT_EQ(s.f.info().last_bearing, Status::kNonFinite);
  s.expect_kept();
  s.expect_inflated_by_next_predict();
}

TEST(BadInput, FilterStereoNanOrInfPixel) {
  Started s;
  Vec2<double> l, r;
  s.pixels(l, r);
  EXPECT_EQ(s.f.update_stereo(Vec2<double>(kNaN, l(1)), r), Status::kNonFinite);
  EXPECT_EQ(s.f.update_stereo(l, Vec2<double>(kInf, r(1))), Status::kNonFinite);
  s.expect_kept();
}

TEST(BadInput, FilterStereoZeroDisparity) {
  Started s;
  Vec2<double> l, r;
  s.pixels(l, r);
  EXPECT_EQ(s.f.update_stereo(l, l), Status::kNonPositiveDisparity);
  s.expect_kept();
  s.expect_inflated_by_next_predict();
}

TEST(BadInput, FilterStereoNegativeDisparity) {
  Started s;
  Vec2<double> l, r;
  s.pixels(l, r);
  EXPECT_EQ(s.f.update_stereo(l, l + Vec2<double>(5.0, 0.0)), Status::kNonPositiveDisparity);
  s.expect_kept();
}

TEST(BadInput, FilterHugeCoordinates) {
  Started s;
  Vec2<double> l, r;
  s.pixels(l, r);
  const Vec2<double> far(1e9, 0.0);
  EXPECT_EQ(s.f.update_stereo(l + far, r + far), Status::kOutOfRange);  // triangulation's working range
  // A finite but absurd bearing is a gated outlier, not a NaN.
  EXPECT_EQ(s.f.update_bearing(l + Vec2<double>(1e12, -1e12)), Status::kRejected);
  s.expect_kept();
}

TEST(BadInput, FilterBearingGatedOutlier) {
  Started s;
  Vec2<double> l, r;
  s.pixels(l, r);
  EXPECT_EQ(s.f.update_bearing(l + Vec2<double>(20000.0, 0.0)), Status::kRejected);  // ~17 sigma
  EXPECT_EQ(s.f.info().bearing_rejected, 1u);
  EXPECT_GT(s.f.info().nis_bearing, s.cfg.gate_bearing_chi2);
  s.expect_kept();
  EXPECT_EQ(s.f.update_bearing(l), Status::kOk);  // the next good one is taken
}

TEST(BadInput, FilterStereoGatedOutlier) {
  Started s;
  Vec2<double> l, r;
  s.pixels(l, r);
  ASSERT_EQ(s.f.update_bearing(l), Status::kOk);
  s.x = s.f.x();
  s.P = s.f.P();
  // depth off by half: the right pixel moved by half the disparity (a wrong stereo match)
  EXPECT_EQ(s.f.update_stereo(l, r + Vec2<double>(0.5 * (l(0) - r(0)), 0.0)), Status::kRejected);
  EXPECT_EQ(s.f.info().stereo_rejected, 1u);
  s.expect_kept();
}

TEST(BadInput, FilterTargetBehindTheCamera) {
  Started s;  // the camera turned away: the predicted target is behind it, no line of sight
  Mat3<double> turn = Mat3<double>::Identity();
  turn(0, 0) = -1.0;
  turn(1, 1) = -1.0;
  ASSERT_EQ(s.f.set_attitude(turn), Status::kOk);
  Vec2<double> l(1000, 1000), r(900, 1000);
  EXPECT_EQ(s.f.update_bearing(l), Status::kOutOfRange);
  EXPECT_EQ(s.f.update_stereo(l, r), Status::kOutOfRange);
  s.expect_kept();
}

TEST(BadInput, FilterBadChiefOrAttitude) {
  Started s;
  const Vec3<double> rc = s.f.r_chief_N(), vc = s.f.v_chief_N();
  EXPECT_EQ(s.f.set_chief(Vec3<double>(kNaN, 0, 0), kChiefV), Status::kNonFinite);
  EXPECT_EQ(s.f.set_chief(Vec3<double>::Zero(), kChiefV), Status::kInvalidArgument);
  EXPECT_EQ(s.f.set_attitude(Mat3<double>::Identity() * 2.0), Status::kInvalidArgument);  // not orthonormal
  EXPECT_EQ(s.f.set_attitude(-Mat3<double>::Identity()), Status::kInvalidArgument);     // det -1
  Mat3<double> n = Mat3<double>::Identity();
  n(1, 2) = kNaN;
  EXPECT_EQ(s.f.set_attitude(n), Status::kNonFinite);
  EXPECT_EQ(s.f.r_chief_N(), rc);
  EXPECT_EQ(s.f.v_chief_N(), vc);
  EXPECT_EQ(s.f.dcm_CN(), Mat3<double>::Identity());
  s.expect_kept();
}

TEST(BadInput, FilterCovarianceLosingPositiveDefiniteness) {
  // A covariance at the edge of the double range: the prediction's Phi P Phi^T overflows to Inf,
  // the check after the step refuses it (kNotPositiveDefinite) and the state is the one before.
  RelativeNavFilter<double> f;
  ASSERT_EQ(f.configure(filter_config()), Status::kOk);
  const Vec6<double> x0 = (Vec6<double>() << 100, 2, -1, 0.01, 0.02, -0.01).finished();
  const Mat6<double> P0 = Mat6<double>::Identity() * 1e307;
  ASSERT_EQ(f.initialise(x0, P0, kChief, kChiefV, Mat3<double>::Identity()), Status::kOk);
  EXPECT_EQ(f.predict(10.0), Status::kNotPositiveDefinite);
  EXPECT_EQ(f.x(), x0);
  EXPECT_EQ(f.P(), P0);
  EXPECT_EQ(f.info().steps, 0u);
  // A measurement update whose Joseph-form result is not positive definite is undone too: with
  // a nearly singular prior (position variances 1e-300 m^2) the update is refused or taken, but
  // the covariance never leaves the positive-definite set and nothing becomes NaN.
  RelativeNavFilter<double> g;
  ASSERT_EQ(g.configure(filter_config()), Status::kOk);
  Mat6<double> Ps = Mat6<double>::Identity() * 1e-300;
  Ps.bottomRightCorner<3, 3>() = Mat3<double>::Identity();
  ASSERT_EQ(g.initialise(x0, Ps, kChief, kChiefV, Mat3<double>::Identity()), Status::kOk);
  const Vec6<double> xg = g.x();
  const Mat6<double> Pg = g.P();
  const Status st = g.update_bearing(Vec2<double>(1100, 1000));
  EXPECT_TRUE(st == Status::kOk || st == Status::kNotPositiveDefinite || st == Status::kRejected) << to_string(st);
  if (!ok(st)) {
    EXPECT_EQ(g.x(), xg);
    EXPECT_EQ(g.P(), Pg);
  }
  EXPECT_TRUE(all_finite(g.x()) && all_finite(g.P()));
  EXPECT_EQ(Eigen::LLT<Mat6<double>>(g.P()).info(), Eigen::Success);
}

// ---------------------------------------------------------------- MonoPoseEstimator (paper 001)

namespace {
MonoCamera<double> mono_camera() {  // the cubesat-separation preset's camera (6 mm, 5.5 um)
  MonoCamera<double> c;
  c.focal_px = 6.0e3 / 5.5;
  c.cx_px = 1023.5;
  c.cy_px = 1023.5;
  return c;
}

// The 8 corners of the 3U cuboid 0.3 x 0.1 x 0.1 m and the two points at 1/3 and 2/3 of the
// edge from corner 0 to corner 4 (along x): markers 0, 4, 8, 9 are collinear.
constexpr int kMarkers = 10;
void markers(Vec3<double>* m) {
  int k = 0;
  for (int sx = -1; sx <= 1; sx += 2)
    for (int sy = -1; sy <= 1; sy += 2)
      for (int sz = -1; sz <= 1; sz += 2) m[k++] = Vec3<double>(0.15 * sx, 0.05 * sy, 0.05 * sz);
  m[8] = m[0] + (m[4] - m[0]) / 3.0;
  m[9] = m[0] + (m[4] - m[0]) * (2.0 / 3.0);
}

// A configured estimator that has made one good estimate (its last good), and the pixels.
struct MonoStarted {
  MonoCamera<double> cam = mono_camera();
  Vec3<double> m[kMarkers];
  Vec2<double> uv[kMarkers];
  MonoPoseEstimator<double> est;
  MonoPoseResult<double> res, good;
  MonoStarted() {
    markers(m);
    EXPECT_EQ(est.configure(cam, m, kMarkers, MonoPoseConfig<double>()), Status::kOk);
    const Mat3<double> A = dcm_from_krylov(0.1, 0.2, 0.3);
    for (int i = 0; i < kMarkers; ++i)
      EXPECT_EQ(project_mono(cam, Vec3<double>(Vec3<double>(2.0, 0.1, -0.05) + A.transpose() * m[i]), 0.01, uv[i]),
                Status::kOk);
    EXPECT_EQ(est.estimate(uv, nullptr, nullptr, res), Status::kOk);
    good = est.last_good();
  }
  void expect_kept() const {
    EXPECT_EQ(est.last_good().status, Status::kOk);
    EXPECT_EQ(est.last_good().dcm_TC, good.dcm_TC);
    EXPECT_EQ(est.last_good().r_TC_C, good.r_TC_C);
    EXPECT_TRUE(all_finite(res.dcm_TC) && all_finite(res.r_TC_C) && is_finite(res.cost_px));
  }
};
}  // namespace

TEST(BadInput, MonoNotConfigured) {
  MonoPoseEstimator<double> est;
  MonoPoseResult<double> res;
  Vec2<double> uv[3] = {};
  EXPECT_EQ(est.estimate(uv, nullptr, nullptr, res), Status::kNotInitialised);
  EXPECT_EQ(res.status, Status::kNotInitialised);
  EXPECT_FALSE(est.configured());
}

TEST(BadInput, MonoConfigOutOfRange) {
  MonoStarted s;
  MonoPoseConfig<double> c;
  c.de.population = 2;
  EXPECT_EQ(s.est.configure(s.cam, s.m, kMarkers, c), Status::kOutOfRange);
  c = MonoPoseConfig<double>();
  c.de.generations = cap::kMaxDeGenerations + 1;
  EXPECT_EQ(s.est.configure(s.cam, s.m, kMarkers, c), Status::kOutOfRange);
  c = MonoPoseConfig<double>();
  c.prior_half_width_rad = 4.0;
  EXPECT_EQ(s.est.configure(s.cam, s.m, kMarkers, c), Status::kOutOfRange);
  c = MonoPoseConfig<double>();
  c.min_depth_m = 0.0;
  EXPECT_EQ(s.est.configure(s.cam, s.m, kMarkers, c), Status::kOutOfRange);
  c = MonoPoseConfig<double>();
  c.target_rms_px = kNaN;
  EXPECT_EQ(s.est.configure(s.cam, s.m, kMarkers, c), Status::kNonFinite);
  c = MonoPoseConfig<double>();
  c.position = static_cast<MonoPositionMethod>(9);
  EXPECT_EQ(s.est.configure(s.cam, s.m, kMarkers, c), Status::kInvalidArgument);
  MonoCamera<double> bad = s.cam;
  bad.focal_px = 0.0;
  EXPECT_EQ(s.est.configure(bad, s.m, kMarkers, MonoPoseConfig<double>()), Status::kInvalidArgument);
  bad = s.cam;
  bad.cy_px = kInf;
  EXPECT_EQ(s.est.configure(bad, s.m, kMarkers, MonoPoseConfig<double>()), Status::kNonFinite);
  // A refused configuration keeps the previous one in force (as MotionEstimator::configure): it
  // used to leave the estimator unconfigured, so one bad telecommand stopped the mono pose.
  EXPECT_TRUE(s.est.configured());
  EXPECT_EQ(s.est.estimate(s.uv, nullptr, nullptr, s.res), Status::kOk);
  EXPECT_EQ(s.est.marker_count(), static_cast<std::size_t>(kMarkers));
}

TEST(BadInput, MonoTooFewMarkers) {
  MonoStarted s;
  MonoPoseEstimator<double> e;
  EXPECT_EQ(e.configure(s.cam, s.m, 2, MonoPoseConfig<double>()), Status::kTooFewPoints);
  EXPECT_EQ(e.configure(s.cam, s.m, cap::kMaxMarkers + 1, MonoPoseConfig<double>()), Status::kCapacityExceeded);
  EXPECT_EQ(e.configure(s.cam, nullptr, kMarkers, MonoPoseConfig<double>()), Status::kInvalidArgument);
  // two of ten visible
  bool vis[kMarkers] = {true, false, true};
  EXPECT_EQ(s.est.estimate(s.uv, vis, nullptr, s.res), Status::kTooFewPoints);
  EXPECT_EQ(s.res.status, Status::kTooFewPoints);
  s.expect_kept();
}

TEST(BadInput, MonoNanOrInfPixel) {
  MonoStarted s;
  Vec2<double> uv[kMarkers];
  for (int i = 0; i < kMarkers; ++i) uv[i] = s.uv[i];
  uv[3](1) = kNaN;
  EXPECT_EQ(s.est.estimate(uv, nullptr, nullptr, s.res), Status::kNonFinite);
  uv[3](1) = s.uv[3](1);
  uv[5](0) = -kInf;
  EXPECT_EQ(s.est.estimate(uv, nullptr, nullptr, s.res), Status::kNonFinite);
  s.expect_kept();
  // a NaN on a marker marked invisible is never read
  bool vis[kMarkers];
  for (int i = 0; i < kMarkers; ++i) vis[i] = i != 5;
  EXPECT_EQ(s.est.estimate(uv, vis, nullptr, s.res), Status::kOk);
  EXPECT_TRUE(all_finite(s.res.r_TC_C));
}

TEST(BadInput, MonoHugeCoordinates) {
  MonoStarted s;
  Vec2<double> uv[kMarkers];
  for (int i = 0; i < kMarkers; ++i) uv[i] = s.uv[i];
  uv[1](0) += 1e9;
  EXPECT_EQ(s.est.estimate(uv, nullptr, nullptr, s.res), Status::kOutOfRange);
  s.expect_kept();
}

TEST(BadInput, MonoNanMarkerOrPrior) {
  MonoStarted s;
  Vec3<double> m[kMarkers];
  markers(m);
  m[6](2) = kNaN;
  MonoPoseEstimator<double> e;
  EXPECT_EQ(e.configure(s.cam, m, kMarkers, MonoPoseConfig<double>()), Status::kNonFinite);
  const Vec3<double> prior(0.1, kInf, 0.0);
  EXPECT_EQ(s.est.estimate(s.uv, nullptr, &prior, s.res), Status::kNonFinite);
  s.expect_kept();
}

TEST(BadInput, MonoCoincidentMarkers) {
  // Every marker the same point: the attitude does not change a pixel. Was accepted (configure
  // OK, then an estimate OK with an arbitrary attitude); now kDegenerate at configure.
  MonoStarted s;
  Vec3<double> m[kMarkers];
  for (auto& v : m) v = Vec3<double>(0.05, 0.01, -0.02);
  MonoPoseEstimator<double> e;
  EXPECT_EQ(e.configure(s.cam, m, kMarkers, MonoPoseConfig<double>()), Status::kDegenerate);
  EXPECT_FALSE(e.configured());
}

TEST(BadInput, MonoCollinearMarkers) {
  // Markers on one line (0, 4, 8, 9 of the cuboid): the rotation about the line is unobservable.
  // Was accepted; now kDegenerate at configure.
  MonoStarted s;
  const Vec3<double> line[4] = {s.m[0], s.m[4], s.m[8], s.m[9]};
  MonoPoseEstimator<double> e;
  EXPECT_EQ(e.configure(s.cam, line, 4, MonoPoseConfig<double>()), Status::kDegenerate);
  // Coplanar markers are not degenerate (one face of the cuboid, four corners).
  const Vec3<double> face[4] = {s.m[0], s.m[1], s.m[2], s.m[3]};
  EXPECT_EQ(e.configure(s.cam, face, 4, MonoPoseConfig<double>()), Status::kOk);
}

TEST(BadInput, MonoCollinearVisibleMarkers) {
  // Only the collinear markers visible in this image: was an OK estimate whose attitude about
  // the line was whatever the DE ended at; now kDegenerate, the last good estimate kept.
  MonoStarted s;
  bool vis[kMarkers] = {};
  vis[0] = vis[4] = vis[8] = vis[9] = true;
  EXPECT_EQ(s.est.estimate(s.uv, vis, nullptr, s.res), Status::kDegenerate);
  EXPECT_EQ(s.res.status, Status::kDegenerate);
  s.expect_kept();
  // the same image with one more (off-line) marker is fine
  vis[1] = true;
  EXPECT_EQ(s.est.estimate(s.uv, vis, nullptr, s.res), Status::kOk);
}

TEST(BadInput, MonoDuplicatedPixels) {
  // Every visible marker reported at the same pixel (a front-end fault): no attitude and centre
  // reproduce it; a status, never a NaN, and the last good estimate kept.
  MonoStarted s;
  Vec2<double> uv[kMarkers];
  for (auto& p : uv) p = s.uv[0];
  const Status st = s.est.estimate(uv, nullptr, nullptr, s.res);
  EXPECT_TRUE(all_finite(s.res.dcm_TC) && all_finite(s.res.r_TC_C) && is_finite(s.res.cost_px));
  if (!ok(st)) {
    s.expect_kept();
  } else {
    EXPECT_GT(s.res.rms_px, 1.0);  // a fit that cannot match: a large misfit, reported as such
  }
}
