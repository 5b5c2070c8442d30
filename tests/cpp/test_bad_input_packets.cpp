// The bad-input catalogue, packet interface (docs/robustness.md, "The catalogue (packet link)"):
// each case sends a stream with one defect through the flight pipeline (app/pipeline.hpp, the
// code inside stereonav-fsw) and checks the documented EVENT or ESTIMATE status, that the
// pipeline keeps running (a good FRAME after the defect still gives an OK estimate), that every
// telemetry packet is well formed with finite estimate fields, and that the last good state is
// kept. For link-level defects (the packet never reaches a component) "kept" is the strongest
// form: every ESTIMATE packet equals, byte for byte, that of the same stream without the defect.
#include <gtest/gtest.h>

#include <limits>
#include <memory>
#include <vector>

#include "stereonav/app/pipeline.hpp"
#include "support/packet_streams.hpp"

using namespace stereonav;
using namespace stereonav::io;
using namespace stereonav::testing_packets;

namespace {

struct PipelineRun {
  std::vector<Bytes> tm;
  std::unique_ptr<Pipeline<double>> p = std::make_unique<Pipeline<double>>();
  static void write(void* ctx, const std::uint8_t* b, std::size_t n) { static_cast<PipelineRun*>(ctx)->tm.emplace_back(b, b + n); }
  explicit PipelineRun(const Bytes& s) {
    EXPECT_EQ(p->attach(&PipelineRun::write, this, nullptr), Status::kOk);
    EXPECT_EQ(p->receive(s.data(), s.size()), Status::kOk);
    p->end_of_stream();
    for (const Bytes& t : tm) {
      EXPECT_TRUE(tm_well_formed(t));
      if (tm_apid(t) == static_cast<std::uint16_t>(TmApid::kEstimate)) {
        EXPECT_TRUE(estimate_fields_finite(t));
      }
    }
  }
  std::vector<Bytes> of(TmApid a) const {
    std::vector<Bytes> out;
    for (const Bytes& t : tm)
      if (tm_apid(t) == static_cast<std::uint16_t>(a)) out.push_back(t);
    return out;
  }
  std::vector<EventCode> events() const {
    std::vector<EventCode> out;
    for (const Bytes& t : of(TmApid::kEvent)) out.push_back(static_cast<EventCode>(tm_event_code(t)));
    return out;
  }
  /// The EVENT packet of code c (the first one); fails the test when there is none.
  Bytes event(EventCode c) const {
    for (const Bytes& t : of(TmApid::kEvent))
      if (tm_event_code(t) == static_cast<std::uint16_t>(c)) return t;
    ADD_FAILURE() << "no event " << static_cast<int>(c);
    return Bytes(io::kAsmBytes + io::packet_bytes(kEventPayload), 0);
  }
};

std::uint8_t est_status(const Bytes& tm) { return get_u8(tm_payload(tm) + 13); }
std::uint8_t trk_status(const Bytes& tm) { return get_u8(tm_payload(tm) + 14); }
std::uint32_t ev_detail(const Bytes& tm) { return get_u32(tm_payload(tm) + 8); }
std::uint8_t ev_status(const Bytes& tm) { return get_u8(tm_payload(tm) + 3); }
std::uint8_t u(Status s) { return static_cast<std::uint8_t>(s); }

// Good frames of a debris pair at 25 m (50 landmarks, w = 0.75), fixed seeds.
const bench::PairData& pair(int k) {
  static std::unique_ptr<bench::PairData> pairs[4];
  if (!pairs[k]) {
    pairs[k] = std::make_unique<bench::PairData>();
    Prng rng(200 + static_cast<std::uint64_t>(k));
    bench::make_pair(rng, 25.0 - k, 50, 0.75, *pairs[k]);
  }
  return *pairs[k];
}
Bytes configure(std::uint16_t seq = 0) { return tc_packet(0x010, seq, configure_payload(bench::debris_camera(), 5)); }
Bytes frame(std::uint16_t k, double t_s) { return tc_packet(0x020, k, frame_payload(k, t_s, pair(k % 4))); }

// CONFIGURE, FRAME 0, `defect`, FRAME 1, FRAME 2: the reference is the same without the defect.
Bytes with_defect(const Bytes& defect) {
  Bytes s;
  append(s, configure());
  append(s, frame(0, 0.1));
  append(s, defect);
  append(s, frame(1, 0.2));
  append(s, frame(2, 0.3));
  return s;
}

// A link-level defect: answered by `code`, the pipeline goes on, and every ESTIMATE is the one
// of the stream without the defect, byte for byte (nothing of the defect reached a component).
void expect_link_defect(const Bytes& defect, EventCode code) {
  const PipelineRun ref(with_defect(Bytes()));
  const PipelineRun bad(with_defect(defect));
  const std::vector<Bytes> e_ref = ref.of(TmApid::kEstimate), e_bad = bad.of(TmApid::kEstimate);
  ASSERT_EQ(e_ref.size(), 3u);
  ASSERT_EQ(e_bad.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(est_status(e_bad[i]), u(Status::kOk)) << i;
    EXPECT_EQ(e_bad[i], e_ref[i]) << i;
  }
  const std::vector<EventCode> ev = bad.events();
  ASSERT_EQ(ev.size(), 2u) << "CONFIGURED and exactly one event for the defect";
  EXPECT_EQ(ev[0], EventCode::kConfigured);
  EXPECT_EQ(ev[1], code);
  EXPECT_EQ(ev_status(bad.event(code)), u(Status::kMalformedPacket));
  EXPECT_EQ(bad.p->counters().frames_ok, 3u);
}

// A header whose fields are all right except the data length: `claimed_total` packet bytes.
Bytes header_claiming(std::uint16_t apid, std::size_t claimed_total) {
  Bytes s(kAsm, kAsm + kAsmBytes);
  PrimaryHeader h;
  h.type = kPacketTypeTc;
  h.apid = apid;
  h.data_length = static_cast<std::uint16_t>(claimed_total - kHeaderBytes - 1);
  std::uint8_t b[kHeaderBytes];
  encode_header(h, b);
  s.insert(s.end(), b, b + kHeaderBytes);
  return s;
}

}  // namespace

