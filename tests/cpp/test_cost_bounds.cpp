// The two bounds of the worst-case cost (issue 10 item 4, docs/robustness.md "Worst-case cost"):
// EstimatorConfig::min_inlier_ratio caps the RANSAC iterations at eq 16's count for that ratio,
// and EstimatorConfig::max_points bounds the points a frame uses by a deterministic spread subset
// of its valid rows. Both default off, bit for bit the old behaviour.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "stereonav/estimation/motion_estimator.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;

namespace {
const StereoCamera<double> kCam = bench::debris_camera();

// Every row's t+1 measurement replaced by another row's: no row is a correct correspondence.
void all_outliers(bench::PairData& d) {
  auto c = std::make_unique<bench::PairData>(d);
  for (std::size_t k = 0; k < d.n; ++k) {
    d.l1[k] = c->l1[(k + d.n / 2 + 1) % d.n];
    d.r1[k] = c->r1[(k + d.n / 2 + 1) % d.n];
  }
}
}  // namespace

TEST(CostBounds, ConfigurationIsChecked) {
  EstimatorConfig<double> c;
  EXPECT_EQ(c.validate(), Status::kOk);  // the defaults: both bounds off
  EXPECT_EQ(c.min_inlier_ratio, 0.0);
  EXPECT_EQ(c.max_points, cap::kMaxLandmarks);
  for (double w : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    c = EstimatorConfig<double>();
    c.min_inlier_ratio = w;
    EXPECT_EQ(c.validate(), Status::kOutOfRange) << w;
  }
  for (std::uint32_t b : {0u, 5u, static_cast<std::uint32_t>(cap::kMaxLandmarks) + 1}) {  // < min_inliers (6), > cap
    c = EstimatorConfig<double>();
    c.max_points = b;
    EXPECT_EQ(c.validate(), Status::kOutOfRange) << b;
  }
}

TEST(CostBounds, MinInlierRatioCapsAnAllOutlierFrameAtEq16) {
  auto d = std::make_unique<bench::PairData>();
  Prng rng(3);
  bench::make_pair(rng, 20.0, 60, 0.75, *d);
  all_outliers(*d);
  auto res = std::make_unique<EstimateResult<double>>();
  for (double w_min : {0.0, 0.75, 0.5}) {
    EstimatorConfig<double> c;
    c.min_inlier_ratio = w_min;
    auto est = std::make_unique<MotionEstimator<double>>();
    ASSERT_EQ(est->configure(kCam, c), Status::kOk);
    EXPECT_EQ(est->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *res), Status::kNoConsensus);
    const std::uint32_t expected =
        w_min > 0 ? ransac_iterations_needed(w_min, c.sample_size, c.confidence, c.max_iterations) : c.max_iterations;
    EXPECT_EQ(res->iterations, expected) << w_min;
  }
  // eq 16 at w = 0.75, n = 3, c = 0.999: log(0.001) / log(1 - 0.421875) = 12.6 -> 13
  EXPECT_EQ(ransac_iterations_needed(0.75, 3, 0.999, 500u), 13u);
}

TEST(CostBounds, PointBudgetUsesTheSpreadSubsetOfValidRows) {
  // 256 rows (192 landmarks at w = 0.75), every 5th row NaN; budget 80: stride ceil(256/80) = 4,
  // phases j = 0..3 of rows j, j+4, ..., skipping the NaN rows, until 80 valid points.
  auto d = std::make_unique<bench::PairData>();
  Prng rng(5);
  bench::make_pair(rng, 20.0, 192, 0.75, *d);
  ASSERT_EQ(d->n, cap::kMaxLandmarks);
  for (std::size_t k = 0; k < d->n; k += 5) d->l0[k](0) = std::numeric_limits<double>::quiet_NaN();
  EstimatorConfig<double> c;
  c.max_points = 80;
  auto est = std::make_unique<MotionEstimator<double>>();
  ASSERT_EQ(est->configure(kCam, c), Status::kOk);
  auto res = std::make_unique<EstimateResult<double>>();
  const Status st = est->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *res);
  EXPECT_EQ(res->num_valid, 80u);
  // The same estimate, unbudgeted, on exactly those rows in that order: the same bits.
  auto sub = std::make_unique<bench::PairData>();
  std::size_t m = 0;
  for (std::size_t j = 0; j < 4 && m < 80; ++j)
    for (std::size_t i = j; i < d->n && m < 80; i += 4) {
      if (i % 5 == 0) continue;  // the NaN rows do not count against the budget
      sub->l0[m] = d->l0[i];
      sub->r0[m] = d->r0[i];
      sub->l1[m] = d->l1[i];
      sub->r1[m] = d->r1[i];
      sub->inlier[m] = d->inlier[i];
      ++m;
    }
  ASSERT_EQ(m, 80u);
  auto ref = std::make_unique<MotionEstimator<double>>();
  ASSERT_EQ(ref->configure(kCam, EstimatorConfig<double>()), Status::kOk);
  auto rr = std::make_unique<EstimateResult<double>>();
  EXPECT_EQ(ref->estimate(sub->l0, sub->r0, sub->l1, sub->r1, m, *rr), st);
  EXPECT_EQ(rr->sigma, res->sigma);
  EXPECT_EQ(rr->r_c, res->r_c);
  EXPECT_EQ(rr->iterations, res->iterations);
  EXPECT_EQ(rr->num_inliers, res->num_inliers);
  // Inlier flags only on rows the budget used: phases 0 and 1 hold 51 valid rows each, so the
  // 80 come from rows 0 and 1 mod 4.
  for (std::size_t i = 0; i < d->n; ++i) {
    if (res->inliers[i]) {
      EXPECT_LT(i % 4, 2u) << i;
    }
  }
  EXPECT_EQ(st, Status::kOk);
}

