// The flight pipeline (app/pipeline.hpp) end to end on packets: its estimates equal a direct
// MotionEstimator + MotionTracker run bit for bit, any split of the input gives the same
// telemetry, and bad packets and commands are each answered by an event with the pipeline
// still working afterwards.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <vector>

#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/byte_order.hpp"
#include "support/pipeline_stream.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;
using namespace stereonav::io;
using namespace stereonav::test;

namespace {

Bytes configure_payload(const StereoCamera<double>& cam, std::uint64_t seed, std::uint16_t hk_period = 0) {
  Bytes p(kConfigurePayload, 0);
  std::uint8_t* b = p.data();
  put_f64(b + 0, cam.focal_px);
  put_f64(b + 8, cam.cx_px);
  put_f64(b + 16, cam.cy_px);
  put_f64(b + 24, cam.baseline_m);
  put_u8(b + 32, 0);  // fast
  put_u8(b + 33, 2);  // profile (the default)
  put_u8(b + 34, 1);  // tracker prior
  put_u8(b + 35, 1);  // K
  put_u32(b + 36, 3);
  put_u32(b + 40, 500);
  put_u32(b + 44, 6);
  put_u32(b + 48, 20);
  put_u32(b + 52, 40);
  put_f64(b + 56, 0.999);
  put_f64(b + 64, 0.4);
  put_f64(b + 72, 0.1);
  put_f64(b + 80, 0.7);
  put_f64(b + 88, 0.9);
  put_u64(b + 96, seed);
  put_f64(b + 104, 0.1);
  put_f64(b + 112, 3.0);
  put_u16(b + 120, hk_period);
  return p;
}

Bytes frame_payload(std::uint32_t id, double t_s, const bench::PairData& d) {
  Bytes p(kFrameHeaderPayload + kFrameRowBytes * d.n, 0);
  put_u32(p.data(), id);
  put_f64(p.data() + 4, t_s);
  put_u16(p.data() + 12, static_cast<std::uint16_t>(d.n));
  for (std::size_t i = 0; i < d.n; ++i) {
    std::uint8_t* r = p.data() + kFrameHeaderPayload + kFrameRowBytes * i;
    const Vec2<double>* v[4] = {&d.l0[i], &d.r0[i], &d.l1[i], &d.r1[i]};
    for (int k = 0; k < 4; ++k) {
      put_f64(r + 16 * k, (*v[k])(0));
      put_f64(r + 16 * k + 8, (*v[k])(1));
    }
  }
  return p;
}


// The scenario: CONFIGURE then `frames` synthetic debris pairs; returns the stream.
Bytes scenario(int frames, std::vector<std::unique_ptr<bench::PairData>>& pairs) {
  Prng rng(99);
  Bytes s = packet(0x010, 0, configure_payload(bench::debris_camera(), 5));
  for (int k = 0; k < frames; ++k) {
    pairs.push_back(std::make_unique<bench::PairData>());
    bench::make_pair(rng, 30.0 - k, 50, 0.75, *pairs.back());
    const Bytes f = packet(0x020, static_cast<std::uint16_t>(k), frame_payload(k, 0.1 * (k + 1), *pairs.back()));
    s.insert(s.end(), f.begin(), f.end());
  }
  return s;
}

}  // namespace