TEST(BadInput, PacketTooShortForItsApid) {
  expect_link_defect(tc_packet(0x012, 0, Bytes{}), EventCode::kBadLength);                           // SET_MODE, 0 bytes
  expect_link_defect(tc_packet(0x010, 1, Bytes(kConfigurePayload - 1, 0)), EventCode::kBadLength);  // CONFIGURE - 1
  expect_link_defect(tc_packet(0x020, 9, Bytes(kFrameHeaderPayload - 1, 0)), EventCode::kBadLength);  // FRAME header cut
}

TEST(BadInput, PacketTooLongForItsApid) {
  expect_link_defect(tc_packet(0x011, 0, Bytes{0, 0, 0}), EventCode::kBadLength);  // RESET with 3 bytes
  // A FRAME whose count field says 2 rows but which carries 3.
  expect_link_defect(tc_packet(0x020, 9, frame_payload(9, 0.15, pair(0), 3, 2)), EventCode::kBadLength);
}

TEST(BadInput, PacketFrameCountBeyondItsRows) {
  // The count field claims 200 rows, the packet carries 2: nothing is read past the packet.
  const PipelineRun r(with_defect(tc_packet(0x020, 9, frame_payload(9, 0.15, pair(0), 2, 200))));
  const Bytes ev = r.event(EventCode::kBadLength);
  EXPECT_EQ(ev_detail(ev), packet_bytes(kFrameHeaderPayload + 2 * kFrameRowBytes));
  expect_link_defect(tc_packet(0x020, 9, frame_payload(9, 0.15, pair(0), 2, 200)), EventCode::kBadLength);
}

TEST(BadInput, PacketLengthFieldBeyondTheBuffer) {
  // A header claiming 2000 bytes, then the stream goes on with good packets: the framer reads
  // into them, the CRC fails, and the hunt resumes inside the refused packet and finds them all.
  Bytes defect = header_claiming(0x020, 2000);
  defect.insert(defect.end(), 10, 0x00);
  expect_link_defect(defect, EventCode::kBadCrc);
  // The same header as the last thing on the stream: TRUNCATED with the bytes received.
  Bytes s;
  append(s, configure());
  append(s, frame(0, 0.1));
  append(s, header_claiming(0x020, 2000));
  const PipelineRun r(s);
  EXPECT_EQ(r.of(TmApid::kEstimate).size(), 1u);
  EXPECT_EQ(ev_detail(r.event(EventCode::kTruncated)), kHeaderBytes);
}

