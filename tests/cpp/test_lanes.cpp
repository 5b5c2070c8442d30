// The two-lane kernels of the estimator's per-point passes (math/lanes.hpp) against the scalar
// code they replace (geometry/stereo_covariance.hpp inverse_spd3) and Eigen's general inverse:
// each lane must give the scalar result and refuse exactly what the scalar code refuses,
// independently of the other lane.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "stereonav/geometry/stereo_covariance.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "stereonav/geometry/triangulation_lanes.hpp"
#include "stereonav/math/lanes.hpp"
#include "stereonav/math/prng.hpp"

using namespace stereonav;

namespace {

constexpr int kRow[6] = {0, 0, 0, 1, 1, 2};
constexpr int kCol[6] = {0, 1, 2, 1, 2, 2};

template <typename S>
void pack(const Mat3<S>& a, const Mat3<S>& b, lanes::V2<S> (&m)[6]) {
  for (int j = 0; j < 6; ++j) m[j] = lanes::V2<S>{a(kRow[j], kCol[j]), b(kRow[j], kCol[j])};
}

template <typename S>
Mat3<S> lane_matrix(const lanes::V2<S> (&r)[6], int ln) {
  Mat3<S> M;
  for (int j = 0; j < 6; ++j) M(kRow[j], kCol[j]) = M(kCol[j], kRow[j]) = r[j][ln];
  return M;
}

// A random SPD matrix shaped like the estimator's residual covariances: a long depth axis (up to
// 10^max_log_ratio times the lateral variance; 1e5 at 80 m) in a random direction.
Mat3<double> random_spd(Prng& rng, double max_log_ratio = 5.0) {
  const Vec3<double> t(rng.normal<double>(), rng.normal<double>(), rng.normal<double>());
  const double lateral = std::pow(10.0, rng.uniform(-8.0, -2.0));
  const double depth = lateral * std::pow(10.0, rng.uniform(0.0, max_log_ratio));
  Mat3<double> M = Mat3<double>::Identity() * lateral + t.normalized() * t.normalized().transpose() * depth;
  M(0, 1) += 0.1 * lateral;
  M(1, 0) = M(0, 1);
  return M;
}

// Two evaluations of the adjugate that group its products differently (a*b+c contracted into one
// rounding or not: aarch64 FMADD) differ by up to ~eps * kappa^2 relative, kappa = |M| |M^-1| the
// condition number, through the cancellations in the cofactors and the determinant.
template <typename S>
S grouping_tolerance(const Mat3<S>& M, const Mat3<S>& inv) {
  const S kappa = M.norm() * inv.norm();
  return S(8) * std::numeric_limits<S>::epsilon() * kappa * kappa;
}

// x86-64 without FMA: no contraction, so the lanes and the scalar code round identically.
#if defined(__x86_64__) && !defined(__FMA__)
constexpr bool kExactGrouping = true;
#else
constexpr bool kExactGrouping = false;
#endif

}  // namespace

TEST(Lanes, FiniteAndSelect) {
  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  const double big = std::numeric_limits<double>::max();
  const lanes::V2<double> x[] = {{1.0, nan}, {inf, -big}, {-inf, 0.0}};
  const bool want[][2] = {{true, false}, {false, true}, {false, true}};
  for (int k = 0; k < 3; ++k) {
    const lanes::M2<double> f = lanes::finite<double>(x[k]);
    for (int ln = 0; ln < 2; ++ln) EXPECT_EQ(f[ln] != 0, want[k][ln]) << k << " " << ln;
    const lanes::V2<double> s = lanes::select<double>(f, x[k]);
    for (int ln = 0; ln < 2; ++ln) {
      if (want[k][ln]) {
        EXPECT_EQ(s[ln], x[k][ln]);
      } else {
        EXPECT_EQ(s[ln], 0.0);  // NaN and Inf lanes cleared, to +0
        EXPECT_FALSE(std::signbit(s[ln]));
      }
    }
  }
}

