// Robust frame-to-frame motion estimator (paper 000, section 3). See the header for the design.
//
// Residual of landmark i under a model (A, r_c): e_i = p1_i - A (p0_i - r_c) [m], with p0, p1
// triangulated by eq 9. Its first-order covariance for unit pixel noise is
// M_i = A Sigma0_i A^T + Sigma1_i, so d_i = sqrt(e_i^T M_i^-1 e_i) is the residual expressed in
// pixels: the inlier test "d_i < inlier_threshold_px" means the same thing at 5 m and at 80 m,
// where the depth noise (0.44 m at 80 m) dwarfs the lateral noise (1 mm). Minimising
// sum_i d_i^2 is the first-order maximum-likelihood two-frame fit with the landmarks
// eliminated, which is what brings the fast method to the Cramer-Rao bound (DESIGN.md 5.4, 6).
#include "stereonav/estimation/motion_estimator.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <cstring>
#include <type_traits>

#include "stereonav/geometry/measurement_model.hpp"
#include "stereonav/geometry/stereo_covariance.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "stereonav/geometry/triangulation_lanes.hpp"
#include "stereonav/math/lanes.hpp"
#include "stereonav/math/mrp.hpp"
#include "motion_estimator_internal.hpp"

namespace stereonav {

namespace {
constexpr std::uint32_t kMaxLocalOptimisations = 2;  //!< LO-RANSAC steps per call
constexpr int kRefineRounds = 3;                     //!< re-weight / re-classify rounds
/// Bound on a fast hypothesis' sample cost after its fit (hypothesis_fast), per (n - 2): the
/// larger of 4 inlier thresholds squared and 64 pixel variances. The cost of an all-inlier sample
/// of n = 3 is chi-square(3) in units of the pixel variance (the law of one inlier's d^2): 64
/// sigma^2 refuses one 8e-14 of the time (1e-3 were the noise twice the configured sigma), and
/// the 4 thr^2 term (64 sigma^2 at the default thr = 4 sigma) follows a looser inlier test.
/// (Refusing a pure sample loses a whole hypothesis, where the inlier test loses one point.)
constexpr double kSampleCostThr2 = 4.0;
constexpr double kSampleCostSigma2 = 64.0;

/// The symmetric 6x6 normal matrix [[Htt, Htu], [Htu^T, Huu]] from its 3x3 blocks (bundle adjustment).
inline Mat6<double> assemble_normal(const Mat3<double>& Htt, const Mat3<double>& Htu, const Mat3<double>& Huu) {
  Mat6<double> H;
  H.topLeftCorner<3, 3>() = Htt;
  H.topRightCorner<3, 3>() = Htu;
  H.bottomLeftCorner<3, 3>() = Htu.transpose();
  H.bottomRightCorner<3, 3>() = Huu;
  return H;
}

/// The lower triangles of the 3x3 blocks of a symmetric 6x6 normal matrix [[Htt, Htu], [Htu^T, Huu]]
/// (Htu is full), summed over points in double (see accumulate()). Lower-triangle order
/// (0,0) (1,0) (1,1) (2,0) (2,1) (2,2). The Cholesky solves read only the lower triangle.
/// T = double, or two lanes of double (the lane-wise partial sums of the two-point passes).
template <typename T>
struct NormalSumsT {
  T tt[6] = {};
  T tu[9] = {};  //!< row-major
  T uu[6] = {};
};

struct NormalSums : NormalSumsT<double> {
  NormalSums() = default;
  /// The sums of two lanes' partial sums (lane 0 + lane 1).
  explicit NormalSums(const NormalSumsT<lanes::V2<double>>& l) {
    for (int k = 0; k < 6; ++k) {
      tt[k] = l.tt[k][0] + l.tt[k][1];
      uu[k] = l.uu[k][0] + l.uu[k][1];
    }
    for (int k = 0; k < 9; ++k) tu[k] = l.tu[k][0] + l.tu[k][1];
  }
  /// The full symmetric 6x6 matrix, the upper triangle mirrored from the lower.
  Mat6<double> matrix() const {
    Mat6<double> H;
    const int r[6] = {0, 1, 1, 2, 2, 2}, c[6] = {0, 0, 1, 0, 1, 2};
    for (int k = 0; k < 6; ++k) {
      H(r[k], c[k]) = H(c[k], r[k]) = tt[k];
      H(3 + r[k], 3 + c[k]) = H(3 + c[k], 3 + r[k]) = uu[k];
    }
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) H(i, 3 + j) = H(3 + j, i) = tu[3 * i + j];
    return H;
  }
};

/// One point's terms of the weighted normal matrix with J = [-[l x], I] and a symmetric W:
/// J^T W J = [[-[l x] W [l x], [l x] W], [., W]], in double (see accumulate()). The six distinct
/// entries of W are read; the 21 lower-triangle sums of NormalSums are updated (T = double, or two
/// lanes of double: two points at once). WithUu = false leaves the W block (uu) out.
template <bool WithUu = true, typename T>
[[gnu::always_inline]] inline void accumulate_lever(T w00, T w01, T w02, T w11, T w12, T w22, T l0, T l1, T l2,
                                                    NormalSumsT<T>& h) {
  // [l x] W, row by row
  const T q00 = l1 * w02 - l2 * w01, q01 = l1 * w12 - l2 * w11, q02 = l1 * w22 - l2 * w12;
  const T q10 = l2 * w00 - l0 * w02, q11 = l2 * w01 - l0 * w12, q12 = l2 * w02 - l0 * w22;
  const T q20 = l0 * w01 - l1 * w00, q21 = l0 * w11 - l1 * w01, q22 = l0 * w12 - l1 * w02;
  // -([l x] W [l x])_ij = -(row i of [l x] W) . (column j of [l x]); columns (0, l2, -l1),
  // (-l2, 0, l0), (l1, -l0, 0); lower triangle only
  h.tt[0] -= q01 * l2 - q02 * l1;
  h.tt[1] -= q11 * l2 - q12 * l1;
  h.tt[2] -= q12 * l0 - q10 * l2;
  h.tt[3] -= q21 * l2 - q22 * l1;
  h.tt[4] -= q22 * l0 - q20 * l2;
  h.tt[5] -= q20 * l1 - q21 * l0;
  h.tu[0] += q00;
  h.tu[1] += q01;
  h.tu[2] += q02;
  h.tu[3] += q10;
  h.tu[4] += q11;
  h.tu[5] += q12;
  h.tu[6] += q20;
  h.tu[7] += q21;
  h.tu[8] += q22;
  if (WithUu) {
    h.uu[0] += w00;
    h.uu[1] += w01;
    h.uu[2] += w11;
    h.uu[3] += w02;
    h.uu[4] += w12;
    h.uu[5] += w22;
  }
}

using estimator_detail::kSymCol;
using estimator_detail::kSymRow;

/// Every entry of a 3x3 matrix in both lanes.
template <typename S>
[[gnu::always_inline]] inline void splat3(const Mat3<S>& M, lanes::V2<S> (&out)[3][3]) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[r][c] = lanes::splat(M(r, c));
}

/// Two adjacent rows k, k + 1 of a structure-of-arrays column from the two lanes.
template <typename S>
[[gnu::always_inline]] inline void store_pair(S* column, std::size_t k, lanes::V2<S> v) {
  __builtin_memcpy(column + k, &v, sizeof v);
}

/// The six distinct entries of rows i0 and i1 of a weight set, one row per lane.
template <typename S, typename Weights>
[[gnu::always_inline]] inline void load_weight_lanes(const Weights& W, std::size_t i0, std::size_t i1,
                                                     lanes::V2<S> (&w)[6]) {
  for (int j = 0; j < 6; ++j) w[j] = lanes::V2<S>{S(W.w[j][i0]), S(W.w[j][i1])};
}

/// d^2 = e^T W e of two points (one per lane), e = p1 - A p0 + A r_c, w the six distinct entries
/// of their W (the paper method's metric, score_double(); the report's residual sum). Am: A in
/// both lanes; Arc: A r_c.
template <typename S>
[[gnu::always_inline]] inline lanes::V2<S> residual2_lanes(const lanes::V2<S> (&Am)[3][3], const lanes::V2<S> (&Arc)[3],
                                                          const Vec3<S>& p0a, const Vec3<S>& p0b, const Vec3<S>& p1a,
                                                          const Vec3<S>& p1b, const lanes::V2<S> (&w)[6]) {
  typedef lanes::V2<S> V;
  const V x[3] = {V{p0a(0), p0b(0)}, V{p0a(1), p0b(1)}, V{p0a(2), p0b(2)}};
  V e[3];
  for (int r = 0; r < 3; ++r) e[r] = V{p1a(r), p1b(r)} - (Am[r][0] * x[0] + Am[r][1] * x[1] + Am[r][2] * x[2]) + Arc[r];
  const V y0 = w[0] * e[0] + w[1] * e[1] + w[2] * e[2];
  const V y1 = w[1] * e[0] + w[3] * e[1] + w[4] * e[2];
  const V y2 = w[2] * e[0] + w[4] * e[1] + w[5] * e[2];
  return e[0] * y0 + e[1] * y1 + e[2] * y2;
}

/// The inlier metric of four rows k..k+3 (one per lane, float): d^2 = |Q e|^2 with e = p1 - A p0 +
/// A r_c and Q the factor of the row's W = Q^T Q (MetricWeights), so d^2 = e^T W e. p0, p1, l: the
/// structure-of-arrays columns (x, y, z; the six factor entries). Am, Arc: A and A r_c in float.
[[gnu::always_inline]] inline lanes::F4 metric4(const lanes::F4 (&Am)[3][3], const lanes::F4 (&Arc)[3],
                                                const float (&p0)[3][cap::kMaxLandmarks],
                                                const float (&p1)[3][cap::kMaxLandmarks],
                                                const float (&l)[6][cap::kMaxLandmarks], std::size_t k) {
  typedef lanes::F4 F;
  F x[3], e[3], L[6];
  for (int r = 0; r < 3; ++r) __builtin_memcpy(&x[r], &p0[r][k], sizeof(F));
  for (int r = 0; r < 3; ++r) {
    F y;
    __builtin_memcpy(&y, &p1[r][k], sizeof(F));
    e[r] = y - (Am[r][0] * x[0] + Am[r][1] * x[1] + Am[r][2] * x[2]) + Arc[r];
  }
  for (int j = 0; j < 6; ++j) __builtin_memcpy(&L[j], &l[j][k], sizeof(F));
  const F u0 = L[0] * e[0];  // Q e: Q lower, entries 00 10 11 20 21 22
  const F u1 = L[1] * e[0] + L[2] * e[1];
  const F u2 = L[3] * e[0] + L[4] * e[1] + L[5] * e[2];
  return u0 * u0 + u1 * u1 + u2 * u2;
}

using estimator_detail::metric_rows;

/// A and A r_c in float, every lane (the metric's model).
template <typename S>
void metric_model(const Mat3<S>& A, const Vec3<S>& r_c, lanes::F4 (&Am)[3][3], lanes::F4 (&Arc)[3]) {
  const Vec3<S> arc = A * r_c;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) Am[r][c] = lanes::splat4(static_cast<float>(A(r, c)));
    Arc[r] = lanes::splat4(static_cast<float>(arc(r)));
  }
}

}  // namespace

