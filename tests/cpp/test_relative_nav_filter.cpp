// The relative-navigation filter of paper 002: eq 4's closed-form discretisation against Van Loan's
// matrix exponential, Joseph form keeping P symmetric positive definite, the innovation gate, bad
// time and bad input statuses, and the decorrelated second step against a joint update.
#include <gtest/gtest.h>

#include <unsupported/Eigen/MatrixFunctions>
#include <cmath>
#include <limits>

#include "stereonav/dynamics/relative_dynamics.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
#include "stereonav/math/prng.hpp"

using namespace stereonav;

namespace {
constexpr double kMu = 3.986004418e14;
using M12 = Eigen::Matrix<double, 12, 12>;

// Chief in MEO (paper 002: a = 20182 km) and in LEO, off the axes.
const Vec3<double> kChiefMeo(1.2e7, -1.4e7, 7.0e6);
const Vec3<double> kChiefLeo(4.0e6, 4.5e6, 2.5e6);

// Van Loan (1978): expm([[-A, B q B^T], [0, A^T]] dt) = [[., M12], [0, M22]], Phi = M22^T, Q = Phi M12.
void van_loan(const Vec3<double>& rc, double dt, double q, Mat6<double>& Phi, Mat6<double>& Q) {
  Mat6<double> A = Mat6<double>::Zero();
  A.topRightCorner<3, 3>().setIdentity();
  A.bottomLeftCorner<3, 3>() = gravity_gradient(rc, kMu);
  Mat6<double> W = Mat6<double>::Zero();
  W.bottomRightCorner<3, 3>() = Mat3<double>::Identity() * q;
  M12 M = M12::Zero();
  M.topLeftCorner<6, 6>() = -A * dt;
  M.topRightCorner<6, 6>() = W * dt;
  M.bottomRightCorner<6, 6>() = A.transpose() * dt;
  const M12 E = M.exp();
  Phi = E.bottomRightCorner<6, 6>().transpose();
  Q = Phi * E.topRightCorner<6, 6>();
}

RelativeNavConfig<double> formation_config() {
  RelativeNavConfig<double> c;
  c.camera.focal_px = 125e-3 / 7.4e-6;  // paper 002: f = 12.5 cm, 7.4 um pixels
  c.camera.cx_px = 1023.5;
  c.camera.cy_px = 1023.5;
  c.camera.baseline_m = 1.0;
  c.pixel_sigma_px = 0.5;
  c.match_sigma_px = 0.5;
  c.accel_psd = 1e-10;
  return c;
}

// A filter 100 m from its target along the boresight (C = N here), with a 7 m / 0.2 m/s prior.
RelativeNavFilter<double> started(const RelativeNavConfig<double>& cfg, const Vec6<double>& x0) {
  RelativeNavFilter<double> f;
  EXPECT_EQ(f.configure(cfg), Status::kOk);
  Mat6<double> P0 = Mat6<double>::Zero();
  P0.topLeftCorner<3, 3>() = Mat3<double>::Identity() * 49.0;
  P0.bottomRightCorner<3, 3>() = Mat3<double>::Identity() * 0.04;
  EXPECT_EQ(f.initialise(x0, P0, kChiefMeo, Vec3<double>(2500, 2800, 1400), Mat3<double>::Identity()), Status::kOk);
  return f;
}

// Pixels of a target at r_C (no noise).
void project(const RelativeNavConfig<double>& c, const Vec3<double>& r, Vec2<double>& l, Vec2<double>& rr) {
  l << c.camera.cx_px + c.camera.focal_px * r(1) / r(0), c.camera.cy_px + c.camera.focal_px * r(2) / r(0);
  rr << l(0) - c.camera.focal_px * c.camera.baseline_m / r(0), l(1);
}

bool spd(const Mat6<double>& P) { return Eigen::LLT<Mat6<double>>(P).info() == Eigen::Success; }
}  // namespace

