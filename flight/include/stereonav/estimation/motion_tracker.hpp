// The motion tracker: accumulates the estimator's frame-to-frame increments into the target's
// attitude (composing MRPs -- not adding them as paper 000 eq 15 does, DESIGN.md 5.3), estimates
// the target's angular velocity under the constant-rate assumption of paper 000 (assumption 3)
// with its uncertainty, and tracks the position and velocity of the target's centroid in the
// camera frame. Key-frame spacing K (paper 000 recommendation 3): an update links frame t-K to t.
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/estimation/motion_estimator.hpp"

namespace stereonav {

/// [s] upper bound of TrackerConfig::max_gap_s (keeps dt^3 terms of the propagation finite).
constexpr double kMaxTrackerGapS = 3600.0;

template <typename S>
struct TrackerConfig {
  S dt_s = S(0.1);                       //!< [s] frame interval
  std::uint32_t key_frame_spacing = 1;   //!< K: an increment spans K frames (1..cap::kMaxKeyFrameSpacing)
  S omega_noise = S(1e-7);               //!< [rad^2/s^3] random-walk density of the rate (near-constant tumble)
  S accel_noise = S(1e-6);               //!< [m^2/s^3] white-acceleration density of the centroid
  S centroid_bias_sigma_m = S(0.05);     //!< [m] visible-surface centroid vs centre of mass (added to R)
  S gate_chi2 = S(16.27);                //!< chi-square(3) gate, 99.9 %, on each innovation
  S initial_omega_sigma = S(0.2);        //!< [rad/s] prior uncertainty of the rate
  S initial_velocity_sigma = S(1.0);     //!< [m/s] prior uncertainty of the centroid velocity
  /// Increments whose rotation is less than this many of its own sigmas (|phi| / sigma_rot) do not
  /// update the rate: at long range a single pair is near the bas-relief ambiguity and its
  /// increment is biased towards the estimator's starting point (docs/results.md), so averaging
  /// many of them would give a confident wrong rate. 0 disables.
  S min_increment_snr = S(3);
  /// [s] longest gap between two frames that is propagated (dt_s * K <= max_gap_s <= kMaxTrackerGapS);
  /// a longer gap is refused with kBadTime, the state kept: reset() the tracker to start again.
  S max_gap_s = S(10);
  /// kOk, or kBadTime (dt_s, max_gap_s) / kOutOfRange: K in 1..kMaxKeyFrameSpacing; every value
  /// finite; 0 <= omega_noise <= 1, 0 <= accel_noise <= 100, 0 <= centroid_bias_sigma_m <= 100,
  /// 0 < gate_chi2 <= 1e6, 0 < initial_omega_sigma <= 10, 0 < initial_velocity_sigma <= 1e3,
  /// 0 <= min_increment_snr <= 1e3.
  Status validate() const;
};

template <typename S>
struct TrackerState {
  Status status = Status::kNotInitialised;  //!< of the last update
  std::uint64_t frames = 0;                 //!< updates received
  std::uint32_t accepted = 0, rejected = 0; //!< rate updates accepted / gated out
  std::uint32_t weak = 0;                   //!< increments below min_increment_snr (not used for the rate)
  bool rate_initialised = false, centroid_initialised = false;
  Vec3<S> omega_TC_C = Vec3<S>::Zero();     //!< [rad/s] angular velocity of the target in C
  Mat3<S> omega_cov = Mat3<S>::Zero();      //!< [rad^2/s^2]
  Vec3<S> sigma_acc = Vec3<S>::Zero();      //!< MRP of A_total: p_t = A_total (p_0 - ...), attitude since frame 0
  Vec3<S> r_centroid_C = Vec3<S>::Zero();   //!< [m] target centroid in C
  Vec3<S> v_centroid_C = Vec3<S>::Zero();   //!< [m/s]
  Mat6<S> centroid_cov = Mat6<S>::Zero();   //!< [m^2, m^2/s^2]
  S t_s = S(0);                             //!< [s] time of the last frame
  S last_rate_nis = S(0);                   //!< NIS of the last rate update (chi-square, 3 dof)
  S last_rot_sigma_rad = S(0);              //!< [rad] one-sigma of the last increment's rotation
  /// Confidence of the last frame in [0, 1]: 1 when accepted with NIS at its mean (3), falling as
  /// exp(-(NIS - 3)/6) above it, 0 when rejected or failed.
  S confidence = S(0);
};

template <typename S>
class MotionTracker {
 public:
  Status configure(const TrackerConfig<S>& cfg);
  void reset();

  /// One frame: the estimator's increment between frames t-K and t (any status: a failed frame
  /// is propagated with the rate estimate and counted), at time t_s [s]. Returns the update's
  /// status: kOk, kRejected (gated out; the state is propagated and kept), kBadTime (t_s not
  /// increasing), the increment's own failure status, or kNotInitialised.
  Status update(const EstimateResult<S>& inc, S t_s);

  /// The constant-rate prediction of the next increment (over K frames), for the estimator's prior.
  bool predict_increment(Vec3<S>& sigma, Vec3<S>& r_c) const;

  const TrackerState<S>& state() const { return st_; }

  /// omega_TC_C [rad/s] from an increment's MRP over dt [s]: A(sigma) = exp(dt [omega x]) as the
  /// rotation of points, i.e. the passive DCM of the rotation vector phi = -omega dt.
  static Vec3<S> rate_from_increment(const Vec3<S>& sigma, S dt);
  /// The inverse: the increment's MRP for a rate over dt.
  static Vec3<S> increment_from_rate(const Vec3<S>& omega, S dt);

 private:
  void propagate(S dt);
  TrackerConfig<S> cfg_;
  TrackerState<S> st_;
  bool configured_ = false;
  bool have_time_ = false;
  // Ring of the last K accumulated attitudes: frame t composes onto frame t-K.
  Vec3<S> ring_[cap::kMaxKeyFrameSpacing];
  std::uint64_t ring_count_ = 0;
};

}  // namespace stereonav