template <typename S>
Status EstimatorConfig<S>::validate() const {
  if (method != EstimatorMethod::kFast && method != EstimatorMethod::kPaper) return Status::kInvalidArgument;
  if (sample_size < 3 || sample_size > cap::kMaxSampleSize) return Status::kOutOfRange;
  if (max_iterations < 1 || max_iterations > cap::kMaxRansacIterations) return Status::kOutOfRange;
  if (!(confidence > S(0) && confidence <= S(1))) return Status::kOutOfRange;
  // Pixel quantities within [1e-6, 1e4] px: the rigidity pre-test squares sigma twice (sigma^4) and
  // the threshold-to-sigma ratio, which must stay finite and non-zero in float (a review finding:
  // at sigma = 1e-25 px in float every sample was refused, at 1e-20 every one accepted).
  if (!(inlier_threshold_px >= S(1e-6) && inlier_threshold_px <= S(1e4))) return Status::kOutOfRange;
  if (!(pixel_sigma_px >= S(1e-6) && pixel_sigma_px <= S(1e4))) return Status::kOutOfRange;
  if (min_inliers < 3 || min_inliers > cap::kMaxLandmarks) return Status::kOutOfRange;
  if (refine_iterations > cap::kMaxRefineIterations) return Status::kOutOfRange;
  if (bundle_iterations > cap::kMaxRefineIterations) return Status::kOutOfRange;
  if (refinement != Refinement::kWeighted && refinement != Refinement::kBundle && refinement != Refinement::kProfile)
    return Status::kInvalidArgument;
  if (de_refine_generations > cap::kMaxDeGenerations) return Status::kOutOfRange;
  if (!(de_box_rotation_rad > S(0) && de_box_rotation_rad <= S(3))) return Status::kOutOfRange;
  if (!(de_box_translation_m > S(0)) || !is_finite(de_box_translation_m)) return Status::kOutOfRange;
  if (!(max_rotation_sigma_rad > S(0)) || !is_finite(max_rotation_sigma_rad)) return Status::kOutOfRange;
  if (!(min_inlier_ratio >= S(0) && min_inlier_ratio <= S(1))) return Status::kOutOfRange;
  if (max_points < min_inliers || max_points < sample_size || max_points > cap::kMaxLandmarks)
    return Status::kOutOfRange;
  return method == EstimatorMethod::kPaper ? de.validate() : Status::kOk;
}

template <typename S>
std::uint32_t ransac_iterations_needed(S w, std::size_t n, S confidence, std::uint32_t k_max) {
  if (!(confidence < S(1)) || !(w > S(0))) return k_max;
  if (w >= S(1)) return 1;
  const S q = std::pow(w, static_cast<S>(n));  // all-inlier probability of one sample
  if (!(q > S(0))) return k_max;
  if (q >= S(1)) return 1;
  const S k = std::log(S(1) - confidence) / std::log(S(1) - q);
  if (!is_finite(k) || k >= static_cast<S>(k_max)) return k_max;
  return k < S(1) ? 1u : static_cast<std::uint32_t>(std::ceil(k));
}

template <typename S>
typename MotionEstimator<S>::Model MotionEstimator<S>::make_model(const Vec3<S>& sigma, const Vec3<S>& r_c) {
  Model m;
  m.sigma = mrp_short(sigma);
  m.A = dcm_from_mrp(m.sigma);
  m.r_c = r_c;
  return m;
}

template <typename S>
Status MotionEstimator<S>::configure(const StereoCamera<S>& camera, const EstimatorConfig<S>& config) {
  const Status cs = camera.validate();
  if (!ok(cs)) return cs;
  const Status s = config.validate();
  if (!ok(s)) return s;
  cam_ = camera;
  cfg_ = config;
  configured_ = true;
  reset();
  return Status::kOk;
}

template <typename S>
void MotionEstimator<S>::reset() {
  have_prior_ = false;
  prior_sigma_.setZero();
  prior_r_c_.setZero();
  rng_.reseed(cfg_.seed);
  for (std::size_t k = 0; k < cap::kMaxLandmarks; ++k) scratch_[k] = static_cast<std::uint32_t>(k);  // the sampler's identity
}

// Step 2 of paper 000 section 3: triangulate both frames (eq 9) and the first-order covariance
// of every point (unit pixel noise). Rows that fail in either frame are left out.
template <typename S>
void MotionEstimator<S>::prepare(const Vec2<S>* uvL_t, const Vec2<S>* uvR_t, const Vec2<S>* uvL_t1,
                                 const Vec2<S>* uvR_t1, std::size_t count) {
  nvalid_ = 0;
  // Point budget (cfg_.max_points, issue 10 item 4): with more rows than the budget the rows are
  // visited in a spread order -- phase j = 0..s-1 takes rows j, j + s, j + 2 s, ... with
  // s = ceil(count / budget), a permutation of all rows -- and the visit stops once the budget of
  // valid points is reached. With count <= budget, s = 1: the rows' own order, results unchanged.
  const std::size_t budget = cfg_.max_points;
  const std::size_t stride = count > budget ? (count + budget - 1) / budget : 1;
  const bool keep_pixels = cfg_.method == EstimatorMethod::kFast && cfg_.refinement == Refinement::kBundle;
  typedef lanes::V2<S> V;
  // Two rows a, b per step, one per lane (geometry/triangulation_lanes.hpp): frame t in f0, t + 1
  // in f1; the camera was validated by configure(). Sigma1's six entries as
  // covariance_from_factors forms them, both lanes at once.
  struct Rows {
    TriangulatedLanes<S> f0, f1;
    V c1[6];
  };
  auto triangulate_rows = [&](std::size_t a, std::size_t b, Rows& t) {
    const lanes::M2<S> ok0 = triangulate_lanes(cam_, V{uvL_t[a](0), uvL_t[b](0)}, V{uvL_t[a](1), uvL_t[b](1)},
                                               V{uvR_t[a](0), uvR_t[b](0)}, V{uvR_t[a](1), uvR_t[b](1)}, t.f0);
    const lanes::M2<S> ok1 = triangulate_lanes(cam_, V{uvL_t1[a](0), uvL_t1[b](0)}, V{uvL_t1[a](1), uvL_t1[b](1)},
                                               V{uvR_t1[a](0), uvR_t1[b](0)}, V{uvR_t1[a](1), uvR_t1[b](1)}, t.f1);
    const V half = lanes::splat(S(0.5)), *u = t.f1.t;
    t.c1[0] = half * u[0] * u[0];
    t.c1[1] = half * u[0] * u[1];
    t.c1[2] = half * u[0] * u[2];
    t.c1[3] = half * (u[1] * u[1] + t.f1.hsq);
    t.c1[4] = half * u[1] * u[2];
    t.c1[5] = half * u[2] * u[2] + t.f1.hsq;
    return ok0 & ok1;
  };
  // Row i from lane ln, at nvalid_ (the structure-of-arrays columns element by element)
  auto store_lane = [&](const Rows& t, int ln, std::size_t i) {
    const std::size_t n = nvalid_;
    for (int r = 0; r < 3; ++r) {
      p0_[n](r) = t.f0.r[r][ln];
      p1_[n](r) = t.f1.r[r][ln];
      mp_.p0[r][n] = static_cast<float>(t.f0.r[r][ln]);  // the inlier metric's float copy
      mp_.p1[r][n] = static_cast<float>(t.f1.r[r][ln]);
      cov_.t0[r][n] = static_cast<float>(t.f0.t[r][ln]);
      t1_[n](r) = t.f1.t[r][ln];
    }
    cov_.h0sq[n] = static_cast<float>(t.f0.hsq[ln]);
    h1sq_[n] = t.f1.hsq[ln];
    for (int e = 0; e < 6; ++e) cov_.c1[e][n] = static_cast<float>(t.c1[e][ln]);
    valid_idx_[n] = static_cast<std::uint32_t>(i);
  };
  // Rows a, b at nvalid_, nvalid_ + 1 (two adjacent rows of each column per store)
  auto store_pair_rows = [&](const Rows& t, std::size_t a, std::size_t b) {
    const std::size_t n = nvalid_;
    for (int r = 0; r < 3; ++r) {
      p0_[n](r) = t.f0.r[r][0];
      p0_[n + 1](r) = t.f0.r[r][1];
      p1_[n](r) = t.f1.r[r][0];
      p1_[n + 1](r) = t.f1.r[r][1];
      lanes::store2f<S>(&mp_.p0[r][n], t.f0.r[r]);
      lanes::store2f<S>(&mp_.p1[r][n], t.f1.r[r]);
      lanes::store2f<S>(&cov_.t0[r][n], t.f0.t[r]);
      t1_[n](r) = t.f1.t[r][0];
      t1_[n + 1](r) = t.f1.t[r][1];
    }
    lanes::store2f<S>(&cov_.h0sq[n], t.f0.hsq);
    store_pair(h1sq_, n, t.f1.hsq);
    for (int e = 0; e < 6; ++e) lanes::store2f<S>(&cov_.c1[e][n], t.c1[e]);
    valid_idx_[n] = static_cast<std::uint32_t>(a);
    valid_idx_[n + 1] = static_cast<std::uint32_t>(b);
  };
  // The rows visited in order, two at a time (a and the next row of its phase, b); a valid row
  // takes the next place, as one at a time would give it.
  auto finish_row = [&](std::size_t i) {  // the per-method extras of the row just stored at nvalid_
    if (cfg_.method == EstimatorMethod::kPaper) m1_[nvalid_] = unit_vector(p1_[nvalid_]);  // eq 10 (the DE cost only)
    if (keep_pixels) {  // the bundle adjustment's measurements (its only reader)
      z0_[nvalid_] = Vec3<S>(uvL_t[i](0), uvL_t[i](1), uvR_t[i](0));
      z1_[nvalid_] = Vec3<S>(uvL_t1[i](0), uvL_t1[i](1), uvR_t1[i](0));
    }
    ++nvalid_;
  };
  for (std::size_t j = 0; j < stride && nvalid_ < budget; ++j) {  // stride <= kMaxLandmarks
    // (a advances by at least stride per step: count / stride steps at most, count <= kMaxLandmarks)
    for (std::size_t a = j; a < count && nvalid_ < budget;) {
      const std::size_t b = a + stride;
      // row a alone (lane 1 repeats it) at the end of the phase, or when the budget has room for
      // one row only (then b is visited next)
      const bool two = b < count && nvalid_ + 2 <= budget;
      Rows t;
      const lanes::M2<S> ok = triangulate_rows(a, two ? b : a, t);
      if (two && ok[0] && ok[1]) {
        store_pair_rows(t, a, b);
        finish_row(a);
        finish_row(b);
      } else {
        if (ok[0]) {
          store_lane(t, 0, a);
          finish_row(a);
        }
        if (two && ok[1] && nvalid_ < budget) {
          store_lane(t, 1, b);
          finish_row(b);
        }
      }
      a = two ? b + stride : b;
    }
  }
  // The metric reads four rows at a time: the rows up to the next multiple of four are zero (its
  // lanes past nvalid_ are masked; kMaxLandmarks is a multiple of four).
  for (std::size_t k = nvalid_; k < metric_rows(nvalid_) && k < cap::kMaxLandmarks; ++k) {
    for (int r = 0; r < 3; ++r) mp_.p0[r][k] = mp_.p1[r][k] = 0.0f;
    // and the covariances' padding rows (compute_weights reads four rows at a time): zero, which
    // is not positive definite, so their weight is W = 0 (past nvalid_: no reader) and their
    // metric factors, which the pass then clears, are 0
    for (int r = 0; r < 3; ++r) cov_.t0[r][k] = 0.0f;
    cov_.h0sq[k] = 0.0f;
    for (int j = 0; j < 6; ++j) cov_.c1[j][k] = 0.0f;
  }
}

// The rotated lateral term of Sigma0: A diag(0, 1/2, 1) A^T = a1 a1^T / 2 + a2 a2^T (a1, a2 the
// columns 1 and 2 of A), the same for every point (stereo_covariance.hpp, factored form).
template <typename S>
Mat3<S> MotionEstimator<S>::lateral_axes(const Mat3<S>& A) const {
  const Vec3<S> a1 = A.col(1), a2 = A.col(2);
  return Mat3<S>(S(0.5) * a1 * a1.transpose() + a2 * a2.transpose());
}

// compute_weights (the weights of every valid row, four rows per instruction in float) is in
// motion_estimator_weights.cpp, compiled without contraction into fused multiply-adds.

// Weighted Gauss-Newton system over the listed points. Parametrisation of a step:
// A <- exp(-[dtheta x]) A and r_c <- r_c + A^T du, so that e <- e - [q x] dtheta + du with
// q = A (p0 - r_c): J = [-[q x], I]. Only cheap 3x3 blocks are formed.
template <typename S>
struct MotionEstimator<S>::System {
  Mat6<double> H;  // in double for both builds: see accumulate()
  Vec6<S> g;
  S cost;
};

