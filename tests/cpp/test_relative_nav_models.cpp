// The relative-navigation filter's added models (issue 7, docs/filter.md): the disparity-space
// second step (StereoModel::kDisparity) against the joint update of the three pixels, its use of
// non-positive disparities at long range, and the nonlinear mean dynamics (RelativeDynamics::
// kTwoBody, kTwoBodyJ2) against an independent fine-step propagation of both orbits.
#include <gtest/gtest.h>

#include <cmath>

#include "stereonav/dynamics/relative_dynamics.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"

using namespace stereonav;

namespace {
constexpr double kMu = 3.986004418e14;
constexpr double kJ2 = 1.08262668e-3;
constexpr double kRe = 6378137.0;
const Vec3<double> kChief(1.2e7, -1.4e7, 7.0e6);   // MEO-like, off the axes
const Vec3<double> kChiefV(2500.0, 2800.0, 1400.0);

RelativeNavConfig<double> config(StereoModel m) {
  RelativeNavConfig<double> c;
  c.camera.focal_px = 125e-3 / 7.4e-6;
  c.camera.cx_px = 1023.5;
  c.camera.cy_px = 1023.5;
  c.camera.baseline_m = 1.0;
  c.accel_psd = 1e-12;
  c.stereo_model = m;
  return c;
}

RelativeNavFilter<double> started(const RelativeNavConfig<double>& c, const Vec6<double>& x0, double sr, double sv) {
  RelativeNavFilter<double> f;
  EXPECT_EQ(f.configure(c), Status::kOk);
  Mat6<double> P0 = Mat6<double>::Zero();
  P0.topLeftCorner<3, 3>() = Mat3<double>::Identity() * (sr * sr);
  P0.bottomRightCorner<3, 3>() = Mat3<double>::Identity() * (sv * sv);
  EXPECT_EQ(f.initialise(x0, P0, kChief, kChiefV, Mat3<double>::Identity()), Status::kOk);
  return f;
}

// Independent reference: each orbit on its own (two-body [+ J2], gravity_acceleration), RK4 with
// 0.05 s steps, the relative state as the difference.
void reference(const Vec6<double>& x0, double j2, double T, Vec6<double>& x) {
  Vec3<double> r[2] = {kChief, kChief + x0.head<3>()}, v[2] = {kChiefV, kChiefV + x0.tail<3>()};
  const double h = 0.05;
  const int n = static_cast<int>(std::lround(T / h));
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < 2; ++i) chief_rk4_step_j2(r[i], v[i], kMu, j2, kRe, h);
  x << r[1] - r[0], v[1] - v[0];
}
}  // namespace

TEST(RelativeNavModels, DisparityStepAfterTheBearingEqualsTheJointThreePixelUpdate) {
  // Nearly linear regime (1 km, a 0.2 m prior): the bearing, then the right camera's column, must
  // equal one update with all three pixels (the 3-dof branch, used when no bearing preceded it).
  const RelativeNavConfig<double> c = config(StereoModel::kDisparity);
  Vec6<double> x0;
  x0 << 1000.0, 12.0, -7.0, 0.01, 0.0, 0.0;
  const Vec3<double> r(1000.15, 11.9, -6.93);  // the truth the pixels are drawn from
  const double f = c.camera.focal_px;
  const Vec2<double> l(c.camera.cx_px + f * r(1) / r(0) + 0.3, c.camera.cy_px + f * r(2) / r(0) - 0.2);
  const Vec2<double> rr(c.camera.cx_px + f * (r(1) - 1.0) / r(0) + 0.4, l(1));
  RelativeNavFilter<double> two = started(c, x0, 0.2, 0.01), joint = started(c, x0, 0.2, 0.01);
  ASSERT_EQ(two.update_bearing(l), Status::kOk);
  ASSERT_EQ(two.update_stereo(l, rr), Status::kOk);
  EXPECT_EQ(two.info().stereo_dof, 1);
  ASSERT_EQ(joint.update_stereo(l, rr), Status::kOk);  // no bearing this epoch: the three pixels
  EXPECT_EQ(joint.info().stereo_dof, 3);
  const Vec6<double> d = (two.P().diagonal().cwiseSqrt());
  for (int i = 0; i < 6; ++i) EXPECT_LT(std::abs(two.x()(i) - joint.x()(i)), 1e-3 * d(i)) << i;
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j) EXPECT_LT(std::abs(two.P()(i, j) - joint.P()(i, j)), 1e-3 * d(i) * d(j)) << i << j;
}

