// Relative-navigation Kalman filter of paper 002 (Yue, Su & Yuan) for formation flying, with the
// paper's two slips corrected (DESIGN.md 5.7, docs/filter.md):
//
//   state     x = [rho_N, rho_dot_N]: the target's position [m] and velocity [m/s] relative to
//             the chief's reference point, ECI components (paper 002 section 3.1);
//   dynamics  eq 4 (gravity gradient of the chief's orbit), discretised in closed form with the
//             white-acceleration process noise of Van Loan's integral (dynamics/relative_dynamics.hpp);
//   step 1    line of sight from the left camera (update_bearing): the normalised image
//             coordinates ((u_L - cx)/f, (v_L - cy)/f) = (y/x, z/x) of r_TC_C;
//   step 2    stereo (update_stereo), with the measurement noise recomputed from the estimated
//             range (eq 3 generalised: the first-order covariance of eq 1 at the estimate), using the
//             state and covariance AFTER step 1 (the paper prints P(k|k-1) and X(k|k-1): slip 1).
//
// Slip 2: the bearing and the stereo position come from the same left-image pixels. With
// StereoModel::kDecorrelated (the default), when step 1 used the same (u_L, v_L) in this epoch,
// step 2 processes only what the stereo pair adds -- the depth x = f B / p -- decorrelated from
// the bearing error (z' = z2 - C21 R1^-1 z1, R' = R2 - C21 R1^-1 C12), with the bearing part taken
// at step 1's own linearisation: exactly the joint update of (bearing, depth) with their full
// covariance, in the paper's two-step form. Otherwise (or with
// StereoModel::kIndependent, the paper's model) it is the triangulated position with its own 3x3
// covariance, treated as independent of the bearing: with the same pixels that double-counts the
// lateral information.
//
// Issue 7 additions (docs/filter.md): StereoModel::kDisparity, step 2 on the pixels (the disparity
// decorrelated from the bearing = the right camera's column, Gaussian at any range), and
// RelativeDynamics::kTwoBody / kTwoBodyJ2, the mean carried by the nonlinear relative motion that
// eq 4 linearises (EKF; the covariance keeps eq 4's Phi and Q). The defaults are the first version's.
//
// Every covariance update is in Joseph form and symmetrised; positive definiteness is checked
// (Cholesky) after every step, and a step that would lose it is undone (kNotPositiveDefinite).
// Innovations are gated on their NIS (chi-square); a gated measurement returns kRejected and
// leaves the state untouched. No heap, bounded loops, no exceptions.
#pragma once

#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/geometry/stereo_camera.hpp"