// triangulate_lanes against the scalar triangulation and covariance factors it replaces in
// MotionEstimator::prepare: the same verdict per lane (whatever the other lane holds) and, for a
// lane that passes, the same point and factors (bit for bit on x86-64, where no multiply-add is
// contracted; within a few ulps elsewhere), over valid pixels, each check's refusal on its own and
// the limits each check accepts.
template <typename S>
void check_triangulate_lanes() {
  StereoCamera<S> cam;
  cam.focal_px = S(2000);
  cam.cx_px = S(1024);
  cam.cy_px = S(1024);
  cam.baseline_m = S(0.3);
  ASSERT_EQ(cam.validate(), Status::kOk);
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  const S lim = S(range::kMaxPixelOffsetPx);
  int refused_alone[18] = {}, accepted_at_limit[18] = {};
  Prng rng(31);
  auto pixels = [&](int kind, S& uL, S& vL, S& uR, S& vR) {
    uL = S(rng.uniform(0.0, 2048.0));
    vL = S(rng.uniform(0.0, 2048.0));
    uR = uL - S(std::pow(10.0, rng.uniform(-0.5, 2.5)));  // disparity 0.3 .. 300 px
    vR = vL;
    switch (kind) {
      case 1: uL = nan; break;
      case 2: vR = inf; break;
      case 3: uR = uL + S(1); break;  // negative disparity
      case 4: uR = uL; break;         // zero disparity
      case 5: vL = S(cam.cy_px + S(range::kMaxPixelOffsetPx) * S(1.5)); break;
      case 6: uR = uL - S(range::kMinDisparityPx) * S(0.5); break;
      case 7: uR = uL - S(range::kMaxDisparityPx) * S(1.5); break;
      case 8: uL = S(cam.cx_px - S(range::kMaxPixelOffsetPx) * S(1.01)); uR = uL - S(10); break;
      // Each offset and disparity check on its own, and the boundaries (all exact in float too:
      // cx = 1024, lim = 2^19): the refusals each check alone makes, and the limits it accepts.
      case 9: uL = cam.cx_px - lim + S(1); uR = uL - S(2); break;    // only u_R - cx below -lim
      case 10: uL = cam.cx_px + lim + S(1); uR = uL - S(10); break;  // only u_L - cx above +lim
      case 11: vL = cam.cy_px - lim * S(1.5); break;                // v_L - cy below -lim
      case 12: uL = S(1000); uR = S(999.5); break;                   // disparity = kMinDisparityPx
      case 13: uL = cam.cx_px + S(8192); uR = cam.cx_px - S(8192); break;  // disparity = kMaxDisparityPx
      case 14: uL = cam.cx_px + lim; uR = uL - S(10); break;        // u_L - cx = +lim
      case 15: uL = cam.cx_px - lim + S(10); uR = cam.cx_px - lim; break;  // u_R - cx = -lim
      case 16:  // |v_L - cy| = lim
        vL = rng.uniform(0.0, 1.0) < 0.5 ? cam.cy_px + lim : cam.cy_px - lim;
        uR = uL - S(10);
        break;
      case 17: uL = S(1000); uR = S(1000) - S(range::kMinDisparityPx) * S(0.75); break;  // just below kMin
      default: break;
    }
  };
  constexpr bool kExact = kExactGrouping;  // float too: no contraction, the same IEEE operations
  int passed = 0;
  for (int t = 0; t < 4000; ++t) {
    S uL[2], vL[2], uR[2], vR[2];
    int kinds[2];
    for (int ln = 0; ln < 2; ++ln) {
      kinds[ln] = rng.uniform(0.0, 1.0) < 0.4 ? 0 : static_cast<int>(rng.below(18));
      pixels(kinds[ln], uL[ln], vL[ln], uR[ln], vR[ln]);
    }
    TriangulatedLanes<S> tr;
    typedef lanes::V2<S> V;
    const lanes::M2<S> ok = triangulate_lanes(cam, V{uL[0], uL[1]}, V{vL[0], vL[1]}, V{uR[0], uR[1]}, V{vR[0], vR[1]}, tr);
    for (int ln = 0; ln < 2; ++ln) {
      Vec3<S> r, tf;
      S hsq;
      const Status st = triangulate_parallel_valid_camera(cam, Vec2<S>(uL[ln], vL[ln]), Vec2<S>(uR[ln], vR[ln]), r);
      ASSERT_EQ(ok[ln] != 0, st == Status::kOk) << t << " lane " << ln << " " << uL[ln] << " " << vL[ln] << " " << uR[ln];
      ASSERT_TRUE(ok[ln] == 0 || ok[ln] == -1);
      (st == Status::kOk ? accepted_at_limit : refused_alone)[kinds[ln]]++;
      if (st != Status::kOk) continue;
      ++passed;
      triangulation_covariance_factors(cam, Vec2<S>(uL[ln], vL[ln]), uR[ln], tf, hsq);
      for (int k = 0; k < 3; ++k) {
        if (kExact) {
          EXPECT_EQ(tr.r[k][ln], r(k));
          EXPECT_EQ(tr.t[k][ln], tf(k));
        } else {
          EXPECT_NEAR(tr.r[k][ln], r(k), 8 * std::numeric_limits<S>::epsilon() * std::abs(r(k)) + S(1e-30));
          EXPECT_NEAR(tr.t[k][ln], tf(k), 8 * std::numeric_limits<S>::epsilon() * (std::abs(tf(k)) + std::abs(tf(0))));
        }
      }
      if (kExact) EXPECT_EQ(tr.hsq[ln], hsq);
      else EXPECT_NEAR(tr.hsq[ln], hsq, 4 * std::numeric_limits<S>::epsilon() * hsq);
    }
  }
  EXPECT_GT(passed, 3000);  // most lanes valid; every refusal kind drawn many times
  for (int k : {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 17}) {  // each refused by one check, and drawn
    EXPECT_GT(refused_alone[k], 50) << "kind " << k;
    EXPECT_EQ(accepted_at_limit[k], 0) << "kind " << k;
  }
  for (int k : {12, 13, 14, 15, 16}) {  // exactly at a limit: accepted
    EXPECT_GT(accepted_at_limit[k], 50) << "kind " << k;
    EXPECT_EQ(refused_alone[k], 0) << "kind " << k;
  }
}

