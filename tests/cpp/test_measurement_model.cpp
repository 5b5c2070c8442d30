// Paper 000 eqs 10-13: the cost L vanishes at the true motion, grows away from it, and rejects bad input.
#include <gtest/gtest.h>

#include <limits>

#include "stereonav/geometry/measurement_model.hpp"
#include "stereonav/math/prng.hpp"

using namespace stereonav;

TEST(MeasurementModel, CostZeroAtTruthAndPositiveElsewhere) {
  Prng rng(21);
  const Vec3<double> sigma(0.01, -0.02, 0.005), r_c(0.05, -0.02, 0.01);
  const Mat3<double> A = dcm_from_mrp(sigma);
  Vec3<double> r1[60], r2[60];
  for (int i = 0; i < 60; ++i) {
    r1[i] = Vec3<double>(80, 20, 5) + Vec3<double>(rng.uniform(-.3, .3), rng.uniform(-.3, .3), rng.uniform(-.3, .3));
    r2[i] = A * (r1[i] - r_c);  // the motion model of DESIGN.md section 3
  }
  double L = -1;
  ASSERT_EQ(unit_vector_cost(sigma, r_c, r1, r2, 60, L), Status::kOk);
  EXPECT_LT(L, 1e-28);
  double L2;
  ASSERT_EQ(unit_vector_cost(Vec3<double>(sigma + Vec3<double>(1e-3, 0, 0)), r_c, r1, r2, 60, L2), Status::kOk);
  EXPECT_GT(L2, 1e-9);
  // Closed form for a pure small rotation error about the boresight-ish: each unit vector moves by
  // ~ 4 * delta_sigma x m, so L ~ mean |4 d x m|^2.
  const Vec3<double> d(0, 0, 1e-4);
  double L3, expect = 0;
  ASSERT_EQ(unit_vector_cost(Vec3<double>(mrp_compose_unchecked(sigma, d)), r_c, r1, r2, 60, L3), Status::kOk);
  for (int i = 0; i < 60; ++i) expect += (4 * d.cross(unit_vector(r2[i]))).squaredNorm() / 60;
  EXPECT_NEAR(L3, expect, 0.01 * expect);
}

TEST(MeasurementModel, BadInputs) {
  Vec3<double> r1[2] = {{1, 0, 0}, {2, 0, 0}}, r2[2] = {{1, 0, 0}, {0, 0, 0}};
  double L = 42;
  EXPECT_EQ(unit_vector_cost(Vec3<double>::Zero().eval(), Vec3<double>::Zero().eval(), r1, r2, 2, L),
            Status::kDegenerate);
  EXPECT_EQ(unit_vector_cost(Vec3<double>::Zero().eval(), Vec3<double>::Zero().eval(), r1, r2, 0, L),
            Status::kTooFewPoints);
  r2[1](0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(unit_vector_cost(Vec3<double>::Zero().eval(), Vec3<double>::Zero().eval(), r1, r2, 2, L),
            Status::kNonFinite);
  EXPECT_EQ(L, 42);
}