TEST(BadInput, PacketBadCrc) {
  Bytes bad = frame(9, 0.15);
  bad[kAsmBytes + kHeaderBytes + 20] ^= 0x04;  // one bit of a pixel coordinate
  expect_link_defect(bad, EventCode::kBadCrc);
  Bytes bad_trailer = configure(7);
  bad_trailer.back() ^= 0xFF;  // the CRC itself (a CONFIGURE with other settings would change things)
  expect_link_defect(bad_trailer, EventCode::kBadCrc);
}

TEST(BadInput, PacketUnknownApid) {
  expect_link_defect(tc_packet(0x055, 0, Bytes{1, 2, 3}), EventCode::kUnknownApid);
  expect_link_defect(tc_packet(0x100, 0, Bytes(kEstimatePayload, 0)), EventCode::kUnknownApid);  // a TM APID as TC
}

TEST(BadInput, PacketTruncatedStream) {
  // The stream ends 50 bytes into a FRAME: TRUNCATED (46 bytes of the packet after the ASM); the
  // estimates before it stand.
  Bytes s;
  append(s, configure());
  append(s, frame(0, 0.1));
  const Bytes cut = frame(1, 0.2);
  s.insert(s.end(), cut.begin(), cut.begin() + 50);
  const PipelineRun r(s);
  ASSERT_EQ(r.of(TmApid::kEstimate).size(), 1u);
  EXPECT_EQ(est_status(r.of(TmApid::kEstimate)[0]), u(Status::kOk));
  EXPECT_EQ(ev_detail(r.event(EventCode::kTruncated)), 46u);
  EXPECT_EQ(r.p->counters().packets_rejected, 1u);
  EXPECT_EQ(r.p->tracker_state().frames, 1u);
}

TEST(BadInput, PacketOversize) {
  // A header claiming kMaxPacketBytes + 1 bytes, and a FRAME of kMaxLandmarks + 1 rows (encoded
  // by hand: encode_packet refuses it): BAD_LENGTH from the framer, detail = the claimed length,
  // without waiting for (or buffering) the claimed bytes.
  expect_link_defect(header_claiming(0x020, cap::kMaxPacketBytes + 1), EventCode::kBadLength);
  const PipelineRun r(with_defect(header_claiming(0x020, cap::kMaxPacketBytes + 1)));
  EXPECT_EQ(ev_detail(r.event(EventCode::kBadLength)), cap::kMaxPacketBytes + 1);
  const std::size_t rows = cap::kMaxLandmarks + 1;
  Bytes big = header_claiming(0x020, packet_bytes(kFrameHeaderPayload + kFrameRowBytes * rows));
  const Bytes body = frame_payload(9, 0.15, pair(0), rows, static_cast<std::uint16_t>(rows));
  append(big, body);
  const std::uint16_t crc = crc16_ccitt(big.data() + kAsmBytes, big.size() - kAsmBytes);
  big.push_back(static_cast<std::uint8_t>(crc >> 8));
  big.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  const PipelineRun r2(with_defect(big));
  EXPECT_EQ(r2.events()[1], EventCode::kBadLength);
  EXPECT_EQ(ev_detail(r2.event(EventCode::kBadLength)), big.size() - kAsmBytes);
  ASSERT_EQ(r2.of(TmApid::kEstimate).size(), 3u);
  for (const Bytes& e : r2.of(TmApid::kEstimate)) EXPECT_EQ(est_status(e), u(Status::kOk));
}

