// Monocular relative pose of a body with known marker points (paper 001, Simakov & Ustyugov):
// differential evolution over the Krylov angles (theta, psi, phi) minimising the pixel misfit
// Phi (eq 5) of the pinhole model (eq 4), the centre of mass from eq 6 (two markers) or its
// least-squares generalisation over all markers, an optional Levenberg-Marquardt refinement of
// the six pose parameters, and the next frame's initial guess from the dynamics (eqs 1-2,
// dynamics/rigid_body.hpp). Static storage, bounded loops, status codes. docs/monopose.md.
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/dynamics/rigid_body.hpp"
#include "stereonav/estimation/differential_evolution.hpp"
#include "stereonav/math/prng.hpp"

namespace stereonav {

/// The mono camera: the left camera of the stereo rig (DESIGN.md section 3): frame C with x along
/// the boresight, y = image u, z = image v; OpenCV pixels.
template <typename S>
struct MonoCamera {
  S focal_px = S(0);  //!< [px] focal length f
  S cx_px = S(0);     //!< [px] principal point, u
  S cy_px = S(0);     //!< [px] principal point, v
  Status validate() const {
    if (!is_finite(focal_px) || !is_finite(cx_px) || !is_finite(cy_px)) return Status::kNonFinite;
    if (!(focal_px > S(0))) return Status::kInvalidArgument;
    return Status::kOk;
  }
};

/// Pinhole projection, paper 001 eq 4 in the project's frame: u = cx + f y/x, v = cy + f z/x
/// (the paper's X = x/(1 - z/f) has its boresight along -z and the origin at the lens' image
/// plane; the two agree up to the axis relabelling). kOutOfRange when x <= min_depth_m.
template <typename S>
inline Status project_mono(const MonoCamera<S>& cam, const Vec3<S>& p_C, S min_depth_m, Vec2<S>& uv) {
  if (!(p_C(0) > min_depth_m)) return Status::kOutOfRange;
  uv << cam.cx_px + cam.focal_px * p_C(1) / p_C(0), cam.cy_px + cam.focal_px * p_C(2) / p_C(0);
  return Status::kOk;
}

/// Which centre-of-mass solver the estimator uses inside the DE cost and for its output.
enum class MonoPositionMethod : std::uint8_t {
  kLeastSquares = 0,  //!< all visible markers, linear least squares (generalises eq 6)
  kEq6 = 1,           //!< paper 001 eq 6: two markers, the pair with the widest image spread
};

template <typename S>
struct MonoPoseConfig {
  DeConfig<S> de;                       //!< population, generations, F, CR, strategy
  S prior_half_width_rad = S(0.0872664626);  //!< [rad] half-width of the box around a prior (5 deg)
  S target_rms_px = S(0);               //!< [px] stop the DE once the RMS misfit <= this (0: run all G; eq 5 eps)
  S min_depth_m = S(0.01);              //!< [m] markers nearer than this (or behind) are infeasible
  MonoPositionMethod position = MonoPositionMethod::kLeastSquares;
  bool refine = true;                   //!< Levenberg-Marquardt on (rotation, r_TC_C) after the DE
  std::uint64_t seed = 1;               //!< PRNG seed of the DE (reset by configure())