TEST(Pipeline, EstimatesEqualTheDirectEstimatorAndTracker) {
  std::vector<std::unique_ptr<bench::PairData>> pairs;
  const Bytes s = scenario(6, pairs);
  Sink sink;
  Pipeline<double>& p = fresh(sink);
  p.start();
  p.receive(s.data(), s.size());
  p.end_of_stream();
  ASSERT_EQ(sink.tm.size(), 2u + 6u);  // BOOT, CONFIGURED, 6 ESTIMATE
  EXPECT_EQ(event_code(sink.tm[0]), static_cast<std::uint16_t>(EventCode::kBoot));
  EXPECT_EQ(event_code(sink.tm[1]), static_cast<std::uint16_t>(EventCode::kConfigured));

  // The same frames straight through the components, as track_sequence runs them.
  auto est = std::make_unique<MotionEstimator<double>>();
  auto trk = std::make_unique<MotionTracker<double>>();
  EstimatorConfig<double> ec;
  ec.seed = 5;
  ASSERT_EQ(est->configure(bench::debris_camera(), ec), Status::kOk);
  ASSERT_EQ(trk->configure(TrackerConfig<double>()), Status::kOk);
  auto r = std::make_unique<EstimateResult<double>>();
  int good = 0;
  for (int k = 0; k < 6; ++k) {
    Vec3<double> ps, pr;
    const bool have = trk->predict_increment(ps, pr);
    est->estimate(pairs[k]->l0, pairs[k]->r0, pairs[k]->l1, pairs[k]->r1, pairs[k]->n, *r, have ? &ps : nullptr,
                  have ? &pr : nullptr);
    trk->update(*r, 0.1 * (k + 1));
    const Bytes& tm = sink.tm[2 + k];
    ASSERT_EQ(apid_of(tm), static_cast<std::uint16_t>(TmApid::kEstimate));
    ASSERT_EQ(tm.size(), 4 + packet_bytes(kEstimatePayload));
    const std::uint8_t* b = payload_of(tm);
    EXPECT_EQ(get_u32(b), static_cast<std::uint32_t>(k));
    EXPECT_EQ(get_u8(b + 13), static_cast<std::uint8_t>(r->status));
    EXPECT_EQ(get_u8(b + 15) & 4u, have ? 4u : 0u);
    good += ok(r->status);
    if (ok(r->status))
      for (int j = 0; j < 3; ++j) {
        EXPECT_EQ(get_f64(b + 36 + 8 * j), r->sigma(j));  // bit-identical
        EXPECT_EQ(get_f64(b + 60 + 8 * j), r->r_c(j));
      }
    for (int j = 0; j < 3; ++j) EXPECT_EQ(get_f64(b + 252 + 8 * j), trk->state().omega_TC_C(j));
    EXPECT_EQ(get_f64(b + 564), trk->state().confidence);
  }
  EXPECT_GE(good, 5);
  EXPECT_EQ(p.counters().frames_received, 6u);
  EXPECT_EQ(p.counters().frames_ok, static_cast<std::uint32_t>(good));
}

TEST(Pipeline, TelemetryDoesNotDependOnHowTheStreamIsSplit) {
  std::vector<std::unique_ptr<bench::PairData>> pairs;
  Bytes s = scenario(3, pairs);
  const Bytes junk = {1, 2, 3, 0x1A, 0xCF};
  s.insert(s.begin() + 200, junk.begin(), junk.end());  // corrupts the first frame... and some garbage
  s.insert(s.end(), junk.begin(), junk.end());
  Sink a, b;
  Pipeline<double>& p = fresh(a);
  p.receive(s.data(), s.size());
  p.end_of_stream();
  Pipeline<double>& q = fresh(b);
  for (std::size_t i = 0; i < s.size(); ++i) q.receive(s.data() + i, 1);
  q.end_of_stream();
  ASSERT_EQ(a.tm.size(), b.tm.size());
  for (std::size_t i = 0; i < a.tm.size(); ++i) EXPECT_EQ(a.tm[i], b.tm[i]) << i;
}

