// Robust frame-to-frame motion estimator of paper 000, section 3: link two stereo frames by
// bounded RANSAC over small subsamples, a model fitted per sample (differential evolution on the
// unit-vector cost L of eq 13 -- method "paper" -- or a closed-form 3-point hypothesis -- method
// "fast"), verification on the points outside the sample, and a refinement on all inliers.
// Motion model (DESIGN.md section 3): p_{t+1} = A(sigma) (p_t - r_c).
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/estimation/differential_evolution.hpp"
#include "stereonav/geometry/stereo_camera.hpp"
#include "stereonav/math/prng.hpp"
#include "stereonav/platform/stage_profile.hpp"

namespace stereonav {

/// Final refinement on the consensus set of the fast method.
enum class Refinement : std::uint8_t {
  kWeighted = 0,  //!< covariance-weighted 3-D residuals, iteratively re-weighted (a fixed point, not the ML)
  kBundle = 1,    //!< then a two-frame bundle adjustment in pixels, landmarks eliminated (Schur)
  kProfile = 2,   //!< Gauss-Newton on the landmarks' profile cost (weights and their gradient re-formed each step)
};

enum class EstimatorMethod : std::uint8_t {
  kFast = 0,   //!< rigidity pre-test + 3-point closed form (triad) + LO-RANSAC + the refinement below (default kProfile)
  kPaper = 1,  //!< RANSAC + DE on L (eq 13) per sample, DE refinement on all inliers
};

template <typename S>
struct EstimatorConfig {
  EstimatorMethod method = EstimatorMethod::kFast;
  std::uint32_t sample_size = 3;        //!< n points per RANSAC sample (3..cap::kMaxSampleSize)
  std::uint32_t max_iterations = 500;   //!< k, hard bound (1..cap::kMaxRansacIterations)
  S confidence = S(0.999);              //!< adaptive stop once (1 - w^n)^k <= 1 - confidence; 1 disables
  S inlier_threshold_px = S(0.4);       //!< [px] on the covariance-weighted residual (see residual_px)
  /// [px] pixel noise: scales the reported covariance; the fast method's rigidity pre-test of a
  /// sample allows inlier_threshold_px / pixel_sigma_px standard deviations of this noise
  S pixel_sigma_px = S(0.1);
  std::uint32_t min_inliers = 6;        //!< fewer inliers than this: kNoConsensus
  /// Gauss-Newton steps of the fast refinement per re-classification round (<= cap::kMaxRefineIterations;
  /// kProfile: one linearisation each, at least one; 2 measured: docs/results.md section 1; a kProfile
  /// round after the first, which starts at the previous round's estimate, takes one less; more is
  /// not better at range: 20 steps, the stationary point, took the 40 m RMS from 1.28 to 1.89x the
  /// bound, docs/results.md section 4). Also the
  /// iteration cap of kWeighted's rounds and of the weighted round before kBundle (10 before the
  /// profile refinement became the default; both converge in two or three).
  std::uint32_t refine_iterations = 2;
  Refinement refinement = Refinement::kProfile;  //!< fast method's final refinement
  /// bundle-adjustment Gauss-Newton steps, one linearisation each; stops earlier once a step is
  /// below 0.1 sigma (<= cap::kMaxRefineIterations; 0: the normal matrix only, no step)
  std::uint32_t bundle_iterations = 2;
  DeConfig<S> de;                       //!< paper method: DE of each sample
  std::uint32_t de_refine_generations = 60;  //!< paper method: DE generations on all inliers
  S de_box_rotation_rad = S(0.05);      //!< [rad] half-width of the DE box around the prior rotation
  S de_box_translation_m = S(0.5);      //!< [m] half-width around the prior centroid displacement
  bool use_previous_as_prior = true;    //!< prior = last good increment (else zero motion)
  /// [rad] an estimate whose rotation 1-sigma exceeds this on any axis is kDegenerate (collinear or
  /// coincident landmarks); 0.1 rad is ~12x the per-pair bound at 80 m for the debris camera.
  S max_rotation_sigma_rad = S(0.1);
  std::uint64_t seed = 1;               //!< PRNG seed (reset() re-seeds)
  // --- Bounded worst-case cost (issue 10 item 4, docs/robustness.md "Worst-case cost") ---
  /// [-] lowest inlier ratio the scenario is specified for; > 0 caps the RANSAC iterations at
  /// ransac_iterations_needed(min_inlier_ratio, n, confidence, max_iterations), so an all-outlier
  /// frame stops where a frame at that ratio would. 0 (default): the cap is max_iterations.
  S min_inlier_ratio = S(0);
  /// Per-frame point budget: at most this many rows that triangulate are used (a deterministic
  /// spread subset when there are more, chosen row by row before triangulating the rest), so
  /// every stage's cost is bounded by the budget, not by the count (min_inliers..cap::kMaxLandmarks).
  std::uint32_t max_points = static_cast<std::uint32_t>(cap::kMaxLandmarks);

