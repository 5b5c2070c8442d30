// MRP, quaternion and Krylov-angle functions against closed forms and each other.
#include <gtest/gtest.h>

#include "stereonav/math/krylov.hpp"
#include "stereonav/math/mrp.hpp"
#include "stereonav/math/prng.hpp"

using namespace stereonav;

namespace {

Vec3<double> random_mrp(Prng& rng, double scale = 1.0) {
  return Vec3<double>(rng.uniform(-scale, scale), rng.uniform(-scale, scale),
                      rng.uniform(-scale, scale));
}

/// Passive DCM of a rotation by angle phi about unit axis e (Schaub & Junkins eq 3.72).
Mat3<double> dcm_axis_angle(const Vec3<double>& e, double phi) {
  return std::cos(phi) * Mat3<double>::Identity() + (1 - std::cos(phi)) * e * e.transpose() -
         std::sin(phi) * skew(e);
}

}  // namespace

TEST(Mrp, DcmMatchesPrincipalRotation) {
  // sigma = e tan(phi/4) is the MRP of the principal rotation (e, phi).
  Prng rng(1);
  for (int k = 0; k < 200; ++k) {
    Vec3<double> e = random_mrp(rng).normalized();
    const double phi = rng.uniform(-3.0, 3.0);
    const Vec3<double> sigma = e * std::tan(phi / 4);
    EXPECT_LT((dcm_from_mrp(sigma) - dcm_axis_angle(e, phi)).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Mrp, DcmIsRotation) {
  Prng rng(2);
  for (int k = 0; k < 200; ++k) {
    const Mat3<double> C = dcm_from_mrp(random_mrp(rng, 2.0));
    EXPECT_LT((C * C.transpose() - Mat3<double>::Identity()).norm(), 1e-12);
    EXPECT_NEAR(C.determinant(), 1.0, 1e-12);
  }
}

TEST(Mrp, RoundTripShortSet) {
  Prng rng(3);
  for (int k = 0; k < 500; ++k) {
    const Vec3<double> s = mrp_short(random_mrp(rng, 3.0));
    Vec3<double> back;
    ASSERT_EQ(dcm_to_mrp(dcm_from_mrp(s), back), Status::kOk);
    EXPECT_LT((back - s).norm(), 1e-10) << s.transpose();
    EXPECT_LE(back.norm(), 1.0 + 1e-12);
  }
}

TEST(Mrp, ShadowSetIsSameAttitude) {
  Prng rng(4);
  for (int k = 0; k < 100; ++k) {
    const Vec3<double> s = random_mrp(rng);
    Vec3<double> sh;
    ASSERT_EQ(mrp_shadow(s, sh), Status::kOk);
    EXPECT_LT((dcm_from_mrp(sh) - dcm_from_mrp(s)).norm(), 1e-12);
    EXPECT_NEAR(sh.norm() * s.norm(), 1.0, 1e-12);
  }
  Vec3<double> out(7, 7, 7);
  EXPECT_EQ(mrp_shadow(Vec3<double>::Zero().eval(), out), Status::kDegenerate);
  EXPECT_EQ(out(0), 7.0);
}

TEST(Mrp, CompositionConvention) {
  // C(compose(s1, s2)) = C(s2) C(s1): s1 first, then s2 (DESIGN.md section 3, Basilisk addMRP).
  Prng rng(5);
  for (int k = 0; k < 500; ++k) {
    const Vec3<double> s1 = random_mrp(rng), s2 = random_mrp(rng);
    Vec3<double> s;
    ASSERT_EQ(mrp_compose(s1, s2, s), Status::kOk);
    EXPECT_LT((dcm_from_mrp(s) - dcm_from_mrp(s2) * dcm_from_mrp(s1)).norm(), 1e-10);
    EXPECT_LE(s.norm(), 1.0 + 1e-12);
  }
}

TEST(Mrp, CompositionNearSingularDenominator) {
  // s2 = shadow-ish of s1 makes 1 + |s1|^2|s2|^2 - 2 s1.s2 vanish; the shadow switch handles it.
  const Vec3<double> s1(0.6, 0.0, 0.0), s2(1.0 / 0.6, 0.0, 0.0);
  Vec3<double> s;
  ASSERT_EQ(mrp_compose(s1, s2, s), Status::kOk);
  EXPECT_LT((dcm_from_mrp(s) - dcm_from_mrp(s2) * dcm_from_mrp(s1)).norm(), 1e-10);
}

TEST(Mrp, NonFiniteRejected) {
  Mat3<double> C = Mat3<double>::Zero();
  const Vec3<double> bad(std::nan(""), 0, 0);
  EXPECT_EQ(mrp_to_dcm(bad, C), Status::kNonFinite);
  EXPECT_EQ(C.norm(), 0.0);
  Vec3<double> s(1, 2, 3);
  EXPECT_EQ(dcm_to_mrp(Mat3<double>::Constant(2.0).eval(), s), Status::kOutOfRange);
  EXPECT_EQ(s(0), 1.0);
  Mat3<double> refl = Mat3<double>::Identity();
  refl(2, 2) = -1;
  EXPECT_EQ(dcm_to_mrp(refl, s), Status::kOutOfRange);
}

TEST(Mrp, KinematicsMatchFiniteDifference) {
  // d sigma/dt = 1/4 B(sigma) omega: integrate the DCM C' = -[w x] C (body rates, passive DCM) and
  // compare the finite-difference MRP rate with the formula.
  Prng rng(6);
  for (int k = 0; k < 50; ++k) {
    const Vec3<double> s = random_mrp(rng, 0.5);
    const Vec3<double> w = random_mrp(rng, 0.2);
    const double h = 1e-6;
    const Mat3<double> C = dcm_from_mrp(s);
    const Vec3<double> wh = w * h;
    const Mat3<double> dC = dcm_axis_angle(wh.normalized(), wh.norm());
    const Vec3<double> s_plus = mrp_from_dcm((dC * C).eval());
    const Vec3<double> rate = (s_plus - s) / h;
    EXPECT_LT((rate - mrp_rate(s, w)).norm(), 1e-5 * (1 + rate.norm()));
  }
}

TEST(Quaternion, RoundTripsAndDcm) {
  Prng rng(7);
  for (int k = 0; k < 200; ++k) {
    const Vec3<double> s = mrp_short(random_mrp(rng, 2.0));
    const Vec4<double> q = quat_from_mrp(s);
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
    EXPECT_LT((dcm_from_quat(q) - dcm_from_mrp(s)).norm(), 1e-12);
    EXPECT_LT((mrp_from_quat(q) - s).norm(), 1e-12);
    const Vec4<double> q2 = quat_from_dcm(dcm_from_quat(q));
    EXPECT_LT(std::min((q2 - q).norm(), (q2 + q).norm()), 1e-12);
  }
}

TEST(Krylov, MatchesThreeTwoOneSequence) {
  // Paper 001's matrix equals R1(phi) R2(theta) R3(psi).
  Prng rng(8);
  for (int k = 0; k < 100; ++k) {
    const double th = rng.uniform(-1.5, 1.5), ps = rng.uniform(-3.1, 3.1), ph = rng.uniform(-3.1, 3.1);
    const Mat3<double> R =
        dcm_axis_angle(Vec3<double>::UnitX(), ph) * dcm_axis_angle(Vec3<double>::UnitY(), th) *
        dcm_axis_angle(Vec3<double>::UnitZ(), ps);
    const Mat3<double> A = dcm_from_krylov(th, ps, ph);
    EXPECT_LT((A - R).norm(), 1e-12);
    const Vec3<double> ang = krylov_from_dcm(A);
    EXPECT_LT((dcm_from_krylov(ang(0), ang(1), ang(2)) - A).norm(), 1e-10);
  }
}
