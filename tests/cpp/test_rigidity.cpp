// The rigidity pre-test of the fast method's RANSAC samples (motion_estimator.cpp, rigid_sample):
// the moments of a triangulated pair's squared distance (geometry/stereo_covariance.hpp) against a
// Monte Carlo of pixel noise through the triangulation of eq 9, its false-rejection rate on rigid
// pairs, and its power against the outliers of the scenarios (wrong stereo and temporal matches).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "stereonav/geometry/stereo_covariance.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "stereonav/math/mrp.hpp"
#include "stereonav/math/prng.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;

namespace {

constexpr double kSigmaPx = 0.1;  // [px] pixel noise of the scenarios

struct Pixels {
  Vec2<double> l, r;
};

Pixels project(const StereoCamera<double>& c, const Vec3<double>& p) {
  Pixels z;
  z.l << c.cx_px + c.focal_px * p(1) / p(0), c.cy_px + c.focal_px * p(2) / p(0);
  z.r << c.cx_px + c.focal_px * (p(1) - c.baseline_m) / p(0), z.l(1);
  return z;
}

/// A measured point: noisy pixels (i.i.d. on u_L, v_L, u_R), triangulated, with its factors.
struct Measured {
  Vec3<double> p, t;
  double hsq;
};

bool measure(const StereoCamera<double>& c, const Pixels& z, Prng& rng, double sigma_px, Measured& m) {
  Vec2<double> l = z.l, r = z.r;
  l(0) += sigma_px * rng.normal<double>();
  l(1) += sigma_px * rng.normal<double>();
  r(0) += sigma_px * rng.normal<double>();
  r(1) = l(1);
  if (!ok(triangulate_parallel_valid_camera(c, l, r, m.p))) return false;
  triangulation_covariance_factors(c, l, r(0), m.t, m.hsq);
  return true;
}

Distance2Moments<double> moments(const Measured& a, const Measured& b) {
  return distance2_moments(a.p, b.p, a.t, b.t, a.hsq, b.hsq, kSigmaPx * kSigmaPx);
}

/// Separations on the debris target (0.6 m x 0.23 m): lateral, along the line of sight, oblique.
const Vec3<double> kSeparations[] = {Vec3<double>(0.0, 0.05, 0.0), Vec3<double>(0.0, 0.0, 0.2),
                                     Vec3<double>(0.3, 0.0, 0.0), Vec3<double>(0.25, 0.3, -0.1)};
const double kRanges[] = {5.0, 20.0, 80.0};

}  // namespace