  Status validate() const;
};

template <typename S>
struct EstimateResult {
  Status status = Status::kNotInitialised;
  Vec3<S> sigma = Vec3<S>::Zero();   //!< [-] MRP of A, short set
  Vec3<S> r_c = Vec3<S>::Zero();     //!< [m] offset of the motion model
  /// [rad^2, m^2] covariance of (delta theta, r_c), delta theta the rotation error vector with
  /// A_est = exp(-[delta theta x]) A_true; from the weighted normal matrix, times sigma_px^2.
  Mat6<S> covariance = Mat6<S>::Zero();
  std::uint32_t iterations = 0;      //!< RANSAC iterations run
  std::uint32_t num_valid = 0;       //!< rows that triangulated in both frames
  std::uint32_t num_inliers = 0;
  std::uint32_t consensus_inliers = 0;  //!< inliers of the best RANSAC hypothesis (prior weights)
  /// samples fitted and scored, of `iterations` drawn: not counted are samples whose fit gave no
  /// model (collinear points, a failed DE) and, in the fast method, samples its rigidity pre-test
  /// refuses, drawn inside the consensus its last LO step fitted, held back by the prior gate (a
  /// row the prior, while it holds half the rows, misses by ten thresholds), or inconsistent (below)
  std::uint32_t hypotheses = 0;
  /// fast method: samples fitted from the prior but not scored, their own weighted cost after the
  /// fit beyond the sample-consistency bound (a wrong match the rigidity pre-test let through)
  std::uint32_t inconsistent_samples = 0;
  S cost = S(0);                     //!< L of eq 13 over the inliers
  S rms_residual_px = S(0);          //!< RMS weighted residual over the inliers [px]
  bool all_inlier_sample_drawn = false;  //!< analysis hook: set when a truth mask was passed
  Vec3<S> centroid_t1_C = Vec3<S>::Zero();  //!< [m] mean of the inlier points at t + 1
  Mat3<S> centroid_cov = Mat3<S>::Zero();   //!< [m^2] its covariance from the stereo noise
  bool inliers[cap::kMaxLandmarks] = {};
};

/// The estimator. Holds all scratch storage (no heap); construct once, call estimate() per pair.
template <typename S>
class MotionEstimator {
 public:
  MotionEstimator() = default;

  /// Validate and store camera and configuration; seeds the PRNG; clears the prior.
  Status configure(const StereoCamera<S>& camera, const EstimatorConfig<S>& config);

  /// Forget the prior and re-seed the PRNG (the next estimate starts from zero motion).
  void reset();

  /// Estimate the motion between frame t (uvL_t, uvR_t) and t+1 (uvL_t1, uvR_t1); row i of each
  /// array is the same landmark; count <= cap::kMaxLandmarks. Rows that do not triangulate are
  /// outliers. prior_sigma/prior_r_c override the stored prior when non-null. truth_inlier
  /// (optional, analysis only) marks the true inlier rows so all_inlier_sample_drawn can be set.
  /// On any failure the result carries the status and the stored prior is kept.
  Status estimate(const Vec2<S>* uvL_t, const Vec2<S>* uvR_t, const Vec2<S>* uvL_t1, const Vec2<S>* uvR_t1,
                  std::size_t count, EstimateResult<S>& out, const Vec3<S>* prior_sigma = nullptr,
                  const Vec3<S>* prior_r_c = nullptr, const bool* truth_inlier = nullptr);

  const EstimatorConfig<S>& config() const { return cfg_; }
  /// The stored prior (last good increment); false when there is none.
  bool prior(Vec3<S>& sigma, Vec3<S>& r_c) const {
    if (!have_prior_) return false;
    sigma = prior_sigma_;
    r_c = prior_r_c_;
    return true;
  }
  bool configured() const { return configured_; }
  /// Time the triangulation, RANSAC and refinement stages of every estimate() into `profile`
  /// (cycle counter, platform/stage_profile.hpp); null (the default) turns the timing off.
  void set_profile(platform::StageProfile* profile) { profile_ = profile; }

