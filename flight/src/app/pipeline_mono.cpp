// The MONO_POSE slot of the flight pipeline (paper 001): MONO_CONFIGURE, MONO_FRAME and the
// MONO_ESTIMATE encoder. Each frame runs MonoPoseEstimator with the previous estimate propagated
// by the rigid-body dynamics (eqs 1-2, mono_predict) as its prior, exactly as the binding's
// whole-separation runner stereonav.flight.estimate_separation chains it, so that the two give
// bit-identical estimates. Layouts: packet_defs.hpp and docs/packets.md.
#include "payload_codec.hpp"
#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/byte_order.hpp"
#include "stereonav/math/krylov.hpp"

namespace stereonav {

using namespace io;
using namespace io::codec;


// MONO_CONFIGURE (docs/packets.md): every field is checked before anything is applied, so a
// refused configuration leaves the running one (and its prior chain) untouched. detail of
// CONFIG_REJECTED: 1 camera, 2 estimator (DE and flags), 3 dynamics, 4 markers.
template <typename S>
void Pipeline<S>::tc_mono_configure(const PrimaryHeader& h, const std::uint8_t* p) {
  MonoCamera<S> cam;
  cam.focal_px = static_cast<S>(get_f64(p + 0));
  cam.cx_px = static_cast<S>(get_f64(p + 8));
  cam.cy_px = static_cast<S>(get_f64(p + 16));
  MonoPoseConfig<S> c;
  c.de.population = get_u32(p + 24);
  c.de.generations = get_u32(p + 28);
  c.de.F = static_cast<S>(get_f64(p + 32));
  c.de.CR = static_cast<S>(get_f64(p + 40));
  const std::uint8_t strategy = get_u8(p + 48), position = get_u8(p + 49), refine = get_u8(p + 50),
                     use_prior = get_u8(p + 51);
  c.de.strategy = strategy == 1 ? DeStrategy::kBest1Bin : DeStrategy::kRand1Bin;
  c.position = position == 1 ? MonoPositionMethod::kEq6 : MonoPositionMethod::kLeastSquares;
  c.refine = refine == 1;
  c.prior_half_width_rad = static_cast<S>(get_f64(p + 52));
  c.target_rms_px = static_cast<S>(get_f64(p + 60));
  c.min_depth_m = static_cast<S>(get_f64(p + 68));
  c.seed = get_u64(p + 76);
  RigidBodyParams<S> body;
  body.inertia_kgm2 = get_vec3<S>(p + 84);
  body.gg_rate2_s2 = static_cast<S>(get_f64(p + 108));
  body.r_hat_C = get_vec3<S>(p + 116);
  body.omega_CN_C = get_vec3<S>(p + 140);
  const S dt_s = static_cast<S>(get_f64(p + 164));
  const std::uint32_t steps = get_u32(p + 172);
  const Vec3<S> omega0 = get_vec3<S>(p + 176);
  const std::uint8_t have_prior0 = get_u8(p + 200);
  const Vec3<S> prior0 = get_vec3<S>(p + 204);
  const std::size_t n = get_u16(p + 228);
  for (std::size_t i = 0; i < n && i < cap::kMaxMarkers; ++i)
    mono_rx_markers_[i] = get_vec3<S>(p + kMonoConfigureHeaderPayload + kMonoMarkerBytes * i);

  std::uint32_t part = 0;
  Status why = cam.validate();
  if (!ok(why)) {
    part = 1;
  } else if (strategy > 1 || position > 1 || refine > 1 || use_prior > 1 || have_prior0 > 1) {
    part = 2;
    why = Status::kInvalidArgument;
  } else if (!ok(why = c.validate())) {
    part = 2;
  } else if (!ok(why = body.validate())) {
    part = 3;
  } else if (!is_finite(dt_s) || !(dt_s > S(0)) || !all_finite(omega0) || !all_finite(prior0)) {
    part = 3;
    why = Status::kNonFinite;
    if (is_finite(dt_s) && !(dt_s > S(0))) why = Status::kBadTime;
  } else if (steps < 1 || steps > cap::kMaxRk4Steps) {
    part = 3;
    why = Status::kOutOfRange;
  } else if (n > cap::kMaxMarkers || n < 3) {
    part = 4;
    why = n < 3 ? Status::kTooFewPoints : Status::kCapacityExceeded;
  } else {
    for (std::size_t i = 0; i < n; ++i)
      if (!all_finite(mono_rx_markers_[i])) {
        part = 4;
        why = Status::kNonFinite;
        break;
      }
    if (part == 0 && !markers_span_a_plane<S>(mono_rx_markers_, nullptr, n)) {  // the estimator would refuse it
      part = 4;
      why = Status::kDegenerate;
    }
  }
  if (part != 0) {
    emit_event(EventCode::kConfigRejected, Severity::kError, why, h.apid, h.seq_count, part);
    return;
  }
  for (std::size_t i = 0; i < n; ++i) mono_markers_[i] = mono_rx_markers_[i];
  mono_cam_ = cam;
  mono_cfg_ = c;
  mono_n_ = n;
  mono_body_ = body;
  mono_dt_s_ = dt_s;
  mono_rk4_steps_ = steps;
  mono_use_prior_ = use_prior == 1;
  mono_omega0_TN_T_ = omega0;
  mono_prior0_rad_ = prior0;
  mono_have_prior0_ = have_prior0 == 1;
  mono_configured_ = true;
  reset_mono_chain();
  if (!mono_configured_) {  // validated above, so only a defect lands here
    emit_event(EventCode::kConfigRejected, Severity::kError, Status::kInvalidArgument, h.apid, h.seq_count, 2u);
    return;
  }
  emit_event(EventCode::kConfigured, Severity::kInfo, Status::kOk, h.apid, h.seq_count, 0);
}

// Back to the state right after MONO_CONFIGURE: the estimator re-configured (its PRNG reseeded)
// and the prior chain restarted from omega0 and prior0, as a fresh estimate_separation run.
template <typename S>
void Pipeline<S>::reset_mono_chain() {
  mono_state_ = RigidBodyState<S>();
  mono_state_.omega_TN_T = mono_omega0_TN_T_;
  mono_prior_rad_ = Vec3<S>::Zero();
  mono_have_prior_ = false;
  mono_result_ = MonoPoseResult<S>();
  if (!mono_configured_) return;
  if (mono_have_prior0_) {
    mono_prior_rad_ = mono_prior0_rad_;
    mono_state_.dcm_TC = dcm_from_krylov(mono_prior0_rad_(0), mono_prior0_rad_(1), mono_prior0_rad_(2));
    mono_have_prior_ = true;
  }
  mono_configured_ = ok(mono_.configure(mono_cam_, mono_markers_, mono_n_, mono_cfg_));
}

// MONO_FRAME: pixels -> MonoPoseEstimator (prior: the dynamics prediction from the last frame,
// paper 001 step 8) -> the chain update -> MONO_ESTIMATE, each stage timed (decode, estimate,
// track = the prediction, encode).
template <typename S>
void Pipeline<S>::run_mono_frame(const PrimaryHeader& h, const std::uint8_t* p, std::size_t n, std::uint64_t t0) {
  ++counters_.frames_received;
  const std::size_t count = (n - kMonoFrameHeaderPayload) / kMonoRowBytes;
  if (!frame_admissible(h, Mode::kMonoPose, mono_configured_, static_cast<std::uint32_t>(count))) return;
  if (count != mono_n_) {  // one row per configured marker, in configuration order
    emit_event(EventCode::kFrameRejected, Severity::kError, Status::kInvalidArgument, h.apid, h.seq_count,
               static_cast<std::uint32_t>(count));
    return;
  }
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint8_t* r = p + kMonoFrameHeaderPayload + kMonoRowBytes * i;
    if (get_u8(r + 16) > 1) {
      emit_event(EventCode::kFrameRejected, Severity::kError, Status::kInvalidArgument, h.apid, h.seq_count,
                 static_cast<std::uint32_t>(count));
      return;
    }
    mono_uv_[i] = Vec2<S>(static_cast<S>(get_f64(r)), static_cast<S>(get_f64(r + 8)));
    mono_vis_[i] = get_u8(r + 16) == 1;
  }
  const std::uint32_t frame_id = get_u32(p);
  const double t_s = get_f64(p + 4);
  const std::uint64_t t1 = cycles_.now();
  const bool prior_on = mono_use_prior_ && mono_have_prior_;
  mono_.estimate(mono_uv_, mono_vis_, prior_on ? &mono_prior_rad_ : nullptr, mono_result_);
  const std::uint64_t t2 = cycles_.now();
  const MonoPoseResult<S>& R = mono_result_;
  const bool good = ok(R.status);
  // The prior chain of estimate_separation: the estimate (if good) propagated by eqs 1-2; on a
  // failed frame the chain continues from the propagated state.
  if (good) mono_state_.dcm_TC = R.dcm_TC;
  bool predicted = false;
  if (good || mono_have_prior_) {
    RigidBodyState<S> next;
    Vec3<S> kp;
    if (ok(mono_predict(mono_body_, mono_state_, mono_dt_s_, mono_rk4_steps_, next, kp))) {
      mono_state_ = next;
      mono_prior_rad_ = kp;
      mono_have_prior_ = true;
      predicted = true;
    }
  }
  const std::uint64_t t3 = cycles_.now();
  last_estimate_status_ = R.status;
  last_tracker_status_ = predicted ? Status::kOk : Status::kNotInitialised;  // the dynamics prediction
  if (good) ++counters_.frames_ok;