TEST(RelativeNavModels, DisparityStepUsesNonPositiveDisparitiesAtLongRange) {
  // 36.7 km: the true disparity is 0.46 px, a noisy one can be negative. The decorrelated depth model
  // refuses the step (first-order depth model invalid); the disparity model takes the pixel as a
  // measurement with its Gaussian noise, and what it adds on depth is tiny (sigma ~ 40 km per frame).
  Vec6<double> x0;
  x0 << 36700.0, 20.0, 5.0, 0.0, 0.0, 0.0;
  const double f = config(StereoModel::kDisparity).camera.focal_px;
  const Vec2<double> l(1023.5 + f * 20.0 / 36700.0, 1023.5 + f * 5.0 / 36700.0);
  const Vec2<double> rr(l(0) + 0.3, l(1));  // disparity -0.3 px
  RelativeNavFilter<double> dis = started(config(StereoModel::kDisparity), x0, 7.0, 0.2);
  RelativeNavFilter<double> dec = started(config(StereoModel::kDecorrelated), x0, 7.0, 0.2);
  ASSERT_EQ(dis.update_bearing(l), Status::kOk);
  ASSERT_EQ(dec.update_bearing(l), Status::kOk);
  const double var_depth = dis.P()(0, 0);
  EXPECT_EQ(dis.update_stereo(l, rr), Status::kOk);
  EXPECT_NE(dec.update_stereo(l, rr), Status::kOk);
  EXPECT_TRUE(std::isfinite(dis.info().nis_stereo));
  EXPECT_LT(dis.P()(0, 0), var_depth);
  EXPECT_GT(dis.P()(0, 0), var_depth * (1.0 - 1e-3));  // 49 m^2 against (4e4 m)^2: nearly nothing
}

TEST(RelativeNavModels, NonlinearMeanFollowsTheTwoOrbits) {
  // 200 s at 36.7 km in MEO: eq 4 leaves out ~0.1 m (second-order gravity); the two-body mean and the
  // two-body + J2 mean follow the independent propagation of both orbits to millimetres.
  Vec6<double> x0;
  x0 << 3.0e4, -1.5e4, 1.5e4, 1.0, 15.0, -8.0;
  const double T = 200.0;
  for (RelativeDynamics dyn : {RelativeDynamics::kLinearEq4, RelativeDynamics::kTwoBody, RelativeDynamics::kTwoBodyJ2}) {
    RelativeNavConfig<double> c = config(StereoModel::kDisparity);
    c.dynamics = dyn;
    RelativeNavFilter<double> f = started(c, x0, 7.0, 0.2);
    for (int k = 0; k < 200; ++k) ASSERT_EQ(f.predict(1.0), Status::kOk);
    Vec6<double> ref;
    reference(x0, dyn == RelativeDynamics::kTwoBodyJ2 ? kJ2 : 0.0, T, ref);
    const double err = (f.x().head<3>() - ref.head<3>()).norm();
    if (dyn == RelativeDynamics::kLinearEq4) {
      EXPECT_GT(err, 0.01) << "eq 4 should miss the second-order term";
    } else {
      EXPECT_LT(err, 1e-3) << static_cast<int>(dyn);
      EXPECT_LT((f.x().tail<3>() - ref.tail<3>()).norm(), 1e-5);
    }
  }
  // The two-body part of relative_gravity is the plain difference (no cancellation at 1 m).
  const Vec3<double> rho(1.0, -2.0, 0.5);
  const Vec3<double> a = relative_gravity(kChief, rho, kMu, 0.0, kRe);
  const Vec3<double> lin = gravity_gradient(kChief, kMu) * rho;
  EXPECT_LT((a - lin).norm(), 1e-6 * lin.norm());
  RelativeNavConfig<double> bad = config(StereoModel::kDisparity);
  bad.j2 = -1.0;
  EXPECT_EQ(bad.validate(), Status::kInvalidArgument);
}