TEST(Lanes, TriangulateLanesMatchesTheScalarTriangulation) {
  check_triangulate_lanes<double>();
  check_triangulate_lanes<float>();
}

// The weight and the inlier metric's factor (lanes::inverse_factor_spd3), and the metric itself in
// float. References: Eigen's general inverse and e^T W e in double, on the estimator's covariance
// shape (random_spd: depth/lateral variance ratios up to 1e5).
TEST(Lanes, CholeskyInverseMatchesEigenAndRefusesWhatIsNotPositiveDefinite) {
  Prng rng(41);
  for (int trial = 0; trial < 2000; ++trial) {
    const Mat3<double> Ma = random_spd(rng), Mb = random_spd(rng);
    lanes::V2<double> m[6], w[6], q[6];
    pack(Ma, Mb, m);
    const lanes::M2<double> ok = lanes::inverse_factor_spd3<double>(m, w, q);
    ASSERT_TRUE(ok[0] && ok[1]) << trial;
    for (int ln = 0; ln < 2; ++ln) {
      const Mat3<double>& M = ln == 0 ? Ma : Mb;
      const Mat3<double> ref = M.inverse();
      EXPECT_LE((lane_matrix<double>(w, ln) - ref).norm(), grouping_tolerance(M, ref) * ref.norm()) << trial;
      Mat3<double> Q = Mat3<double>::Zero();  // entries 00 10 11 20 21 22
      Q(0, 0) = q[0][ln];
      Q(1, 0) = q[1][ln];
      Q(1, 1) = q[2][ln];
      Q(2, 0) = q[3][ln];
      Q(2, 1) = q[4][ln];
      Q(2, 2) = q[5][ln];
      // Q is the inverse of M's Cholesky factor: Q M Q^T = I
      EXPECT_LE((Q * M * Q.transpose() - Mat3<double>::Identity()).norm(), 1e-9) << trial;
    }
  }
  // Refused lanes: W = +0 and Q = NaN, the other lane untouched; not positive definite, NaN, Inf.
  const Mat3<double> good = random_spd(rng);
  Mat3<double> indefinite = good;
  indefinite(2, 2) = -indefinite(2, 2);
  Mat3<double> with_nan = good, with_inf = good;
  with_nan(1, 2) = with_nan(2, 1) = std::numeric_limits<double>::quiet_NaN();
  with_inf(0, 0) = std::numeric_limits<double>::infinity();
  // pivots whose inverse overflows: a denormal multiple of the identity (W = 1e310 I), and one
  // tiny diagonal entry beside large ones (the finiteness test of the sum of W's and Q's entries)
  const Mat3<double> denormal = Mat3<double>::Identity() * 1e-310;
  Mat3<double> huge_entry = Mat3<double>::Zero();
  huge_entry.diagonal() << 1e-310, 1e100, 1e100;
  for (const Mat3<double>& bad :
       {indefinite, with_nan, with_inf, Mat3<double>::Zero().eval(), denormal, huge_entry}) {
    lanes::V2<double> m[6], w[6], q[6];
    pack(good, bad, m);
    const lanes::M2<double> ok = lanes::inverse_factor_spd3<double>(m, w, q);
    EXPECT_TRUE(ok[0] != 0 && ok[1] == 0);
    for (int j = 0; j < 6; ++j) {
      EXPECT_TRUE(std::isfinite(w[j][0]) && std::isfinite(q[j][0]));
      EXPECT_EQ(w[j][1], 0.0);
      EXPECT_FALSE(std::signbit(w[j][1]));
      EXPECT_TRUE(std::isnan(q[j][1]));
    }
  }
}