TEST(CostBounds, RowsTriangulatedInPairsKeepTheVisitOrderAtEveryBudget) {
  // prepare() triangulates two rows per step (one per lane). A row whose pair partner fails (bad
  // at t or at t + 1), a budget with room for one row only and a phase's last row must leave the
  // same valid rows in the same order as one row at a time: the same bits as an unbudgeted
  // estimate on exactly those rows.
  auto d = std::make_unique<bench::PairData>();
  Prng rng(11);
  bench::make_pair(rng, 20.0, 150, 0.75, *d);
  ASSERT_EQ(d->n, 200u);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<bool> bad(d->n, false);
  for (std::size_t k = 0; k < d->n; k += 7) {  // frame t fails
    d->l0[k](1) = nan;
    bad[k] = true;
  }
  for (std::size_t k = 3; k < d->n; k += 11) {  // frame t + 1 fails (zero disparity)
    d->r1[k](0) = d->l1[k](0);
    bad[k] = true;
  }
  for (std::uint32_t budget = 50; budget <= 120; ++budget) {  // every parity and end case
    EstimatorConfig<double> c;
    c.max_points = budget;
    auto est = std::make_unique<MotionEstimator<double>>();
    ASSERT_EQ(est->configure(kCam, c), Status::kOk);
    auto res = std::make_unique<EstimateResult<double>>();
    const Status st = est->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *res);
    ASSERT_EQ(res->num_valid, budget);
    const std::size_t stride = (d->n + budget - 1) / budget;
    auto sub = std::make_unique<bench::PairData>();
    std::size_t m = 0;
    for (std::size_t j = 0; j < stride && m < budget; ++j)
      for (std::size_t i = j; i < d->n && m < budget; i += stride) {
        if (bad[i]) continue;
        sub->l0[m] = d->l0[i];
        sub->r0[m] = d->r0[i];
        sub->l1[m] = d->l1[i];
        sub->r1[m] = d->r1[i];
        ++m;
      }
    ASSERT_EQ(m, budget);
    auto ref = std::make_unique<MotionEstimator<double>>();
    ASSERT_EQ(ref->configure(kCam, EstimatorConfig<double>()), Status::kOk);
    auto rr = std::make_unique<EstimateResult<double>>();
    EXPECT_EQ(ref->estimate(sub->l0, sub->r0, sub->l1, sub->r1, m, *rr), st) << budget;
    EXPECT_EQ(st, Status::kOk) << budget;
    EXPECT_EQ(rr->sigma, res->sigma) << budget;
    EXPECT_EQ(rr->r_c, res->r_c) << budget;
    EXPECT_EQ(rr->covariance, res->covariance) << budget;
    EXPECT_EQ(rr->num_inliers, res->num_inliers) << budget;
    EXPECT_EQ(rr->rms_residual_px, res->rms_residual_px) << budget;
  }
}

TEST(CostBounds, DefaultsLeaveEstimatesBitForBit) {
  // max_points >= count and min_inlier_ratio = 0 change nothing (the rows' own order, the old cap).
  auto d = std::make_unique<bench::PairData>();
  Prng rng(9);
  bench::make_pair(rng, 50.0, 60, 0.75, *d);
  EstimatorConfig<double> a, b;
  b.max_points = static_cast<std::uint32_t>(d->n);
  auto ea = std::make_unique<MotionEstimator<double>>(), eb = std::make_unique<MotionEstimator<double>>();
  ASSERT_EQ(ea->configure(kCam, a), Status::kOk);
  ASSERT_EQ(eb->configure(kCam, b), Status::kOk);
  auto ra = std::make_unique<EstimateResult<double>>(), rb = std::make_unique<EstimateResult<double>>();
  ASSERT_EQ(ea->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *ra), Status::kOk);
  ASSERT_EQ(eb->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *rb), Status::kOk);
  EXPECT_EQ(ra->sigma, rb->sigma);
  EXPECT_EQ(ra->r_c, rb->r_c);
  EXPECT_EQ(ra->covariance, rb->covariance);
  EXPECT_EQ(ra->iterations, rb->iterations);
}