namespace {
// Exact pixels of a target at r_C (camera attitude = identity, so C = N).
void exact_pixels(const RelativeNavConfig<double>& c, const Vec3<double>& r, Vec2<double>& l, Vec2<double>& rr) {
  const double f = c.camera.focal_px;
  l << c.camera.cx_px + f * r(1) / r(0), c.camera.cy_px + f * r(2) / r(0);
  rr << c.camera.cx_px + f * (r(1) - c.camera.baseline_m) / r(0), l(1);
}
}  // namespace

TEST(RelativeNavModels, IteratedStepsGateOnTheirLastLinearisation) {
  // 100 m, the 7 m prior 20 m too far (2.9 sigma: a draw of 1 in 270). The disparity's NIS at the
  // prior is (x_prior / x)^2 (20 / 7)^2 = 11.8, above the 99.9 % gate of 10.83, only because 1/x is
  // curved; at the converged iterate it is the prior's own (20 / 7)^2 = 8.2 and the frame is used.
  const RelativeNavConfig<double> c = config(StereoModel::kDisparity);
  const Vec3<double> r(100.0, 2.0, -1.0);
  Vec6<double> x0;
  x0 << r(0) + 20.0, r(1), r(2), 0.0, 0.0, 0.0;
  RelativeNavFilter<double> f = started(c, x0, 7.0, 0.2);
  Vec2<double> l, rr;
  exact_pixels(c, r, l, rr);
  ASSERT_EQ(f.update_bearing(l), Status::kOk);
  ASSERT_EQ(f.update_stereo(l, rr), Status::kOk);
  EXPECT_NEAR(f.info().nis_stereo, (20.0 / 7.0) * (20.0 / 7.0), 0.5);
  EXPECT_LT((f.x().head<3>() - r).norm(), 0.1);  // exact pixels: the depth is found
  EXPECT_LT(f.P()(0, 0), 1.0);
}

TEST(RelativeNavModels, GateLockOutIsReleased) {
  // 100 m, the initial velocity 0.7 m/s off in both lateral axes (3.5 sigma each): frame 0 fixes the
  // position, not the velocity, so from frame 1 on the predicted line of sight is off by
  // (0.7, 0.7) t m against a sigma of ~0.2 t m. The NIS (~24) stays above the gate at every frame:
  // with gate_release_after = 0 the filter never takes a measurement again; with 3 it takes the
  // fourth frame ungated and converges.
  for (const std::uint32_t release : {0u, 3u}) {
    RelativeNavConfig<double> c = config(StereoModel::kDisparity);
    c.gate_release_after = release;
    const Vec3<double> r(100.0, 0.5, -0.3);  // static target (the gravity gradient moves it < 0.1 mm here)
    Vec6<double> x0;
    x0 << r, 0.0, 0.7, 0.7;
    RelativeNavFilter<double> f = started(c, x0, 7.0, 0.2);
    Vec2<double> l, rr;
    exact_pixels(c, r, l, rr);
    Status sb = Status::kOk;
    for (int k = 0; k <= 10; ++k) {
      if (k > 0) ASSERT_EQ(f.predict(1.0), Status::kOk);
      sb = f.update_bearing(l);
      f.update_stereo(l, rr);
      if (k == 0) EXPECT_EQ(sb, Status::kOk);
      if (k >= 1 && k <= 3) EXPECT_EQ(sb, Status::kRejected) << k;
      if (release == 3 && k == 4) {
        EXPECT_EQ(sb, Status::kOk);
        EXPECT_EQ(f.info().gate_releases, 2u);  // the bearing and the stereo step
      }
    }
    if (release == 0) {
      EXPECT_EQ(sb, Status::kRejected);
      EXPECT_EQ(f.info().bearing_rejected, 10u);
      EXPECT_EQ(f.info().gate_releases, 0u);
    } else {
      EXPECT_EQ(sb, Status::kOk);
      EXPECT_LT((f.x().head<3>() - r).norm(), 0.05);
      EXPECT_LT(f.x().tail<3>().norm(), 0.05);
    }
  }
}
