// Monocular pose of paper 001 (estimation/mono_pose.hpp) and the rigid-body prediction
// (dynamics/rigid_body.hpp): exact recovery on noiseless markers, eq 6 against least squares,
// conservation laws of the RK4 propagation, statuses on bad input.
#include <gtest/gtest.h>

#include <cmath>

#include "stereonav/dynamics/rigid_body.hpp"
#include "stereonav/estimation/mono_pose.hpp"
#include "stereonav/math/krylov.hpp"
#include "stereonav/math/prng.hpp"

using namespace stereonav;

namespace {
constexpr double kDeg = 3.14159265358979323846 / 180.0;

MonoCamera<double> sep_camera() {  // the cubesat-separation preset's camera (6 mm, 5.5 um)
  MonoCamera<double> c;
  c.focal_px = 6.0e3 / 5.5;
  c.cx_px = 1023.5;
  c.cy_px = 1023.5;
  return c;
}

// The 8 corners of the 3U cuboid 0.3 x 0.1 x 0.1 m, body frame, about the centre of mass.
void corners(Vec3<double>* m) {
  int k = 0;
  for (int sx = -1; sx <= 1; sx += 2)
    for (int sy = -1; sy <= 1; sy += 2)
      for (int sz = -1; sz <= 1; sz += 2) m[k++] = Vec3<double>(0.15 * sx, 0.05 * sy, 0.05 * sz);
}

void project_all(const MonoCamera<double>& cam, const Mat3<double>& A, const Vec3<double>& r, const Vec3<double>* m,
                 int n, Vec2<double>* uv) {
  for (int i = 0; i < n; ++i) ASSERT_TRUE(ok(project_mono(cam, Vec3<double>(r + A.transpose() * m[i]), 0.01, uv[i])));
}

double angle_between(const Mat3<double>& a, const Mat3<double>& b) {
  const double c = ((a * b.transpose()).trace() - 1.0) / 2.0;
  return std::acos(std::min(1.0, std::max(-1.0, c)));
}

double energy(const RigidBodyParams<double>& p, const Vec3<double>& w) {
  return 0.5 * w.dot(p.inertia_kgm2.cwiseProduct(w));
}
}  // namespace

TEST(MonoPose, ProjectionMatchesPinholeFormula) {
  const auto cam = sep_camera();
  Vec2<double> uv;
  ASSERT_TRUE(ok(project_mono(cam, Vec3<double>(2.0, 0.1, -0.2), 0.01, uv)));
  EXPECT_NEAR(uv(0), 1023.5 + cam.focal_px * 0.05, 1e-9);
  EXPECT_NEAR(uv(1), 1023.5 - cam.focal_px * 0.1, 1e-9);
  EXPECT_EQ(project_mono(cam, Vec3<double>(-1.0, 0.0, 0.0), 0.01, uv), Status::kOutOfRange);
}

TEST(MonoPose, Eq6AndLeastSquaresRecoverTheCentreExactlyAtTheTrueAttitude) {
  const auto cam = sep_camera();
  Vec3<double> m[8];
  corners(m);
  const Mat3<double> A = dcm_from_krylov(0.3, -1.1, 2.0);
  const Vec3<double> r(3.0, 0.2, -0.1);
  Vec2<double> uv[8];
  project_all(cam, A, r, m, 8, uv);
  Vec3<double> r6, rls;
  ASSERT_TRUE(ok(mono_position_eq6(cam, A, m[0], m[7], uv[0], uv[7], r6)));
  ASSERT_TRUE(ok(mono_position_ls(cam, A, m, uv, nullptr, 8, rls)));
  EXPECT_LT((r6 - r).norm(), 1e-10);
  EXPECT_LT((rls - r).norm(), 1e-10);
}

