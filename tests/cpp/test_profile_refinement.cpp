// The fast method's profile refinement (Refinement::kProfile) against independent references:
// the factored stereo covariance against J J^T, the stationarity of the landmarks' profile cost
// sum_i e_i^T (A Sigma0_i A^T + Sigma1_i)^-1 e_i at the estimate (a finite-difference gradient
// formed here, not by the estimator), and agreement with the pixel bundle adjustment.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/geometry/stereo_covariance.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "stereonav/math/mrp.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;

namespace {

/// The profile cost of the inliers of `res` at the motion (sigma, r_c), formed from the pixels with
/// the library's triangulation and J J^T covariance (not the factored form under test).
double profile_cost(const bench::PairData& d, const EstimateResult<double>& res, const Vec3<double>& sigma,
                    const Vec3<double>& r_c) {
  const StereoCamera<double> cam = bench::debris_camera();
  const Mat3<double> A = dcm_from_mrp(sigma);
  double c = 0;
  for (std::size_t i = 0; i < d.n; ++i) {
    if (!res.inliers[i]) continue;
    Vec3<double> p0, p1;
    EXPECT_EQ(triangulate_parallel(cam, d.l0[i], d.r0[i], p0), Status::kOk);
    EXPECT_EQ(triangulate_parallel(cam, d.l1[i], d.r1[i], p1), Status::kOk);
    const Mat3<double> S0 = triangulation_covariance_unit(cam, d.l0[i], d.r0[i](0));
    const Mat3<double> S1 = triangulation_covariance_unit(cam, d.l1[i], d.r1[i](0));
    const Vec3<double> e = p1 - A * (p0 - r_c);
    c += e.dot(Mat3<double>(A * S0 * A.transpose() + S1).inverse() * e);
  }
  return c;
}

/// Central-difference gradient of profile_cost in (dtheta, r_c) at the estimate of `res`, dtheta
/// the rotation A <- exp(-[dtheta x]) A (the parametrisation of res.covariance).
Vec6<double> profile_gradient(const bench::PairData& d, const EstimateResult<double>& res) {
  Vec6<double> g;
  for (int j = 0; j < 6; ++j) {
    const double h = 1e-3 * std::sqrt(res.covariance(j, j));  // [rad or m]
    Vec3<double> sp = res.sigma, sm = res.sigma, rp = res.r_c, rm = res.r_c;
    if (j < 3) {
      Vec3<double> dth = Vec3<double>::Zero();
      dth(j) = h;
      const Vec3<double> ds = dth * (std::tan(h / 4) / h);  // MRP of exp(-[dtheta x])
      sp = mrp_compose_unchecked<double>(res.sigma, ds);  // A(ds) A(sigma), as the estimator steps
      sm = mrp_compose_unchecked<double>(res.sigma, Vec3<double>(-ds));
    } else {
      rp(j - 3) += h;
      rm(j - 3) -= h;
    }
    g(j) = (profile_cost(d, res, sp, rp) - profile_cost(d, res, sm, rm)) / (2 * h);
  }
  return g;
}

/// Distance of an estimate from the stationary point in standard deviations (the Newton decrement):
/// sqrt(g^T C g / 4) / sigma_px with C the covariance [rad^2, m^2] at sigma_px = 0.1 px, since the
/// profile cost is for unit pixel noise.
double sigmas_from_stationary(const Vec6<double>& g, const Mat6<double>& C) {
  return std::sqrt(std::max(0.0, g.dot(C * g) / 4.0)) / 0.1 / 0.1;
}

EstimatorConfig<double> fast_config(Refinement r, std::uint32_t steps) {
  EstimatorConfig<double> c;
  c.refinement = r;
  c.refine_iterations = steps;
  c.use_previous_as_prior = false;
  return c;
}

}  // namespace

TEST(ProfileRefinement, FactoredCovarianceEqualsJJt) {
  const StereoCamera<double> cam = bench::debris_camera();
  Prng rng(4);
  for (int k = 0; k < 50; ++k) {  // pixels anywhere in the image, disparities 5..500 px
    const Vec2<double> uv(rng.uniform(0, 2048), rng.uniform(0, 2048));
    const double uR = uv(0) - rng.uniform(5, 500);
    Vec3<double> t;
    double hsq = 0;
    triangulation_covariance_factors(cam, uv, uR, t, hsq);
    const Mat3<double> ref = triangulation_covariance_unit(cam, uv, uR);
    const Mat3<double> got = covariance_from_factors(t, hsq);
    EXPECT_LT((got - ref).norm(), 1e-12 * ref.norm()) << k;
  }
}

