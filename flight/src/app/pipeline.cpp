// The flight pipeline: dispatch of telecommands and frames, the stereo-motion path (paper 000:
// estimator + tracker, the tracker's constant-rate prediction as each estimate's prior, as
// stereonav.flight.track_sequence runs it) and the telemetry encoders. Layouts: packet_defs.hpp
// and docs/packets.md.
#include "stereonav/app/pipeline.hpp"

#include "payload_codec.hpp"
#include "stereonav/io/byte_order.hpp"

namespace stereonav {

using namespace io;
using namespace io::codec;

namespace {
constexpr std::size_t tm_index(TmApid a) { return static_cast<std::size_t>(static_cast<std::uint16_t>(a) - 0x100u); }

/// Slot of a telecommand APID for the sequence-count check; kTcSlots when unknown.
std::size_t tc_slot(std::uint16_t apid) {
  switch (static_cast<TcApid>(apid)) {
    case TcApid::kConfigure: return 0;
    case TcApid::kReset: return 1;
    case TcApid::kSetMode: return 2;
    case TcApid::kRequestHk: return 3;
    case TcApid::kFrame: return 4;
    case TcApid::kMonoConfigure: return 5;
    case TcApid::kMonoFrame: return 6;
    case TcApid::kFilterConfigure: return 7;
    case TcApid::kFilterFrame: return 8;
  }
  return 9;
}

/// Expected payload length of a known telecommand (FRAME: from its landmark count).
bool payload_length_ok(std::uint16_t apid, const std::uint8_t* p, std::size_t n) {
  switch (static_cast<TcApid>(apid)) {
    case TcApid::kConfigure: return n == kConfigurePayload;
    case TcApid::kReset: return n == kResetPayload;
    case TcApid::kSetMode: return n == kSetModePayload;
    case TcApid::kRequestHk: return n == kRequestHkPayload;
    case TcApid::kFrame:
      return n >= kFrameHeaderPayload && n == kFrameHeaderPayload + kFrameRowBytes * get_u16(p + 12);
    case TcApid::kMonoConfigure:
      return n >= kMonoConfigureHeaderPayload &&
             n == kMonoConfigureHeaderPayload + kMonoMarkerBytes * get_u16(p + 228);
    case TcApid::kMonoFrame:
      return n >= kMonoFrameHeaderPayload && n == kMonoFrameHeaderPayload + kMonoRowBytes * get_u16(p + 12);
    case TcApid::kFilterConfigure: return n == kFilterConfigurePayload;
    case TcApid::kFilterFrame: return n == kFilterFramePayload;
  }
  return false;
}

}  // namespace

template <typename S>
Status Pipeline<S>::attach(TmWriter writer, void* ctx, CycleClock clock) {
  if (writer == nullptr) return Status::kInvalidArgument;
  writer_ = writer;
  writer_ctx_ = ctx;
  cycles_.clock = clock;
  return Status::kOk;
}

template <typename S>
void Pipeline<S>::start() {
  emit_event(EventCode::kBoot, Severity::kInfo, Status::kOk, kNoApid, kNoSeq, kPacketFormatVersion);
}

template <typename S>
Status Pipeline<S>::receive(const std::uint8_t* data, std::size_t n) {
  if (data == nullptr) return n == 0 ? Status::kOk : Status::kInvalidArgument;
  std::size_t off = 0;
  // Each round takes at least one byte: drain() leaves at most one incomplete packet buffered,
  // and the buffer holds two (capacities.hpp).
  for (std::size_t round = 0; off < n && round <= n; ++round) {
    off += framer_.push(data + off, n - off);
    drain(false);
  }
  return Status::kOk;
}

template <typename S>
void Pipeline<S>::end_of_stream() {
  drain(true);
}

template <typename S>
void Pipeline<S>::drain(bool eos) {
  for (std::size_t k = 0; k < PacketFramer::kMaxItemsPerCall; ++k) {
    const std::uint64_t t0 = cycles_.now();
    const FramerItem item = framer_.next(eos);
    if (item.kind == FramerItemKind::kNone) return;
    on_item(item, t0);
  }
}

template <typename S>
void Pipeline<S>::on_item(const FramerItem& it, std::uint64_t t0) {
  const std::uint16_t apid = it.header.apid, seq = it.header.seq_count;
  switch (it.kind) {
    case FramerItemKind::kNone: return;
    case FramerItemKind::kPacket:
      dispatch(it.header, it.packet + kHeaderBytes, it.size - kHeaderBytes - kCrcBytes, t0);
      return;
    case FramerItemKind::kGarbage:
      counters_.bytes_discarded += it.detail;
      emit_event(EventCode::kGarbage, Severity::kWarning, Status::kMalformedPacket, kNoApid, kNoSeq, it.detail);
      return;
    case FramerItemKind::kBadHeader:
      ++counters_.packets_rejected;
      emit_event(EventCode::kBadHeader, Severity::kError, Status::kMalformedPacket, apid, seq, it.detail);
      return;
    case FramerItemKind::kBadLength:
      ++counters_.packets_rejected;
      emit_event(EventCode::kBadLength, Severity::kError, Status::kMalformedPacket, apid, seq, it.detail);
      return;
    case FramerItemKind::kBadCrc:
      ++counters_.packets_rejected;
      emit_event(EventCode::kBadCrc, Severity::kError, Status::kMalformedPacket, apid, seq, it.detail);
      return;
    case FramerItemKind::kTruncated:
      ++counters_.packets_rejected;
      emit_event(EventCode::kTruncated, Severity::kError, Status::kMalformedPacket, apid, seq, it.detail);
      return;
  }
}

template <typename S>
void Pipeline<S>::note_sequence(const PrimaryHeader& h, std::size_t slot) {
  if (slot >= kTcSlots) return;
  if (tc_seen_[slot] && h.seq_count != (tc_seq_[slot] + 1u) % kSeqCountModulo) ++counters_.tc_sequence_gaps;
  tc_seen_[slot] = true;
  tc_seq_[slot] = h.seq_count;
  counters_.last_tc_seq = h.seq_count;
  counters_.last_tc_apid = h.apid;
}

template <typename S>
void Pipeline<S>::dispatch(const PrimaryHeader& h, const std::uint8_t* p, std::size_t n, std::uint64_t t0) {
  const std::size_t slot = tc_slot(h.apid);
  if (slot >= kTcSlots) {
    ++counters_.packets_rejected;
    emit_event(EventCode::kUnknownApid, Severity::kError, Status::kMalformedPacket, h.apid, h.seq_count, h.apid);
    return;
  }
  if (!payload_length_ok(h.apid, p, n)) {
    ++counters_.packets_rejected;
    emit_event(EventCode::kBadLength, Severity::kError, Status::kMalformedPacket, h.apid, h.seq_count,
               static_cast<std::uint32_t>(h.packet_bytes()));
    return;
  }
  ++counters_.packets_accepted;
  note_sequence(h, slot);
  switch (static_cast<TcApid>(h.apid)) {
    case TcApid::kConfigure: tc_configure(h, p); return;
    case TcApid::kReset: tc_reset(h); return;
    case TcApid::kSetMode: tc_set_mode(h, p); return;
    case TcApid::kRequestHk:
      emit_housekeeping();
      emit_cycles();
      return;
    case TcApid::kFrame: run_frame(h, p, n, t0); return;
    case TcApid::kMonoConfigure: tc_mono_configure(h, p); return;
    case TcApid::kMonoFrame: run_mono_frame(h, p, n, t0); return;
    case TcApid::kFilterConfigure: tc_filter_configure(h, p); return;
    case TcApid::kFilterFrame: run_filter_frame(h, p, t0); return;
  }
}

// CONFIGURE (docs/packets.md): every field is checked before anything is applied, so a refused
// configuration leaves the running one untouched.
template <typename S>
void Pipeline<S>::tc_configure(const PrimaryHeader& h, const std::uint8_t* p) {
  StereoCamera<S> cam;
  cam.focal_px = static_cast<S>(get_f64(p + 0));
  cam.cx_px = static_cast<S>(get_f64(p + 8));
  cam.cy_px = static_cast<S>(get_f64(p + 16));
  cam.baseline_m = static_cast<S>(get_f64(p + 24));
  EstimatorConfig<S> e;
  const std::uint8_t method = get_u8(p + 32), refinement = get_u8(p + 33), prior = get_u8(p + 34);
  TrackerConfig<S> t;
  t.key_frame_spacing = get_u8(p + 35);
  e.sample_size = get_u32(p + 36);
  e.max_iterations = get_u32(p + 40);
  e.min_inliers = get_u32(p + 44);
  e.de.population = get_u32(p + 48);
  e.de.generations = get_u32(p + 52);
  e.confidence = static_cast<S>(get_f64(p + 56));
  e.inlier_threshold_px = static_cast<S>(get_f64(p + 64));
  e.pixel_sigma_px = static_cast<S>(get_f64(p + 72));
  e.de.F = static_cast<S>(get_f64(p + 80));
  e.de.CR = static_cast<S>(get_f64(p + 88));
  e.seed = get_u64(p + 96);
  t.dt_s = static_cast<S>(get_f64(p + 104));
  t.min_increment_snr = static_cast<S>(get_f64(p + 112));
  const std::uint16_t hk_period = get_u16(p + 120);
  // The cost bounds (docs/robustness.md, "Worst-case cost"): point budget (0 = none) and the
  // inlier share the RANSAC iteration cap is sized for.
  const std::uint16_t max_points = get_u16(p + 122);
  e.max_points = max_points == 0 ? static_cast<std::uint32_t>(cap::kMaxLandmarks) : max_points;
  e.min_inlier_ratio = static_cast<S>(get_f64(p + 124));
  e.method = method == 1 ? EstimatorMethod::kPaper : EstimatorMethod::kFast;
  e.refinement = refinement == 0 ? Refinement::kWeighted : refinement == 1 ? Refinement::kBundle : Refinement::kProfile;

  const Status sc = cam.validate();
  Status se = (method > 1 || refinement > 2 || prior > 1) ? Status::kInvalidArgument : e.validate();
  const Status st = t.validate();
  if (!ok(sc) || !ok(se) || !ok(st)) {
    const std::uint32_t part = !ok(sc) ? 1u : (!ok(se) ? 2u : 3u);
    const Status why = !ok(sc) ? sc : (!ok(se) ? se : st);
    emit_event(EventCode::kConfigRejected, Severity::kError, why, h.apid, h.seq_count, part);
    return;
  }
  se = estimator_.configure(cam, e);
  const Status st2 = tracker_.configure(t);
  if (!ok(se) || !ok(st2)) {  // validated above, so only a defect lands here
    configured_ = false;
    emit_event(EventCode::kConfigRejected, Severity::kError, !ok(se) ? se : st2, h.apid, h.seq_count,
               !ok(se) ? 2u : 3u);
    return;
  }
  cam_ = cam;
  tracker_prior_ = prior == 1;
  hk_period_frames_ = hk_period;
  configured_ = true;
  last_estimate_status_ = last_tracker_status_ = Status::kNotInitialised;
  emit_event(EventCode::kConfigured, Severity::kInfo, Status::kOk, h.apid, h.seq_count, 0);
}

template <typename S>
void Pipeline<S>::tc_reset(const PrimaryHeader& h) {
  if (configured_) {
    estimator_.reset();
    tracker_.reset();
  }
  reset_mono_chain();
  reset_filter();
  last_estimate_status_ = last_tracker_status_ = Status::kNotInitialised;
  emit_event(EventCode::kResetDone, Severity::kInfo, Status::kOk, h.apid, h.seq_count, 0);
}

template <typename S>
void Pipeline<S>::tc_set_mode(const PrimaryHeader& h, const std::uint8_t* p) {
  const std::uint8_t m = get_u8(p);
  switch (m) {
    case static_cast<std::uint8_t>(Mode::kStereoMotion):
      mode_ = Mode::kStereoMotion;
      emit_event(EventCode::kModeChanged, Severity::kInfo, Status::kOk, h.apid, h.seq_count, m);
      return;
    case static_cast<std::uint8_t>(Mode::kMonoPose):  // frames: MONO_FRAME (pipeline_mono.cpp)
      mode_ = Mode::kMonoPose;
      emit_event(EventCode::kModeChanged, Severity::kInfo, Status::kOk, h.apid, h.seq_count, m);
      return;
    case static_cast<std::uint8_t>(Mode::kFilter):  // frames: FILTER_FRAME (pipeline_filter.cpp)
      mode_ = Mode::kFilter;
      emit_event(EventCode::kModeChanged, Severity::kInfo, Status::kOk, h.apid, h.seq_count, m);
      return;
    default:
      emit_event(EventCode::kBadParameter, Severity::kError, Status::kInvalidArgument, h.apid, h.seq_count, m);
      return;
  }
}

template <typename S>
bool Pipeline<S>::frame_admissible(const PrimaryHeader& h, Mode want, bool slot_configured, std::uint32_t count) {
  if (mode_ != want) {  // a frame packet of another mode: that mode's frame packet expected
    emit_event(EventCode::kModeMismatch, Severity::kWarning, Status::kInvalidArgument, h.apid, h.seq_count,
               static_cast<std::uint32_t>(mode_));
    return false;
  }
  if (!slot_configured) {
    emit_event(EventCode::kNotConfigured, Severity::kWarning, Status::kNotInitialised, h.apid, h.seq_count, count);
    return false;
  }
  return true;
}

// The common tail of every frame: stage cycles (decode t0-t1, estimate t1-t2, track t2-t3,
// encode t3-now, frame t0-now) and the estimate packet out.
template <typename S>
void Pipeline<S>::end_frame(bool encoded, std::uint64_t t0, std::uint64_t t1, std::uint64_t t2, std::uint64_t t3) {
  const std::uint64_t t4 = cycles_.now();
  cycles_.add(Stage::kDecode, t0, t1);
  cycles_.add(Stage::kEstimate, t1, t2);
  cycles_.add(Stage::kTrack, t2, t3);
  cycles_.add(Stage::kEncode, t3, t4);
  cycles_.add(Stage::kFrame, t0, t4);
  if (encoded) write_tx();
}

template <typename S>
void Pipeline<S>::run_frame(const PrimaryHeader& h, const std::uint8_t* p, std::size_t n, std::uint64_t t0) {
  ++counters_.frames_received;
  const std::size_t count = (n - kFrameHeaderPayload) / kFrameRowBytes;
  if (frame_admissible(h, Mode::kStereoMotion, configured_, static_cast<std::uint32_t>(count))) {
    if (count > cap::kMaxLandmarks) {
      emit_event(EventCode::kFrameRejected, Severity::kError, Status::kCapacityExceeded, h.apid, h.seq_count,
                 static_cast<std::uint32_t>(count));
    } else {
      run_stereo_motion(p, count, t0);
    }
  }
  periodic_housekeeping();
}

// The stereo-motion path: rows -> MotionEstimator (prior = the tracker's constant-rate
// prediction) -> MotionTracker -> ESTIMATE, each stage timed.
template <typename S>
void Pipeline<S>::run_stereo_motion(const std::uint8_t* p, std::size_t count, std::uint64_t t0) {
  const std::uint32_t frame_id = get_u32(p);
  const double t_s = get_f64(p + 4);
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint8_t* r = p + kFrameHeaderPayload + kFrameRowBytes * i;
    for (std::size_t k = 0; k < 4; ++k)
      rows_[k][i] = Vec2<S>(static_cast<S>(get_f64(r + 16 * k)), static_cast<S>(get_f64(r + 16 * k + 8)));
  }
  const std::uint64_t t1 = cycles_.now();
  Vec3<S> ps, pr;
  const bool have_prior = tracker_prior_ && tracker_.predict_increment(ps, pr);
  const Status se = estimator_.estimate(rows_[0], rows_[1], rows_[2], rows_[3], count, result_,
                                        have_prior ? &ps : nullptr, have_prior ? &pr : nullptr);
  const std::uint64_t t2 = cycles_.now();
  const Status st = tracker_.update(result_, static_cast<S>(t_s));
  const std::uint64_t t3 = cycles_.now();
  last_estimate_status_ = se;
  last_tracker_status_ = st;
  if (ok(se)) ++counters_.frames_ok;