TEST(MonoPose, LeastSquaresBeatsEq6UnderPixelNoise) {
  // Eq 6 uses three of the four equations of two markers; LS uses all 2N: its error is smaller.
  const auto cam = sep_camera();
  Vec3<double> m[8];
  corners(m);
  Prng rng(7);
  double e6 = 0.0, els = 0.0;
  const int trials = 300;
  for (int t = 0; t < trials; ++t) {
    const Mat3<double> A = dcm_from_krylov(rng.uniform(-1.2, 1.2), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
    const Vec3<double> r(rng.uniform(1.0, 8.0), rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2));
    Vec2<double> uv[8];
    project_all(cam, A, r, m, 8, uv);
    for (auto& p : uv) p += Vec2<double>(0.3 * rng.normal<double>(), 0.3 * rng.normal<double>());
    // the pair the estimator would choose: widest min(|du|, |dv|)
    int bi = 0, bj = 1;
    double best = -1.0;
    for (int i = 0; i < 8; ++i)
      for (int j = i + 1; j < 8; ++j) {
        const double s = std::min(std::abs(uv[i](0) - uv[j](0)), std::abs(uv[i](1) - uv[j](1)));
        if (s > best) best = s, bi = i, bj = j;
      }
    Vec3<double> r6, rls;
    ASSERT_TRUE(ok(mono_position_ls(cam, A, m, uv, nullptr, 8, rls)));
    if (!ok(mono_position_eq6(cam, A, m[bi], m[bj], uv[bi], uv[bj], r6))) continue;
    e6 += (r6 - r).squaredNorm();
    els += (rls - r).squaredNorm();
  }
  EXPECT_LT(els, 0.5 * e6) << "RMS LS " << std::sqrt(els / trials) << " eq6 " << std::sqrt(e6 / trials);
}

TEST(MonoPose, DeRecoversExactPoseFromNoiselessMarkersWithoutPrior) {
  const auto cam = sep_camera();
  Vec3<double> m[8];
  corners(m);
  MonoPoseConfig<double> cfg;
  cfg.de.population = 40;
  cfg.de.generations = 300;
  cfg.de.strategy = DeStrategy::kRand1Bin;
  MonoPoseEstimator<double> est;
  ASSERT_TRUE(ok(est.configure(cam, m, 8, cfg)));
  Prng rng(11);
  for (int t = 0; t < 10; ++t) {
    const Mat3<double> A = dcm_from_krylov(rng.uniform(-1.2, 1.2), rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
    const Vec3<double> r(rng.uniform(0.8, 6.0), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3));
    Vec2<double> uv[8];
    project_all(cam, A, r, m, 8, uv);
    MonoPoseResult<double> res;
    ASSERT_TRUE(ok(est.estimate(uv, nullptr, nullptr, res)));
    EXPECT_LT(angle_between(res.dcm_TC, A), 1e-7) << "trial " << t;
    EXPECT_LT((res.r_TC_C - r).norm(), 1e-7);
    EXPECT_LT(res.cost_px, 1e-5);
    EXPECT_TRUE(res.eq6_ok);
    EXPECT_LT((dcm_from_krylov(res.krylov_rad(0), res.krylov_rad(1), res.krylov_rad(2)) - A).norm(), 1e-7);
  }
}

TEST(MonoPose, PriorBoxWithoutRefinementStillConvergesAndStopsAtTarget) {
  const auto cam = sep_camera();
  Vec3<double> m[8];
  corners(m);
  MonoPoseConfig<double> cfg;
  cfg.refine = false;
  cfg.de.population = 20;
  cfg.de.generations = 400;
  cfg.target_rms_px = 0.01;
  MonoPoseEstimator<double> est;
  ASSERT_TRUE(ok(est.configure(cam, m, 8, cfg)));
  const Vec3<double> k_true(0.2, 0.5, -0.7);
  const Mat3<double> A = dcm_from_krylov(k_true(0), k_true(1), k_true(2));
  const Vec3<double> r(2.0, 0.05, 0.0);
  Vec2<double> uv[8];
  project_all(cam, A, r, m, 8, uv);
  const Vec3<double> prior = k_true + Vec3<double>(2.0, -1.5, 1.0) * kDeg;
  MonoPoseResult<double> res;
  ASSERT_TRUE(ok(est.estimate(uv, nullptr, &prior, res)));
  EXPECT_TRUE(res.used_prior);
  EXPECT_LE(res.rms_px, 0.01);
  EXPECT_LT(res.generations, 400u);  // stopped at the target, not at the bound
  EXPECT_LT(angle_between(res.dcm_TC, A), 0.2 * kDeg);
}