TEST(Pipeline, BadPacketsAndCommandsAreAnsweredByEventsAndTheLinkKeepsWorking) {
  std::vector<std::unique_ptr<bench::PairData>> pairs;
  Prng rng(3);
  pairs.push_back(std::make_unique<bench::PairData>());
  bench::make_pair(rng, 20.0, 40, 1.0, *pairs.back());
  const Bytes frame = frame_payload(7, 0.1, *pairs[0]);
  Bytes s;
  auto add = [&](const Bytes& x) { s.insert(s.end(), x.begin(), x.end()); };
  add(packet(0x020, 0, frame));                                            // NOT_CONFIGURED
  add(packet(0x010, 0, configure_payload(bench::debris_camera(), 1)));     // CONFIGURED
  Bytes badcfg = configure_payload(bench::debris_camera(), 1);
  put_f64(badcfg.data() + 24, -0.3);                                       // negative baseline
  add(packet(0x010, 1, badcfg));                                           // CONFIG_REJECTED (camera)
  add(packet(0x012, 0, Bytes{0}));                                         // BAD_PARAMETER (no mode 0)
  add(packet(0x012, 1, Bytes{4}));                                         // BAD_PARAMETER (no mode 4)
  add(packet(0x012, 2, Bytes{9}));                                         // BAD_PARAMETER
  add(packet(0x012, 3, Bytes{1, 0}));                                      // BAD_LENGTH (2-byte SET_MODE)
  add(packet(0x055, 0, Bytes{1, 2, 3}));                                   // UNKNOWN_APID
  Bytes bad = packet(0x020, 1, frame);
  bad[100] ^= 0x80;
  add(bad);                                                                // BAD_CRC
  add(Bytes{'g', 'a', 'r', 'b', 'a', 'g', 'e'});                           // GARBAGE (7)
  add(packet(0x020, 2, frame));                                            // ESTIMATE, still working
  add(packet(0x013, 0, Bytes{}));                                          // HOUSEKEEPING + CYCLES
  const Bytes cut = packet(0x020, 3, frame);
  add(Bytes(cut.begin(), cut.begin() + 50));                               // TRUNCATED at the end
  Sink sink;
  Pipeline<double>& p = fresh(sink);
  p.receive(s.data(), s.size());
  p.end_of_stream();
  const EventCode want[] = {EventCode::kNotConfigured, EventCode::kConfigured,    EventCode::kConfigRejected,
                            EventCode::kBadParameter,    EventCode::kBadParameter,    EventCode::kBadParameter,
                            EventCode::kBadLength,       EventCode::kUnknownApid,     EventCode::kBadCrc,
                            EventCode::kGarbage};
  ASSERT_EQ(sink.tm.size(), 10u + 1u + 2u + 1u);
  for (std::size_t i = 0; i < 10; ++i) {
    ASSERT_EQ(apid_of(sink.tm[i]), static_cast<std::uint16_t>(TmApid::kEvent)) << i;
    EXPECT_EQ(event_code(sink.tm[i]), static_cast<std::uint16_t>(want[i])) << i;
  }
  EXPECT_EQ(get_u32(payload_of(sink.tm[2]) + 8), 1u);  // the camera part was refused
  EXPECT_EQ(get_u32(payload_of(sink.tm[9]) + 8), 7u);  // 7 garbage bytes
  ASSERT_EQ(apid_of(sink.tm[10]), static_cast<std::uint16_t>(TmApid::kEstimate));
  EXPECT_EQ(get_u8(payload_of(sink.tm[10]) + 13), 0u);  // status ok: the refused config changed nothing
  ASSERT_EQ(apid_of(sink.tm[11]), static_cast<std::uint16_t>(TmApid::kHousekeeping));
  const std::uint8_t* hk = payload_of(sink.tm[11]);
  EXPECT_EQ(get_u32(hk + 4), 2u);   // frames received (the one before CONFIGURE counts)
  EXPECT_EQ(get_u32(hk + 8), 1u);   // frames ok
  EXPECT_EQ(get_u32(hk + 16), 3u);  // rejected: bad length, unknown apid, bad crc
  EXPECT_EQ(get_u32(hk + 20), 7u);  // garbage bytes
  EXPECT_EQ(apid_of(sink.tm[12]), static_cast<std::uint16_t>(TmApid::kCycles));
  EXPECT_EQ(get_u8(payload_of(sink.tm[12]) + 1), 0u);  // no clock attached: clock_source 0
  EXPECT_EQ(event_code(sink.tm[13]), static_cast<std::uint16_t>(EventCode::kTruncated));
  EXPECT_EQ(get_u32(payload_of(sink.tm[13]) + 8), 46u);
  // Telemetry sequence counts run per APID: events 0..10, one estimate 0.
  EXPECT_EQ(get_u16(sink.tm[13].data() + 6) & 0x3FFF, 10);
  EXPECT_EQ(get_u16(sink.tm[10].data() + 6) & 0x3FFF, 0);
}

TEST(Pipeline, CycleStatsFromAClock) {
  StageStats s;
  s.add(5);
  s.add(2);
  s.add(11);
  EXPECT_EQ(s.count, 3u);
  EXPECT_EQ(s.min, 2u);
  EXPECT_EQ(s.max, 11u);
  EXPECT_EQ(s.mean(), 6u);
  // A fake clock that ticks 10 per read: every stage of a frame gets a positive count.
  static std::uint64_t ticks = 0;
  ticks = 0;
  std::vector<std::unique_ptr<bench::PairData>> pairs;
  const Bytes st = scenario(2, pairs);
  Sink sink;
  Pipeline<double>& p = fresh(sink);
  p.attach(&Sink::write, &sink, []() -> std::uint64_t { return ticks += 10; });
  p.receive(st.data(), st.size());
  for (std::size_t k = 0; k < kStageCount; ++k) {
    EXPECT_EQ(p.cycles().stage[k].count, 2u) << k;
    EXPECT_GE(p.cycles().stage[k].min, 10u) << k;
  }
  EXPECT_GT(p.cycles().stage[static_cast<std::size_t>(Stage::kFrame)].min,
            p.cycles().stage[static_cast<std::size_t>(Stage::kEstimate)].max);
}

TEST(Pipeline, EntryPointsCheckTheirArguments) {
  Sink sink;
  Pipeline<double>& p = fresh(sink);
  EXPECT_EQ(p.attach(nullptr, nullptr, nullptr), Status::kInvalidArgument);
  EXPECT_EQ(p.receive(nullptr, 3), Status::kInvalidArgument);
  EXPECT_EQ(p.receive(nullptr, 0), Status::kOk);
  p.start();  // the refused attach kept the sink
  ASSERT_EQ(sink.tm.size(), 1u);
  EXPECT_EQ(event_code(sink.tm[0]), static_cast<std::uint16_t>(EventCode::kBoot));
  EXPECT_FALSE(p.configured());
  EXPECT_EQ(p.mode(), Mode::kStereoMotion);
}