// The closed forms of distance2_moments against the same moments from explicit 3x3 matrices:
// Sigma = Sigma_a + Sigma_b from covariance_from_factors, tr Sigma, v^T Sigma v and tr(Sigma^2)
// by Eigen products, at points with non-parallel depth directions and a non-negligible lateral
// term (the Monte Carlo below cannot resolve those terms: they are 1e-3 of the depth terms there).
TEST(Rigidity, MomentsEqualTheExplicitMatrixForms) {
  Prng rng(40);
  for (int k = 0; k < 200; ++k) {
    const Vec3<double> pa(rng.uniform(1.0, 5.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
    const Vec3<double> pb(rng.uniform(1.0, 5.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
    const Vec3<double> ta(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
    const Vec3<double> tb(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
    const double ha = rng.uniform(0.1, 1.0), hb = rng.uniform(0.1, 1.0), sigma2 = rng.uniform(0.01, 2.0);
    const Mat3<double> Sig = covariance_from_factors(ta, ha) + covariance_from_factors(tb, hb);
    const Vec3<double> v = pa - pb;
    const double mean_noise = sigma2 * Sig.trace();
    const double var = 4.0 * sigma2 * v.dot(Sig * v) + 2.0 * sigma2 * sigma2 * (Sig * Sig).trace();
    const Distance2Moments<double> m = distance2_moments(pa, pb, ta, tb, ha, hb, sigma2);
    EXPECT_NEAR(m.d2, v.squaredNorm() - mean_noise, 1e-12 * (v.squaredNorm() + mean_noise));
    EXPECT_NEAR(m.var, var, 1e-12 * var);
  }
}

// distances_agree: symmetric in the two frames, refuses beyond k sigma, refuses non-finite moments.
TEST(Rigidity, AgreementTestIsATwoSidedKSigmaTest) {
  Distance2Moments<double> a, b;
  a.d2 = 1.0;
  a.var = 0.5;
  b.var = 0.5;  // sigma of the difference: 1
  for (double dd : {-3.9, -1.0, 0.0, 2.0, 3.9}) {
    b.d2 = 1.0 + dd;
    EXPECT_TRUE(distances_agree(a, b, 4.0)) << dd;
    EXPECT_TRUE(distances_agree(b, a, 4.0)) << dd;
  }
  for (double dd : {-4.1, 4.1, 50.0}) {
    b.d2 = 1.0 + dd;
    EXPECT_FALSE(distances_agree(a, b, 4.0)) << dd;
    EXPECT_FALSE(distances_agree(b, a, 4.0)) << dd;
  }
  b.d2 = 1.0;
  b.var = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(distances_agree(a, b, 4.0));
  b.var = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(distances_agree(a, b, 4.0));
  b.var = 0.5;
  b.d2 = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(distances_agree(a, b, 4.0));
}

// Mean and variance of the measured |p_a - p_b|^2 against the formula at the true points.
TEST(Rigidity, SquaredDistanceMomentsMatchMonteCarlo) {
  const auto cam = bench::debris_camera();
  Prng rng(41);
  constexpr int kDraws = 20000;
  for (double range : kRanges) {
    for (const auto& sep : kSeparations) {
      const Vec3<double> pa = Vec3<double>(80, 20, 5).normalized() * range, pb = pa + sep;
      const Pixels za = project(cam, pa), zb = project(cam, pb);
      Measured ta, tb;  // the true points with their factors (noise-free pixels)
      ASSERT_TRUE(measure(cam, za, rng, 0.0, ta) && measure(cam, zb, rng, 0.0, tb));
      const Distance2Moments<double> f = moments(ta, tb);
      double sum = 0, sum2 = 0;
      for (int k = 0; k < kDraws; ++k) {
        Measured a, b;
        ASSERT_TRUE(measure(cam, za, rng, kSigmaPx, a) && measure(cam, zb, rng, kSigmaPx, b));
        const double d2 = (a.p - b.p).squaredNorm();
        sum += d2;
        sum2 += d2 * d2;
      }
      const double mean = sum / kDraws, var = sum2 / kDraws - mean * mean;
      const double noise_mean = sep.squaredNorm() - f.d2;  // sigma^2 tr Sigma
      SCOPED_TRACE(::testing::Message() << "range " << range << " m, separation " << sep.transpose());
      // The mean within 5 standard errors of the Monte Carlo, the variance within 10 %.
      EXPECT_NEAR(mean, sep.squaredNorm() + noise_mean, 5.0 * std::sqrt(var / kDraws) + 1e-12);
      EXPECT_NEAR(var / f.var, 1.0, 0.1);
    }
  }
}

// Rigid pairs (a tumble of 0.01 rad and a translation between the frames), moments at the measured
// points as the estimator forms them: the k = 4 test rejects about a 4-sigma event's share.
TEST(Rigidity, RigidPairsPassAtTheInlierTestsSigmaCount) {
  const auto cam = bench::debris_camera();
  Prng rng(42);
  const Mat3<double> A = dcm_from_mrp(Vec3<double>(0.0, 0.0025, 0.0025 * std::tan(0.25)));
  const Vec3<double> r_c(0.03, -0.01, 0.02);
  int trials = 0, rejected = 0;
  for (double range : kRanges) {
    for (const auto& sep : kSeparations) {
      for (int k = 0; k < 5000; ++k) {
        const Vec3<double> pa = Vec3<double>(80, 20, 5).normalized() * range, pb = pa + sep;
        const Vec3<double> qa = A * (pa - r_c), qb = A * (pb - r_c);  // p_{t+1} = A (p_t - r_c)
        Measured a0, b0, a1, b1;
        if (!measure(cam, project(cam, pa), rng, kSigmaPx, a0) || !measure(cam, project(cam, pb), rng, kSigmaPx, b0) ||
            !measure(cam, project(cam, qa), rng, kSigmaPx, a1) || !measure(cam, project(cam, qb), rng, kSigmaPx, b1))
          continue;
        ++trials;
        rejected += distances_agree(moments(a0, b0), moments(a1, b1), 4.0) ? 0 : 1;
      }
    }
  }
  ASSERT_GT(trials, 55000);
  std::printf("rigid pairs refused: %d of %d\n", rejected, trials);
  // A Gaussian statistic at 4 sigma: 6.3e-5; allow the non-Gaussian tails of |v + delta|^2.
  EXPECT_LT(static_cast<double>(rejected) / trials, 1e-3) << rejected << " of " << trials;
}

// The outliers of the scenarios (tests/cpp/support/synthetic_pairs.hpp, sim measurements): a wrong
// stereo match at t + 1 (disparity 10-50 % off) is refused at every range; a wrong temporal match
// (another landmark's t + 1 measurement, 0.2 m or more away) is refused at 20 m and closer.
TEST(Rigidity, RefusesTheScenariosOutliers) {
  const auto cam = bench::debris_camera();
  Prng rng(43);
  for (double range : kRanges) {
    int stereo_refused = 0, temporal_refused = 0;
    constexpr int kTrials = 2000;
    for (int k = 0; k < kTrials; ++k) {
      const Vec3<double> pa = Vec3<double>(80, 20, 5).normalized() * range;
      const Vec3<double> pb = pa + Vec3<double>(rng.uniform(-0.1, 0.1), rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.1));
      Measured a0, b0, a1, b1, wrong;
      ASSERT_TRUE(measure(cam, project(cam, pa), rng, kSigmaPx, a0) && measure(cam, project(cam, pb), rng, kSigmaPx, b0) &&
                  measure(cam, project(cam, pa), rng, kSigmaPx, a1));
      // wrong stereo match of b at t + 1: its disparity 10-50 % too large
      Pixels zb = project(cam, pb);
      zb.r(0) = zb.l(0) - (zb.l(0) - zb.r(0)) * (1.0 + rng.uniform(0.1, 0.5));
      ASSERT_TRUE(measure(cam, zb, rng, kSigmaPx, b1));
      stereo_refused += distances_agree(moments(a0, b0), moments(a1, b1), 4.0) ? 0 : 1;
      // wrong temporal match: b's t + 1 measurement is another landmark's, 0.2-0.4 m from b
      const Vec3<double> dir = Vec3<double>(rng.normal<double>(), rng.normal<double>(), rng.normal<double>()).normalized();
      ASSERT_TRUE(measure(cam, project(cam, Vec3<double>(pb + dir * rng.uniform(0.2, 0.4))), rng, kSigmaPx, wrong));
      temporal_refused += distances_agree(moments(a0, b0), moments(a1, wrong), 4.0) ? 0 : 1;
    }
    SCOPED_TRACE(::testing::Message() << "range " << range << " m");
    std::printf("%g m: wrong stereo refused %d, wrong temporal refused %d of %d\n", range, stereo_refused,
                temporal_refused, kTrials);
    EXPECT_GT(stereo_refused, 0.99 * kTrials);
    if (range <= 20.0) EXPECT_GT(temporal_refused, 0.6 * kTrials);
  }
}