TEST(MonoPose, EstimatorSkipsInvisibleMarkersAndFloatBuildWorks) {
  MonoCamera<float> cam;
  cam.focal_px = 1090.9f;
  cam.cx_px = 1023.5f;
  cam.cy_px = 1023.5f;
  Vec3<double> md[8];
  corners(md);
  Vec3<float> m[8];
  for (int i = 0; i < 8; ++i) m[i] = md[i].cast<float>();
  MonoPoseEstimator<float> est;
  MonoPoseConfig<float> cfg;
  cfg.de.population = 30;
  cfg.de.generations = 200;
  ASSERT_TRUE(ok(est.configure(cam, m, 8, cfg)));
  const Mat3<float> A = dcm_from_krylov(0.1f, 0.4f, 0.3f);
  const Vec3<float> r(1.5f, 0.0f, 0.02f);
  Vec2<float> uv[8];
  bool vis[8];
  for (int i = 0; i < 8; ++i) {
    ASSERT_TRUE(ok(project_mono(cam, Vec3<float>(r + A.transpose() * m[i]), 0.01f, uv[i])));
    vis[i] = i != 3 && i != 5;
  }
  uv[3] = Vec2<float>(1.0e5f, -3.0f);  // garbage where invisible: must be ignored
  uv[5] = Vec2<float>(std::nanf(""), 0.0f);
  MonoPoseResult<float> res;
  ASSERT_TRUE(ok(est.estimate(uv, vis, nullptr, res)));
  EXPECT_EQ(res.markers_used, 6u);
  EXPECT_LT((res.r_TC_C - r).norm(), 1e-3f);
}

TEST(MonoPose, BadInputsGiveStatusesAndKeepTheLastGoodEstimate) {
  const auto cam = sep_camera();
  Vec3<double> m[8];
  corners(m);
  MonoPoseEstimator<double> est;
  MonoPoseResult<double> res;
  Vec2<double> uv[8];
  EXPECT_EQ(est.estimate(uv, nullptr, nullptr, res), Status::kNotInitialised);
  EXPECT_EQ(res.status, Status::kNotInitialised);
  MonoPoseConfig<double> cfg;
  MonoCamera<double> bad = cam;
  bad.focal_px = -1.0;
  EXPECT_EQ(est.configure(bad, m, 8, cfg), Status::kInvalidArgument);
  EXPECT_EQ(est.configure(cam, m, 2, cfg), Status::kTooFewPoints);
  EXPECT_EQ(est.configure(cam, m, cap::kMaxMarkers + 1, cfg), Status::kCapacityExceeded);
  EXPECT_EQ(est.configure(cam, nullptr, 8, cfg), Status::kInvalidArgument);
  MonoPoseConfig<double> badcfg = cfg;
  badcfg.de.population = 2;
  EXPECT_EQ(est.configure(cam, m, 8, badcfg), Status::kOutOfRange);
  badcfg = cfg;
  badcfg.prior_half_width_rad = 0.0;
  EXPECT_EQ(est.configure(cam, m, 8, badcfg), Status::kOutOfRange);
  ASSERT_TRUE(ok(est.configure(cam, m, 8, cfg)));
  const Mat3<double> A = dcm_from_krylov(0.1, 0.2, 0.3);
  project_all(cam, A, Vec3<double>(2.0, 0.0, 0.0), m, 8, uv);
  ASSERT_TRUE(ok(est.estimate(uv, nullptr, nullptr, res)));
  const Vec3<double> good_r = est.last_good().r_TC_C;
  Vec2<double> nan_uv[8];
  for (int i = 0; i < 8; ++i) nan_uv[i] = uv[i];
  nan_uv[2](0) = std::nan("");
  EXPECT_EQ(est.estimate(nan_uv, nullptr, nullptr, res), Status::kNonFinite);
  EXPECT_EQ(res.status, Status::kNonFinite);
  bool vis[8] = {true, true, false, false, false, false, false, false};
  EXPECT_EQ(est.estimate(uv, vis, nullptr, res), Status::kTooFewPoints);
  const Vec3<double> nan_prior(std::nan(""), 0.0, 0.0);
  EXPECT_EQ(est.estimate(uv, nullptr, &nan_prior, res), Status::kNonFinite);
  EXPECT_EQ(est.estimate(nullptr, nullptr, nullptr, res), Status::kInvalidArgument);
  EXPECT_EQ(est.last_good().r_TC_C, good_r);
  // eq 6 with two markers on the same image column is degenerate, not a NaN
  Vec3<double> r6;
  EXPECT_EQ(mono_position_eq6(cam, A, m[0], m[1], Vec2<double>(1000, 900), Vec2<double>(1000, 950), r6),
            Status::kDegenerate);
  EXPECT_EQ(mono_position_ls(cam, A, m, uv, vis, 1, r6), Status::kTooFewPoints);
}

