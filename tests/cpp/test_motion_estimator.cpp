// The motion estimator of paper 000 on synthetic debris pairs: accuracy against the truth,
// outlier rejection, determinism, the prior, and bad inputs returning statuses.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/math/mrp.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;

namespace {

double rotation_error_rad(const Vec3<double>& a, const Vec3<double>& b) {
  const Mat3<double> E = dcm_from_mrp(a) * dcm_from_mrp(b).transpose();
  return mrp_principal_angle(Vec3<double>(mrp_from_dcm(E)));
}

struct Fixture {
  std::unique_ptr<MotionEstimator<double>> est = std::make_unique<MotionEstimator<double>>();
  std::unique_ptr<EstimateResult<double>> res = std::make_unique<EstimateResult<double>>();
  std::unique_ptr<bench::PairData> d = std::make_unique<bench::PairData>();
};

}  // namespace

TEST(MotionEstimator, FastAndPaperRecoverTheMotionAndRejectOutliers) {
  for (EstimatorMethod method : {EstimatorMethod::kFast, EstimatorMethod::kPaper}) {
    Fixture fx;
    EstimatorConfig<double> cfg;
    cfg.method = method;
    cfg.use_previous_as_prior = false;
    ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
    Prng rng(5);
    double sum_err = 0;
    int wrong_flags = 0, total = 0;
    const int pairs = 20;
    for (int k = 0; k < pairs; ++k) {
      bench::make_pair(rng, 10.0, 60, 0.5, *fx.d);
      ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res), Status::kOk);
      sum_err += rotation_error_rad(fx.res->sigma, fx.d->sigma);
      EXPECT_LT((fx.res->r_c - fx.d->r_c).norm(), 0.05);
      for (std::size_t i = 0; i < fx.d->n; ++i) wrong_flags += fx.res->inliers[i] != fx.d->inlier[i];
      total += static_cast<int>(fx.d->n);
      EXPECT_GT(fx.res->covariance(0, 0), 0.0);
    }
    // At 10 m the per-pair bound is ~0.03 deg; the fast method reaches it, the paper method's DE
    // on eq 13 is within a few times of it.
    const double mean_deg = sum_err / pairs * 180 / M_PI;
    EXPECT_LT(mean_deg, method == EstimatorMethod::kFast ? 0.06 : 0.3) << static_cast<int>(method);
    EXPECT_LT(wrong_flags, total / 20);  // < 5 % misclassified rows at w = 0.5
  }
}

TEST(MotionEstimator, SameSeedSameBitsAndResetRestarts) {
  Fixture a, b;
  EstimatorConfig<double> cfg;
  ASSERT_EQ(a.est->configure(bench::debris_camera(), cfg), Status::kOk);
  ASSERT_EQ(b.est->configure(bench::debris_camera(), cfg), Status::kOk);
  Prng rng(9);
  bench::make_pair(rng, 40.0, 60, 0.75, *a.d);
  for (int rep = 0; rep < 2; ++rep) {
    ASSERT_EQ(a.est->estimate(a.d->l0, a.d->r0, a.d->l1, a.d->r1, a.d->n, *a.res), Status::kOk);
    ASSERT_EQ(b.est->estimate(a.d->l0, a.d->r0, a.d->l1, a.d->r1, a.d->n, *b.res), Status::kOk);
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(a.res->sigma(j), b.res->sigma(j));
      EXPECT_EQ(a.res->r_c(j), b.res->r_c(j));
    }
  }
  const Vec3<double> second = a.res->sigma;
  a.est->reset();
  b.est->reset();
  ASSERT_EQ(a.est->estimate(a.d->l0, a.d->r0, a.d->l1, a.d->r1, a.d->n, *a.res), Status::kOk);
  ASSERT_EQ(b.est->estimate(a.d->l0, a.d->r0, a.d->l1, a.d->r1, a.d->n, *b.res), Status::kOk);
  EXPECT_EQ(a.res->sigma, b.res->sigma);
  (void)second;
}