namespace stereonav {

/// How step 2 treats its correlation with step 1 (DESIGN.md 5.7).
enum class StereoModel : std::uint8_t {
  kDecorrelated = 0,  //!< depth decorrelated from the same epoch's bearing (joint-update equivalent)
  kIndependent = 1,   //!< the paper's model: stereo position independent of the bearing
  /// Disparity space (docs/filter.md 2): the pixels themselves, whose noise is Gaussian at any
  /// range. After the same epoch's bearing, step 2 is the disparity decorrelated from it,
  /// p - f b_u = c_x - u_R (the right camera's column, independent of (u_L, v_L) exactly); without
  /// it, the three normalised pixels (u_L, v_L, u_R). Non-positive disparities are measurements
  /// too (long range), so nothing is triangulated and no depth gate applies.
  kDisparity = 2,
};

/// How predict() carries the state's mean (the covariance always uses eq 4's transition).
enum class RelativeDynamics : std::uint8_t {
  kLinearEq4 = 0,   //!< paper 002 eq 4 (linear gravity gradient), the chief two-body
  kTwoBody = 1,     //!< the nonlinear two-body relative motion g(r_c + rho) - g(r_c), RK4
  kTwoBodyJ2 = 2,   //!< the same with the J2 term in both orbits (chief too)
};

template <typename S>
struct RelativeNavConfig {
  StereoCamera<S> camera;            //!< rectified rig; the left camera is the origin of C
  S pixel_sigma_px = S(0.5);         //!< [px] 1-sigma of u_L and v_L (left-image localisation)
  S match_sigma_px = S(0.5);         //!< [px] 1-sigma of u_R (matching); disparity sigma = hypot of both
  S accel_psd = S(1e-10);            //!< [m^2/s^3] PSD q of the white unmodelled acceleration, per axis
  S mu = S(3.986004418e14);          //!< [m^3/s^2] Earth's gravitational parameter
  S max_substep_s = S(10);           //!< [s] predict() splits longer steps (<= cap::kMaxFilterSubsteps)
  S gate_bearing_chi2 = S(13.82);    //!< chi-square(2) gate, 99.9 %
  S gate_depth_chi2 = S(10.83);      //!< chi-square(1) gate, 99.9 % (decorrelated depth)
  S gate_stereo_chi2 = S(16.27);     //!< chi-square(3) gate, 99.9 % (stereo position)
  /// Gauss-Newton iterations of the line-of-sight update (iterated EKF; 1 = plain EKF), at most
  /// cap::kMaxFilterIterations. A 7 m prior at 100 m is a 4 deg pointing error: one linearisation
  /// leaves a second-order error of ~0.5 m that the updated covariance (mm) does not cover.
  /// StereoModel::kDisparity's step 2 iterates as many times.
  std::uint32_t bearing_iterations = 5;
  /// Largest one-frame relative depth sigma (eq 3 at the estimated depth, x sigma_d / (f B), sigma_d
  /// the disparity noise) at which step 2 is used. Beyond it the first-order stereo model is not
  /// valid -- at 36.7 km with a 0.46 px disparity, p can be negative and the pairs that still
  /// triangulate (p >= 0.5 px) are a biased subset -- so update_stereo returns kOutOfRange and the
  /// filter relies on the line of sight and the dynamics. Not used by StereoModel::kDisparity,
  /// whose measurement (the pixels) is Gaussian at any range.
  S max_depth_rel_sigma = S(0.1);
  /// Gate lock-out release (issue 7, docs/filter.md 2): after this many consecutive rejected
  /// measurements of one step (bearing or stereo), its next measurement is applied without the
  /// gate; 0 = never. A consistent filter's prediction can sit in the gate's 0.1 % tail (at 100 m:
  /// an initial velocity error that frame 0 cannot see); without updates its error and covariance
  /// then grow together, the NIS stays above the gate and every later frame is refused too.
  std::uint32_t gate_release_after = 3;
  StereoModel stereo_model = StereoModel::kDecorrelated;
  /// The mean's dynamics (docs/filter.md 1): eq 4 (the paper's), or the nonlinear relative motion
  /// eq 4 linearises (EKF: the mean by RK4, the covariance by eq 4's Phi and Q).
  RelativeDynamics dynamics = RelativeDynamics::kLinearEq4;
  S j2 = S(1.08262668e-3);           //!< [-] Earth's J2 (EGM96), used by kTwoBodyJ2; ECI z = spin axis
  S r_earth_m = S(6378137);          //!< [m] Earth's equatorial radius (WGS-84), for J2
  Vec3<S> r_camera_C = Vec3<S>::Zero();  //!< [m] left camera relative to the chief's reference point (paper's X_i), C
  Status validate() const;
};

/// What the filter did in its last call of each kind.
template <typename S>
struct RelativeNavInfo {
  Status last_predict = Status::kNotInitialised;
  Status last_bearing = Status::kNotInitialised;
  Status last_stereo = Status::kNotInitialised;
  S nis_bearing = S(0);             //!< NIS of the last bearing innovation (chi-square, 2 dof)
  S nis_stereo = S(0);              //!< NIS of the last stereo innovation (dof in stereo_dof)
  std::uint8_t stereo_dof = 0;      //!< 1: decorrelated depth, 3: stereo position
  std::uint8_t bearing_iterations = 0;  //!< Gauss-Newton iterations the last bearing update took
  std::uint32_t bearing_accepted = 0, bearing_rejected = 0;
  std::uint32_t stereo_accepted = 0, stereo_rejected = 0;
  std::uint32_t steps = 0;          //!< predictions
  std::uint32_t gate_releases = 0;  //!< measurements applied ungated after gate_release_after rejections
};

template <typename S>
class RelativeNavFilter {
 public:
  using Vec6S = Vec6<S>;
  using Mat6S = Mat6<S>;
  using Mat2R = Eigen::Matrix<S, 2, 2>;

  /// Check and store the configuration; the filter needs initialise() afterwards.
  Status configure(const RelativeNavConfig<S>& cfg);

  /// Start from x0 = [rho_N, rho_dot_N] with covariance P0 (symmetric positive definite), the
  /// chief's ECI state (r [m], v [m/s]) and the camera attitude dcm_CN (orthonormal, det +1).
  Status initialise(const Vec6S& x0, const Mat6S& P0, const Vec3<S>& r_chief_N, const Vec3<S>& v_chief_N,
                    const Mat3<S>& dcm_CN);