  Status validate() const {
    Status s = de.validate();
    if (!ok(s)) return s;
    if (de.strategy != DeStrategy::kRand1Bin && de.strategy != DeStrategy::kBest1Bin) return Status::kInvalidArgument;
    if (!is_finite(prior_half_width_rad) || !is_finite(target_rms_px) || !is_finite(min_depth_m))
      return Status::kNonFinite;
    if (!(prior_half_width_rad > S(0)) || prior_half_width_rad > S(3.14159265358979)) return Status::kOutOfRange;
    if (target_rms_px < S(0) || !(min_depth_m > S(0))) return Status::kOutOfRange;
    if (position != MonoPositionMethod::kLeastSquares && position != MonoPositionMethod::kEq6)
      return Status::kInvalidArgument;
    return Status::kOk;
  }
};

template <typename S>
struct MonoPoseResult {
  Status status = Status::kNotInitialised;
  Vec3<S> krylov_rad = Vec3<S>::Zero();  //!< [rad] (theta, psi, phi) of dcm_TC (math/krylov.hpp)
  Mat3<S> dcm_TC = Mat3<S>::Identity();  //!< [-] v_T = dcm_TC v_C (paper 001's A)
  Vec3<S> r_TC_C = Vec3<S>::Zero();      //!< [m] final centre of mass (after refinement if on)
  Vec3<S> r_TC_C_eq6 = Vec3<S>::Zero();  //!< [m] eq 6 at the DE attitude (zero if degenerate)
  Vec3<S> r_TC_C_ls = Vec3<S>::Zero();   //!< [m] least squares at the DE attitude
  S cost_px = S(0);                      //!< [px] Phi, eq 5, of the final pose
  S cost_de_px = S(0);                   //!< [px] Phi at the end of the DE
  S rms_px = S(0);                       //!< [px] Phi / sqrt(2 n)
  std::uint32_t generations = 0;         //!< DE generations run
  std::uint32_t evaluations = 0;         //!< DE cost evaluations
  std::uint32_t refine_iterations = 0;
  std::uint32_t markers_used = 0;
  bool eq6_ok = false;                   //!< eq 6 had a non-degenerate marker pair
  bool used_prior = false;
};

/// True when the markers (those with used[i], or all when used is null) span more than a line:
/// paper 001 needs the attitude observable, and on one line -- or all at one point -- the rotation
/// about that line does not change a pixel. MonoPoseEstimator::configure and the pipeline's
/// MONO_CONFIGURE refuse such a set (kDegenerate).
template <typename S>
bool markers_span_a_plane(const Vec3<S>* markers_T, const bool* used, std::size_t n);

/// Centre of mass for a known attitude, least squares over the visible markers (generalises
/// paper 001 eq 6): substituting eq 3, p_i = r + dcm_TC^T m_i, into eq 4 gives per marker the
/// two linear equations (u_i - cx)(r_x + q_ix) = f (r_y + q_iy), (v_i - cy)(r_x + q_ix) = f (r_z + q_iz).
/// kTooFewPoints for < 2 markers, kDegenerate for an ill-conditioned system.
template <typename S>
Status mono_position_ls(const MonoCamera<S>& cam, const Mat3<S>& dcm_TC, const Vec3<S>* markers_T, const Vec2<S>* uv,
                        const bool* visible, std::size_t n, Vec3<S>& r_TC_C);

/// Centre of mass from paper 001 eq 6 with markers i and j: depth r_x and lateral r_y from the
/// two u equations, r_z from the two v equations with the depth eliminated between them.
/// kDegenerate when |u_i - u_j| or |v_i - v_j| is below 1e-9 f.
template <typename S>
Status mono_position_eq6(const MonoCamera<S>& cam, const Mat3<S>& dcm_TC, const Vec3<S>& m_i, const Vec3<S>& m_j,
                         const Vec2<S>& uv_i, const Vec2<S>& uv_j, Vec3<S>& r_TC_C);

/// Paper 001 eq 5: Phi = sqrt(sum_i (u_i - u_i,mod)^2 + (v_i - v_i,mod)^2) over the visible markers [px].
/// kOutOfRange if a marker is nearer than min_depth_m.
template <typename S>
Status mono_misfit(const MonoCamera<S>& cam, const Mat3<S>& dcm_TC, const Vec3<S>& r_TC_C, const Vec3<S>* markers_T,
                   const Vec2<S>* uv, const bool* visible, std::size_t n, S min_depth_m, S& phi_px);

/// Krylov angles of the next frame from the dynamics (paper 001 step 8, eqs 1-2): propagate
/// `state` over dt_s with `steps` RK4 steps; writes the propagated state and its Krylov angles.
template <typename S>
Status mono_predict(const RigidBodyParams<S>& params, const RigidBodyState<S>& state, S dt_s, std::uint32_t steps,
                    RigidBodyState<S>& next, Vec3<S>& krylov_prior_rad);

/// The estimator: configure once with the camera and the marker points m_i (T frame, relative to
/// the centre of mass), then estimate() per image. Holds only fixed-size storage.
template <typename S>
class MonoPoseEstimator {
 public:
  /// Validate and store the camera, the markers (3..cap::kMaxMarkers, finite) and the config.
  Status configure(const MonoCamera<S>& cam, const Vec3<S>* markers_T, std::size_t n, const MonoPoseConfig<S>& cfg);

  /// Pose from the pixels uv[i] of marker i (visible[i] false or nullptr = all used). With
  /// prior_krylov_rad the DE searches the box prior +- prior_half_width_rad and seeds one member
  /// with the prior; without, the full angle box. Needs >= 3 visible markers. On failure the
  /// result carries the status and the last good estimate is untouched (last_good()).
  Status estimate(const Vec2<S>* uv, const bool* visible, const Vec3<S>* prior_krylov_rad, MonoPoseResult<S>& out);

  const MonoPoseResult<S>& last_good() const { return last_good_; }
  std::size_t marker_count() const { return n_; }
  bool configured() const { return configured_; }

 private:
  S cost(const S* x) const;  // Phi of the Krylov angles x (eq 5 with the configured position solver)
  Status position(const Mat3<S>& A, Vec3<S>& r) const;
  std::size_t refine(Mat3<S>& A, Vec3<S>& r, S& phi) const;

  MonoCamera<S> cam_{};
  MonoPoseConfig<S> cfg_{};
  Vec3<S> markers_[cap::kMaxMarkers];
  std::size_t n_ = 0;
  bool configured_ = false;
  Prng rng_{1u};
  DeWorkspace<S> ws_{};
  MonoPoseResult<S> last_good_{};
  // per-estimate working copies
  Vec2<S> uv_[cap::kMaxMarkers];
  bool vis_[cap::kMaxMarkers] = {};
  std::size_t pair_i_ = 0, pair_j_ = 1;
  bool pair_ok_ = false;
};

extern template class MonoPoseEstimator<float>;
extern template class MonoPoseEstimator<double>;

}  // namespace stereonav
