// Motion tracker: MRP accumulation, constant-rate Kalman filter on omega, constant-velocity
// filter on the centroid. See the header.
#include "stereonav/estimation/motion_tracker.hpp"

#include <cmath>

#include "stereonav/geometry/stereo_covariance.hpp"
#include "stereonav/math/mrp.hpp"

namespace stereonav {

template <typename S>
Status TrackerConfig<S>::validate() const {
  if (!(dt_s > S(0)) || !is_finite(dt_s)) return Status::kBadTime;
  if (key_frame_spacing < 1 || key_frame_spacing > cap::kMaxKeyFrameSpacing) return Status::kOutOfRange;
  if (!(omega_noise >= S(0)) || !(accel_noise >= S(0)) || !(centroid_bias_sigma_m >= S(0))) return Status::kOutOfRange;
  if (!is_finite(omega_noise) || !is_finite(accel_noise) || !is_finite(centroid_bias_sigma_m)) return Status::kOutOfRange;
  if (!(gate_chi2 > S(0)) || !(initial_omega_sigma > S(0)) || !(initial_velocity_sigma > S(0))) return Status::kOutOfRange;
  // Physical upper bounds (found by fuzzing: a finite but huge noise density overflowed the
  // covariance propagation to Inf): documented in motion_tracker.hpp.
  if (!(omega_noise <= S(1)) || !(accel_noise <= S(100)) || !(centroid_bias_sigma_m <= S(100)) ||
      !(gate_chi2 <= S(1e6)) || !(initial_omega_sigma <= S(10)) || !(initial_velocity_sigma <= S(1e3)) ||
      !(min_increment_snr <= S(1e3)))
    return Status::kOutOfRange;
  if (!is_finite(max_gap_s) || !(max_gap_s >= dt_s * static_cast<S>(key_frame_spacing)) ||
      !(max_gap_s <= S(kMaxTrackerGapS)))
    return Status::kBadTime;
  if (!(min_increment_snr >= S(0)) || !is_finite(min_increment_snr)) return Status::kOutOfRange;
  return Status::kOk;
}

template <typename S>
Vec3<S> MotionTracker<S>::rate_from_increment(const Vec3<S>& sigma, S dt) {
  // Principal rotation vector of the passive DCM: phi = 4 atan|sigma| sigma/|sigma|; omega = -phi/dt.
  const Vec3<S> s = mrp_short(sigma);
  const S n = s.norm();
  if (!(n > S(0))) return Vec3<S>::Zero();
  return -(S(4) * std::atan(n) / n / dt) * s;
}

template <typename S>
Vec3<S> MotionTracker<S>::increment_from_rate(const Vec3<S>& omega, S dt) {
  const Vec3<S> phi = -omega * dt;
  const S a = phi.norm();
  if (!(a > S(0))) return Vec3<S>::Zero();
  return phi * (std::tan(a / S(4)) / a);
}

template <typename S>
Status MotionTracker<S>::configure(const TrackerConfig<S>& cfg) {
  const Status s = cfg.validate();
  if (!ok(s)) return s;
  cfg_ = cfg;
  configured_ = true;
  reset();
  return Status::kOk;
}

namespace {

/// The symmetric matrix of a 3x3 covariance's upper triangle (the 3x3 inverses read only that
/// triangle): a lower triangle that disagrees is ignored, not carried into the Joseph updates
/// (found by fuzzing: 1.8e308 below the diagonal of an increment's covariance passed the SPD
/// test, overflowed R to Inf and turned the rate covariance into NaN).
template <typename S>
Mat3<S> upper_symmetric(const Mat3<S>& C) {
  Mat3<S> out = C;
  out(1, 0) = C(0, 1);
  out(2, 0) = C(0, 2);
  out(2, 1) = C(1, 2);
  return out;
}

}  // namespace

template <typename S>
void MotionTracker<S>::reset() {
  st_ = TrackerState<S>();
  st_.omega_cov = Mat3<S>::Identity() * (cfg_.initial_omega_sigma * cfg_.initial_omega_sigma);
  have_time_ = false;
  ring_count_ = 0;
  for (std::size_t i = 0; i < cap::kMaxKeyFrameSpacing; ++i) ring_[i].setZero();
}

// Time update over dt [s]: rate random walk; centroid constant velocity with white acceleration
// (the discrete Q of the continuous white-noise acceleration model).
template <typename S>
void MotionTracker<S>::propagate(S dt) {
  st_.omega_cov += Mat3<S>::Identity() * (cfg_.omega_noise * dt);
  if (st_.centroid_initialised) {
    st_.r_centroid_C += st_.v_centroid_C * dt;
    Mat6<S> F = Mat6<S>::Identity();
    F.template topRightCorner<3, 3>() = Mat3<S>::Identity() * dt;
    Mat6<S> Q = Mat6<S>::Zero();
    const S q = cfg_.accel_noise;
    Q.template topLeftCorner<3, 3>() = Mat3<S>::Identity() * (q * dt * dt * dt / S(3));
    Q.template topRightCorner<3, 3>() = Mat3<S>::Identity() * (q * dt * dt / S(2));
    Q.template bottomLeftCorner<3, 3>() = Mat3<S>::Identity() * (q * dt * dt / S(2));
    Q.template bottomRightCorner<3, 3>() = Mat3<S>::Identity() * (q * dt);
    st_.centroid_cov = F * st_.centroid_cov * F.transpose() + Q;
  }
}

template <typename S>
Status MotionTracker<S>::update(const EstimateResult<S>& inc, S t_s) {
  if (!configured_) return Status::kNotInitialised;
  // Refused, state kept: a time that is not finite, does not increase, or leaves a gap longer
  // than max_gap_s (the propagation would lose all meaning; found by fuzzing: a gap of 1e308 s
  // overflowed the centroid covariance to Inf).
  if (!is_finite(t_s) || (have_time_ && (!(t_s > st_.t_s) || !(t_s - st_.t_s <= cfg_.max_gap_s)))) {
    st_.status = Status::kBadTime;
    st_.confidence = S(0);
    return st_.status;
  }
  const S dt_frame = have_time_ ? t_s - st_.t_s : cfg_.dt_s;
  const S dt_inc = cfg_.dt_s * static_cast<S>(cfg_.key_frame_spacing);
  propagate(dt_frame);
  st_.t_s = t_s;
  have_time_ = true;
  ++st_.frames;

  // Attitude: compose onto the attitude K frames back (ring buffer), or propagate with the rate.
  const std::size_t K = cfg_.key_frame_spacing;
  const std::size_t slot = static_cast<std::size_t>(ring_count_ % K);
  const Vec3<S> base = ring_count_ >= K ? ring_[slot] : Vec3<S>::Zero();
  Vec3<S> incr = increment_from_rate(st_.omega_TC_C, dt_inc);
  Status result = inc.status;
  const bool finite_inc = all_finite(inc.sigma) && all_finite(inc.covariance) && all_finite(inc.centroid_t1_C) &&
                          all_finite(inc.centroid_cov);
  // An increment flagged OK with a non-finite field is refused as such, never counted as an
  // update (found by fuzzing: it used to return kOk without updating anything).
  if (ok(inc.status) && !finite_inc) result = Status::kNonFinite;
  // Its rotation covariance must be a covariance (bad-input catalogue: an indefinite one would
  // make the Joseph update lose positive-definiteness, and sqrt(trace) a NaN).
  const Mat3<S> C_rot = upper_symmetric(Mat3<S>(inc.covariance.template topLeftCorner<3, 3>()));  // [rad^2]
  const Mat3<S> C_cen = upper_symmetric(inc.centroid_cov);                                       // [m^2]
  Mat3<S> Rinv;
  const bool spd_inc = finite_inc && inverse_spd3(C_rot, Rinv);
  if (ok(inc.status) && finite_inc && !spd_inc) result = Status::kNotPositiveDefinite;
  const bool good = ok(inc.status) && spd_inc;
  if (good) {
    // Rate update: z = omega from the increment, R = Cov(dtheta)/dt^2, inflated by K because
    // overlapping key-frame increments share frames (their errors are correlated).
    const Vec3<S> z = rate_from_increment(inc.sigma, dt_inc);
    const Mat3<S> R = C_rot * (static_cast<S>(K) / (dt_inc * dt_inc));
    st_.last_rot_sigma_rad = std::sqrt(C_rot.trace());
    const S snr = (z.norm() * dt_inc) / (st_.last_rot_sigma_rad > S(0) ? st_.last_rot_sigma_rad : S(1));
    const bool weak = cfg_.min_increment_snr > S(0) && snr < cfg_.min_increment_snr;
    if (weak) ++st_.weak;
    const Vec3<S> y = z - st_.omega_TC_C;
    const Mat3<S> Sm = st_.omega_cov + R;
    Mat3<S> Si;
    if (weak) {
      result = Status::kRejected;  // uninformative about the rate: propagate, keep sigma honest
      incr = inc.sigma;            // still the best estimate of this increment's attitude change
    } else if (!inverse_spd3(Sm, Si)) {
      result = Status::kNotPositiveDefinite;
    } else {
      const S nis = y.dot(Si * y);
      st_.last_rate_nis = nis;
      // The first updates set the rate (the initial sigma is wide): never gate those.
      if (st_.accepted >= 3 && nis > cfg_.gate_chi2) {
        ++st_.rejected;
        result = Status::kRejected;
      } else {
        const Mat3<S> Kg = st_.omega_cov * Si;
        const Mat3<S> IK = Mat3<S>::Identity() - Kg;
        st_.omega_TC_C += Kg * y;
        st_.omega_cov = IK * st_.omega_cov * IK.transpose() + Kg * R * Kg.transpose();  // Joseph form
        st_.omega_cov = ((st_.omega_cov + st_.omega_cov.transpose()) * S(0.5)).eval();  // eval: no aliasing
        st_.rate_initialised = true;
        ++st_.accepted;
        incr = inc.sigma;
        result = Status::kOk;
      }
    }
    // Centroid: the mean of the inlier points at t (visible surface), bias variance added.
    Mat3<S> Rc = C_cen + Mat3<S>::Identity() * (cfg_.centroid_bias_sigma_m * cfg_.centroid_bias_sigma_m);
    Mat3<S> Rci;
    if ((ok(result) || weak) && inverse_spd3(Rc, Rci)) {  // the centroid's R must be a covariance too
      if (!st_.centroid_initialised) {
        st_.r_centroid_C = inc.centroid_t1_C;
        st_.v_centroid_C.setZero();
        st_.centroid_cov.setZero();
        st_.centroid_cov.template topLeftCorner<3, 3>() = Rc;
        st_.centroid_cov.template bottomRightCorner<3, 3>() =
            Mat3<S>::Identity() * (cfg_.initial_velocity_sigma * cfg_.initial_velocity_sigma);
        st_.centroid_initialised = true;
      } else {
        const Vec3<S> yc = inc.centroid_t1_C - st_.r_centroid_C;
        const Mat3<S> Sc = st_.centroid_cov.template topLeftCorner<3, 3>() + Rc;
        Mat3<S> Sci;
        if (inverse_spd3(Sc, Sci) && yc.dot(Sci * yc) <= cfg_.gate_chi2 * S(4)) {
          const Eigen::Matrix<S, 6, 3> Kc = st_.centroid_cov.template leftCols<3>() * Sci;
          Eigen::Matrix<S, 3, 1> dx = yc;
          st_.r_centroid_C += Kc.template topRows<3>() * dx;
          st_.v_centroid_C += Kc.template bottomRows<3>() * dx;
          Eigen::Matrix<S, 3, 6> H = Eigen::Matrix<S, 3, 6>::Zero();
          H.template leftCols<3>() = Mat3<S>::Identity();
          const Mat6<S> IKH = Mat6<S>::Identity() - Kc * H;
          st_.centroid_cov = IKH * st_.centroid_cov * IKH.transpose() + Kc * Rc * Kc.transpose();
          st_.centroid_cov = ((st_.centroid_cov + st_.centroid_cov.transpose()) * S(0.5)).eval();  // eval: no aliasing
        }
      }
    }
  }
  const Vec3<S> acc = mrp_compose_unchecked<S>(base, incr);
  ring_[slot] = all_finite(acc) ? acc : base;
  ++ring_count_;
  st_.sigma_acc = ring_[slot];
  st_.confidence = ok(result) ? std::exp(-(st_.last_rate_nis > S(3) ? st_.last_rate_nis - S(3) : S(0)) / S(6))
                              : S(0);
  st_.status = result;
  return result;
}

template <typename S>
bool MotionTracker<S>::predict_increment(Vec3<S>& sigma, Vec3<S>& r_c) const {
  if (!st_.rate_initialised || !st_.centroid_initialised) return false;
  const S dt = cfg_.dt_s * static_cast<S>(cfg_.key_frame_spacing);
  sigma = increment_from_rate(st_.omega_TC_C, dt);
  // The centroid c moves to c + v dt and rotates in place: c1 = A (c0 - r_c) => r_c = c0 - A^T c1.
  // The next increment links frame t-K+1 to t+1; the tracked centroid is at frame t.
  const Mat3<S> A = dcm_from_mrp(sigma);
  const Vec3<S> c0 = st_.r_centroid_C - st_.v_centroid_C * (dt - cfg_.dt_s);
  const Vec3<S> c1 = c0 + st_.v_centroid_C * dt;
  r_c = c0 - A.transpose() * c1;
  return all_finite(sigma) && all_finite(r_c);
}

template class MotionTracker<float>;
template class MotionTracker<double>;
template struct TrackerConfig<float>;
template struct TrackerConfig<double>;

}  // namespace stereonav