  // MONO_ESTIMATE payload (docs/packets.md): pose fields are zero when the estimate failed.
  std::uint8_t* b = payload_;
  const Vec3<S> zero = Vec3<S>::Zero();
  put_estimate_head(b, frame_id, t_s, mode_);
  put_u8(b + 13, static_cast<std::uint8_t>(R.status));
  put_u8(b + 14, static_cast<std::uint8_t>((R.used_prior ? 1u : 0u) | (good && R.eq6_ok ? 2u : 0u) |
                                           (predicted ? 4u : 0u) | (mono_have_prior_ ? 8u : 0u)));
  put_u8(b + 15, 0u);
  put_u32(b + 16, R.generations);
  put_u32(b + 20, R.evaluations);
  put_u32(b + 24, good ? R.markers_used : 0u);
  put_u32(b + 28, good ? R.refine_iterations : 0u);
  put_dense(b + 32, good ? R.krylov_rad : zero);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      put_f64(b + 56 + 8 * (3 * i + j), good ? static_cast<double>(R.dcm_TC(i, j)) : 0.0);
  put_dense(b + 128, good ? R.r_TC_C : zero);
  put_dense(b + 152, good ? R.r_TC_C_eq6 : zero);
  put_dense(b + 176, good ? R.r_TC_C_ls : zero);
  put_f64(b + 200, good ? static_cast<double>(R.cost_px) : 0.0);
  put_f64(b + 208, good ? static_cast<double>(R.cost_de_px) : 0.0);
  put_f64(b + 216, good ? static_cast<double>(R.rms_px) : 0.0);
  put_dense(b + 224, mono_have_prior_ ? mono_prior_rad_ : zero);
  end_frame(encode_tm(TmApid::kMonoEstimate, payload_, kMonoEstimatePayload), t0, t1, t2, t3);
  periodic_housekeeping();
}

// The members defined here, for the two scalar types of pipeline.cpp's `template class`.
#define STEREONAV_PIPELINE_MONO(S)                                                                     \
  template void Pipeline<S>::tc_mono_configure(const PrimaryHeader&, const std::uint8_t*);             \
  template void Pipeline<S>::run_mono_frame(const PrimaryHeader&, const std::uint8_t*, std::size_t,    \
                                            std::uint64_t);                                            \
  template void Pipeline<S>::reset_mono_chain();
STEREONAV_PIPELINE_MONO(float)
STEREONAV_PIPELINE_MONO(double)
#undef STEREONAV_PIPELINE_MONO

}  // namespace stereonav
