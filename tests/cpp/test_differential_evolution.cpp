// Differential evolution: finds known minima, respects the box, is deterministic for a seed,
// and never evaluates the cost more than NP * (G + 1) times.
#include <gtest/gtest.h>

#include <cmath>

#include "stereonav/estimation/differential_evolution.hpp"

using namespace stereonav;

namespace {
struct Counting {
  int calls = 0;
  double operator()(const double* x) {
    ++calls;
    // Shifted sphere + Rosenbrock valley in 4-D: minimum 0 at (1, 1, 0.5, -0.25).
    const double a = x[0] - 1, b = x[1] - x[0] * x[0], c = x[2] - 0.5, d = x[3] + 0.25;
    return a * a + 10 * b * b + c * c + d * d;
  }
};
}  // namespace

TEST(DifferentialEvolution, FindsMinimumBothStrategies) {
  for (DeStrategy st : {DeStrategy::kRand1Bin, DeStrategy::kBest1Bin}) {
    DeConfig<double> cfg;
    cfg.population = 30;
    cfg.generations = 400;
    cfg.strategy = st;
    const double lo[4] = {-2, -2, -2, -2}, hi[4] = {2, 2, 2, 2};
    DeWorkspace<double> ws;
    DeResult<double> res;
    Prng rng(3);
    Counting f;
    ASSERT_EQ(differential_evolution(cfg, 4, lo, hi, nullptr, rng, f, ws, res), Status::kOk);
    EXPECT_LT(res.f, 1e-8) << static_cast<int>(st);
    EXPECT_NEAR(res.x[0], 1.0, 1e-3);
    EXPECT_NEAR(res.x[3], -0.25, 1e-3);
    EXPECT_EQ(f.calls, 30 * 401);
    EXPECT_EQ(res.evaluations, 30u * 401u);
  }
}

TEST(DifferentialEvolution, StaysInBoxAndIsDeterministic) {
  DeConfig<double> cfg;
  cfg.population = 12;
  cfg.generations = 50;
  const double lo[4] = {1.5, -0.1, 0.0, 0.0}, hi[4] = {1.7, 0.1, 0.2, 0.2};  // excludes the minimum
  DeWorkspace<double> ws1, ws2;
  DeResult<double> r1, r2;
  Prng a(11), b(11);
  Counting f1, f2;
  ASSERT_EQ(differential_evolution(cfg, 4, lo, hi, nullptr, a, f1, ws1, r1), Status::kOk);
  ASSERT_EQ(differential_evolution(cfg, 4, lo, hi, nullptr, b, f2, ws2, r2), Status::kOk);
  for (int d = 0; d < 4; ++d) {
    EXPECT_GE(r1.x[d], lo[d]);
    EXPECT_LE(r1.x[d], hi[d]);
    EXPECT_EQ(r1.x[d], r2.x[d]);  // same seed, same bits
  }
  EXPECT_NEAR(r1.x[0], 1.5, 1e-4);  // the constrained minimum sits on the box edge
}

TEST(DifferentialEvolution, RejectsBadConfiguration) {
  DeConfig<double> cfg;
  const double lo[1] = {0}, hi[1] = {1};
  DeWorkspace<double> ws;
  DeResult<double> r;
  Prng rng(1);
  auto f = [](const double* x) { return x[0]; };
  cfg.population = 2;
  EXPECT_EQ(differential_evolution(cfg, 1, lo, hi, nullptr, rng, f, ws, r), Status::kOutOfRange);
  cfg.population = 10;
  cfg.F = 0;
  EXPECT_EQ(differential_evolution(cfg, 1, lo, hi, nullptr, rng, f, ws, r), Status::kOutOfRange);
  cfg.F = 0.5;
  EXPECT_EQ(differential_evolution(cfg, 7, lo, hi, nullptr, rng, f, ws, r), Status::kInvalidArgument);
  const double bad_hi[1] = {-1};
  EXPECT_EQ(differential_evolution(cfg, 1, lo, bad_hi, nullptr, rng, f, ws, r), Status::kInvalidArgument);
}