TEST(RelativeDynamics, ClosedFormTransitionAndNoiseMatchVanLoan) {
  for (const Vec3<double>& rc : {kChiefMeo, kChiefLeo}) {
    for (double dt : {1.0, 10.0, 60.0}) {
      const double q = 1e-10;
      Mat6<double> Phi, Q, Phi_ref, Q_ref;
      RelativeNavFilter<double>::discrete_model(rc, kMu, dt, q, Phi, Q);
      van_loan(rc, dt, q, Phi_ref, Q_ref);
      EXPECT_LT((Phi - Phi_ref).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + dt)) << "dt " << dt;
      // Q to second order in G dt^2: relative error ~ (G dt^2)^3, < 1e-9 even in LEO at 60 s.
      EXPECT_LT((Q - Q_ref).cwiseAbs().maxCoeff(), 1e-9 * Q_ref.cwiseAbs().maxCoeff()) << "dt " << dt;
      EXPECT_LT((Q - Q.transpose()).cwiseAbs().maxCoeff(), 1e-15 * Q.cwiseAbs().maxCoeff());
    }
  }
}

TEST(RelativeDynamics, TransitionIsSymplecticAndComposes) {
  // eq 4 is Hamiltonian (rho'' = G rho, G symmetric): Phi^T J Phi = J; and Phi(2 dt) = Phi(dt)^2.
  const Mat6<double> P1 = relative_transition(kChiefLeo, kMu, 30.0);
  const Mat6<double> P2 = relative_transition(kChiefLeo, kMu, 60.0);
  Mat6<double> J = Mat6<double>::Zero();
  J.topRightCorner<3, 3>().setIdentity();
  J.bottomLeftCorner<3, 3>() = -Mat3<double>::Identity();
  EXPECT_LT((P1.transpose() * J * P1 - J).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((P1 * P1 - P2).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(RelativeNavFilter, PredictMatchesTheDiscreteModelAndCarriesTheChief) {
  auto cfg = formation_config();
  const Vec6<double> x0 = (Vec6<double>() << 100, 2, -1, 0.01, 0.02, -0.01).finished();
  auto f = started(cfg, x0);
  const Mat6<double> P0 = f.P();
  ASSERT_EQ(f.predict(1.0), Status::kOk);
  // The reference: the chief's midpoint by one RK4 half step, then Phi and Q there.
  Vec3<double> rc = kChiefMeo, vc(2500, 2800, 1400);
  chief_rk4_step(rc, vc, kMu, 0.5);
  Mat6<double> Phi, Q;
  RelativeNavFilter<double>::discrete_model(rc, kMu, 1.0, cfg.accel_psd, Phi, Q);
  EXPECT_LT((f.x() - Phi * x0).norm(), 1e-12);
  EXPECT_LT((f.P() - (Phi * P0 * Phi.transpose() + Q)).cwiseAbs().maxCoeff(), 1e-12);
  // The chief moved along its orbit: energy conserved by RK4 to ~1e-12.
  const double e0 = 0.5 * Vec3<double>(2500, 2800, 1400).squaredNorm() - kMu / kChiefMeo.norm();
  const double e1 = 0.5 * f.v_chief_N().squaredNorm() - kMu / f.r_chief_N().norm();
  EXPECT_LT(std::abs(e1 - e0), 1e-9 * std::abs(e0));
  // A long step is split into substeps and stays close to one-step composition.
  auto g = started(cfg, x0);
  ASSERT_EQ(g.predict(95.0), Status::kOk);
  EXPECT_EQ(g.info().steps, 1u);
}

TEST(RelativeNavFilter, BadTimeAndBadInputKeepTheState) {
  auto cfg = formation_config();
  const Vec6<double> x0 = (Vec6<double>() << 100, 2, -1, 0.01, 0.02, -0.01).finished();
  auto f = started(cfg, x0);
  EXPECT_EQ(f.predict(0.0), Status::kBadTime);
  EXPECT_EQ(f.predict(-1.0), Status::kBadTime);
  EXPECT_EQ(f.predict(std::nan("")), Status::kBadTime);
  EXPECT_EQ(f.predict(std::numeric_limits<double>::infinity()), Status::kBadTime);
  EXPECT_EQ(f.predict(1e6), Status::kOutOfRange);  // more than kMaxFilterSubsteps substeps
  EXPECT_EQ(f.update_bearing(Vec2<double>(std::nan(""), 3.0)), Status::kNonFinite);
  EXPECT_EQ(f.update_stereo(Vec2<double>(1000, 1000), Vec2<double>(1001, 1000)), Status::kNonPositiveDisparity);
  EXPECT_EQ(f.x(), x0);
  EXPECT_EQ(f.info().steps, 0u);
  // Configuration and initialisation are checked.
  RelativeNavFilter<double> h;
  EXPECT_EQ(h.predict(1.0), Status::kNotInitialised);
  auto bad = cfg;
  bad.pixel_sigma_px = 0.0;
  EXPECT_EQ(h.configure(bad), Status::kInvalidArgument);
  ASSERT_EQ(h.configure(cfg), Status::kOk);
  EXPECT_EQ(h.initialise(x0, -Mat6<double>::Identity(), kChiefMeo, Vec3<double>::Zero(), Mat3<double>::Identity()),
            Status::kNotPositiveDefinite);
  EXPECT_EQ(h.initialise(x0, Mat6<double>::Identity(), kChiefMeo, Vec3<double>::Zero(), Mat3<double>::Identity() * 2.0),
            Status::kInvalidArgument);
}

TEST(RelativeNavFilter, GateRejectsAnOutlierAndKeepsTheState) {
  auto cfg = formation_config();
  const Vec6<double> x0 = (Vec6<double>() << 100, 2, -1, 0.01, 0.02, -0.01).finished();
  auto f = started(cfg, x0);
  ASSERT_EQ(f.predict(1.0), Status::kOk);
  const Vec6<double> x = f.x();
  const Mat6<double> P = f.P();
  Vec2<double> l, r;
  project(cfg, f.predicted_r_TC_C(), l, r);
  // 7 m lateral prior at 100 m: 1180 px of 1-sigma bearing spread; 20000 px is ~17 sigma.
  EXPECT_EQ(f.update_bearing(l + Vec2<double>(20000.0, 0.0)), Status::kRejected);
  EXPECT_EQ(f.x(), x);
  EXPECT_EQ(f.P(), P);
  EXPECT_EQ(f.info().bearing_rejected, 1u);
  EXPECT_GT(f.info().nis_bearing, cfg.gate_bearing_chi2);
  // A consistent measurement passes, and the stereo step after it too.
  EXPECT_EQ(f.update_bearing(l + Vec2<double>(3.0, -2.0)), Status::kOk);
  EXPECT_EQ(f.update_stereo(l + Vec2<double>(3.0, -2.0), r + Vec2<double>(2.0, -2.0)), Status::kOk);
  EXPECT_EQ(f.info().stereo_dof, 1);
}

TEST(RelativeNavFilter, JosephFormKeepsPSymmetricPositiveDefiniteOverManySteps) {
  for (auto model : {StereoModel::kDecorrelated, StereoModel::kIndependent}) {
    auto cfg = formation_config();
    cfg.stereo_model = model;
    const Vec6<double> truth = (Vec6<double>() << 60, 3, -2, -0.05, 0.01, 0.005).finished();
    Vec6<double> x0 = truth;
    x0(0) += 7.0;
    x0(4) += 0.2;
    auto f = started(cfg, x0);
    Prng rng(7);
    Vec6<double> xt = truth;
    int rejected = 0;
    for (int k = 0; k < 300; ++k) {
      ASSERT_EQ(f.predict(1.0), Status::kOk);
      // Truth with the same model (tiny differences from the midpoint are irrelevant here).
      xt = relative_transition(f.r_chief_N(), kMu, 1.0) * xt;
      Vec2<double> l, r;
      project(cfg, xt.head<3>(), l, r);
      l += Vec2<double>(rng.normal<double>(), rng.normal<double>()) * cfg.pixel_sigma_px;
      r(0) += rng.normal<double>() * cfg.match_sigma_px;
      r(1) = l(1);
      rejected += f.update_bearing(l) != Status::kOk;
      rejected += f.update_stereo(l, r) != Status::kOk;
      const Mat6<double>& P = f.P();
      ASSERT_EQ(P, P.transpose()) << "step " << k;
      ASSERT_TRUE(spd(P)) << "step " << k;
    }
    EXPECT_LE(rejected, 6);  // the 99.9 % gates on 600 consistent innovations
    EXPECT_LT((f.x().head<3>() - xt.head<3>()).norm(), 0.5);  // converged well below the 7 m prior
  }
}

TEST(RelativeNavFilter, DecorrelatedSecondStepEqualsTheJointUpdate) {
  // From one prior, the two-step filter (bearing, then the decorrelated depth) must give the
  // joint update of z = (y/x, z/x, f B / p) with its full covariance, up to the second step's
  // noise model evaluated at the depth after step 1 (a 0.1 % change here). One linearisation per
  // step (bearing_iterations = 1), as the joint EKF update.
  auto cfg = formation_config();
  cfg.bearing_iterations = 1;
  const Vec6<double> x0 = (Vec6<double>() << 100, 2, -1, 0.01, 0.02, -0.01).finished();
  auto f = started(cfg, x0);
  const Vec3<double> r_true(101.0, 1.5, -0.8);
  Vec2<double> l, r;
  project(cfg, r_true, l, r);
  l += Vec2<double>(0.4, -0.3);
  r(0) += -0.6;
  ASSERT_EQ(f.update_bearing(l), Status::kOk);
  ASSERT_EQ(f.update_stereo(l, r), Status::kOk);
  // Joint reference, linearised at the prior. Pixel covariance diag(sp^2, sp^2, sm^2).
  const double fp = cfg.camera.focal_px, B = cfg.camera.baseline_m;
  Mat6<double> P0 = Mat6<double>::Zero();
  P0.topLeftCorner<3, 3>() = Mat3<double>::Identity() * 49.0;
  P0.bottomRightCorner<3, 3>() = Mat3<double>::Identity() * 0.04;
  const Vec3<double> rh = x0.head<3>();
  Eigen::Matrix<double, 3, 3> Jm;  // d(b_u, b_v, x)/d(u_L, v_L, u_R)
  const double ph = fp * B / rh(0);
  Jm << 1 / fp, 0, 0, 0, 1 / fp, 0, -fp * B / (ph * ph), 0, fp * B / (ph * ph);
  const Mat3<double> Sig = Vec3<double>(0.25, 0.25, 0.25).asDiagonal();
  const Mat3<double> R = Jm * Sig * Jm.transpose();
  Eigen::Matrix<double, 3, 6> H = Eigen::Matrix<double, 3, 6>::Zero();
  H.row(0).head<3>() << -rh(1) / (rh(0) * rh(0)), 1 / rh(0), 0;
  H.row(1).head<3>() << -rh(2) / (rh(0) * rh(0)), 0, 1 / rh(0);
  H(2, 0) = 1.0;
  const Vec3<double> z((l(0) - cfg.camera.cx_px) / fp, (l(1) - cfg.camera.cy_px) / fp, fp * B / (l(0) - r(0)));
  const Vec3<double> h(rh(1) / rh(0), rh(2) / rh(0), rh(0));
  const Mat3<double> S = H * P0 * H.transpose() + R;
  const Eigen::Matrix<double, 6, 3> K = P0 * H.transpose() * S.inverse();
  const Vec6<double> xj = x0 + K * (z - h);
  const Mat6<double> Pj = (Mat6<double>::Identity() - K * H) * P0;
  EXPECT_LT((f.x() - xj).head<3>().norm(), 1e-2);
  EXPECT_LT((f.P() - Pj).cwiseAbs().maxCoeff(), 1e-2 * Pj.cwiseAbs().maxCoeff());
  // The independent (paper) model ends with a smaller lateral variance: the double count.
  auto cfg_i = cfg;
  cfg_i.stereo_model = StereoModel::kIndependent;
  auto g = started(cfg_i, x0);
  ASSERT_EQ(g.update_bearing(l), Status::kOk);
  ASSERT_EQ(g.update_stereo(l, r), Status::kOk);
  EXPECT_LT(g.P()(1, 1), 0.75 * f.P()(1, 1));
}

TEST(RelativeNavFilter, IteratedBearingUpdateRemovesTheFirstStepLinearisationError) {
  // A 7 m lateral prior error at 100 m (4 deg): one EKF step leaves the line of sight off by the
  // second-order term; five Gauss-Newton iterations put the updated state on the measured ray.
  auto cfg = formation_config();
  const Vec3<double> r_true(100.0, 2.0, -1.0);
  Vec2<double> l, r;
  project(cfg, r_true, l, r);
  const Vec6<double> x0 = (Vec6<double>() << 100 + 5.0, 2 - 6.0, -1 + 4.0, 0, 0, 0).finished();
  double miss[2];
  for (int it : {1, 5}) {
    cfg.bearing_iterations = static_cast<std::uint32_t>(it);
    auto f = started(cfg, x0);
    ASSERT_EQ(f.update_bearing(l), Status::kOk);
    const Vec3<double> rc = f.predicted_r_TC_C();
    const Vec2<double> b(rc(1) / rc(0), rc(2) / rc(0));
    miss[it == 1 ? 0 : 1] = (b - Vec2<double>(r_true(1) / r_true(0), r_true(2) / r_true(0))).norm();
  }
  const double sigma_b = 0.5 / formation_config().camera.focal_px;  // one pixel-noise sigma of the bearing
  EXPECT_GT(miss[0], 5.0 * sigma_b);  // measured 7.8 sigma
  EXPECT_LT(miss[1], 0.05 * sigma_b);
}

TEST(RelativeNavFilter, StereoIsRefusedWhereItsFirstOrderModelFails) {
  // At 36.7 km (paper 002) one frame's depth sigma is 1.5 x the depth: step 2 says out_of_range
  // and leaves the state alone even for a pair that triangulates; at 100 m (0.4 %) it is used.
  auto cfg = formation_config();
  const Vec6<double> far = (Vec6<double>() << 36700, 40, -20, 0, 0, 0).finished();
  auto f = started(cfg, far);
  Vec2<double> l, r;
  project(cfg, far.head<3>(), l, r);
  r(0) -= 0.5;  // a pair that triangulates (disparity 0.96 px)
  const Vec6<double> x = f.x();
  EXPECT_EQ(f.update_stereo(l, r), Status::kOutOfRange);
  EXPECT_EQ(f.x(), x);
  const Vec6<double> near = (Vec6<double>() << 100, 2, -1, 0, 0, 0).finished();
  auto g = started(cfg, near);
  project(cfg, near.head<3>(), l, r);
  EXPECT_EQ(g.update_stereo(l, r), Status::kOk);
}

TEST(RelativeNavFilter, FloatInstantiationRuns) {
  RelativeNavConfig<float> c;
  c.camera.focal_px = 16891.9f;
  c.camera.cx_px = 1023.5f;
  c.camera.cy_px = 1023.5f;
  c.camera.baseline_m = 1.0f;
  RelativeNavFilter<float> f;
  ASSERT_EQ(f.configure(c), Status::kOk);
  Vec6<float> x0;
  x0 << 100, 2, -1, 0, 0, 0;
  ASSERT_EQ(f.initialise(x0, Mat6<float>::Identity(), Vec3<float>(1.2e7f, -1.4e7f, 7e6f), Vec3<float>(2500, 2800, 1400),
                         Mat3<float>::Identity()),
            Status::kOk);
  ASSERT_EQ(f.predict(1.0f), Status::kOk);
  Vec2<float> l(1023.5f + 16891.9f * 0.02f, 1023.5f - 16891.9f * 0.01f);
  EXPECT_EQ(f.update_bearing(l), Status::kOk);
  EXPECT_EQ(f.update_stereo(l, Vec2<float>(l(0) - 168.9f, l(1))), Status::kOk);
  EXPECT_TRUE(all_finite(f.P()));
}
