// The FILTER slot of the flight pipeline (paper 002): FILTER_CONFIGURE, FILTER_FRAME and the
// FILTER_ESTIMATE encoder. Each frame runs RelativeNavFilter exactly as the formation campaign
// (stereonav.montecarlo.formation.run_filter) drives it: the first frame after FILTER_CONFIGURE
// or RESET is processed at the initial state, every later one is predict(t - t_last) (eq 4),
// update_bearing(uv_L) (step 1) and update_stereo(uv_L, uv_R) (step 2, the same pixels), so that
// the two give bit-identical estimates. Layouts: packet_defs.hpp and docs/packets.md.
#include <cmath>

#include "payload_codec.hpp"
#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/byte_order.hpp"

namespace stereonav {

using namespace io;
using namespace io::codec;

// FILTER_CONFIGURE (docs/packets.md): the configuration is checked by a scratch filter
// (configure + initialise) before it replaces the running one, so a refused FILTER_CONFIGURE
// leaves the running filter and its estimate untouched. detail of CONFIG_REJECTED: 1 camera,
// 2 filter settings (noise, gates, model), 3 initial state, covariance, chief state or attitude.
template <typename S>
void Pipeline<S>::tc_filter_configure(const PrimaryHeader& h, const std::uint8_t* p) {
  RelativeNavConfig<S> c;
  c.camera.focal_px = static_cast<S>(get_f64(p + 0));
  c.camera.cx_px = static_cast<S>(get_f64(p + 8));
  c.camera.cy_px = static_cast<S>(get_f64(p + 16));
  c.camera.baseline_m = static_cast<S>(get_f64(p + 24));
  c.pixel_sigma_px = static_cast<S>(get_f64(p + 32));
  c.match_sigma_px = static_cast<S>(get_f64(p + 40));
  c.accel_psd = static_cast<S>(get_f64(p + 48));
  c.mu = static_cast<S>(get_f64(p + 56));
  c.max_substep_s = static_cast<S>(get_f64(p + 64));
  c.gate_bearing_chi2 = static_cast<S>(get_f64(p + 72));
  c.gate_depth_chi2 = static_cast<S>(get_f64(p + 80));
  c.gate_stereo_chi2 = static_cast<S>(get_f64(p + 88));
  c.max_depth_rel_sigma = static_cast<S>(get_f64(p + 96));
  c.r_camera_C = get_vec3<S>(p + 104);
  c.bearing_iterations = get_u32(p + 128);
  const std::uint8_t model = get_u8(p + 132);     // StereoModel: 0 decorrelated, 1 independent, 2 disparity
  const std::uint8_t dynamics = get_u8(p + 133);  // RelativeDynamics: 0 eq 4, 1 two-body, 2 two-body + J2
  if (model <= 2) c.stereo_model = static_cast<StereoModel>(model);
  if (dynamics <= 2) c.dynamics = static_cast<RelativeDynamics>(dynamics);  // j2, r_earth_m: flight defaults
  FilterInit in;
  get_dense(p + 136, in.x0);
  get_upper(p + 184, in.P0);
  in.r_chief_N = get_vec3<S>(p + 352);
  in.v_chief_N = get_vec3<S>(p + 376);
  get_dense(p + 400, in.dcm_CN);

  std::uint32_t part = 0;
  Status why = c.camera.validate();
  if (!ok(why)) {
    part = 1;
  } else if (model > 2 || dynamics > 2 || get_u16(p + 134) != 0) {  // the two models and the reserved bytes
    part = 2;
    why = Status::kInvalidArgument;
  } else if (!ok(why = filter_rx_.configure(c))) {
    part = 2;
  } else if (!ok(why = filter_rx_.initialise(in.x0, in.P0, in.r_chief_N, in.v_chief_N, in.dcm_CN))) {
    part = 3;
  }
  if (part != 0) {
    emit_event(EventCode::kConfigRejected, Severity::kError, why, h.apid, h.seq_count, part);
    return;
  }
  filter_cfg_ = c;
  filter_init_ = in;
  filter_configured_ = true;
  reset_filter();
  if (!filter_configured_) {  // checked by the scratch filter above, so only a defect lands here
    emit_event(EventCode::kConfigRejected, Severity::kError, Status::kInvalidArgument, h.apid, h.seq_count, 3u);
    return;
  }
  emit_event(EventCode::kConfigured, Severity::kInfo, Status::kOk, h.apid, h.seq_count, 0);
}

// Back to the state right after FILTER_CONFIGURE: the filter re-configured and re-initialised at
// the configured x0, P0, chief state and attitude; the next frame is the first (no prediction).
template <typename S>
void Pipeline<S>::reset_filter() {
  filter_have_time_ = false;
  filter_last_t_s_ = 0.0;
  if (!filter_configured_) return;
  filter_configured_ = ok(filter_.configure(filter_cfg_)) &&
                       ok(filter_.initialise(filter_init_.x0, filter_init_.P0, filter_init_.r_chief_N,
                                             filter_init_.v_chief_N, filter_init_.dcm_CN));
}

// FILTER_FRAME: pixels -> [predict over the time since the last frame] -> bearing (step 1) ->
// stereo (step 2) -> FILTER_ESTIMATE, each stage timed (decode, estimate = the two updates,
// track = the prediction, encode). A frame whose time is not finite, or whose update mask or
// reserved bytes are out of their set, is refused (FRAME_REJECTED) before the filter sees it;
// anything the filter refuses (time not increasing, pixels that do not triangulate, gated
// innovations) leaves its state as it was and is reported in the FILTER_ESTIMATE statuses.
template <typename S>
void Pipeline<S>::run_filter_frame(const PrimaryHeader& h, const std::uint8_t* p, std::uint64_t t0) {
  ++counters_.frames_received;
  if (!frame_admissible(h, Mode::kFilter, filter_configured_, 1u)) return;
  const std::uint32_t frame_id = get_u32(p);
  const double t_s = get_f64(p + 4);
  const std::uint8_t mask = get_u8(p + 12);
  if (!std::isfinite(t_s) || mask > 3u || get_u8(p + 13) != 0 || get_u16(p + 14) != 0) {
    emit_event(EventCode::kFrameRejected, Severity::kError,
               std::isfinite(t_s) ? Status::kInvalidArgument : Status::kNonFinite, h.apid, h.seq_count, mask);
    return;
  }
  const Vec2<S> uvL(static_cast<S>(get_f64(p + 16)), static_cast<S>(get_f64(p + 24)));
  const Vec2<S> uvR(static_cast<S>(get_f64(p + 32)), static_cast<S>(get_f64(p + 40)));
  const std::uint64_t t1 = cycles_.now();
  // Time update (eq 4) from the last processed frame; the first frame is at the initial state.
  Status sp = Status::kNotInitialised;
  if (filter_have_time_) sp = filter_.predict(static_cast<S>(t_s - filter_last_t_s_));
  const bool time_ok = !filter_have_time_ || ok(sp);
  if (time_ok) {
    filter_have_time_ = true;
    filter_last_t_s_ = t_s;
  }
  const std::uint64_t t2 = cycles_.now();
  // Measurement updates (steps 1 and 2); skipped when the time update was refused, so that a
  // frame out of order never updates the state at the wrong epoch.
  Status sb = Status::kNotInitialised, ss = Status::kNotInitialised;
  if (time_ok && (mask & 1u) != 0) sb = filter_.update_bearing(uvL);
  if (time_ok && (mask & 2u) != 0) ss = filter_.update_stereo(uvL, uvR);
  const std::uint64_t t3 = cycles_.now();
  const bool good = time_ok && (ok(sb) || ok(ss));
  last_estimate_status_ = (mask & 1u) != 0 ? sb : ss;  // HOUSEKEEPING: the bearing (else the stereo) update
  last_tracker_status_ = sp;                            // and the time update
  if (good) ++counters_.frames_ok;

  // FILTER_ESTIMATE payload (docs/packets.md): the filter's state after this frame (the last good
  // one when nothing was applied).
  const RelativeNavInfo<S>& I = filter_.info();
  std::uint8_t* b = payload_;
  put_estimate_head(b, frame_id, t_s, mode_);
  put_u8(b + 13, static_cast<std::uint8_t>(sp));
  put_u8(b + 14, static_cast<std::uint8_t>(sb));
  put_u8(b + 15, static_cast<std::uint8_t>(ss));
  put_u8(b + 16, static_cast<std::uint8_t>((filter_.initialised() ? 1u : 0u) | (ok(sp) ? 2u : 0u) |
                                           (ok(sb) ? 4u : 0u) | (ok(ss) ? 8u : 0u) |
                                           (sb == Status::kRejected ? 16u : 0u) |
                                           (ss == Status::kRejected ? 32u : 0u)));
  put_u8(b + 17, ok(ss) ? I.stereo_dof : static_cast<std::uint8_t>(0));
  put_u8(b + 18, ok(sb) ? I.bearing_iterations : static_cast<std::uint8_t>(0));
  put_u8(b + 19, mask);
  put_u32(b + 20, I.steps);
  put_u32(b + 24, I.bearing_accepted);
  put_u32(b + 28, I.bearing_rejected);
  put_u32(b + 32, I.stereo_accepted);
  put_u32(b + 36, I.stereo_rejected);
  put_f64(b + 40, (ok(sb) || sb == Status::kRejected) ? static_cast<double>(I.nis_bearing) : 0.0);
  put_f64(b + 48, (ok(ss) || ss == Status::kRejected) ? static_cast<double>(I.nis_stereo) : 0.0);
  put_dense(b + 56, filter_.x());
  put_upper(b + 104, filter_.P());
  put_dense(b + 272, filter_.r_chief_N());
  put_dense(b + 296, filter_.v_chief_N());
  end_frame(encode_tm(TmApid::kFilterEstimate, payload_, kFilterEstimatePayload), t0, t1, t2, t3);
  periodic_housekeeping();
}

// The members defined here, for the two scalar types of pipeline.cpp's `template class`.
#define STEREONAV_PIPELINE_FILTER(S)                                                                  \
  template void Pipeline<S>::tc_filter_configure(const PrimaryHeader&, const std::uint8_t*);          \
  template void Pipeline<S>::run_filter_frame(const PrimaryHeader&, const std::uint8_t*, std::uint64_t); \
  template void Pipeline<S>::reset_filter();
STEREONAV_PIPELINE_FILTER(float)
STEREONAV_PIPELINE_FILTER(double)
#undef STEREONAV_PIPELINE_FILTER

}  // namespace stereonav
