// The motion estimator's weight pass (paper 000 section 3's estimator, DESIGN.md 5.4: the
// first-order covariance of a residual e_i = p1_i - A (p0_i - r_c), M_i = A Sigma0_i A^T + Sigma1_i,
// and its inverse W_i, the weight of the fits and of the inlier metric), four rows per
// instruction in float.
//
// This file is compiled with -ffp-contract=off (flight/CMakeLists.txt): the pass is in float, and
// a multiply-add fused on one target (aarch64's default) and rounded twice on another (baseline
// x86-64 has no FMA) would give weights that differ by ~1e-7 relative, which the long-range
// geometry amplifies to 1e-4 of the estimate. Unfused everywhere, the host and the flight build
// form the same weights bit for bit, and their estimates agree as the double passes do
// (docs/hil.md: 1e-6 of each field).
#include <cstring>

#include "motion_estimator_internal.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/math/lanes.hpp"

namespace stereonav {

using estimator_detail::kSymCol;
using estimator_detail::kSymRow;
using estimator_detail::metric_rows;

// W_i = (A Sigma0_i A^T + Sigma1_i)^-1 for every valid point [px^2/m^2], with
// A Sigma0_i A^T = h0sq_i G + a_i a_i^T / 2, G = A diag(0, 1/2, 1) A^T = a1 a1^T / 2 + a2 a2^T
// (a1, a2 the columns 1 and 2 of A; lateral_axes, formed here so that it is unfused too) and
// a_i = A t0_i (stored in W.a). Four rows per iteration in float (lanes::F4): the factor of M_i
// loses ~eps_f * (depth/lateral variance ratio) * sin^2(off-axis angle) of the weight, ~4e-4 at
// 80 m and 0.15 rad off axis for the debris camera (Lanes.FourLaneFloatFactorMatchesTheDouble...);
// W and a are stored in float (Weights). A point whose covariance is not positive
// definite gets W = 0 and so can never be an inlier. lw gets the factors of the same W for the
// inlier metric (metric4), zero past nvalid_ up to the next multiple of four.
template <typename S>
void MotionEstimator<S>::compute_weights(const Mat3<S>& A, Weights& W, MetricWeights& lw) const {
  typedef lanes::F4 F;
  F Am[3][3], Gm[6];  // rows k..k + 3 per iteration, one per lane
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Am[r][c] = lanes::splat4(static_cast<float>(A(r, c)));
  for (int j = 0; j < 6; ++j) {
    const int r = kSymRow[j], c = kSymCol[j];
    Gm[j] = lanes::splat4(static_cast<float>(S(0.5) * A(r, 1) * A(c, 1) + A(r, 2) * A(c, 2)));
  }
  const F half = lanes::splat4(0.5f);
  // k + 3 < kMaxLandmarks (k is a multiple of four, kMaxLandmarks too); rows past nvalid_ are
  // prepare()'s zero padding, whose W = 0 lands past nvalid_ (no reader) and whose factor is
  // cleared below
  for (std::size_t k = 0; k < nvalid_; k += 4) {  // nvalid_ <= kMaxLandmarks
    F t[3], c1[6], av[3], m[6], w[6], q[6];
    for (int r = 0; r < 3; ++r) t[r] = lanes::load4f(&cov_.t0[r][k]);
    for (int j = 0; j < 6; ++j) c1[j] = lanes::load4f(&cov_.c1[j][k]);
    const F h0 = lanes::load4f(&cov_.h0sq[k]);
    for (int r = 0; r < 3; ++r) av[r] = Am[r][0] * t[0] + Am[r][1] * t[1] + Am[r][2] * t[2];
    const F ha[3] = {half * av[0], half * av[1], half * av[2]};
    for (int j = 0; j < 6; ++j) m[j] = h0 * Gm[j] + ha[kSymRow[j]] * av[kSymCol[j]] + c1[j];
    lanes::inverse_factor_spd3_4(m, w, q);
    for (int r = 0; r < 3; ++r) std::memcpy(&W.a[r][k], &av[r], sizeof(F));
    for (int j = 0; j < 6; ++j) std::memcpy(&W.w[j][k], &w[j], sizeof(F));
    for (int j = 0; j < 6; ++j) std::memcpy(&lw.l[j][k], &q[j], sizeof(F));
  }
  for (std::size_t k = nvalid_; k < metric_rows(nvalid_) && k < cap::kMaxLandmarks; ++k)
    for (int j = 0; j < 6; ++j) lw.l[j][k] = 0.0f;
}

template void MotionEstimator<float>::compute_weights(const Mat3<float>&, Weights&, MetricWeights&) const;
template void MotionEstimator<double>::compute_weights(const Mat3<double>&, Weights&, MetricWeights&) const;

}  // namespace stereonav