  // ESTIMATE payload (docs/packets.md): increment fields are zero when the estimate failed.
  const bool good = ok(se);
  const TrackerState<S>& T = tracker_.state();
  std::uint8_t* b = payload_;
  put_estimate_head(b, frame_id, t_s, mode_);
  put_u8(b + 13, static_cast<std::uint8_t>(se));
  put_u8(b + 14, static_cast<std::uint8_t>(st));
  put_u8(b + 15, static_cast<std::uint8_t>((T.rate_initialised ? 1u : 0u) | (T.centroid_initialised ? 2u : 0u) |
                                           (have_prior ? 4u : 0u)));
  put_u32(b + 16, result_.num_valid);
  put_u32(b + 20, good ? result_.num_inliers : 0u);
  put_u32(b + 24, result_.iterations);
  put_f64(b + 28, good ? static_cast<double>(result_.rms_residual_px) : 0.0);
  put_dense(b + 36, good ? result_.sigma : Vec3<S>::Zero().eval());
  put_dense(b + 60, good ? result_.r_c : Vec3<S>::Zero().eval());
  put_upper(b + 84, good ? result_.covariance : Mat6<S>::Zero().eval());
  put_dense(b + 252, T.omega_TC_C);
  put_upper(b + 276, T.omega_cov);
  put_dense(b + 324, T.sigma_acc);
  put_dense(b + 348, T.r_centroid_C);
  put_dense(b + 372, T.v_centroid_C);
  put_upper(b + 396, T.centroid_cov);
  put_f64(b + 564, static_cast<double>(T.confidence));
  end_frame(encode_tm(TmApid::kEstimate, payload_, kEstimatePayload), t0, t1, t2, t3);
}