 private:
  struct Model {
    Mat3<S> A;
    Vec3<S> sigma;
    Vec3<S> r_c;
  };
  struct System;  // weighted normal equations
  /// The inlier metric's copy of a weight set, in float and structure of arrays (four rows per
  /// instruction, lanes::F4): the factor Q of each row's W = Q^T Q (Q = R^-1, R the Cholesky
  /// factor of the row's covariance; entries 00 10 11 20 21 22), so that d^2 = |Q e|^2; NaN for a
  /// row whose covariance is not positive definite.
  struct MetricWeights {
    alignas(16) float l[6][cap::kMaxLandmarks];
  };
  /// A weight set in structure-of-arrays layout, so that four adjacent rows are one load for the
  /// weight pass (math/lanes.hpp): the six distinct entries of each row's W = (A Sigma0 A^T + Sigma1)^-1
  /// (00 01 02 11 12 22) [px^2/m^2] and a = A t0 [m/px] at the rotation A it was formed at. In
  /// float in both builds: the weight pass forms them in float (compute_weights), so a double
  /// copy would hold the same values at twice the stores.
  struct Weights {
    alignas(16) float w[6][cap::kMaxLandmarks];
    alignas(16) float a[3][cap::kMaxLandmarks];
  };
  /// The rows' covariances (unit pixel noise) in the same layout, filled by prepare(): Sigma0 in
  /// factored form, h0sq diag(0, 1/2, 1) + t0 t0^T / 2 (stereo_covariance.hpp), and Sigma1's six
  /// distinct entries (00 01 02 11 12 22) [m^2/px^2]. The rows past nvalid_ up to the next
  /// multiple of four are zero. In float in both builds: the weight pass (compute_weights) forms
  /// W in float from them, four rows per load; the rigidity pre-test, the profile gradient and
  /// the report's centroid covariance read them converted (float's ~6e-8 relative per entry).
  struct RowCovariances {
    alignas(16) float t0[3][cap::kMaxLandmarks];
    alignas(16) float h0sq[cap::kMaxLandmarks];
    alignas(16) float c1[6][cap::kMaxLandmarks];
  };
  /// The points in the same layout (p0, p1 [m], float): the metric's copy, filled by prepare().
  struct MetricPoints {
    alignas(16) float p0[3][cap::kMaxLandmarks];
    alignas(16) float p1[3][cap::kMaxLandmarks];
  };
  void prepare(const Vec2<S>* uvL_t, const Vec2<S>* uvR_t, const Vec2<S>* uvL_t1, const Vec2<S>* uvR_t1,
               std::size_t count);
  void compute_weights(const Mat3<S>& A, Weights& W, MetricWeights& lw) const;
  Mat3<S> lateral_axes(const Mat3<S>& A) const;
  System accumulate(const Model& m, const Weights& W, const std::uint32_t* idx, std::size_t n,
                    const Vec3<S>& pivot) const;
  Vec3<S> centroid_t1(const std::uint32_t* idx, std::size_t n) const;
  S cost_of(const Model& m, const Weights& W, const std::uint32_t* idx, std::size_t n) const;
  bool gauss_newton(Model& m, const Weights& W, const std::uint32_t* idx, std::size_t n, std::uint32_t iters,
                    Mat6<double>* H_out, S tol_sigma2 = S(1e-4));
  bool profile_gauss_newton(Model& m, Weights& W, MetricWeights& lw, bool weights_at_m,
                            const std::uint32_t* idx, std::size_t n, std::uint32_t steps, Mat6<double>& H_out);
  bool bundle_adjust(Model& m, const std::uint32_t* idx, std::size_t n, std::uint32_t max_linearisations,
                     Mat6<double>& H_out);
  bool rigid_sample(const std::uint32_t* sample, std::size_t n) const;
  /// false when no model (collinear points, a failed solve) or, with `inconsistent` set, when the
  /// sample's own post-fit cost refuses it
  bool hypothesis_fast(const std::uint32_t* sample, std::size_t n, const Model& prior, Model& out,
                       bool& inconsistent);
  bool hypothesis_paper(const std::uint32_t* sample, std::size_t n, const Model& prior, Model& out);
  bool de_fit(const std::uint32_t* idx, std::size_t n, const Model& centre, S box_scale, std::uint32_t generations,
              Model& out);
  S score(const Model& m, S bail_out, std::uint32_t& inliers, std::uint32_t* list = nullptr) const;
  template <bool kList, bool kKeep = false>
  S score_impl(const Model& m, S bail_out, std::uint32_t& inliers, std::uint32_t* list,
               float* keep = nullptr) const;
  S score_prior(const Model& prior, std::uint32_t& inliers);
  std::size_t inlier_list(const Model& m, const MetricWeights& lw, std::uint32_t* idx) const;
  S score_double(const Model& m, const Weights& W, S bail_out, std::uint32_t& inliers, std::uint32_t* list) const;
  static Model make_model(const Vec3<S>& sigma, const Vec3<S>& r_c);
  struct ReportSums {
    S L, r2;       //!< eq 13 sum [-]; weighted residual sum [px^2]
    Vec3<S> c1;    //!< [m] sum of the t + 1 points
    Mat3<S> cc;    //!< [m^2] sum of their covariances (unit pixel noise)
  };
  ReportSums report_sums(const Model& m, const std::uint32_t* idx, std::size_t n) const;