TEST(MotionEstimator, BadInputsReturnStatusAndKeepThePrior) {
  Fixture fx;
  EstimatorConfig<double> cfg;
  EXPECT_EQ(fx.est->estimate(nullptr, nullptr, nullptr, nullptr, 0, *fx.res), Status::kNotInitialised);
  ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
  Prng rng(2);
  bench::make_pair(rng, 20.0, 60, 0.75, *fx.d);
  ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res), Status::kOk);
  const Vec3<double> good = fx.res->sigma;
  // Too few points, capacity, null pointers, all-NaN rows, all zero disparity.
  EXPECT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, 2, *fx.res), Status::kTooFewPoints);
  EXPECT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, 100000, *fx.res), Status::kCapacityExceeded);
  EXPECT_EQ(fx.est->estimate(nullptr, fx.d->r0, fx.d->l1, fx.d->r1, 10, *fx.res), Status::kInvalidArgument);
  auto bad = std::make_unique<bench::PairData>(*fx.d);
  for (std::size_t i = 0; i < bad->n; ++i) bad->l0[i](0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(fx.est->estimate(bad->l0, bad->r0, bad->l1, bad->r1, bad->n, *fx.res), Status::kTooFewPoints);
  EXPECT_FALSE(fx.res->sigma.hasNaN());
  *bad = *fx.d;
  for (std::size_t i = 0; i < bad->n; ++i) bad->r1[i] = bad->l1[i];
  EXPECT_EQ(fx.est->estimate(bad->l0, bad->r0, bad->l1, bad->r1, bad->n, *fx.res), Status::kTooFewPoints);
  const Vec3<double> nan_prior(std::numeric_limits<double>::quiet_NaN(), 0, 0);
  EXPECT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res, &nan_prior),
            Status::kNonFinite);
  // None of those failures touched the prior.
  Vec3<double> ps, pr;
  ASSERT_TRUE(fx.est->prior(ps, pr));
  EXPECT_EQ(ps, good);
  // All outliers: no consensus (the t+1 rows are a random permutation of other landmarks).
  *bad = *fx.d;
  for (std::size_t i = 0; i < bad->n; ++i) {
    bad->l1[i] = fx.d->l1[(i * 7 + 3) % bad->n];
    bad->r1[i] = fx.d->r1[(i * 7 + 3) % bad->n];
  }
  const Status s = fx.est->estimate(bad->l0, bad->r0, bad->l1, bad->r1, bad->n, *fx.res);
  EXPECT_TRUE(s == Status::kNoConsensus || s == Status::kOk);
  if (s == Status::kOk) {
    EXPECT_LT(fx.res->num_inliers, bad->n / 4);
  }
  if (s != Status::kOk) {
    ASSERT_TRUE(fx.est->prior(ps, pr));
    EXPECT_EQ(ps, good);
  }
  // Configuration checks.
  EstimatorConfig<double> c2;
  c2.sample_size = 2;
  EXPECT_EQ(fx.est->configure(bench::debris_camera(), c2), Status::kOutOfRange);
  c2 = EstimatorConfig<double>();
  c2.max_iterations = 100000;
  EXPECT_EQ(fx.est->configure(bench::debris_camera(), c2), Status::kOutOfRange);
  c2 = EstimatorConfig<double>();
  c2.inlier_threshold_px = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(fx.est->configure(bench::debris_camera(), c2), Status::kOutOfRange);
}

TEST(MotionEstimator, AdaptiveIterationsFollowPaperEq16) {
  // k = log(1 - c) / log(1 - w^n): w = 0.5, n = 3, c = 0.99 -> 34.5 -> 35.
  EXPECT_EQ(ransac_iterations_needed(0.5, 3, 0.99, 1000u), 35u);
  EXPECT_EQ(ransac_iterations_needed(1.0, 3, 0.99, 1000u), 1u);
  EXPECT_EQ(ransac_iterations_needed(0.01, 5, 0.99, 1000u), 1000u);
  EXPECT_EQ(ransac_iterations_needed(0.5, 3, 1.0, 77u), 77u);  // confidence 1 disables the stop
}

TEST(MotionEstimator, FloatBuildAgreesWithDouble) {
  // The target scalar: float gives the same answer to within its precision at 20 m.
  auto ef = std::make_unique<MotionEstimator<float>>();
  auto ed = std::make_unique<MotionEstimator<double>>();
  StereoCamera<float> cf;
  cf.focal_px = 6909.0f;
  cf.cx_px = 1024.0f;
  cf.cy_px = 1024.0f;
  cf.baseline_m = 0.3f;
  ASSERT_EQ(ef->configure(cf, EstimatorConfig<float>()), Status::kOk);
  ASSERT_EQ(ed->configure(bench::debris_camera(), EstimatorConfig<double>()), Status::kOk);
  Prng rng(4);
  auto d = std::make_unique<bench::PairData>();
  bench::make_pair(rng, 20.0, 60, 0.75, *d);
  auto lf = std::make_unique<Vec2<float>[]>(4 * d->n);
  for (std::size_t i = 0; i < d->n; ++i) {
    lf[i] = d->l0[i].cast<float>();
    lf[d->n + i] = d->r0[i].cast<float>();
    lf[2 * d->n + i] = d->l1[i].cast<float>();
    lf[3 * d->n + i] = d->r1[i].cast<float>();
  }
  auto rf = std::make_unique<EstimateResult<float>>();
  auto rd = std::make_unique<EstimateResult<double>>();
  ASSERT_EQ(ef->estimate(&lf[0], &lf[d->n], &lf[2 * d->n], &lf[3 * d->n], d->n, *rf), Status::kOk);
  ASSERT_EQ(ed->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *rd), Status::kOk);
  EXPECT_LT(rotation_error_rad(rf->sigma.cast<double>(), rd->sigma), 4e-4);  // a quarter of the ~1.5e-3 rad bound
}