// CONFIGURE's housekeeping period: HOUSEKEEPING and CYCLES after every hk_period_frames-th frame.
template <typename S>
void Pipeline<S>::periodic_housekeeping() {
  if (hk_period_frames_ > 0 && counters_.frames_received % hk_period_frames_ == 0) {
    emit_housekeeping();
    emit_cycles();
  }
}

template <typename S>
void Pipeline<S>::emit_housekeeping() {
  std::uint8_t b[kHousekeepingPayload] = {};
  put_u8(b + 0, static_cast<std::uint8_t>(mode_));
  put_u8(b + 1, configured_ ? 1u : 0u);
  put_u8(b + 2, static_cast<std::uint8_t>(last_estimate_status_));
  put_u8(b + 3, static_cast<std::uint8_t>(last_tracker_status_));
  put_u32(b + 4, counters_.frames_received);
  put_u32(b + 8, counters_.frames_ok);
  put_u32(b + 12, counters_.packets_accepted);
  put_u32(b + 16, counters_.packets_rejected);
  put_u32(b + 20, counters_.bytes_discarded);
  put_u32(b + 24, counters_.events_emitted);
  put_u32(b + 28, counters_.tc_sequence_gaps);
  put_u16(b + 32, counters_.last_tc_seq);
  put_u16(b + 34, counters_.last_tc_apid);
  if (encode_tm(TmApid::kHousekeeping, b, sizeof(b))) write_tx();
}