template <typename S>
typename MotionEstimator<S>::System MotionEstimator<S>::accumulate(const Model& m, const Weights& W,
                                                                   const std::uint32_t* idx, std::size_t n,
                                                                   const Vec3<S>& pivot) const {
  // The normal matrix is formed in double even in the float build: r_c couples to the rotation
  // as (range / target size)^2, so H's condition number (~1e8 at 20 m for the debris target)
  // exceeds float's precision, and a float H came out indefinite on good pairs (aarch64 and clang
  // float builds; MotionEstimator.FloatBuildAgreesWithDouble). Each term is PSD when formed in
  // double from the float q and W.
  // Two points per iteration, one per lane (math/lanes.hpp), as in profile_gauss_newton.
  typedef lanes::V2<S> V;
  typedef lanes::V2<double> VD;
  V Am[3][3], rc[3], pv[3];
  splat3(m.A, Am);
  for (int r = 0; r < 3; ++r) {
    rc[r] = lanes::splat(m.r_c(r));
    pv[r] = lanes::splat(pivot(r));
  }
  NormalSumsT<VD> h;
  V gt[3] = {}, gu[3] = {}, cost = {};
  for (std::size_t k = 0; k < n; k += 2) {  // n <= kMaxLandmarks
    const bool two = k + 1 < n;
    const std::uint32_t i0 = idx[k], i1 = two ? idx[k + 1] : i0;
    V w[6];
    load_weight_lanes<S>(W, i0, i1, w);
    if (!two)  // an odd count: the second lane repeats the first point with W = +0 (cleared, not multiplied: 0 * Inf)
      for (int j = 0; j < 6; ++j) w[j] = lanes::select<S>(lanes::M2<S>{-1, 0}, w[j]);
    const V d0 = V{p0_[i0](0), p0_[i1](0)} - rc[0], d1 = V{p0_[i0](1), p0_[i1](1)} - rc[1];
    const V d2 = V{p0_[i0](2), p0_[i1](2)} - rc[2];
    V q[3], e[3], y[3], l[3];
    for (int r = 0; r < 3; ++r) {
      q[r] = Am[r][0] * d0 + Am[r][1] * d1 + Am[r][2] * d2;
      e[r] = V{p1_[i0](r), p1_[i1](r)} - q[r];
      l[r] = q[r] - pv[r];  // lever about the pivot (see apply_step)
    }
    y[0] = w[0] * e[0] + w[1] * e[1] + w[2] * e[2];  // W e
    y[1] = w[1] * e[0] + w[3] * e[1] + w[4] * e[2];
    y[2] = w[2] * e[0] + w[4] * e[1] + w[5] * e[2];
    accumulate_lever<true>(lanes::to_double(w[0]), lanes::to_double(w[1]), lanes::to_double(w[2]),
                           lanes::to_double(w[3]), lanes::to_double(w[4]), lanes::to_double(w[5]),
                           lanes::to_double(l[0]), lanes::to_double(l[1]), lanes::to_double(l[2]), h);
    gt[0] += l[1] * y[2] - l[2] * y[1];  // J_theta^T W e
    gt[1] += l[2] * y[0] - l[0] * y[2];
    gt[2] += l[0] * y[1] - l[1] * y[0];
    for (int r = 0; r < 3; ++r) gu[r] += y[r];
    cost += e[0] * y[0] + e[1] * y[1] + e[2] * y[2];
  }
  System s;
  s.H = NormalSums(h).matrix();
  s.g << gt[0][0] + gt[0][1], gt[1][0] + gt[1][1], gt[2][0] + gt[2][1], gu[0][0] + gu[0][1], gu[1][0] + gu[1][1],
      gu[2][0] + gu[2][1];
  s.cost = cost[0] + cost[1];
  return s;
}

template <typename S>
S MotionEstimator<S>::cost_of(const Model& m, const Weights& W, const std::uint32_t* idx, std::size_t n) const {
  S cost = S(0);
  for (std::size_t k = 0; k < n; ++k) {  // n <= kMaxLandmarks
    const std::uint32_t i = idx[k];
    const Vec3<S> e = p1_[i] - m.A * (p0_[i] - m.r_c);
    const S w00 = S(W.w[0][i]), w01 = S(W.w[1][i]), w02 = S(W.w[2][i]), w11 = S(W.w[3][i]), w12 = S(W.w[4][i]),
            w22 = S(W.w[5][i]);
    const Vec3<S> y(w00 * e(0) + w01 * e(1) + w02 * e(2), w01 * e(0) + w11 * e(1) + w12 * e(2),
                    w02 * e(0) + w12 * e(1) + w22 * e(2));  // W e
    cost += e.dot(y);
  }
  return cost;
}

// Mean of the t + 1 points of the listed rows [m]: the pivot of a refinement step.
template <typename S>
Vec3<S> MotionEstimator<S>::centroid_t1(const std::uint32_t* idx, std::size_t n) const {
  Vec3<S> c = Vec3<S>::Zero();
  for (std::size_t k = 0; k < n; ++k) c += p1_[idx[k]];
  return n > 0 ? Vec3<S>(c / static_cast<S>(n)) : c;
}

namespace {

/// Cholesky factor L (lower, row-major plain array) of the symmetric positive-definite 6x6 matrix
/// H + lambda diag H, its lower triangle read from H (the only part the normal matrices' users
/// rely on); fixed size, plain arrays (Eigen's LDLT pivots through dynamic blocks: ~10x slower
/// here). False when a diagonal entry is not positive and finite, or a pivot is not positive
/// relative to its own diagonal entry: the test of the Jacobi-scaled matrix D H D (D =
/// diag(1/sqrt(H_ii)), unit diagonal), whose pivots are H's times D_jj^2. Rotation [rad] and
/// translation [m] columns differ by many orders of magnitude, so one scale for all pivots let
/// rounding through in float (the clang sanitizer build: kDegenerate on a good float pair).
/// Cholesky's rounding does not depend on a diagonal scaling (van der Sluis), so the factor is
/// formed on H itself: the scaled matrix, 60 multiplications and six square roots per call, is
/// not formed (docs/results.md section 4).
template <typename T>
bool factor6(const Mat6<T>& H, T lambda, T (&L)[6][6]) {
  T hd[6];
  for (int i = 0; i < 6; ++i) {
    hd[i] = H(i, i) + lambda * H(i, i);
    if (!(hd[i] > T(0)) || !is_finite(hd[i])) return false;
  }
#pragma GCC unroll 6
  for (int j = 0; j < 6; ++j) {
    T d = hd[j];
#pragma GCC unroll 6
    for (int k = 0; k < j; ++k) d -= L[j][k] * L[j][k];
    if (!(d > T(1e-13) * hd[j])) return false;
    const T ljj = std::sqrt(d);
    L[j][j] = ljj;
#pragma GCC unroll 6
    for (int i = j + 1; i < 6; ++i) {
      T v = H(i, j);
#pragma GCC unroll 6
      for (int k = 0; k < j; ++k) v -= L[i][k] * L[j][k];
      L[i][j] = v / ljj;
    }
  }
  return true;
}

/// Solve L L^T x = b in place (b in, x out) given the Cholesky factor.
template <typename S>
void cholesky6_solve(const S (&L)[6][6], S (&b)[6]) {
  S y[6];
#pragma GCC unroll 6
  for (int i = 0; i < 6; ++i) {
    S v = b[i];
#pragma GCC unroll 6
    for (int k = 0; k < i; ++k) v -= L[i][k] * y[k];
    y[i] = v / L[i][i];
  }
#pragma GCC unroll 6
  for (int i = 5; i >= 0; --i) {
    S v = y[i];
#pragma GCC unroll 6
    for (int k = i + 1; k < 6; ++k) v -= L[k][i] * b[k];
    b[i] = v / L[i][i];
  }
}

/// Solve (H + lambda diag H) delta = -g (Cholesky, any precision T).
template <typename T>
bool solve6_impl(const Mat6<T>& H, const Vec6<T>& g, T lambda, Vec6<T>& delta) {
  T L[6][6];
  if (!factor6(H, lambda, L)) return false;
  T x[6];
  for (int i = 0; i < 6; ++i) x[i] = g(i);
  cholesky6_solve(L, x);
  for (int i = 0; i < 6; ++i) delta(i) = -x[i];
  return all_finite(delta);
}

/// T H^-1 T^T for T = [[I, 0], [B, C]] (3x3 blocks) through the Cholesky factor H = L L^T: with
/// X = L^-1 T^T (six forward substitutions; T^T's first three columns are unit vectors, so their
/// substitutions start at the diagonal), T H^-1 T^T = X^T X -- exactly symmetric, and neither H^-1
/// nor a 6x6 product is formed (the covariance transform of estimate(); double).
bool transformed_inverse6(const Mat6<double>& H, const Mat3<double>& B, const Mat3<double>& C, Mat6<double>& out) {
  double L[6][6];
  if (!factor6(H, 0.0, L)) return false;
  double inv_diag[6];
  for (int i = 0; i < 6; ++i) inv_diag[i] = 1.0 / L[i][i];
  double X[6][6];  // X[i][c]: row i of L^-1 T^T, column c
#pragma GCC unroll 6
  for (int c = 0; c < 6; ++c) {
    // column c of T^T: e_c for c < 3; (row c - 3 of B, column c - 3 of C^T) for c >= 3
    double b[6];
    for (int i = 0; i < 3; ++i) {
      b[i] = c < 3 ? (i == c ? 1.0 : 0.0) : B(c - 3, i);
      b[3 + i] = c < 3 ? 0.0 : C(c - 3, i);
    }
    const int first = c < 3 ? c : 0;  // the rows above a unit vector's 1 are zero
#pragma GCC unroll 6
    for (int i = 0; i < 6; ++i) {
      if (i < first) {
        X[i][c] = 0.0;
        continue;
      }
      double v = b[i];
#pragma GCC unroll 6
      for (int k = first; k < i; ++k) v -= L[i][k] * X[k][c];
      X[i][c] = v * inv_diag[i];
    }
  }
#pragma GCC unroll 6
  for (int i = 0; i < 6; ++i) {
#pragma GCC unroll 6
    for (int j = 0; j <= i; ++j) {
      double v = 0.0;
#pragma GCC unroll 6
      for (int k = 0; k < 6; ++k) v += X[k][i] * X[k][j];
      out(i, j) = out(j, i) = v;
    }
  }
  return all_finite(out);
}

/// The 6x6 solves in double even in the float build: the normal matrix couples the rotation with
/// r_c as (range / target size)^2 (~4e3 at 20 m for the debris target), close to float's 2^-24
/// once accumulated over the inliers; float Cholesky then failed on good pairs (aarch64 with FMA,
/// clang on x86-64; MotionEstimator.FloatBuildAgreesWithDouble). 6x6 only: a few hundred double
/// operations per call.
template <typename S>
bool solve6(const Mat6<double>& H, const Vec6<S>& g, S lambda, Vec6<S>& delta) {
  Vec6<double> dd;
  if (!solve6_impl<double>(H, g.template cast<double>(), static_cast<double>(lambda), dd)) return false;
  delta = dd.cast<S>();
  return all_finite(delta);
}


/// Apply a step: sigma <- compose(sigma, dsigma), dsigma = tan(|dtheta|/4) dtheta/|dtheta| (the
/// MRP of exp(-[dtheta x])), and r_c <- r_c + A^T du.
template <typename S>
void apply_step(const Vec6<S>& d, const Mat3<S>& A, const Vec3<S>& pivot, Vec3<S>& sigma, Vec3<S>& r_c) {
  const Vec3<S> dth = d.template head<3>();
  const S a = dth.norm();
  const Vec3<S> ds = a > S(0) ? Vec3<S>(dth * (std::tan(a / S(4)) / a)) : Vec3<S>::Zero();
  sigma = mrp_compose_unchecked<S>(sigma, ds);
  const Mat3<S> R = dcm_from_mrp(ds);  // exp(-[dtheta x])
  r_c += A.transpose() * (pivot - R.transpose() * (pivot - d.template tail<3>()));
}

}  // namespace