  /// Replace the chief's ECI state (e.g. a new GNSS fix); between fixes predict() propagates it.
  Status set_chief(const Vec3<S>& r_chief_N, const Vec3<S>& v_chief_N);
  /// Replace the camera attitude (orthonormal, det +1).
  Status set_attitude(const Mat3<S>& dcm_CN);

  /// Time update over dt [s] > 0: eq 4 with G at the midpoint of each substep of the chief's
  /// two-body orbit (RK4). kBadTime for dt <= 0 or non-finite, kOutOfRange when dt needs more
  /// than cap::kMaxFilterSubsteps substeps. Also starts a new measurement epoch.
  Status predict(S dt_s);

  /// Step 1: line of sight of the target's left-image pixel (u_L, v_L) [px].
  Status update_bearing(const Vec2<S>& uv_left_px);

  /// Step 2: the stereo measurement of the same target, left pixel (u_L, v_L) and right pixel
  /// (u_R, v_R) [px] (rectified: v_R is not used). kNonPositiveDisparity / kOutOfRange when the
  /// pair does not triangulate (paper 000 eq 9 working range).
  Status update_stereo(const Vec2<S>& uv_left_px, const Vec2<S>& uv_right_px);

  const Vec6S& x() const { return x_; }
  const Mat6S& P() const { return P_; }
  const Vec3<S>& r_chief_N() const { return rc_; }
  const Vec3<S>& v_chief_N() const { return vc_; }
  const Mat3<S>& dcm_CN() const { return dcm_CN_; }
  const RelativeNavInfo<S>& info() const { return info_; }
  bool initialised() const { return initialised_; }

  /// The target relative to the left camera in C, predicted from the state [m].
  Vec3<S> predicted_r_TC_C() const;

  /// The discrete model of one substep (for tests and peers): Phi and Q over dt [s] with G at
  /// r_chief_N.
  static void discrete_model(const Vec3<S>& r_chief_N, S mu, S dt, S q, Mat6S& Phi, Mat6S& Q);

 private:
  template <int M>
  Status kalman_update(const Eigen::Matrix<S, M, 1>& nu, const Eigen::Matrix<S, M, 6>& H,
                       const Eigen::Matrix<S, M, M>& R, S gate, S& nis);
  bool bearing_model(const Vec3<S>& r_C, Vec2<S>& h, Eigen::Matrix<S, 2, 6>& H) const;
  /// Iterated (Gauss-Newton) update of M normalised pixel coordinates z with covariance R:
  /// model(r_C, h, H) gives h and H at an iterate (false: no projection there).
  template <int M, typename Model>
  Status iterated_update(const Eigen::Matrix<S, M, 1>& z, const Eigen::Matrix<S, M, M>& R, S gate, const Model& model,
                         S& nis);
  Status update_stereo_disparity(const Vec2<S>& uv_left_px, const Vec2<S>& uv_right_px);
  /// The gate of a step whose last `run` measurements were rejected (released: no gate).
  S gate_for(S gate, std::uint32_t run) const;
  /// True when a step with `run` consecutive rejections is released from its gate.
  bool released(std::uint32_t run) const;
  /// Count a step's accepted / rejected measurement for the lock-out release.
  static void count_gate(Status st, std::uint32_t& run);

  RelativeNavConfig<S> cfg_;
  Vec6S x_ = Vec6S::Zero();
  Mat6S P_ = Mat6S::Identity();
  Vec3<S> rc_ = Vec3<S>::Zero(), vc_ = Vec3<S>::Zero();
  Mat3<S> dcm_CN_ = Mat3<S>::Identity();
  RelativeNavInfo<S> info_;
  bool configured_ = false, initialised_ = false;
  // Consecutive rejected measurements of step 1 and step 2 (gate lock-out release).
  std::uint32_t bearing_reject_run_ = 0, stereo_reject_run_ = 0;
  // The bearing applied in this epoch (for the decorrelation of step 2): its pixels, measurement
  // and the linearisation it was applied with (point, h and H there).
  bool epoch_bearing_ = false;
  Vec2<S> epoch_uv_ = Vec2<S>::Zero();
  Vec2<S> epoch_z_ = Vec2<S>::Zero(), epoch_h_ = Vec2<S>::Zero();
  Vec6S epoch_xlin_ = Vec6S::Zero();
  Eigen::Matrix<S, 2, 6> epoch_H_ = Eigen::Matrix<S, 2, 6>::Zero();
};

}  // namespace stereonav