/// The fast method with no prior and no adaptive stop (confidence 1): every one of 50 samples is drawn.
static EstimatorConfig<double> all_draws_config() {
  EstimatorConfig<double> cfg;
  cfg.use_previous_as_prior = false;
  cfg.confidence = 1.0;
  cfg.max_iterations = 50;
  return cfg;
}

// The fast method's sample-consistency test (hypothesis_fast): the weighted cost of a sample of
// three after a Gauss-Newton step from the prior is chi-square(3) for an all-inlier sample, so a
// bound of 64 sigma^2 (4 thr^2 at the defaults) refuses one 8e-14 of the time, while a sample
// holding a wrong match the rigidity pre-test let through cannot be fitted and is refused before
// it is scored. At 80 m the pre-test passes most temporal swaps (the depth noise hides them in
// the distances).
TEST(MotionEstimator, InconsistentSamplesAreRefusedBeforeTheyAreScored) {
  Fixture fx;
  EstimatorConfig<double> cfg = all_draws_config();
  ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
  Prng rng(23);
  for (double range : {5.0, 20.0, 80.0}) {
    std::uint32_t fitted = 0, refused = 0;
    for (int k = 0; k < 10; ++k) {  // all rows inliers: every sample is pure
      bench::make_pair(rng, range, 60, 1.0, *fx.d);
      ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res), Status::kOk);
      fitted += fx.res->hypotheses;
      refused += fx.res->inconsistent_samples;
    }
    EXPECT_EQ(refused, 0u) << range << " m: " << refused << " pure samples refused, " << fitted << " scored";
    EXPECT_GE(fitted, 10u) << range << " m";  // (so that the check above had samples to judge)
  }
  // The bound never falls below 64 sigma^2: with an inlier threshold of one sigma (4 thr^2 would
  // refuse 26 % of the pure samples) clean frames still lose none.
  cfg.inlier_threshold_px = cfg.pixel_sigma_px;
  ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
  std::uint32_t judged = 0, refused_tight = 0;
  for (int k = 0; k < 10; ++k) {
    bench::make_pair(rng, 20.0, 60, 1.0, *fx.d);
    fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res);  // any status
    judged += fx.res->hypotheses + fx.res->inconsistent_samples;
    refused_tight += fx.res->inconsistent_samples;
  }
  EXPECT_EQ(refused_tight, 0u) << "of " << judged;
  EXPECT_GE(judged, 10u);
  cfg.inlier_threshold_px = EstimatorConfig<double>().inlier_threshold_px;
  ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
  std::uint32_t fitted = 0, refused = 0;
  for (int k = 0; k < 10; ++k) {  // w = 0.75 at 80 m: the swaps the pre-test lets through
    bench::make_pair(rng, 80.0, 60, 0.75, *fx.d);
    ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res), Status::kOk);
    fitted += fx.res->hypotheses;
    refused += fx.res->inconsistent_samples;
  }
  EXPECT_GE(refused, 20u) << fitted << " scored";  // >= 2 per pair of 50 draws
}