// Gauss-Newton on sum_i e_i^T W_i e_i over the listed points with fixed weights. From a good
// start (a RANSAC hypothesis) it converges in two or three steps; it stops when a step is below
// 1 % of a standard deviation (delta^T H delta < 1e-4 sigma_px^2) and falls back to the previous
// iterate if a step ever increases the cost. H_out gets the normal matrix at the returned model.
// tol_sigma2 is the stop in units of sigma^2 (1e-4 = 1 % of a sigma; looser when a bundle
// adjustment follows, which converges the last fraction of a sigma itself).
template <typename S>
bool MotionEstimator<S>::gauss_newton(Model& m, const Weights& W, const std::uint32_t* idx, std::size_t n,
                                      std::uint32_t iters, Mat6<double>* H_out, S tol_sigma2) {
  if (n < 3) return false;
  const Vec3<S> pivot = centroid_t1(idx, n);
  const S tol = tol_sigma2 * cfg_.pixel_sigma_px * cfg_.pixel_sigma_px;
  Model cur = m;
  System sys = accumulate(cur, W, idx, n, pivot);
  Model prev = cur;
  Mat6<double> H_prev = sys.H;
  S cost_prev = sys.cost;
  for (std::uint32_t it = 0; it < iters; ++it) {
    Vec6<S> d;
    if (!solve6(sys.H, sys.g, S(0), d)) return false;
    prev = cur;
    H_prev = sys.H;
    cost_prev = sys.cost;
    Vec3<S> s2 = cur.sigma, r2 = cur.r_c;
    apply_step(d, cur.A, pivot, s2, r2);
    cur = make_model(s2, r2);
    const S step2 = static_cast<S>(d.template cast<double>().dot(sys.H * d.template cast<double>()));
    if (step2 < tol || it + 1 == iters) break;  // converged or out of steps: keep the step
    sys = accumulate(cur, W, idx, n, pivot);
    if (sys.cost > cost_prev) {  // diverging: back to the previous iterate
      cur = prev;
      sys.H = H_prev;
      break;
    }
  }
  m = cur;
  if (H_out) *H_out = sys.H;
  return all_finite(m.sigma) && all_finite(m.r_c);
}

// Gauss-Newton on the landmarks' profile cost sum_i e_i^T M_i(A)^-1 e_i, M_i(A) = A Sigma0_i A^T +
// Sigma1_i: the two-frame maximum likelihood with the landmarks eliminated (to first order in the
// pixel noise, the cost the bundle adjustment minimises). The weights are re-formed at every step,
// and the gradient carries their dependence on the rotation: with y = M^-1 e and z = A Sigma0 A^T y,
// d(e^T M^-1 e)/d dtheta = 2 (lever x y + z x y) (dM = S0 [dtheta x] - [dtheta x] S0). Without the
// second term the iteration converges to the fixed point of re-weighting, which is not the minimum:
// at 40 m its rotation error median was 1.3x the Cramer-Rao bound against 0.9x (docs/results.md §4).
// The normal matrix is the Gauss-Newton one (J^T M^-1 J). Each linearisation re-forms the weights
// of every row with compute_weights (float, four rows per instruction: cheaper per row than the
// inliers' weights formed one pair at a time in double, and it leaves the next round's inlier
// metric at the latest model too). W, a and lw (out) hold the weights of the last linearisation
// (one step before the result, or at the result when its last step was rejected; a point whose M
// is not positive definite gets W = 0). The last step is taken without a new linearisation, so
// its descent is not checked (docs/results.md section 4).
template <typename S>
bool MotionEstimator<S>::profile_gauss_newton(Model& m, Weights& W, MetricWeights& lw,
                                              bool weights_at_m, const std::uint32_t* idx, std::size_t n, std::uint32_t steps,
                                              Mat6<double>& H_out) {
  if (n < 3) return false;
  const Vec3<S> pivot = centroid_t1(idx, n);
  const S tol = S(1e-4) * cfg_.pixel_sigma_px * cfg_.pixel_sigma_px;
  const std::uint32_t lins = steps < 1 ? 1u : steps;
  // One pass over the points at the model `at` with the weights W, a (formed at `at`): the step's
  // normal matrix h, the gradient and the cost; the reported normal matrix f
  // (the fused lever) only when WithF. f is needed from one linearisation only, the one whose
  // H_out is returned, so the passes that cannot be that one skip it (two of the five 3x3 lever
  // products per point).
  struct Pass {
    NormalSums h, f;
    Vec3<S> gt = Vec3<S>::Zero(), gu = Vec3<S>::Zero();
    S cost = S(0);
  };
  auto point_pass = [&](auto with_f, const Model& at) {
    // Two points per iteration, one per lane (math/lanes.hpp).
    typedef lanes::V2<S> V;
    typedef lanes::V2<double> VD;
    V Am[3][3], Gm[3][3], rc[3], pv[3];
    splat3(at.A, Am);
    splat3(lateral_axes(at.A), Gm);
    for (int r = 0; r < 3; ++r) {
      rc[r] = lanes::splat(at.r_c(r));
      pv[r] = lanes::splat(pivot(r));
    }
    const V half = lanes::splat(S(0.5));
    NormalSumsT<VD> h, f;
    V gt[3] = {}, gu[3] = {}, cost = {};
    for (std::size_t k = 0; k < n; k += 2) {  // n <= kMaxLandmarks
      const bool two = k + 1 < n;
      const std::uint32_t i0 = idx[k], i1 = two ? idx[k + 1] : i0;
      V p0[3], p1[3], av[3], w[6];
      for (int r = 0; r < 3; ++r) {
        p0[r] = V{p0_[i0](r), p0_[i1](r)};
        p1[r] = V{p1_[i0](r), p1_[i1](r)};
        av[r] = V{S(W.a[r][i0]), S(W.a[r][i1])};
      }
      const V h0 = V{S(cov_.h0sq[i0]), S(cov_.h0sq[i1])};
      load_weight_lanes<S>(W, i0, i1, w);
      if (!two)  // an odd count: the second lane repeats the first point with W = +0 (cleared, not multiplied: 0 * Inf)
        for (int j = 0; j < 6; ++j) w[j] = lanes::select<S>(lanes::M2<S>{-1, 0}, w[j]);
      V q[3], e[3], y[3], s0y[3], l[3];
      const V d0 = p0[0] - rc[0], d1 = p0[1] - rc[1], d2 = p0[2] - rc[2];
      for (int r = 0; r < 3; ++r) {
        q[r] = Am[r][0] * d0 + Am[r][1] * d1 + Am[r][2] * d2;
        e[r] = p1[r] - q[r];
      }
      y[0] = w[0] * e[0] + w[1] * e[1] + w[2] * e[2];
      y[1] = w[1] * e[0] + w[3] * e[1] + w[4] * e[2];
      y[2] = w[2] * e[0] + w[4] * e[1] + w[5] * e[2];
      // A Sigma0 A^T y = h0sq G y + a (a . y) / 2
      // (a . y / 2: the halving is exact, so this is bit for bit (a / 2) (a . y))
      const V hay = half * (av[0] * y[0] + av[1] * y[1] + av[2] * y[2]);
      for (int r = 0; r < 3; ++r) s0y[r] = h0 * (Gm[r][0] * y[0] + Gm[r][1] * y[1] + Gm[r][2] * y[2]) + av[r] * hay;
      // The gradient's lever is at the fused landmark, A (P* - r_c) - pivot with P* = p0 + Sigma0 A^T y
      // the two frames' best estimate of the landmark given the motion (so q + S0 y - pivot). The
      // step's normal matrix keeps the lever of p0: with the fused lever in the step too, the steps
      // at 80 m ran down the bas-relief valley to estimates whose curvature gave rotation sigmas of
      // 0.1-0.4 rad (kDegenerate on 6 of 50 good pairs). The reported H_out has the fused lever.
      for (int r = 0; r < 3; ++r) l[r] = q[r] - pv[r];
      const VD w0 = lanes::to_double(w[0]), w1 = lanes::to_double(w[1]), w2 = lanes::to_double(w[2]);
      const VD w3 = lanes::to_double(w[3]), w4 = lanes::to_double(w[4]), w5 = lanes::to_double(w[5]);
      accumulate_lever<true>(w0, w1, w2, w3, w4, w5, lanes::to_double(l[0]), lanes::to_double(l[1]),
                             lanes::to_double(l[2]), h);
      const V lf0 = l[0] + s0y[0], lf1 = l[1] + s0y[1], lf2 = l[2] + s0y[2];
      if constexpr (decltype(with_f)::value)  // the W block is h's: copied after the loop
        accumulate_lever<false>(w0, w1, w2, w3, w4, w5, lanes::to_double(lf0), lanes::to_double(lf1),
                                lanes::to_double(lf2), f);
      gt[0] += lf1 * y[2] - lf2 * y[1];
      gt[1] += lf2 * y[0] - lf0 * y[2];
      gt[2] += lf0 * y[1] - lf1 * y[0];
      for (int r = 0; r < 3; ++r) gu[r] += y[r];
      cost += e[0] * y[0] + e[1] * y[1] + e[2] * y[2];
    }
    Pass r;
    r.h = NormalSums(h);
    r.f = NormalSums(f);
    for (int j = 0; j < 6; ++j) r.f.uu[j] = r.h.uu[j];
    r.gt = Vec3<S>(gt[0][0] + gt[0][1], gt[1][0] + gt[1][1], gt[2][0] + gt[2][1]);
    r.gu = Vec3<S>(gu[0][0] + gu[0][1], gu[1][0] + gu[1][1], gu[2][0] + gu[2][1]);
    r.cost = cost[0] + cost[1];
    return r;
  };
  // The reported normal matrix of a linearisation at `at` whose pass skipped it (the same
  // operations on the same weights: bit for bit, unless the weights are formed here).
  auto fused_normal = [&](const Model& at, bool reform) {
    if (reform) compute_weights(at.A, W, lw);
    return point_pass(std::true_type{}, at).f.matrix();
  };
  S cost_prev = S(3.0e38);
  Model prev = m;
  for (std::uint32_t it = 0; it < lins; ++it) {  // one linearisation per step (steps <= kMaxRefineIterations)
    const bool fresh = it == 0 && weights_at_m;  // the caller's W and a are at m: no re-forming
    const bool last = it + 1 == lins;
    // (two instances: with or without the reported matrix f)
    if (!fresh) compute_weights(m.A, W, lw);  // the weights at m (every row: the next round's metric too)
    const Pass p = last ? point_pass(std::true_type{}, m) : point_pass(std::false_type{}, m);
    const S cost = p.cost;
    if (it > 0 && cost > cost_prev) {  // the last step did not descend: back to the previous iterate
      m = prev;
      // H_out of that iterate, at its weights: this pass re-formed W and a at the rejected model,
      // so they are re-formed at the returned one (and left there for the caller). The same values
      // as that iterate's pass, except when it used the caller's weights formed at another
      // rotation (round 0's prior weights, within 2e-4 rad of it).
      H_out = fused_normal(prev, true);
      return all_finite(m.sigma) && all_finite(m.r_c);
    }
    const Mat6<double> H = p.h.matrix();
    Vec6<S> g;
    g << p.gt, p.gu;
    Vec6<S> d;
    if (!solve6(H, g, S(0), d)) return false;
    if (last) H_out = p.f.matrix();
    prev = m;
    cost_prev = cost;
    Vec3<S> s2 = m.sigma, r2 = m.r_c;
    apply_step(d, m.A, pivot, s2, r2);
    m = make_model(s2, r2);
    const S step2 = static_cast<S>(d.template cast<double>().dot(H * d.template cast<double>()));
    if (step2 < tol) {  // converged
      if (!last) H_out = fused_normal(prev, false);  // W and a are still this linearisation's
      break;
    }
  }
  // The last step is kept without a new linearisation: H_out is the normal matrix one step (a
  // fraction of a sigma once converged) before the result.
  return all_finite(m.sigma) && all_finite(m.r_c);
}