TEST(BadInput, PacketGarbageBetweenPackets) {
  // Junk with partial sync markers in it: one GARBAGE event with its byte count.
  const Bytes junk = {'n', 'o', 'i', 's', 'e', 0x1A, 0xCF, 0xFC, 0x00, 0x1A, 0xCF, 0xFF};
  expect_link_defect(junk, EventCode::kGarbage);
  const PipelineRun r(with_defect(junk));
  EXPECT_EQ(ev_detail(r.event(EventCode::kGarbage)), junk.size());
  EXPECT_EQ(r.p->counters().bytes_discarded, junk.size());
}

TEST(BadInput, PacketFrameBeforeConfigure) {
  // NOT_CONFIGURED (status NOT_INITIALISED, detail = the row count), no ESTIMATE; the CONFIGURE
  // and frames after it run as if the early frame had never come.
  Bytes s = frame(9, 0.05);
  const Bytes rest = with_defect(Bytes());
  append(s, rest);
  const PipelineRun r(s), ref(rest);
  ASSERT_GE(r.events().size(), 1u);
  EXPECT_EQ(r.events()[0], EventCode::kNotConfigured);
  EXPECT_EQ(ev_status(r.event(EventCode::kNotConfigured)), u(Status::kNotInitialised));
  EXPECT_EQ(ev_detail(r.event(EventCode::kNotConfigured)), pair(1).n);  // frame(9) carries pair 1
  ASSERT_EQ(r.of(TmApid::kEstimate).size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(r.of(TmApid::kEstimate)[i], ref.of(TmApid::kEstimate)[i]) << i;
}

TEST(BadInput, PacketConfigureOutOfRange) {
  // Each CONFIGURE with one field out of range is refused (CONFIG_REJECTED, detail = the part:
  // 1 camera, 2 estimator, 3 tracker) and the previous configuration stays in force: the
  // estimates equal those of the stream without it, byte for byte.
  struct Bad {
    std::size_t off;
    int kind;  // 0 f64, 1 u32, 2 u8
    double value;
    std::uint32_t part;
  };
  const Bad cases[] = {
      {24, 0, -0.3, 1},        // negative baseline
      {0, 0, std::nan(""), 1},  // NaN focal length
      {36, 1, 21, 2},          // sample size > kMaxSampleSize
      {40, 1, 0, 2},           // k = 0
      {48, 1, 65, 2},          // NP > kMaxDePopulation (checked with the paper method, which runs DE)
      {56, 0, 1.5, 2},         // confidence > 1
      {32, 2, 7, 2},           // unknown method
      {35, 2, 0, 3},           // K = 0
      {104, 0, 0.0, 3},        // dt = 0
  };
  for (const Bad& c : cases) {
    Bytes p = configure_payload(bench::debris_camera(), 99);  // another seed: would change the estimates
    if (c.kind == 0) put_f64(p.data() + c.off, c.value);
    if (c.kind == 1) put_u32(p.data() + c.off, static_cast<std::uint32_t>(c.value));
    if (c.kind == 2) put_u8(p.data() + c.off, static_cast<std::uint8_t>(c.value));
    if (c.off == 48) put_u8(p.data() + 32, 1);  // the fast method ignores the DE settings
    const Bytes defect = tc_packet(0x010, 1, p);
    const PipelineRun ref(with_defect(Bytes())), bad(with_defect(defect));
    ASSERT_EQ(bad.events().size(), 2u) << c.off;
    EXPECT_EQ(bad.events()[1], EventCode::kConfigRejected) << c.off;
    EXPECT_EQ(ev_detail(bad.event(EventCode::kConfigRejected)), c.part) << c.off;
    EXPECT_NE(ev_status(bad.event(EventCode::kConfigRejected)), u(Status::kOk)) << c.off;
    ASSERT_EQ(bad.of(TmApid::kEstimate).size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(bad.of(TmApid::kEstimate)[i], ref.of(TmApid::kEstimate)[i]) << c.off;
    EXPECT_TRUE(bad.p->configured());
  }
}

TEST(BadInput, PacketFrameTimeBackwards) {
  // A FRAME whose time is before the last one: its ESTIMATE reports the tracker's BAD_TIME, the
  // tracker state is unchanged by it (bit for bit), and the next frame is tracked.
  Bytes s;
  append(s, configure());
  append(s, frame(0, 0.1));
  append(s, frame(1, 0.2));
  PipelineRun before(s);
  append(s, frame(2, 0.15));
  PipelineRun after(s);
  const TrackerState<double>& a = before.p->tracker_state();
  const TrackerState<double>& b = after.p->tracker_state();
  EXPECT_EQ(trk_status(after.of(TmApid::kEstimate).back()), u(Status::kBadTime));
  EXPECT_EQ(b.frames, a.frames);
  EXPECT_EQ(b.t_s, a.t_s);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(b.omega_TC_C(j), a.omega_TC_C(j));
    EXPECT_EQ(b.r_centroid_C(j), a.r_centroid_C(j));
  }
  EXPECT_TRUE(b.omega_cov == a.omega_cov);
  EXPECT_TRUE(b.centroid_cov == a.centroid_cov);
  EXPECT_EQ(b.confidence, 0.0);  // the refused frame's output carries no confidence (tracker rule)
  append(s, frame(3, 0.3));
  PipelineRun next(s);
  EXPECT_EQ(trk_status(next.of(TmApid::kEstimate).back()), u(Status::kOk));
  EXPECT_EQ(next.p->tracker_state().frames, a.frames + 1);
  // A NaN time is refused the same way.
  Bytes n = s;
  append(n, frame(0, std::nan("")));
  PipelineRun nan_run(n);
  EXPECT_EQ(trk_status(nan_run.of(TmApid::kEstimate).back()), u(Status::kBadTime));
  EXPECT_EQ(nan_run.p->tracker_state().frames, next.p->tracker_state().frames);
}

TEST(BadInput, PacketFrameZeroRows) {
  // A well-formed FRAME with n = 0: ESTIMATE with TOO_FEW_POINTS, zeros in the increment fields,
  // the tracker's rate kept; the next frame is estimated.
  Bytes s;
  append(s, configure());
  append(s, frame(0, 0.1));
  append(s, frame(1, 0.2));
  PipelineRun before(s);
  append(s, tc_packet(0x020, 2, frame_payload(2, 0.3, pair(0), 0, 0)));
  PipelineRun after(s);
  const Bytes e = after.of(TmApid::kEstimate).back();
  EXPECT_EQ(est_status(e), u(Status::kTooFewPoints));
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(get_f64(tm_payload(e) + 36 + 8 * j), 0.0);
    EXPECT_EQ(after.p->tracker_state().omega_TC_C(j), before.p->tracker_state().omega_TC_C(j));
  }
  append(s, frame(3, 0.4));
  PipelineRun next(s);
  EXPECT_EQ(est_status(next.of(TmApid::kEstimate).back()), u(Status::kOk));
}