  StereoCamera<S> cam_;
  EstimatorConfig<S> cfg_;
  bool configured_ = false;
  bool have_prior_ = false;
  Vec3<S> prior_sigma_ = Vec3<S>::Zero();
  Vec3<S> prior_r_c_ = Vec3<S>::Zero();
  Prng rng_;
  platform::StageProfile* profile_ = nullptr;  //!< not owned; optional stage timing

  // Per-call scratch, sized by the capacities.
  std::size_t nvalid_ = 0;
  std::uint32_t valid_idx_[cap::kMaxLandmarks];
  Vec3<S> p0_[cap::kMaxLandmarks];
  Vec3<S> p1_[cap::kMaxLandmarks];
  Vec3<S> m1_[cap::kMaxLandmarks];  //!< unit vectors of p1 (eq 10), computed once per call
  Vec3<S> z0_[cap::kMaxLandmarks];  //!< [px] measured (u_L, v_L, u_R) at t
  Vec3<S> z1_[cap::kMaxLandmarks];  //!< [px] measured (u_L, v_L, u_R) at t + 1
  // Bundle-adjustment scratch: landmark estimates and the per-landmark Schur blocks.
  Vec3<S> ba_p_[cap::kMaxLandmarks];
  Mat3<S> ba_uinv_[cap::kMaxLandmarks];
  Mat3<S> ba_atm_[cap::kMaxLandmarks];  //!< A^T D1^T D1: the landmark-motion coupling (Schur)
  Vec3<S> ba_gp_[cap::kMaxLandmarks];
  Vec3<S> ba_q_[cap::kMaxLandmarks];    //!< A (P - r_c) at the linearisation point
  RowCovariances cov_;  //!< Sigma0's factors and Sigma1 of every valid row
  Vec3<S> t1_[cap::kMaxLandmarks];  //!< Sigma1's factors (rigidity pre-test)
  S h1sq_[cap::kMaxLandmarks];
  Weights w_prior_;  //!< at the prior rotation
  Weights w_exact_;  //!< at the rotation of the current refinement round
  MetricWeights lw_prior_;  //!< w_prior_'s factors (the inlier metric of score())
  MetricWeights lw_exact_;  //!< w_exact_'s factors (inlier_list())
  MetricPoints mp_;
  alignas(16) float d2_prior_[cap::kMaxLandmarks];  //!< every row's d^2 under the prior (score_prior)
  bool prior_holds_ = false;  //!< the prior's consensus holds half the valid rows (the prior start and gate)
  std::uint32_t scratch_[cap::kMaxLandmarks];
  std::uint32_t sel_[cap::kMaxLandmarks];
  std::uint32_t sel2_[cap::kMaxLandmarks];
  std::uint32_t sample_[cap::kMaxSampleSize];
  bool lo_set_[cap::kMaxLandmarks];  //!< rows of the last LO-RANSAC step (fast method: samples inside are skipped)
  DeWorkspace<S> de_ws_;
};

/// Number of RANSAC iterations for confidence c with inlier ratio w and sample size n:
/// k = log(1 - c) / log(1 - w^n) (paper 000 eq 16 with C(I,n)/C(T,n) ~ w^n), clamped to [1, k_max].
template <typename S>
std::uint32_t ransac_iterations_needed(S w, std::size_t n, S confidence, std::uint32_t k_max);

}  // namespace stereonav