namespace {

/// Stereo projection pi(X) = (cx + f y/x, cy + f z/x, cx + f (y - B)/x) [px] (DESIGN.md section 3)
/// with its Jacobian in factored form: D = fx [[-a, 1, 0], [-b, 0, 1],
/// [-c, 1, 0]], fx = f/x, a = y/x, b = z/x, c = (y - B)/x, so that D^T D and D^T r cost a handful
/// of operations instead of 3x3 products; false when the point is not in front of the cameras.
template <typename S>
struct StereoLin {
  Vec3<S> z;  //!< [px] pi(X)
  S fx, a, b, c;
};

template <typename S>
bool project_lin(const StereoCamera<S>& cam, const Vec3<S>& X, StereoLin<S>& l) {
  if (!(X(0) > S(0))) return false;
  const S ix = S(1) / X(0);
  l.fx = cam.focal_px * ix;
  l.a = X(1) * ix;
  l.b = X(2) * ix;
  l.c = (X(1) - cam.baseline_m) * ix;
  l.z << cam.cx_px + cam.focal_px * l.a, cam.cy_px + cam.focal_px * l.b, cam.cx_px + cam.focal_px * l.c;
  return true;
}

/// D^T D for the factored Jacobian (symmetric 3x3, in double).
template <typename S>
Mat3<double> stereo_dtd(const StereoLin<S>& l) {
  const double f2 = static_cast<double>(l.fx) * static_cast<double>(l.fx);
  const double a = l.a, b = l.b, c = l.c;
  Mat3<double> M;
  M << f2 * (a * a + b * b + c * c), -f2 * (a + c), -f2 * b,
       -f2 * (a + c), 2.0 * f2, 0.0,
       -f2 * b, 0.0, f2;
  return M;
}

/// D^T r for the factored Jacobian (in double).
template <typename S>
Vec3<double> stereo_dtr(const StereoLin<S>& l, const Vec3<S>& r) {
  const double fx = l.fx;
  return Vec3<double>(-fx * (l.a * r(0) + l.b * r(1) + l.c * r(2)), fx * (r(0) + r(2)), fx * r(1));
}

}  // namespace

// Two-frame bundle adjustment over the listed inliers: unknowns the motion (dtheta, du as in
// accumulate()) and every landmark P_i at t; residuals the six pixels (u_L, v_L, u_R) at t and
// t + 1, i.i.d. unit noise -- exactly the model of the Cramer-Rao bound (DESIGN.md section 6).
// Each landmark's 3x3 block is eliminated (Schur complement). With D0, D1 the projection
// Jacobians at t and t + 1, M = D1^T D1 and J = [[q x]; I] (6x3), the landmark's terms are
//   G = -D1 J^T,  W = -J M A,  U = D0^T D0 + A^T M A,
// so its Schur term G^T G - W U^-1 W^T = J K J^T with the 3x3 K = M - M A U^-1 A^T M (the
// information of the motion residual once the landmark is eliminated), and its reduced gradient
// is -J h with h = D1^T r1 - M A U^-1 g_P, g_P = D0^T r0 + A^T D1^T r1: one iteration is a few
// 3x3 products per landmark, the same structure as the weighted system of accumulate().
// Levenberg-Marquardt damping on the reduced 6x6 system (re-solved at the same linearisation when
// a trial step fails); at most min(bundle_iterations, max_linearisations) steps, stopping once a step is below 10 % of a
// standard deviation. H_out gets the reduced normal matrix of the last linearisation (the
// motion's Fisher information times sigma_px^2; the step after it is within a fraction of a sigma).
template <typename S>
bool MotionEstimator<S>::bundle_adjust(Model& m, const std::uint32_t* idx, std::size_t n,
                                       std::uint32_t max_linearisations, Mat6<double>& H_out) {
  if (n < 3) return false;
  const Vec3<S> pivot = centroid_t1(idx, n);
  for (std::size_t k = 0; k < n; ++k) ba_p_[k] = p0_[idx[k]];
  constexpr int kMaxDampingTries = 3;  // trial steps per linearisation
  const S tol = S(1e-2) * cfg_.pixel_sigma_px * cfg_.pixel_sigma_px;
  const std::uint32_t steps = cfg_.bundle_iterations;
  const std::uint32_t cap_steps = steps < max_linearisations ? steps : max_linearisations;
  const std::uint32_t linearisations = cap_steps < 1 ? 1u : cap_steps;
  S lambda = S(1e-6);
  bool have_h = false;
  for (std::uint32_t it = 0; it < linearisations; ++it) {
    // Linearise at (m, P): reduced system H dm = -b, formed in double in both builds (the Schur
    // term is a difference of two large PSD terms; see accumulate() on the float build).
    const Mat3<double> Ad = m.A.template cast<double>();
    Mat3<double> Htt = Mat3<double>::Zero(), Htu = Mat3<double>::Zero(), Huu = Mat3<double>::Zero();
    Vec3<double> bt = Vec3<double>::Zero(), bu = Vec3<double>::Zero();
    S cost = S(0);
    for (std::size_t k = 0; k < n; ++k) {
      const std::uint32_t i = idx[k];
      const Vec3<S> q = m.A * (ba_p_[k] - m.r_c);
      StereoLin<S> l0, l1;
      if (!project_lin(cam_, ba_p_[k], l0) || !project_lin(cam_, q, l1)) return false;
      const Vec3<S> r0 = l0.z - z0_[i], r1 = l1.z - z1_[i];
      cost += r0.squaredNorm() + r1.squaredNorm();
      const Mat3<double> M = stereo_dtd(l1);
      const Mat3<double> AtM = Ad.transpose() * M;  // (M A)^T
      const Mat3<double> U = stereo_dtd(l0) + AtM * Ad;
      Mat3<double> Ui;
      if (!inverse_spd3(U, Ui)) return false;
      const Mat3<double> MAUi = AtM.transpose() * Ui;
      const Mat3<double> K = M - MAUi * AtM;
      const Vec3<double> D1r1 = stereo_dtr(l1, r1);
      const Vec3<double> gp = stereo_dtr(l0, r0) + Ad.transpose() * D1r1;
      const Vec3<double> h = D1r1 - MAUi * gp;
      const Vec3<double> qd = Vec3<S>(q - pivot).template cast<double>();  // lever (apply_step)
      const Mat3<double> Q = skew(qd);
      const Mat3<double> QK = Q * K;
      Htt.noalias() -= QK * Q;  // J K J^T, top-left: -[q x] K [q x]
      Htu += QK;
      Huu += K;
      bt -= qd.cross(h);
      bu -= h;
      ba_uinv_[k] = Ui.template cast<S>();
      ba_atm_[k] = AtM.template cast<S>();
      ba_gp_[k] = gp.template cast<S>();
      ba_q_[k] = q - pivot;
    }
    const Mat6<double> H = assemble_normal(Htt, Htu, Huu);
    H_out = H;
    have_h = true;
    if (cfg_.bundle_iterations == 0) break;
    Vec6<S> b;
    b << bt.template cast<S>(), bu.template cast<S>();
    // Back-substitution for the landmarks, dP = -U^-1 (g_P + W^T d) with W^T d = -A^T M (du - q x
    // dtheta), and a trial step; accepted only if the cost drops, else more damping.
    bool accepted = false;
    Vec6<S> d = Vec6<S>::Zero();
    for (int tr = 0; tr < kMaxDampingTries && !accepted; ++tr) {
      if (!solve6(H, b, lambda, d)) return true;  // keep the current (already consistent) estimate
      Vec3<S> s2 = m.sigma, rc2 = m.r_c;
      apply_step(d, m.A, pivot, s2, rc2);
      const Model m2 = make_model(s2, rc2);
      const Vec3<S> dth = d.template head<3>(), du = d.template tail<3>();
      S c2 = S(0);
      bool in_front = true;
      for (std::size_t k = 0; k < n && in_front; ++k) {
        const Vec3<S> P2 = ba_p_[k] - ba_uinv_[k] * (ba_gp_[k] - ba_atm_[k] * (du - ba_q_[k].cross(dth)));
        StereoLin<S> l0, l1;
        in_front = project_lin(cam_, P2, l0) && project_lin(cam_, Vec3<S>(m2.A * (P2 - m2.r_c)), l1);
        if (in_front) c2 += (l0.z - z0_[idx[k]]).squaredNorm() + (l1.z - z1_[idx[k]]).squaredNorm();
      }
      if (!in_front || !(c2 < cost)) {
        lambda = lambda < S(1e-3) ? S(1e-3) : lambda * S(10);
        continue;
      }
      accepted = true;
      for (std::size_t k = 0; k < n; ++k)
        ba_p_[k] -= ba_uinv_[k] * (ba_gp_[k] - ba_atm_[k] * (du - ba_q_[k].cross(dth)));
      m = m2;
      lambda = lambda * S(0.1) > S(1e-9) ? lambda * S(0.1) : S(1e-9);
    }
    if (!accepted) break;  // no descent at this linearisation: converged to round-off
    if (static_cast<S>(d.template cast<double>().dot(H * d.template cast<double>())) < tol) break;
  }
  return have_h && all_finite(m.sigma) && all_finite(m.r_c);
}

namespace {

/// The triangle a b c spans a plane: |n| > 1e-6 |u| |v| with u = b - a, v = c - a, n = u x v (not
/// collinear, not coincident), in squares (no square root); uu and n out for the triad's frame.
template <typename S>
bool spans_plane(const Vec3<S>& a, const Vec3<S>& b, const Vec3<S>& c, S& uu, Vec3<S>& n) {
  const Vec3<S> u = b - a, v = c - a;
  n = u.cross(v);
  uu = u.squaredNorm();
  return uu > S(0) && n.squaredNorm() > S(1e-12) * uu * v.squaredNorm();
}

/// Closed-form rigid motion from three points (Horn 1987, the triad method): orthonormal frames
/// built on the triangles a0 b0 c0 and a1 b1 c1 give R = T1 T0^T, t = centroid1 - R centroid0.
/// False for (nearly) collinear or coincident points.
template <typename S>
bool triad_motion(const Vec3<S>& a0, const Vec3<S>& b0, const Vec3<S>& c0, const Vec3<S>& a1,
                  const Vec3<S>& b1, const Vec3<S>& c1, Mat3<S>& R, Vec3<S>& t) {
  auto frame = [](const Vec3<S>& a, const Vec3<S>& b, const Vec3<S>& c, Mat3<S>& T) {
    S uu;
    Vec3<S> n;
    if (!spans_plane(a, b, c, uu, n)) return false;
    const Vec3<S> u = b - a;
    const S nn = n.squaredNorm();
    const Vec3<S> e1 = u * (S(1) / std::sqrt(uu)), e3 = n * (S(1) / std::sqrt(nn));
    T.col(0) = e1;
    T.col(1) = e3.cross(e1);
    T.col(2) = e3;
    return true;
  };
  Mat3<S> T0, T1;
  if (!frame(a0, b0, c0, T0) || !frame(a1, b1, c1, T1)) return false;
  R = T1 * T0.transpose();
  t = (a1 + b1 + c1) / S(3) - R * ((a0 + b0 + c0) / S(3));
  return all_finite(R) && all_finite(t);
}

}  // namespace

// Rigidity pre-test of a sample (a rigid motion keeps distances; the consistency test of stereo
// visual odometry, Howard 2008): for every pair of sampled points the squared distance at t + 1
// must agree with the one at t within k standard deviations of their difference, k =
// inlier_threshold_px / pixel_sigma_px (the inlier test's own number of sigmas). A sample holding
// a wrong stereo match (a depth error of 10-50 %) or a wrong temporal match fails it at ~100
// operations per pair, before the hypothesis is fitted and scored; an all-inlier sample passes
// it except at a k-sigma event per pair. Fast method only (the paper method fits every sample).
template <typename S>
bool MotionEstimator<S>::rigid_sample(const std::uint32_t* sample, std::size_t n_sample) const {
  const S sigma2 = cfg_.pixel_sigma_px * cfg_.pixel_sigma_px;
  const S k = cfg_.inlier_threshold_px / cfg_.pixel_sigma_px;
  for (std::size_t x = 0; x < n_sample; ++x) {      // n_sample <= kMaxSampleSize
    for (std::size_t y = x + 1; y < n_sample; ++y) {  // n_sample <= kMaxSampleSize
      const std::uint32_t a = sample[x], b = sample[y];
      // the pair's moments at t (lane 0) and at t + 1 (lane 1) in one pass (math/lanes.hpp)
      typedef lanes::V2<S> V;
      const V pa[3] = {V{p0_[a](0), p1_[a](0)}, V{p0_[a](1), p1_[a](1)}, V{p0_[a](2), p1_[a](2)}};
      const V pb[3] = {V{p0_[b](0), p1_[b](0)}, V{p0_[b](1), p1_[b](1)}, V{p0_[b](2), p1_[b](2)}};
      const V ta[3] = {V{S(cov_.t0[0][a]), t1_[a](0)}, V{S(cov_.t0[1][a]), t1_[a](1)}, V{S(cov_.t0[2][a]), t1_[a](2)}};
      const V tb[3] = {V{S(cov_.t0[0][b]), t1_[b](0)}, V{S(cov_.t0[1][b]), t1_[b](1)}, V{S(cov_.t0[2][b]), t1_[b](2)}};
      const Distance2Moments<V> m = distance2_moments_of<S, V>(pa, pb, ta, tb, V{S(cov_.h0sq[a]), h1sq_[a]},
                                                               V{S(cov_.h0sq[b]), h1sq_[b]}, lanes::splat(sigma2));
      if (!distances_agree(m.d2[0], m.var[0], m.d2[1], m.var[1], k)) return false;
    }
  }
  return true;
}