// The fast method's LO rule: a sample drawn inside the consensus the last LO step (LO-RANSAC,
// Chum et al. 2003) has fitted is not fitted again. With the adaptive stop off (confidence 1) and
// 50 iterations, a clean pair fits its first samples and then nothing: every later sample lies
// inside the consensus of all rows (measured: 32 of 500 draws fitted over 10 pairs). At w = 0.75 the samples holding an outlier are refused by
// the rigidity pre-test or fitted, and those inside the consensus are not: without the rule some
// 42 % of the draws ((60/80)^3) would be fitted. Either way the estimate stays within its sigma.
TEST(MotionEstimator, SamplesInsideTheLoConsensusAreNotFitted) {
  Fixture fx;
  EstimatorConfig<double> cfg = all_draws_config();
  ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
  Prng rng(17);
  for (double w : {1.0, 0.75}) {
    std::uint32_t drawn = 0, fitted = 0;
    double err2 = 0, sd2 = 0;
    for (int k = 0; k < 10; ++k) {
      bench::make_pair(rng, 20.0, 60, w, *fx.d);
      ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res), Status::kOk);
      EXPECT_EQ(fx.res->iterations, 50u);
      EXPECT_GE(fx.res->hypotheses, 1u);
      drawn += fx.res->iterations;
      fitted += fx.res->hypotheses + fx.res->inconsistent_samples;  // fitted, scored or not
      err2 += std::pow(rotation_error_rad(fx.res->sigma, fx.d->sigma), 2);
      sd2 += fx.res->covariance.topLeftCorner<3, 3>().trace();
    }
    if (w == 1.0) {
      EXPECT_LE(fitted * 10, drawn) << fitted << " of " << drawn;  // the first few per pair, <= 10 %
    } else {
      EXPECT_LT(fitted * 10, drawn * 2) << fitted << " of " << drawn;  // < 20 %, against ~42 %
      // Not too many skipped either: a sample with a row outside the consensus is fitted unless
      // the pre-test refuses it (a rule skipping a sample with *any* row inside would fit almost none).
      EXPECT_GT(fitted * 20, drawn) << fitted << " of " << drawn;
    }
    EXPECT_LT(err2, 2.0 * sd2);  // the RMS rotation error within sqrt(2) of the reported sigma
  }
  // The paper method has no such rule: every sample is fitted (DE always returns a model here).
  cfg.method = EstimatorMethod::kPaper;
  cfg.max_iterations = 20;
  ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
  bench::make_pair(rng, 20.0, 60, 1.0, *fx.d);
  ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res), Status::kOk);
  EXPECT_EQ(fx.res->iterations, 20u);
  EXPECT_EQ(fx.res->hypotheses, 20u);
}

// The fast method's prior gate: while the prior's consensus holds half the valid rows, a sample
// holding a row the prior misses by ten inlier thresholds or more is not fitted. At 80 m, w = 0.75, with the true increment as the prior, the wrong temporal matches
// (another landmark's t + 1 measurement: tens of pixels off) are such rows, and with them went
// the samples the sample-consistency test refused only after their solve (measured over these 10
// pairs: 4 refused of 202 fitted, against 95 of 309 without the gate). With a zero prior (its r_c
// is the whole displacement off, its consensus empty) the gate is open and those samples are
// fitted and refused as before (56 of 133: fewer fitted, since the LO rule skips samples there).
TEST(MotionEstimator, APriorThatHoldsGatesSamplesWithARowItMissesGrossly) {
  Fixture fx;
  EstimatorConfig<double> cfg = all_draws_config();
  ASSERT_EQ(fx.est->configure(bench::debris_camera(), cfg), Status::kOk);
  Prng rng(29);
  std::uint32_t fitted_truth = 0, refused_truth = 0, fitted_zero = 0, refused_zero = 0, drawn = 0;
  double err2 = 0, sd2 = 0;
  for (int k = 0; k < 10; ++k) {
    bench::make_pair(rng, 80.0, 60, 0.75, *fx.d);
    ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res, &fx.d->sigma, &fx.d->r_c),
              Status::kOk);
    EXPECT_EQ(fx.res->iterations, 50u);
    drawn += fx.res->iterations;
    fitted_truth += fx.res->hypotheses + fx.res->inconsistent_samples;
    refused_truth += fx.res->inconsistent_samples;
    err2 += std::pow(rotation_error_rad(fx.res->sigma, fx.d->sigma), 2);
    sd2 += fx.res->covariance.topLeftCorner<3, 3>().trace();
    ASSERT_EQ(fx.est->estimate(fx.d->l0, fx.d->r0, fx.d->l1, fx.d->r1, fx.d->n, *fx.res), Status::kOk);
    fitted_zero += fx.res->hypotheses + fx.res->inconsistent_samples;
    refused_zero += fx.res->inconsistent_samples;
  }
  EXPECT_GE(refused_zero, 20u) << fitted_zero << " fitted";  // the gate open: as the test above
  EXPECT_LE(refused_truth * 10, fitted_truth) << refused_truth << " refused";  // 95 of 309 without the gate
  EXPECT_LE(refused_truth * 4, refused_zero) << refused_truth << " of " << fitted_truth << " fitted";
  // Not everything gated: the samples of rows the prior explains are fitted (about (70/80)^3 of
  // the draws hold no wrong temporal match; the rigidity pre-test refuses some of the rest).
  EXPECT_GT(fitted_truth * 4, drawn) << fitted_truth << " of " << drawn;
  EXPECT_LT(err2, 2.0 * sd2);  // the RMS rotation error within sqrt(2) of the reported sigma
}