TEST(BadInput, PacketFrameNanAndDuplicateRows) {
  // Rows of NaN and Inf and one row repeated: the good rows still give an OK estimate (bad rows
  // are never inliers), and a frame of one row repeated 50 times fails without touching the rate.
  bench::PairData d = pair(1);
  for (std::size_t i = 0; i < 5; ++i) d.l1[i](0) = std::nan("");
  d.r0[7](1) = std::numeric_limits<double>::infinity();
  d.l0[9](0) = 1e300;
  Bytes s;
  append(s, configure());
  append(s, frame(0, 0.1));
  append(s, tc_packet(0x020, 1, frame_payload(1, 0.2, d)));
  PipelineRun r(s);
  EXPECT_EQ(est_status(r.of(TmApid::kEstimate).back()), u(Status::kOk));
  bench::PairData one = pair(2);
  for (std::size_t i = 0; i < one.n; ++i) {
    one.l0[i] = one.l0[0];
    one.r0[i] = one.r0[0];
    one.l1[i] = one.l1[0];
    one.r1[i] = one.r1[0];
  }
  const TrackerState<double> rate_before = r.p->tracker_state();
  append(s, tc_packet(0x020, 2, frame_payload(2, 0.3, one)));
  PipelineRun dup(s);
  EXPECT_NE(est_status(dup.of(TmApid::kEstimate).back()), u(Status::kOk));
  for (int j = 0; j < 3; ++j) EXPECT_EQ(dup.p->tracker_state().omega_TC_C(j), rate_before.omega_TC_C(j));
}