// The weight passes' four-lane float factor (lanes::inverse_factor_spd3_4, compute_weights) against
// Eigen's inverse in double, on the estimator's covariance shape with the depth axis theta off the
// camera's z axis. M in float already carries a rounding of eps_f * (depth variance) in its
// off-axis entries, which is eps_f * ratio * sin^2(theta) of the lateral variance, so the error is
// measured whitened (the largest |eigenvalue| of L^T (W_f - W) L with M = L L^T: the relative
// error of e^T W e in the worst direction e) against 1e-6 + 8 eps_f * ratio * sin^2(theta): ~4e-4 for the debris camera at 80 m (ratio
// 7e4) and 0.15 rad off axis.
TEST(Lanes, FourLaneFloatFactorMatchesTheDoubleInverseWithinItsRoundingBound) {
  Prng rng(43);
  const double eps_f = std::numeric_limits<float>::epsilon() / 2;
  double worst_ratio_to_bound = 0.0;
  for (int trial = 0; trial < 1000; ++trial) {
    Mat3<double> M[4];
    double bound[4];
    lanes::F4 m[6], w[6], q[6];
    for (int ln = 0; ln < 4; ++ln) {
      const double theta = rng.uniform(0.0, 0.5), phi = rng.uniform(0.0, 6.283185307179586);
      const Vec3<double> t(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      const double lateral = std::pow(10.0, rng.uniform(-8.0, -2.0));
      const double ratio = std::pow(10.0, rng.uniform(0.0, 6.0));
      M[ln] = Mat3<double>::Identity() * lateral + t * t.transpose() * (lateral * (ratio - 1.0));
      bound[ln] = 1e-6 + 8.0 * eps_f * ratio * std::sin(theta) * std::sin(theta);
      for (int j = 0; j < 6; ++j) m[j][ln] = static_cast<float>(M[ln](kRow[j], kCol[j]));
    }
    const lanes::M4 ok = lanes::inverse_factor_spd3_4(m, w, q);
    for (int ln = 0; ln < 4; ++ln) {
      if (bound[ln] > 1e-2) continue;  // beyond first order: not the estimator's geometry
      ASSERT_NE(ok[ln], 0) << trial;
      Mat3<double> Wf, Q = Mat3<double>::Zero();
      for (int j = 0; j < 6; ++j) Wf(kRow[j], kCol[j]) = Wf(kCol[j], kRow[j]) = static_cast<double>(w[j][ln]);
      const int qr[6] = {0, 1, 1, 2, 2, 2}, qc[6] = {0, 0, 1, 0, 1, 2};  // Q's entries 00 10 11 20 21 22
      for (int j = 0; j < 6; ++j) Q(qr[j], qc[j]) = static_cast<double>(q[j][ln]);
      const Mat3<double> L = M[ln].llt().matrixL();
      const Mat3<double> E = L.transpose() * (Wf - M[ln].inverse()) * L;
      const double err = Eigen::SelfAdjointEigenSolver<Mat3<double>>(0.5 * (E + E.transpose())).eigenvalues().cwiseAbs().maxCoeff();
      EXPECT_LE(err, bound[ln]) << trial << " lane " << ln;
      // W = Q^T Q: the metric's factor is the weight's
      EXPECT_LE((Q.transpose() * Q - Wf).norm(), 1e-6 * Wf.norm()) << trial;
      worst_ratio_to_bound = std::max(worst_ratio_to_bound, err / bound[ln]);
    }
  }
  std::printf("four-lane float factor: worst error / bound %.2f\n", worst_ratio_to_bound);
  // Refused lanes (not positive definite, NaN, Inf, zero): W = +0, Q = NaN, the other lanes kept.
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
  lanes::F4 m[6], w[6], q[6];
  const float good[6] = {2.0f, 0.1f, 0.0f, 1.0f, 0.0f, 3.0f};
  for (int j = 0; j < 6; ++j) m[j] = lanes::splat4(good[j]);
  m[5][1] = -3.0f;  // lane 1: indefinite
  m[4][2] = nan;    // lane 2: NaN
  for (int j = 0; j < 6; ++j) m[j][3] = j == 0 ? inf : 0.0f;  // lane 3: Inf
  const lanes::M4 ok = lanes::inverse_factor_spd3_4(m, w, q);
  EXPECT_EQ(lanes::bits4(ok), 0x1u);
  for (int j = 0; j < 6; ++j) {
    EXPECT_TRUE(std::isfinite(w[j][0]) && std::isfinite(q[j][0]));
    for (int ln = 1; ln < 4; ++ln) {
      EXPECT_EQ(w[j][ln], 0.0f);
      EXPECT_FALSE(std::signbit(w[j][ln]));
      EXPECT_TRUE(std::isnan(q[j][ln]));
    }
  }
}

TEST(Lanes, CholeskyInverseAcceptsTinyButRepresentableCovariances) {
  // 1e-104 I: the adjugate's determinant (1e-312) would overflow its reciprocal, but the factor's
  // pivots (1e-52) and W = 1e104 I are representable, so the lane is accepted and exact.
  lanes::V2<double> m[6], w[6], q[6];
  const Mat3<double> tiny = Mat3<double>::Identity() * 1e-104;
  pack(tiny, tiny, m);
  const lanes::M2<double> ok = lanes::inverse_factor_spd3<double>(m, w, q);
  EXPECT_TRUE(ok[0] != 0 && ok[1] != 0);
  EXPECT_LE((lane_matrix<double>(w, 0) - Mat3<double>::Identity() * 1e104).norm(), 1e-14 * 1e104);
}

TEST(Lanes, FloatMetricMatchesTheDoubleWeightedResidualAlongTheDepthAxis) {
  // d^2 = |Q e|^2 in float against e^T W e in double, for residuals mostly along the depth axis
  // (where a float e^T W e cancels: ~eps * depth/lateral variance ratio relative) and mixed
  // ones, at ratios up to 1e6 (80 m, B = 0.3 m: 3e5).
  Prng rng(42);
  double worst = 0.0;
  for (int trial = 0; trial < 4000; ++trial) {
    const Vec3<double> t = Vec3<double>(rng.normal<double>(), rng.normal<double>(), rng.normal<double>()).normalized();
    const double lateral = std::pow(10.0, rng.uniform(-8.0, -2.0));
    const double ratio = std::pow(10.0, rng.uniform(0.0, 6.0));
    const Mat3<double> M = Mat3<double>::Identity() * lateral + t * t.transpose() * (lateral * ratio);
    const Mat3<double> W = M.inverse();
    // a residual of d ~ 1-10 sigma along the depth axis plus a lateral part
    const Vec3<double> lat = Vec3<double>(rng.normal<double>(), rng.normal<double>(), rng.normal<double>()).cross(t);
    const Vec3<double> e = t * (std::sqrt(lateral * ratio) * rng.uniform(1.0, 10.0)) +
                           lat * (std::sqrt(lateral) * rng.uniform(0.0, 3.0));
    const double ref = e.dot(W * e);
    lanes::V2<double> m[6], w[6], q[6];
    pack(M, M, m);
    lanes::inverse_factor_spd3<double>(m, w, q);
    float qf[6], ef[3];
    for (int j = 0; j < 6; ++j) qf[j] = static_cast<float>(q[j][0]);
    for (int r = 0; r < 3; ++r) ef[r] = static_cast<float>(e(r));
    const float u0 = qf[0] * ef[0];
    const float u1 = qf[1] * ef[0] + qf[2] * ef[1];
    const float u2 = qf[3] * ef[0] + qf[4] * ef[1] + qf[5] * ef[2];
    const double got = static_cast<double>(u0 * u0 + u1 * u1 + u2 * u2);
    worst = std::max(worst, std::abs(got - ref) / ref);
  }
  // float's unit roundoff (6e-8) times the square root of the ratio (1e3) and a few roundings
  EXPECT_LT(worst, 2e-4);
  std::printf("float metric: worst relative error of d^2 %.2e over 4000 residuals\n", worst);
}

TEST(Lanes, FourLaneHelpers) {
  const lanes::F4 a = {1.0f, -2.0f, 3.0f, std::numeric_limits<float>::quiet_NaN()};
  const lanes::F4 thr = lanes::splat4(2.5f);
  const lanes::M4 in = a < thr;  // NaN compares false
  EXPECT_EQ(lanes::bits4(in), 0x3u);
  const lanes::F4 b = lanes::blend4(in, a, thr);
  EXPECT_EQ(b[0], 1.0f);
  EXPECT_EQ(b[1], -2.0f);
  EXPECT_EQ(b[2], 2.5f);
  EXPECT_EQ(b[3], 2.5f);
  EXPECT_EQ(lanes::sum4(b), (1.0f + 2.5f) + (-2.0f + 2.5f));
  for (std::size_t n = 0; n <= 4; ++n) EXPECT_EQ(lanes::bits4(lanes::first_lanes4(n)), (1u << n) - 1u) << n;
  float dst[3] = {0.0f, 0.0f, 7.0f};
  lanes::store2f<double>(dst, lanes::V2<double>{0.1, -1e300});
  EXPECT_EQ(dst[0], 0.1f);
  EXPECT_EQ(dst[1], -std::numeric_limits<float>::infinity());
  EXPECT_EQ(dst[2], 7.0f);  // two floats written, no more
}