// Fast hypothesis: one weighted Gauss-Newton step over the whole sample from the prior or, when
// the prior neither holds half the rows nor agrees with the sample (see below), from the better
// of (the closed-form triad motion of the first three sampled points, the prior). The closed form
// alone inherits the depth noise (0.44 m at 80 m on a 0.6 m target); the weighted step moves it
// to what the sample's lateral (well-measured) coordinates say.
template <typename S>
bool MotionEstimator<S>::hypothesis_fast(const std::uint32_t* sample, std::size_t n, const Model& prior, Model& out,
                                         bool& inconsistent) {
  inconsistent = false;
  Model start = prior;
  // A sample whose first three points are coincident or collinear gives no triad (the rotation
  // about their line is free): no hypothesis, as RANSAC implementations check a subset before
  // fitting it. (Fitting it from the prior gave a step from a singular system that round-off let
  // through: 256 copies of one row then ran all 500 iterations, each scoring every row.)
  // A sample inside the prior's consensus (each row an inlier of the prior's metric, d2_prior_
  // from its score) starts from the prior without a triad: the prior already agrees with the
  // sample within the noise, where the triad inherits the depth noise (0.1-0.4 rad at 20 m, see
  // below), so the triad's own cost is not formed to choose between them. So does every sample
  // while the prior's consensus holds half the valid rows (prior_holds_): measured on the
  // driver's 100 pairs with the last estimate as the prior, the hypotheses fitted from the triad
  // then gave a new best 5 times in 450 scored at 20-80 m (against 62 in 160 at 20 m from a zero
  // prior, whose consensus is empty), and the sample-consistency test judges a step from the prior.
  const float thr2 = static_cast<float>(cfg_.inlier_threshold_px * cfg_.inlier_threshold_px);
  bool inside = true;
  for (std::size_t k = 0; k < n; ++k) inside = inside && d2_prior_[sample[k]] < thr2;  // n <= kMaxSampleSize
  bool from_prior = true;
  if (inside || prior_holds_) {
    S uu;
    Vec3<S> nrm;
    if (!spans_plane(p0_[sample[0]], p0_[sample[1]], p0_[sample[2]], uu, nrm) ||
        !spans_plane(p1_[sample[0]], p1_[sample[1]], p1_[sample[2]], uu, nrm))
      return false;
  } else {
    Mat3<S> R;
    Vec3<S> t;
    if (!triad_motion(p0_[sample[0]], p0_[sample[1]], p0_[sample[2]], p1_[sample[0]], p1_[sample[1]],
                      p1_[sample[2]], R, t))
      return false;
    Model tri;  // (A is the triad's own rotation: no round trip through the MRP; its MRP only if used)
    tri.A = R;
    tri.sigma.setZero();
    tri.r_c = -R.transpose() * t;
    // the sample's cost under the prior: its rows' d^2 from the prior's score (float metric)
    S cost_prior = S(0);
    for (std::size_t k = 0; k < n; ++k) cost_prior += static_cast<S>(d2_prior_[sample[k]]);  // n <= kMaxSampleSize
    from_prior = !(cost_of(tri, w_prior_, sample, n) < cost_prior);
    if (!from_prior) {
      start = tri;
      start.sigma = mrp_short(mrp_from_dcm(R));
    }
  }
  const Vec3<S> pivot = centroid_t1(sample, n);
  const System sys = accumulate(start, w_prior_, sample, n, pivot);
  Vec6<S> d;
  if (!solve6(sys.H, sys.g, S(1e-9), d)) return false;
  // The sample's own consistency: its weighted cost after the step, as Gauss-Newton predicts it
  // (c + g^T d, d = -H^-1 g: free once the step is solved). n points give 3 n residuals for the
  // 6 motion parameters, so an all-inlier sample's cost at its fit is chi-square with 3 n - 6
  // degrees of freedom -- 3 for n = 3, the law of one inlier's d^2 -- while a sample holding a
  // wrong match that the rigidity pre-test let through (a temporal swap at long range, where the
  // depth noise hides it in the distances) cannot be fitted. Such a sample is not scored.
  // Only a step from the prior is judged: one step from the triad is not a fit at 20 m, where
  // the triad's rotation inherits the depth noise (measured at 20 m with zero motion as the
  // prior: 19 of 168 all-inlier samples over 100 pairs predicted 4-200 thr^2 after steps of
  // 0.1-0.4 rad, all from the triad; none from the prior, at 20 or 80 m, with either prior).
  const S by_thr = S(kSampleCostThr2) * cfg_.inlier_threshold_px * cfg_.inlier_threshold_px;
  const S by_sigma = S(kSampleCostSigma2) * cfg_.pixel_sigma_px * cfg_.pixel_sigma_px;
  const S bound = S(n - 2) * (by_thr > by_sigma ? by_thr : by_sigma);
  if (from_prior && !(sys.cost + sys.g.dot(d) <= bound)) {
    inconsistent = true;
    return false;
  }
  Vec3<S> sigma = start.sigma, r_c = start.r_c;
  apply_step(d, start.A, pivot, sigma, r_c);
  out = make_model(sigma, r_c);
  return all_finite(out.sigma) && all_finite(out.r_c);
}

namespace {

/// The paper method's search space: x = [sigma (3), d (3)], d the displacement of the centroid
/// c of the points in use, so that r_c = c - A^T (c + d). Rotation and translation decouple in
/// this form (r_c itself trades 80 m x rotation), which keeps the DE box small. L is unchanged.
template <typename S>
Vec3<S> rc_from_displacement(const Mat3<S>& A, const Vec3<S>& c, const Vec3<S>& d) {
  return c - A.transpose() * (c + d);
}

}  // namespace

// DE minimising L (eq 13) over the listed points within a box around `centre` (box half-widths
// de_box_* times box_scale), seeded with the centre itself.
template <typename S>
bool MotionEstimator<S>::de_fit(const std::uint32_t* idx, std::size_t n, const Model& centre, S box_scale,
                                std::uint32_t generations, Model& out) {
  Vec3<S> c = Vec3<S>::Zero();
  for (std::size_t k = 0; k < n; ++k) c += p0_[idx[k]];
  c /= S(n);
  const Vec3<S> d0 = centre.A * (c - centre.r_c) - c;
  S lo[6], hi[6], seed[6];
  const S bs = std::tan(cfg_.de_box_rotation_rad * box_scale / S(4));
  const S bt = cfg_.de_box_translation_m * box_scale;
  for (int j = 0; j < 3; ++j) {
    lo[j] = centre.sigma(j) - bs;
    hi[j] = centre.sigma(j) + bs;
    lo[3 + j] = d0(j) - bt;
    hi[3 + j] = d0(j) + bt;
    seed[j] = centre.sigma(j);
    seed[3 + j] = d0(j);
  }
  const Vec3<S>* P0 = p0_;
  const Vec3<S>* M1 = m1_;
  auto cost = [&](const S* x) {
    const Vec3<S> s(x[0], x[1], x[2]);
    const Mat3<S> A = dcm_from_mrp(s);
    const Vec3<S> rc = rc_from_displacement(A, c, Vec3<S>(x[3], x[4], x[5]));
    S sum = S(0);
    for (std::size_t k = 0; k < n; ++k) {
      const Vec3<S> d = P0[idx[k]] - rc;
      sum += (M1[idx[k]] - A * (d / d.norm())).squaredNorm();  // eq 11 against eq 10
    }
    return sum / S(n);  // eq 13
  };
  DeConfig<S> dc = cfg_.de;
  dc.generations = generations;
  DeResult<S> res;
  if (!ok(differential_evolution(dc, 6, lo, hi, seed, rng_, cost, de_ws_, res))) return false;
  const Vec3<S> s(res.x[0], res.x[1], res.x[2]);
  out = make_model(s, rc_from_displacement(dcm_from_mrp(s), c, Vec3<S>(res.x[3], res.x[4], res.x[5])));
  return all_finite(out.r_c);
}

// Paper hypothesis (section 3, steps 3a-3c): DE on the sample within the box around the prior.
template <typename S>
bool MotionEstimator<S>::hypothesis_paper(const std::uint32_t* sample, std::size_t n, const Model& prior, Model& out) {
  return de_fit(sample, n, prior, S(1), cfg_.de.generations, out);
}

// MSAC score with the prior weights: sum_i min(d_i^2, thr^2); counts d_i < thr. Stops early
// (returns a value >= bail_out) once the partial sum can no longer beat the best so far. The
// metric runs four rows at a time in float (metric4, MetricWeights; the sum in float too, block
// by block): it decides inlier or outlier and ranks hypotheses, while every fit stays in S.
// list (optional): the indices of the counted points, complete unless the score bailed out.
template <typename S>
S MotionEstimator<S>::score(const Model& m, S bail_out, std::uint32_t& inliers, std::uint32_t* list) const {
  if (cfg_.method == EstimatorMethod::kPaper) return score_double(m, w_prior_, bail_out, inliers, list);
  return list ? score_impl<true>(m, bail_out, inliers, list) : score_impl<false>(m, bail_out, inliers, nullptr);
}

// The prior's score (no bail-out), keeping every row's d^2 under the prior in d2_prior_ for the
// fast hypotheses' choice of start (hypothesis_fast).
template <typename S>
S MotionEstimator<S>::score_prior(const Model& prior, std::uint32_t& inliers) {
  if (cfg_.method == EstimatorMethod::kPaper) return score_double(prior, w_prior_, S(3.0e38), inliers, nullptr);
  return score_impl<false, true>(prior, S(3.0e38), inliers, nullptr, d2_prior_);
}

template <typename S>
template <bool kList, bool kKeep>
S MotionEstimator<S>::score_impl(const Model& m, S bail_out, std::uint32_t& inliers, std::uint32_t* list,
                                 float* keep) const {
  typedef lanes::F4 F;
  const float thr2s = static_cast<float>(cfg_.inlier_threshold_px * cfg_.inlier_threshold_px);
  const F thr2 = lanes::splat4(thr2s);
  F Am[3][3], Arc[3];
  metric_model(m.A, m.r_c, Am, Arc);
  float sum = 0.0f;
  std::uint32_t n = 0;
  for (std::size_t k = 0; k < nvalid_; k += 4) {  // nvalid_ <= kMaxLandmarks
    const F d2 = metric4(Am, Arc, mp_.p0, mp_.p1, lw_prior_.l, k);
    if constexpr (kKeep) __builtin_memcpy(keep + k, &d2, sizeof d2);  // k + 4 <= kMaxLandmarks
    lanes::M4 in = d2 < thr2;  // false for NaN (a W that is not positive definite)
    F part = lanes::blend4(in, d2, thr2);
    if (nvalid_ - k < 4) {  // the last rows: lanes past nvalid_ count nothing
      const lanes::M4 live = lanes::first_lanes4(nvalid_ - k);
      in &= live;
      part = (F)((lanes::M4)part & live);
    }
    unsigned bits = lanes::bits4(in);
    if constexpr (kList) {
      for (int j = 0; j < 4 && bits != 0u; ++j) {  // the counted rows in order
        const unsigned b = static_cast<unsigned>(__builtin_ctz(bits));
        list[n++] = static_cast<std::uint32_t>(k + b);
        bits &= bits - 1u;
      }
    } else {
      n += (bits & 1u) + ((bits >> 1) & 1u) + ((bits >> 2) & 1u) + (bits >> 3);
    }
    sum += lanes::sum4(part);
    if (static_cast<S>(sum) >= bail_out) break;
  }
  inliers = n;
  return static_cast<S>(sum);
}