template <typename S>
void Pipeline<S>::emit_cycles() {
  std::uint8_t b[kCyclesPayload] = {};
  put_u8(b + 0, static_cast<std::uint8_t>(kStageCount));
  put_u8(b + 1, cycles_.clock ? 1u : 0u);
  for (std::size_t s = 0; s < kStageCount; ++s) {
    const StageStats& x = cycles_.stage[s];
    std::uint8_t* q = b + 4 + 32 * s;
    put_u64(q + 0, x.count);
    put_u64(q + 8, x.min);
    put_u64(q + 16, x.mean());
    put_u64(q + 24, x.max);
  }
  if (encode_tm(TmApid::kCycles, b, sizeof(b))) write_tx();
}

template <typename S>
void Pipeline<S>::emit_event(EventCode code, Severity sev, Status status, std::uint16_t apid, std::uint16_t seq,
                             std::uint32_t detail) {
  std::uint8_t b[kEventPayload] = {};
  put_u16(b + 0, static_cast<std::uint16_t>(code));
  put_u8(b + 2, static_cast<std::uint8_t>(sev));
  put_u8(b + 3, static_cast<std::uint8_t>(status));
  put_u16(b + 4, apid);
  put_u16(b + 6, seq);
  put_u32(b + 8, detail);
  ++counters_.events_emitted;
  if (encode_tm(TmApid::kEvent, b, sizeof(b))) write_tx();
}

template <typename S>
bool Pipeline<S>::encode_tm(TmApid apid, const std::uint8_t* payload, std::size_t n) {
  std::uint16_t& seq = tm_seq_[tm_index(apid)];
  tx_len_ = 0;
  if (!ok(encode_packet(kPacketTypeTm, static_cast<std::uint16_t>(apid), seq, payload, n, tx_, sizeof(tx_), tx_len_)))
    return false;
  seq = static_cast<std::uint16_t>((seq + 1u) % kSeqCountModulo);
  return true;
}

template <typename S>
void Pipeline<S>::write_tx() {
  if (writer_ != nullptr && tx_len_ > 0) writer_(writer_ctx_, tx_, tx_len_);
}

template class Pipeline<float>;
template class Pipeline<double>;

}  // namespace stereonav