TEST(MonoPose, DeTargetCostStopsAtTheFirstGenerationMeetingIt) {
  // DeConfig::target_cost (paper 001 step 6): stop once the best cost <= target; off when < 0.
  DeConfig<double> cfg;
  cfg.population = 20;
  cfg.generations = 500;
  cfg.target_cost = 1e-6;
  const double lo[2] = {-5.0, -5.0}, hi[2] = {5.0, 5.0};
  DeWorkspace<double> ws;
  DeResult<double> res, full;
  const auto sphere = [](const double* x) { return x[0] * x[0] + x[1] * x[1]; };
  Prng rng(3);
  ASSERT_TRUE(ok(differential_evolution(cfg, 2, lo, hi, nullptr, rng, sphere, ws, res)));
  EXPECT_LE(res.f, 1e-6);
  EXPECT_LT(res.generations, 500u);
  EXPECT_EQ(res.evaluations, 20u * (res.generations + 1u));
  cfg.target_cost = -1.0;
  Prng rng2(3);
  ASSERT_TRUE(ok(differential_evolution(cfg, 2, lo, hi, nullptr, rng2, sphere, ws, full)));
  EXPECT_EQ(full.generations, 500u);
  // a seed already at the target: no generation at all
  cfg.target_cost = 1e-6;
  const double seed[2] = {0.0, 0.0};
  ASSERT_TRUE(ok(differential_evolution(cfg, 2, lo, hi, seed, rng, sphere, ws, res)));
  EXPECT_EQ(res.generations, 0u);
}

TEST(RigidBody, Rk4ConservesEnergyAndAngularMomentumWithoutTorque) {
  RigidBodyParams<double> p;
  p.inertia_kgm2 = Vec3<double>(0.00405, 0.0146, 0.0146);
  p.gg_rate2_s2 = 0.0;
  RigidBodyState<double> s;
  s.dcm_TC = dcm_from_krylov(0.2, -0.4, 1.0);
  s.omega_TN_T = Vec3<double>(0.3, 4.0, 4.0) * kDeg;
  const Vec3<double> H0 = s.dcm_TC.transpose() * p.inertia_kgm2.cwiseProduct(s.omega_TN_T);
  const double T0 = energy(p, s.omega_TN_T);
  RigidBodyState<double> e;
  ASSERT_TRUE(ok(propagate_rk4(p, s, 10.0, 100, e)));
  const Vec3<double> H1 = e.dcm_TC.transpose() * p.inertia_kgm2.cwiseProduct(e.omega_TN_T);
  EXPECT_LT(std::abs(energy(p, e.omega_TN_T) - T0) / T0, 1e-10);
  EXPECT_LT((H1 - H0).norm() / H0.norm(), 1e-9);
  EXPECT_LT((e.dcm_TC * e.dcm_TC.transpose() - Mat3<double>::Identity()).norm(), 1e-12);
  // The motion is not trivial: the attitude has turned by tens of degrees.
  EXPECT_GT(angle_between(e.dcm_TC, s.dcm_TC), 20.0 * kDeg);
}

TEST(RigidBody, Rk4MatchesAnalyticAxisymmetricMotionAndIsFourthOrder) {
  // I_y = I_z: omega_x constant, the transverse part rotates at lambda = (I_t - I_a)/I_t omega_x.
  RigidBodyParams<double> p;
  p.inertia_kgm2 = Vec3<double>(0.00405, 0.0146, 0.0146);
  RigidBodyState<double> s;
  s.omega_TN_T = Vec3<double>(0.5, 0.07, 0.03);
  const double lam = (0.0146 - 0.00405) / 0.0146 * 0.5, t = 10.0;
  // w_y' = lam w_z, w_z' = -lam w_y (Euler's equations, paper 001 eq 1, torque-free)
  const Vec3<double> w_true(0.5, 0.07 * std::cos(lam * t) + 0.03 * std::sin(lam * t),
                            -0.07 * std::sin(lam * t) + 0.03 * std::cos(lam * t));
  RigidBodyState<double> a, b;
  ASSERT_TRUE(ok(propagate_rk4(p, s, t, 20, a)));
  ASSERT_TRUE(ok(propagate_rk4(p, s, t, 40, b)));
  const double ea = (a.omega_TN_T - w_true).norm(), eb = (b.omega_TN_T - w_true).norm();
  EXPECT_LT(eb, 1e-5);
  EXPECT_NEAR(ea / eb, 16.0, 3.0);  // halving the step divides the error by 2^4
}