// The paper method's metric: d^2 = e^T W e in S, two rows per instruction (residual2_lanes), the
// sum formed row by row. Its RANSAC runs each sample's DE from a box around the prior, and with
// the estimator's last estimate as the prior a sequence of pairs is chaotic: measured with the
// float metric, the bench driver's chain of 100 pairs at 20 m took another path at its second
// pair and cost 6.7 M instructions per pair instead of 3.2 M (identical results with zero motion
// as the prior; docs/results.md section 4). Kept in S so that paper-4M's figures stand as measured.
template <typename S>
S MotionEstimator<S>::score_double(const Model& m, const Weights& W, S bail_out, std::uint32_t& inliers,
                                   std::uint32_t* list) const {
  const S thr2 = cfg_.inlier_threshold_px * cfg_.inlier_threshold_px;
  S sum = S(0);
  inliers = 0;
  lanes::V2<S> Am[3][3], Arc[3];
  splat3(m.A, Am);
  const Vec3<S> arc = m.A * m.r_c;
  for (int r = 0; r < 3; ++r) Arc[r] = lanes::splat(arc(r));
  for (std::size_t k = 0; k < nvalid_; k += 2) {  // nvalid_ <= kMaxLandmarks
    const bool two = k + 1 < nvalid_;
    const std::size_t k1 = two ? k + 1 : k;
    lanes::V2<S> w[6];
    load_weight_lanes<S>(W, k, k1, w);
    const lanes::V2<S> d2 = residual2_lanes(Am, Arc, p0_[k], p0_[k1], p1_[k], p1_[k1], w);
    for (int ln = 0; ln < 2; ++ln) {
      if (ln == 1 && !two) break;  // an odd count: the second lane repeats the first point
      if (d2[ln] < thr2) {
        sum += d2[ln];
        if (list) list[inliers] = static_cast<std::uint32_t>(k + ln);
        ++inliers;
      } else {
        sum += thr2;
      }
    }
    if (sum >= bail_out) return sum;
  }
  return sum;
}

// Indices of the points with d_i < threshold under the weights whose metric factors are lw
// (the float metric of score()); returns their number.
template <typename S>
std::size_t MotionEstimator<S>::inlier_list(const Model& m, const MetricWeights& lw, std::uint32_t* idx) const {
  if (cfg_.method == EstimatorMethod::kPaper) {  // the metric in S (score_double)
    std::uint32_t n = 0;
    score_double(m, w_exact_, S(3.0e38), n, idx);
    return n;
  }
  typedef lanes::F4 F;
  const F thr2 = lanes::splat4(static_cast<float>(cfg_.inlier_threshold_px * cfg_.inlier_threshold_px));
  F Am[3][3], Arc[3];
  metric_model(m.A, m.r_c, Am, Arc);
  std::size_t n = 0;
  for (std::size_t k = 0; k < nvalid_; k += 4) {  // nvalid_ <= kMaxLandmarks
    lanes::M4 in = metric4(Am, Arc, mp_.p0, mp_.p1, lw.l, k) < thr2;
    if (nvalid_ - k < 4) in &= lanes::first_lanes4(nvalid_ - k);
    unsigned bits = lanes::bits4(in);
    for (int j = 0; j < 4 && bits != 0u; ++j) {  // in row order
      idx[n++] = static_cast<std::uint32_t>(k + static_cast<unsigned>(__builtin_ctz(bits)));
      bits &= bits - 1u;
    }
  }
  return n;
}