TEST(ProfileRefinement, EstimateIsAStationaryPointOfTheProfileCost) {
  // Converged (up to 20 steps), the profile refinement is within a few hundredths of a sigma of a
  // stationary point of the profile cost at 20 m; at 40 m, where the valley of the bas-relief
  // ambiguity makes Gauss-Newton slow and a non-descending step ends it early, on average within a
  // tenth of the distance of the weighted refinement (one pair of eight stopped 0.4 sigma away). The
  // re-weighting fixed point
  // (kWeighted, which drops the weights' dependence on the rotation) is off it (measured: 0.8 sigma
  // on average at 20 m, 5 sigma at 40 m).
  for (double range : {20.0, 40.0}) {
    double worst_profile = 0, mean_profile = 0, mean_weighted = 0, worst_default = 0;
    Prng rng(21);
    const int pairs = 8;
    for (int k = 0; k < pairs; ++k) {
      auto d = std::make_unique<bench::PairData>();
      bench::make_pair(rng, range, 60, 1.0, *d);
      auto res_p = std::make_unique<EstimateResult<double>>();
      auto res_w = std::make_unique<EstimateResult<double>>();
      for (Refinement r : {Refinement::kProfile, Refinement::kWeighted}) {
        auto est = std::make_unique<MotionEstimator<double>>();
        ASSERT_EQ(est->configure(bench::debris_camera(), fast_config(r, 20)), Status::kOk);
        EstimateResult<double>& res = r == Refinement::kProfile ? *res_p : *res_w;
        ASSERT_EQ(est->estimate(d->l0, d->r0, d->l1, d->r1, d->n, res), Status::kOk);
      }
      // Both measured with the profile estimate's covariance (the same yardstick).
      const double dp = sigmas_from_stationary(profile_gradient(*d, *res_p), res_p->covariance);
      worst_profile = std::max(worst_profile, dp);
      mean_profile += dp / pairs;
      if (range < 30) {  // the shipped setting, two steps per round
        auto est = std::make_unique<MotionEstimator<double>>();
        ASSERT_EQ(est->configure(bench::debris_camera(), fast_config(Refinement::kProfile, 2)), Status::kOk);
        auto res_d = std::make_unique<EstimateResult<double>>();
        ASSERT_EQ(est->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *res_d), Status::kOk);
        worst_default = std::max(worst_default, sigmas_from_stationary(profile_gradient(*d, *res_d), res_p->covariance));
      }
      res_w->covariance = res_p->covariance;
      mean_weighted += sigmas_from_stationary(profile_gradient(*d, *res_w), res_p->covariance) / pairs;
    }
    if (range < 30) EXPECT_LT(worst_profile, 0.05) << range << " m";
    // The shipped two steps stop short of it (measured worst 0.25 sigma over these 8 pairs), still
    // well inside the weighted fixed point's 0.8 sigma average.
    if (range < 30) EXPECT_LT(worst_default, 0.4) << range << " m (the default two steps)";
    EXPECT_LT(mean_profile, 0.1 * mean_weighted) << range << " m";
    EXPECT_GT(mean_weighted, 0.3) << range << " m";
  }
}

TEST(ProfileRefinement, AgreesWithTheBundleAdjustmentAtCloseRange) {
  // At 10 m the two-frame problem is nearly linear: the profile refinement (two steps, the default)
  // and the pixel bundle adjustment (five steps) find the same motion to within half a sigma (6 dof; measured <= 0.33: the profile cost is the
  // pixel likelihood to first order in the noise).
  Prng rng(8);
  for (int k = 0; k < 10; ++k) {
    auto d = std::make_unique<bench::PairData>();
    bench::make_pair(rng, 10.0, 60, 0.75, *d);
    auto a = std::make_unique<MotionEstimator<double>>();
    auto b = std::make_unique<MotionEstimator<double>>();
    EstimatorConfig<double> cb = fast_config(Refinement::kBundle, 10);
    cb.bundle_iterations = 5;
    ASSERT_EQ(a->configure(bench::debris_camera(), EstimatorConfig<double>{}), Status::kOk);
    ASSERT_EQ(b->configure(bench::debris_camera(), cb), Status::kOk);
    auto ra = std::make_unique<EstimateResult<double>>();
    auto rb = std::make_unique<EstimateResult<double>>();
    ASSERT_EQ(a->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *ra), Status::kOk);
    ASSERT_EQ(b->estimate(d->l0, d->r0, d->l1, d->r1, d->n, *rb), Status::kOk);
    // Difference in the bundle adjustment's standard deviations (Mahalanobis, 6 dof).
    const Mat3<double> E = dcm_from_mrp(ra->sigma) * dcm_from_mrp(rb->sigma).transpose();
    Vec6<double> dx;
    dx << Vec3<double>(4 * mrp_from_dcm(E)), ra->r_c - rb->r_c;  // small angle: dtheta = 4 sigma(E)
    EXPECT_LT(std::sqrt(dx.dot(rb->covariance.inverse() * dx)), 0.5) << k;
  }
}