TEST(RigidBody, GravityGradientUsesThreeMuOverRCubedOnEveryAxis) {
  RigidBodyParams<double> p;
  p.inertia_kgm2 = Vec3<double>(1.0, 2.0, 3.0);
  p.gg_rate2_s2 = 1.0;
  p.r_hat_C = Vec3<double>(1.0, 1.0, 1.0).normalized();
  const Vec3<double> L = gravity_gradient_torque(p, Mat3<double>(Mat3<double>::Identity()));
  // 3 mu/R^3 r x (I r) for r = (1,1,1)/sqrt 3: (3 - 2, 1 - 3, 2 - 1) * 3 / 3
  const Vec3<double> r = p.r_hat_C;
  const Vec3<double> ref = 3.0 * r.cross(p.inertia_kgm2.cwiseProduct(r));
  EXPECT_LT((L - ref).norm(), 1e-14);
  EXPECT_NEAR(L(0), 1.0, 1e-14);  // the paper's printed 5 would give 5/3
}

TEST(RigidBody, ObserverRateEntersTheRelativeKinematics) {
  // A body at rest in inertial space seen from a frame C rotating at omega_CN about z_C: it
  // turns by -omega_CN t about z in C (eq 2 with omega0).
  RigidBodyParams<double> p;
  p.inertia_kgm2 = Vec3<double>(1.0, 1.0, 1.0);
  p.omega_CN_C = Vec3<double>(0.0, 0.0, 0.01);
  RigidBodyState<double> s, e;
  ASSERT_TRUE(ok(propagate_rk4(p, s, 10.0, 10, e)));
  // v_T = dcm_TC v_C with T inertially fixed, C rotated by +0.1 rad about z: dcm_TC = R3(-0.1)
  const Mat3<double> expect = dcm_from_krylov(0.0, -0.1, 0.0);
  EXPECT_LT((e.dcm_TC - expect).norm(), 1e-10);
}

TEST(RigidBody, BadInputsGiveStatuses) {
  RigidBodyParams<double> p;
  p.inertia_kgm2 = Vec3<double>(1.0, 2.0, 3.0);
  RigidBodyState<double> s, e;
  EXPECT_EQ(propagate_rk4(p, s, 0.0, 10, e), Status::kBadTime);
  EXPECT_EQ(propagate_rk4(p, s, std::nan(""), 10, e), Status::kBadTime);
  EXPECT_EQ(propagate_rk4(p, s, 1.0, 0, e), Status::kOutOfRange);
  EXPECT_EQ(propagate_rk4(p, s, 1.0, cap::kMaxRk4Steps + 1, e), Status::kOutOfRange);
  RigidBodyParams<double> q = p;
  q.inertia_kgm2 = Vec3<double>(1.0, 1.0, 5.0);  // violates the triangle inequality
  EXPECT_EQ(propagate_rk4(q, s, 1.0, 10, e), Status::kInvalidArgument);
  q = p;
  q.r_hat_C = Vec3<double>(0.0, 2.0, 0.0);
  EXPECT_EQ(propagate_rk4(q, s, 1.0, 10, e), Status::kInvalidArgument);
  RigidBodyState<double> bad = s;
  bad.dcm_TC(0, 0) = 3.0;
  EXPECT_EQ(propagate_rk4(p, bad, 1.0, 10, e), Status::kInvalidArgument);
  bad = s;
  bad.omega_TN_T(1) = std::nan("");
  EXPECT_EQ(propagate_rk4(p, bad, 1.0, 10, e), Status::kNonFinite);
}