// The report's sums over the listed points, two per iteration (math/lanes.hpp): L of eq 13
// (sum_i |m_i(M2) - m_i(M1 | x)|^2, eqs 10-11: measure_model.hpp unit_vector_residual2), the
// weighted residual sum e^T W e with the weights w_exact_, the sum of the t + 1 points and of
// their covariances.
template <typename S>
typename MotionEstimator<S>::ReportSums MotionEstimator<S>::report_sums(const Model& m, const std::uint32_t* idx,
                                                                       std::size_t n) const {
  typedef lanes::V2<S> V;
  V Am[3][3], Arc[3], rc[3];
  splat3(m.A, Am);
  const Vec3<S> arc = m.A * m.r_c;
  for (int r = 0; r < 3; ++r) {
    Arc[r] = lanes::splat(arc(r));
    rc[r] = lanes::splat(m.r_c(r));
  }
  V L = {}, r2 = {}, c1[3] = {}, cc[6] = {};
  // Rows i0, i1 (one per lane); with `odd`, lane 1 repeats i0 and is cleared from every sum.
  auto rows = [&](std::uint32_t i0, std::uint32_t i1, auto odd) {
    auto keep = [&](V x) {
      if constexpr (decltype(odd)::value) return lanes::select<S>(lanes::M2<S>{-1, 0}, x);
      return x;
    };
    V p0[3], d[3], p1[3];
    for (int r = 0; r < 3; ++r) {
      p0[r] = V{p0_[i0](r), p0_[i1](r)};
      d[r] = p0[r] - rc[r];
      p1[r] = V{p1_[i0](r), p1_[i1](r)};
    }
    // e = p1 - A p0 + A r_c, the residual of the weighted sum below (the operations of residual2_lanes)
    V w[6], e[3];
    load_weight_lanes<S>(w_exact_, i0, i1, w);
    for (int r = 0; r < 3; ++r) e[r] = p1[r] - (Am[r][0] * p0[0] + Am[r][1] * p0[1] + Am[r][2] * p0[2]) + Arc[r];
    // eq 10 minus eq 11, m1 - A m0 = p1 / n1 - A d / nd with d = p0 - r_c, n1 = |p1|, nd = |d| =
    // |A d|: A d = p1 - e, so m1 - A m0 = (p1 (nd - n1) + e n1) / (n1 nd) -- one division instead of
    // six and no 3x3 product, at the old form's precision (its radial parts cancel as before)
    const V nd = lanes::sqrt<S>(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    const V n1 = lanes::sqrt<S>(p1[0] * p1[0] + p1[1] * p1[1] + p1[2] * p1[2]);
    const V dn = nd - n1, den = n1 * nd;
    V res2 = {};
    for (int r = 0; r < 3; ++r) {
      const V x = p1[r] * dn + e[r] * n1;
      res2 += x * x;
    }
    L += keep(res2 / (den * den));
    const V y0 = w[0] * e[0] + w[1] * e[1] + w[2] * e[2];
    const V y1 = w[1] * e[0] + w[3] * e[1] + w[4] * e[2];
    const V y2 = w[2] * e[0] + w[4] * e[1] + w[5] * e[2];
    r2 += keep(e[0] * y0 + e[1] * y1 + e[2] * y2);
    for (int r = 0; r < 3; ++r) c1[r] += keep(p1[r]);
    for (int j = 0; j < 6; ++j) cc[j] += keep(V{S(cov_.c1[j][i0]), S(cov_.c1[j][i1])});
  };
  std::size_t k = 0;
  for (; k + 1 < n; k += 2) rows(idx[k], idx[k + 1], std::false_type{});  // n <= kMaxLandmarks
  if (k < n) rows(idx[k], idx[k], std::true_type{});  // an odd count's last row
  ReportSums rs;
  rs.L = L[0] + L[1];
  rs.r2 = r2[0] + r2[1];
  for (int r = 0; r < 3; ++r) rs.c1(r) = c1[r][0] + c1[r][1];
  for (int j = 0; j < 6; ++j) rs.cc(kSymRow[j], kSymCol[j]) = rs.cc(kSymCol[j], kSymRow[j]) = cc[j][0] + cc[j][1];
  return rs;
}

template <typename S>
Status MotionEstimator<S>::estimate(const Vec2<S>* uvL_t, const Vec2<S>* uvR_t, const Vec2<S>* uvL_t1,
                                    const Vec2<S>* uvR_t1, std::size_t count, EstimateResult<S>& out,
                                    const Vec3<S>* prior_sigma, const Vec3<S>* prior_r_c,
                                    const bool* truth_inlier) {
  out = EstimateResult<S>();
  auto fail = [&](Status s) {
    out.status = s;
    return s;
  };
  if (!configured_) return fail(Status::kNotInitialised);
  if (count > cap::kMaxLandmarks) return fail(Status::kCapacityExceeded);
  if (count > 0 && (!uvL_t || !uvR_t || !uvL_t1 || !uvR_t1)) return fail(Status::kInvalidArgument);
  if ((prior_sigma && !all_finite(*prior_sigma)) || (prior_r_c && !all_finite(*prior_r_c)))
    return fail(Status::kNonFinite);
  const std::size_t n = cfg_.sample_size;
  if (count < n) return fail(Status::kTooFewPoints);

  platform::StageTimer t_tri(profile_, platform::Stage::kTriangulation);
  prepare(uvL_t, uvR_t, uvL_t1, uvR_t1, count);
  t_tri.stop();
  out.num_valid = static_cast<std::uint32_t>(nvalid_);
  if (nvalid_ < n || nvalid_ < cfg_.min_inliers) return fail(Status::kTooFewPoints);

  // The prior: explicit, else the last good increment, else zero motion.
  Vec3<S> ps = Vec3<S>::Zero(), pr = Vec3<S>::Zero();
  if (cfg_.use_previous_as_prior && have_prior_) {
    ps = prior_sigma_;
    pr = prior_r_c_;
  }
  if (prior_sigma) ps = *prior_sigma;
  if (prior_r_c) pr = *prior_r_c;
  platform::StageTimer t_ransac(profile_, platform::Stage::kRansac);
  const Model prior = make_model(ps, pr);
  compute_weights(prior.A, w_prior_, lw_prior_);

  // Step 3 of section 3: bounded RANSAC with an adaptive stop. The prior is a hypothesis too: a
  // good one (the last increment of a constant-rate tumble) already sets the adaptive bound.
  Model best = prior;
  std::uint32_t best_inl = 0;
  S best_score = score_prior(prior, best_inl);
  prior_holds_ = 2 * static_cast<std::size_t>(best_inl) >= nvalid_;  // (hypothesis_fast)
  const S nv = static_cast<S>(nvalid_);
  // Iteration cap (issue 10 item 4): the iterations a frame at the lowest specified inlier ratio
  // needs (eq 16), so a frame with fewer inliers (all outliers) costs no more than such a frame.
  const std::uint32_t k_cap = cfg_.min_inlier_ratio > S(0)
                                  ? ransac_iterations_needed(cfg_.min_inlier_ratio, n, cfg_.confidence,
                                                             cfg_.max_iterations)
                                  : cfg_.max_iterations;
  std::uint32_t lo_done = 0;
  const bool fast = cfg_.method == EstimatorMethod::kFast;
  bool have_lo_set = false;  // lo_set_ holds the inliers of the model the last LO step gave
  // LO-RANSAC (Chum et al. 2003): one weighted step over the inliers of a new so-far-best model
  // h (listed in sel_ by its score), so that the inlier count, and with it the adaptive bound,
  // reflects the consensus set. The fast method then skips the samples drawn inside that
  // consensus: their triad and weighted step would refit points the LO step has just fitted
  // together. (The prior is not given an LO step: measured, that made the prior's consensus win
  // far-range pairs whose cost is flat along the bas-relief valley, and the tracker's rate error
  // at 20-40 m grew from 0.21 to 0.39 deg/s, docs/results.md section 4.)
  auto local_optimisation = [&](const Model& h, std::uint32_t h_inl) {
    ++lo_done;
    Model lo = h;
    std::uint32_t lo_inl = 0;
    const std::uint32_t* set = sel_;  // the best model's inliers: h's, or the LO result's
    std::size_t nset = h_inl;
    if (gauss_newton(lo, w_prior_, sel_, h_inl, 1, nullptr)) {  // one step
      const S lo_sc = score(lo, best_score, lo_inl, sel2_);
      if (lo_sc < best_score) {
        best_score = lo_sc;
        best_inl = lo_inl;
        best = lo;
        set = sel2_;
        nset = lo_inl;
      }
    }
    if (fast) {
      std::memset(lo_set_, 0, nvalid_ * sizeof(bool));  // nvalid_ <= kMaxLandmarks
      for (std::size_t k = 0; k < nset; ++k) lo_set_[set[k]] = true;  // nset <= nvalid_
      have_lo_set = true;
    }
  };
  std::uint32_t k_needed = ransac_iterations_needed(static_cast<S>(best_inl) / nv, n, cfg_.confidence,
                                                    cfg_.max_iterations);
  // The prior gate: while the prior's consensus holds half the valid rows, a sample holding a row
  // the prior misses by ten inlier thresholds or more (d^2 >= 100 thr^2) is not fitted. Such a row
  // is an outlier of every model near the prior (a true inlier would need ten times the lever of
  // the rows the prior explains); measured on the driver's 100 pairs, no such sample gave a new
  // best at 40 or 80 m (687 fitted, 480 of them refused by the sample-consistency test only after
  // their solve). It still counts as a draw of the adaptive stop, as the LO rule's samples do.
  const float gross2 = 100.0f * static_cast<float>(cfg_.inlier_threshold_px * cfg_.inlier_threshold_px);
  std::uint32_t it = 0;
  bool pure_drawn = false;
  // (scratch_ holds the identity permutation: filled by reset(), restored by every draw)
  for (it = 0; it < k_cap && it < k_needed; ++it) {
    rng_.sample_distinct_from_identity<cap::kMaxSampleSize>(scratch_, nvalid_, n, sample_);  // n <= kMaxSampleSize
    if (truth_inlier) {
      bool pure = true;
      for (std::size_t k = 0; k < n; ++k) pure = pure && truth_inlier[valid_idx_[sample_[k]]];
      pure_drawn = pure_drawn || pure;
    }
    if (fast && have_lo_set) {
      bool inside = true;
      for (std::size_t k = 0; k < n && inside; ++k) inside = lo_set_[sample_[k]];  // n <= kMaxSampleSize
      if (inside) continue;
    }
    if (fast && prior_holds_) {
      bool gross = false;
      // (a NaN d^2, a row whose covariance is not positive definite and so never an inlier, too)
      for (std::size_t k = 0; k < n; ++k) gross = gross || !(d2_prior_[sample_[k]] < gross2);  // n <= kMaxSampleSize
      if (gross) continue;
    }
    Model h;
    bool inconsistent = false;
    const bool okh = (cfg_.method == EstimatorMethod::kPaper)
                         ? hypothesis_paper(sample_, n, prior, h)
                         : (rigid_sample(sample_, n) && hypothesis_fast(sample_, n, prior, h, inconsistent));
    out.inconsistent_samples += inconsistent ? 1u : 0u;
    if (!okh) continue;
    ++out.hypotheses;
    std::uint32_t inl = 0;
    // step 3d: the check on the points left out (and the sample), keeping the inlier list for
    // the LO step (complete when h beats the best: the score did not bail out)
    const S sc = score(h, best_score, inl, sel_);
    if (sc >= best_score) continue;
    best_score = sc;
    best_inl = inl;
    best = h;
    if (lo_done < kMaxLocalOptimisations) local_optimisation(h, inl);
    k_needed = ransac_iterations_needed(static_cast<S>(best_inl) / nv, n, cfg_.confidence, cfg_.max_iterations);
  }
  out.iterations = it;
  out.consensus_inliers = best_inl;
  out.all_inlier_sample_drawn = pure_drawn;
  t_ransac.stop();
  if (best_inl < cfg_.min_inliers) return fail(Status::kNoConsensus);
  platform::StageTimer t_refine(profile_, platform::Stage::kRefinement);  // to the end of the call

  // Refinement on all inliers (step 3c on the consensus set), re-weighted at the current model
  // and re-classified with those exact weights each round, at most kRefineRounds rounds.
  Model m = best;
  std::size_t ninl = 0;
  std::uint32_t* cur = sel_;
  std::uint32_t* prev = sel2_;
  std::size_t nprev = 0;
  Mat6<double> H = Mat6<double>::Zero();  // the normal matrix, double in both builds (accumulate())
  bool have_h = false;
  // Round 0 may reuse the prior weights when the best hypothesis is within 2e-4 rad of the prior:
  // the weights change with the rotation only through A Sigma0 A^T, and by less than the
  // lateral/depth noise ratio there (the case of a tracked, constant-rate tumble).
  // Likewise a later round re-weights only when the refinement moved the rotation by more than that.
  auto close = [](const Mat3<S>& a, const Mat3<S>& b) { return (a.transpose() * b).trace() > S(3) - S(4e-8); };
  Mat3<S> A_weights = prior.A;
  // With the bundle adjustment to follow, one weighted round is enough to start it.
  const bool bundle = cfg_.method == EstimatorMethod::kFast && cfg_.refinement == Refinement::kBundle;
  const int rounds = bundle ? 1 : kRefineRounds;
  // The profile refinement forms the weights of every row at each of its linearisations itself; a
  // later round re-classifies every row with the metric factors of the last one (lw_exact_: one
  // step before the result, a fraction of a sigma from it once converged; not re-formed at the
  // result, which would cost a weight pass per round and moves no outlier across the threshold).
  const bool profile = cfg_.method == EstimatorMethod::kFast && cfg_.refinement == Refinement::kProfile;
  bool weights_at_m = false;
  for (int round = 0; round < rounds; ++round) {
    if (profile && round > 0) {
      weights_at_m = false;
    } else if (round == 0 && close(m.A, prior.A)) {
      for (int j = 0; j < 6; ++j) std::memcpy(w_exact_.w[j], w_prior_.w[j], nvalid_ * sizeof(float));
      for (int r = 0; r < 3; ++r) std::memcpy(w_exact_.a[r], w_prior_.a[r], nvalid_ * sizeof(float));
      for (int j = 0; j < 6; ++j)  // and the metric's factors, padding included (metric_rows <= kMaxLandmarks)
        std::memcpy(lw_exact_.l[j], lw_prior_.l[j], metric_rows(nvalid_) * sizeof(float));
      weights_at_m = true;
    } else if (round == 0 || !close(m.A, A_weights)) {
      compute_weights(m.A, w_exact_, lw_exact_);
      A_weights = m.A;
      weights_at_m = true;
    }
    ninl = inlier_list(m, lw_exact_, cur);
    if (ninl < cfg_.min_inliers) return fail(Status::kNoConsensus);
    const bool same = round > 0 && ninl == nprev && std::memcmp(cur, prev, ninl * sizeof(std::uint32_t)) == 0;
    if (same && have_h) break;
    bool okr;
    if (cfg_.method == EstimatorMethod::kPaper) {
      // DE on eq 13 over all inliers in a box of half the sample box around the best hypothesis
      // (step 3c of section 3 applied to the consensus set).
      okr = cfg_.de_refine_generations == 0 || de_fit(cur, ninl, m, S(0.5), cfg_.de_refine_generations, m);
      have_h = false;
    } else if (profile) {
      // A later round starts at the previous round's estimate, refine_iterations steps in, its
      // inliers changed by a borderline point or two: one linearisation less (one, for the default
      // two: a Gauss-Newton step from within a fraction of a sigma).
      const std::uint32_t steps = round == 0 || cfg_.refine_iterations < 2 ? cfg_.refine_iterations
                                                                            : cfg_.refine_iterations - 1;
      okr = profile_gauss_newton(m, w_exact_, lw_exact_, weights_at_m, cur, ninl, steps, H);
      have_h = okr;
    } else {
      okr = gauss_newton(m, w_exact_, cur, ninl, cfg_.refine_iterations, &H, bundle ? S(1e-2) : S(1e-4));
      have_h = okr;
    }
    if (!okr) return fail(Status::kDegenerate);
    std::uint32_t* tmp = prev;
    prev = cur;
    cur = tmp;
    nprev = ninl;
  }
  // After the loop `prev` holds the inliers the last refinement used (on an early exit `cur` holds
  // the same list); H is that refinement's normal matrix at (or one converged step from) m. (`cur`
  // is not that list after a loop run to its end, the paper method's case: a libFuzzer finding.)
  const std::uint32_t* final_idx = prev;
  if (!have_h) H = accumulate(m, w_exact_, final_idx, ninl, centroid_t1(final_idx, ninl)).H;
  // The fast method's last step: a two-frame bundle adjustment on the consensus set, then one
  // re-classification with the weights at its result (a second adjustment if that changed it).
  if (bundle) {
    for (int round = 0; round < 2; ++round) {
      // (A second adjustment restarts its landmarks at the triangulated points, so it gets the
      // full bundle_iterations too: one linearisation from there cost accuracy at 20-80 m.)
      if (!bundle_adjust(m, final_idx, ninl, cfg_.bundle_iterations, H)) return fail(Status::kDegenerate);
      if (!close(m.A, A_weights)) {  // the weights move with the rotation only (see round 0)
        compute_weights(m.A, w_exact_, lw_exact_);
        A_weights = m.A;
      }
      std::uint32_t* other = (final_idx == sel_) ? sel2_ : sel_;
      const std::size_t n2 = inlier_list(m, lw_exact_, other);
      bool same = n2 == ninl;
      same = same && std::memcmp(other, final_idx, n2 * sizeof(std::uint32_t)) == 0;
      if (same) break;
      if (n2 < cfg_.min_inliers) return fail(Status::kNoConsensus);
      final_idx = other;
      ninl = n2;
      if (round == 1 && !bundle_adjust(m, final_idx, ninl, cfg_.bundle_iterations, H))
        return fail(Status::kDegenerate);
    }
  }
  // Report: L (eq 13) and the weighted RMS over the inliers, the inliers' centroid at t + 1 and
  // its covariance.
  const ReportSums rs = report_sums(m, final_idx, ninl);
  // An inlier at r_c or at the camera (a zero-length unit vector of eq 10-11) would make L NaN:
  // a status, not a silent NaN in the result (the last good estimate stays the prior).
  if (!is_finite(rs.L) || !is_finite(rs.r2) || !all_finite(rs.c1) || !all_finite(rs.cc))
    return fail(Status::kDegenerate);
  // Covariance of (dtheta, du) -> (dtheta, dr_c) with dr_c = A^T (du + [pivot x] dtheta) (the
  // first order of apply_step, whose pivot is the centroid of the points H was formed on -- the
  // report's centroid of the final inliers: the bundle block above may have changed the inlier
  // list); times sigma_px^2.
  const Vec3<S> pivot_H = rs.c1 / S(ninl);
  const Mat3<double> At = m.A.transpose().template cast<double>();
  Mat6<double> cov_unit;  // T H^-1 T^T, T = [[I, 0], [A^T [pivot x], A^T]]
  if (!transformed_inverse6(H, Mat3<double>(At * skew(Vec3<double>(pivot_H.template cast<double>()))), At, cov_unit))
    return fail(Status::kDegenerate);
  const Mat6<S> cov = (cov_unit * static_cast<double>(cfg_.pixel_sigma_px * cfg_.pixel_sigma_px)).template cast<S>();
  if (!all_finite(cov) || !all_finite(m.sigma) || !all_finite(m.r_c)) return fail(Status::kDegenerate);
  // A rotation the data do not determine (collinear or coincident landmarks: the rotation about
  // the line is unobservable, the damped normal matrix only looks invertible) is degenerate, not
  // an estimate (bad-input catalogue).
  const S max_var = cfg_.max_rotation_sigma_rad * cfg_.max_rotation_sigma_rad;
  if (!(cov(0, 0) <= max_var && cov(1, 1) <= max_var && cov(2, 2) <= max_var)) return fail(Status::kDegenerate);

  // the per-row inlier mask
  for (std::size_t k = 0; k < ninl; ++k) out.inliers[valid_idx_[final_idx[k]]] = true;
  out.centroid_t1_C = rs.c1 / S(ninl);
  out.centroid_cov = rs.cc * (cfg_.pixel_sigma_px * cfg_.pixel_sigma_px / (S(ninl) * S(ninl)));
  out.cost = rs.L / S(ninl);
  out.rms_residual_px = std::sqrt(rs.r2 / S(ninl));
  out.sigma = m.sigma;
  out.r_c = m.r_c;
  out.covariance = cov;  // (X^T X: symmetric by construction)
  out.num_inliers = static_cast<std::uint32_t>(ninl);
  out.status = Status::kOk;
  prior_sigma_ = m.sigma;
  prior_r_c_ = m.r_c;
  have_prior_ = true;
  return Status::kOk;
}

template class MotionEstimator<float>;
template class MotionEstimator<double>;
template struct EstimatorConfig<float>;
template struct EstimatorConfig<double>;
template std::uint32_t ransac_iterations_needed<float>(float, std::size_t, float, std::uint32_t);
template std::uint32_t ransac_iterations_needed<double>(double, std::size_t, double, std::uint32_t);

}  // namespace stereonav
