// The motion tracker: MRP accumulation (composition, not eq 15's addition), the rate filter on a
// constant tumble, key frames, and bad time/increments.
#include <gtest/gtest.h>

#include <cmath>

#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/math/mrp.hpp"
#include "stereonav/math/prng.hpp"

using namespace stereonav;

namespace {
EstimateResult<double> perfect_increment(const Vec3<double>& omega, double dt, double rot_sd, Prng* rng) {
  EstimateResult<double> r;
  r.status = Status::kOk;
  Vec3<double> w = omega;
  if (rng) w += Vec3<double>(rng->normal<double>(), rng->normal<double>(), rng->normal<double>()) * (rot_sd / dt);
  r.sigma = MotionTracker<double>::increment_from_rate(w, dt);
  r.covariance = Mat6<double>::Identity() * 1e-6;
  r.covariance.topLeftCorner<3, 3>() = Mat3<double>::Identity() * (rot_sd * rot_sd);  // per axis, as drawn
  r.centroid_t1_C = Vec3<double>(20, 5, 1);
  r.centroid_cov = Mat3<double>::Identity() * 1e-4;
  return r;
}
}  // namespace

TEST(MotionTracker, RateIncrementRoundTripAndSign) {
  const Vec3<double> w(0.01, -0.07, 0.05);
  const Vec3<double> s = MotionTracker<double>::increment_from_rate(w, 0.1);
  EXPECT_LT((MotionTracker<double>::rate_from_increment(s, 0.1) - w).norm(), 1e-15);
  // A(sigma) rotates points by +omega dt: a point on the x axis moves towards +y for omega along +z.
  const Mat3<double> A = dcm_from_mrp(MotionTracker<double>::increment_from_rate(Vec3<double>(0, 0, 1.0), 0.1));
  EXPECT_GT((A * Vec3<double>(1, 0, 0))(1), 0.09);
}

TEST(MotionTracker, ConvergesOnConstantTumbleAndComposesAttitude) {
  MotionTracker<double> trk;
  TrackerConfig<double> cfg;
  ASSERT_EQ(trk.configure(cfg), Status::kOk);
  const Vec3<double> w(0.0, 0.0698, 0.0698);  // (0, 4, 4) deg/s
  Prng rng(1);
  const double sd = 0.001;  // rad per increment and axis: |phi| / sigma_rot = 5.7 > min_increment_snr
  for (int k = 1; k <= 500; ++k) ASSERT_NE(trk.update(perfect_increment(w, 0.1, sd, &rng), 0.1 * k), Status::kBadTime);
  const auto& s = trk.state();
  // 500 measurements of sd/dt = 0.01 rad/s per axis: the filter is ~20x better than one.
  EXPECT_LT((s.omega_TC_C - w).norm(), 0.002);
  EXPECT_LT(std::sqrt(s.omega_cov.trace()), 0.002);
  EXPECT_EQ(s.weak, 0u);
  EXPECT_GT(s.accepted, 480u);
  // Composed attitude ~ the rotation by w over 50 s (errors accumulate as a random walk).
  const Vec3<double> phi = -w * 50.0;  // passive rotation vector
  const Mat3<double> truth = dcm_from_mrp(Vec3<double>(phi.normalized() * std::tan(phi.norm() / 4)));
  const double err = mrp_principal_angle(Vec3<double>(mrp_from_dcm(Mat3<double>(dcm_from_mrp(s.sigma_acc) * truth.transpose()))));
  EXPECT_LT(err, 5 * sd * std::sqrt(500.0));
  // Adding the MRPs as vectors (paper 000 eq 15) would be far off after 50 s (~4 rad).
  Vec3<double> added = Vec3<double>::Zero();
  for (int k = 0; k < 500; ++k) added += MotionTracker<double>::increment_from_rate(w, 0.1);
  EXPECT_GT(mrp_principal_angle(Vec3<double>(mrp_from_dcm(Mat3<double>(dcm_from_mrp(added) * truth.transpose())))), 0.5);
}

TEST(MotionTracker, WeakIncrementsDoNotMakeAConfidentRate) {
  // Increments whose rotation is within ~1 sigma of zero (the far-range regime) are not averaged
  // into the rate: the tracker's sigma stays at its prior instead of shrinking around a biased value.
  MotionTracker<double> trk;
  ASSERT_EQ(trk.configure(TrackerConfig<double>()), Status::kOk);
  const Vec3<double> w(0.0, 0.0698, 0.0698);
  Prng rng(2);
  for (int k = 1; k <= 300; ++k) EXPECT_EQ(trk.update(perfect_increment(w, 0.1, 0.008, &rng), 0.1 * k), Status::kRejected);
  EXPECT_EQ(trk.state().weak, 300u);
  EXPECT_GT(std::sqrt(trk.state().omega_cov.trace()), 0.2);
  EXPECT_EQ(trk.state().confidence, 0.0);
}

TEST(MotionTracker, KeyFramesComposeOntoTheFrameKBack) {
  MotionTracker<double> trk;
  TrackerConfig<double> cfg;
  cfg.key_frame_spacing = 3;
  ASSERT_EQ(trk.configure(cfg), Status::kOk);
  const Vec3<double> w(0.02, 0.05, -0.03);
  for (int k = 1; k <= 30; ++k) ASSERT_EQ(trk.update(perfect_increment(w, 0.3, 1e-9, nullptr), 0.1 * k), Status::kOk);
  // Frame 30 chains increments of 0.3 s: 10 of them = 3 s of rotation.
  const Vec3<double> phi = -w * 3.0;
  const Mat3<double> truth = dcm_from_mrp(Vec3<double>(phi.normalized() * std::tan(phi.norm() / 4)));
  const double err = mrp_principal_angle(
      Vec3<double>(mrp_from_dcm(Mat3<double>(dcm_from_mrp(trk.state().sigma_acc) * truth.transpose()))));
  EXPECT_LT(err, 1e-6);
  EXPECT_LT((trk.state().omega_TC_C - w).norm(), 1e-5);
}

TEST(MotionTracker, BadTimeFailedIncrementsAndGating) {
  MotionTracker<double> trk;
  EXPECT_EQ(trk.update(EstimateResult<double>(), 0.1), Status::kNotInitialised);
  TrackerConfig<double> cfg;
  ASSERT_EQ(trk.configure(cfg), Status::kOk);
  const Vec3<double> w(0.0, 0.07, 0.07);
  for (int k = 1; k <= 50; ++k) trk.update(perfect_increment(w, 0.1, 1e-4, nullptr), 0.1 * k);
  const auto before = trk.state();
  EXPECT_EQ(trk.update(perfect_increment(w, 0.1, 1e-4, nullptr), 5.0), Status::kBadTime);  // not increasing
  EXPECT_EQ(trk.update(perfect_increment(w, 0.1, 1e-4, nullptr), std::nan("")), Status::kBadTime);
  EXPECT_EQ(trk.state().omega_TC_C, before.omega_TC_C);
  EstimateResult<double> failed;
  failed.status = Status::kNoConsensus;
  EXPECT_EQ(trk.update(failed, 5.1), Status::kNoConsensus);  // propagated, not updated
  EXPECT_EQ(trk.state().omega_TC_C, before.omega_TC_C);
  EXPECT_FALSE(trk.state().omega_TC_C.hasNaN());
  EstimateResult<double> wild = perfect_increment(Vec3<double>(1.0, -1.0, 0.5), 0.1, 1e-4, nullptr);
  EXPECT_EQ(trk.update(wild, 5.2), Status::kRejected);  // far outside the gate
  EXPECT_LT((trk.state().omega_TC_C - w).norm(), 1e-3);
  EstimateResult<double> nan_inc = perfect_increment(w, 0.1, 1e-4, nullptr);
  nan_inc.sigma(0) = std::nan("");
  trk.update(nan_inc, 5.3);
  EXPECT_FALSE(trk.state().omega_TC_C.hasNaN());
  EXPECT_FALSE(trk.state().sigma_acc.hasNaN());
  TrackerConfig<double> bad;
  bad.key_frame_spacing = 0;
  EXPECT_EQ(trk.configure(bad), Status::kOutOfRange);
  bad = TrackerConfig<double>();
  bad.dt_s = 0;
  EXPECT_EQ(trk.configure(bad), Status::kBadTime);
}
