// The MONO_POSE mode of the flight pipeline (app/pipeline.hpp, pipeline_mono.cpp) on packets:
// its MONO_ESTIMATEs equal a direct MonoPoseEstimator run with the dynamics prior chained as
// stereonav.flight.estimate_separation chains it, bit for bit (a failed frame included); RESET
// restarts that chain; bad configurations and frames, and frames of the other mode, are each
// answered by an event with the state kept.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/byte_order.hpp"
#include "stereonav/math/krylov.hpp"
#include "support/pipeline_stream.hpp"

using namespace stereonav;
using namespace stereonav::io;
using namespace stereonav::test;

namespace {

constexpr std::size_t kN = 8;  // markers: the corners of a 3U cuboid

struct MonoSetup {
  MonoCamera<double> cam;
  Vec3<double> m[kN];
  MonoPoseConfig<double> cfg;
  RigidBodyParams<double> body;
  double dt_s = 0.1;
  std::uint32_t steps = 4;
  Vec3<double> omega0 = Vec3<double>(0.0, 0.0698, 0.0698);  // [rad/s]
  MonoSetup() {
    cam.focal_px = 6.0e3 / 5.5;
    cam.cx_px = 1023.5;
    cam.cy_px = 1023.5;
    std::size_t k = 0;
    for (int sx = -1; sx <= 1; sx += 2)
      for (int sy = -1; sy <= 1; sy += 2)
        for (int sz = -1; sz <= 1; sz += 2) m[k++] = Vec3<double>(0.15 * sx, 0.05 * sy, 0.05 * sz);
    cfg.de.population = 20;
    cfg.de.generations = 30;
    cfg.seed = 11;
    body.inertia_kgm2 = Vec3<double>(0.0042, 0.0167, 0.0167);
    body.gg_rate2_s2 = 1.3e-6;
  }
};

Bytes mono_configure_payload(const MonoSetup& s) {
  Bytes p(kMonoConfigureHeaderPayload + kMonoMarkerBytes * kN, 0);
  std::uint8_t* b = p.data();
  put_f64(b + 0, s.cam.focal_px);
  put_f64(b + 8, s.cam.cx_px);
  put_f64(b + 16, s.cam.cy_px);
  put_u32(b + 24, s.cfg.de.population);
  put_u32(b + 28, s.cfg.de.generations);
  put_f64(b + 32, s.cfg.de.F);
  put_f64(b + 40, s.cfg.de.CR);
  put_u8(b + 48, 0);  // rand1bin
  put_u8(b + 49, 0);  // least squares
  put_u8(b + 50, 1);  // refine
  put_u8(b + 51, 1);  // use the prior
  put_f64(b + 52, s.cfg.prior_half_width_rad);
  put_f64(b + 60, s.cfg.target_rms_px);
  put_f64(b + 68, s.cfg.min_depth_m);
  put_u64(b + 76, s.cfg.seed);
  for (int i = 0; i < 3; ++i) {
    put_f64(b + 84 + 8 * i, s.body.inertia_kgm2(i));
    put_f64(b + 116 + 8 * i, s.body.r_hat_C(i));
    put_f64(b + 140 + 8 * i, s.body.omega_CN_C(i));
    put_f64(b + 176 + 8 * i, s.omega0(i));
  }
  put_f64(b + 108, s.body.gg_rate2_s2);
  put_f64(b + 164, s.dt_s);
  put_u32(b + 172, s.steps);
  put_u8(b + 200, 0);  // no prior for frame 0: full search
  put_u16(b + 228, static_cast<std::uint16_t>(kN));
  for (std::size_t i = 0; i < kN; ++i)
    for (int d = 0; d < 3; ++d) put_f64(b + kMonoConfigureHeaderPayload + kMonoMarkerBytes * i + 8 * d, s.m[i](d));
  return p;
}

// Frame k of a tumbling 3U at 3-4 m: pixels of the markers (frame 3 has only two visible, so its
// estimate fails and the chain runs on the prediction).
struct Frames {
  Vec2<double> uv[6][kN];
  bool vis[6][kN];
  explicit Frames(const MonoSetup& s) {
    for (int k = 0; k < 6; ++k) {
      const Mat3<double> A = dcm_from_krylov(0.2 + 0.007 * k, -0.1 + 0.004 * k, 0.3 + 0.006 * k);
      const Vec3<double> r(3.0 + 0.1 * k, 0.05, -0.02);
      for (std::size_t i = 0; i < kN; ++i) {
        EXPECT_TRUE(ok(project_mono(s.cam, Vec3<double>(r + A.transpose() * s.m[i]), 0.01, uv[k][i])));
        const double a = static_cast<double>(i + 7 * k), b = static_cast<double>(i + 3 * k);
        uv[k][i] += Vec2<double>(0.1 * std::sin(1.0 + a), 0.1 * std::cos(2.0 + b));  // deterministic "noise"
        vis[k][i] = k != 3 || i < 2;
      }
    }
    vis[4][5] = false;
  }
};

Bytes mono_frame_payload(std::uint32_t id, double t_s, const Vec2<double>* uv, const bool* vis, std::size_t n) {
  Bytes p(kMonoFrameHeaderPayload + kMonoRowBytes * n, 0);
  put_u32(p.data(), id);
  put_f64(p.data() + 4, t_s);
  put_u16(p.data() + 12, static_cast<std::uint16_t>(n));
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t* r = p.data() + kMonoFrameHeaderPayload + kMonoRowBytes * i;
    put_f64(r, uv[i](0));
    put_f64(r + 8, uv[i](1));
    put_u8(r + 16, vis[i] ? 1 : 0);
  }
  return p;
}

// The reference: estimate_separation's loop (bindings/bind_mono.cpp), written out.
std::vector<MonoPoseResult<double>> reference(const MonoSetup& s, const Frames& f, std::vector<Vec3<double>>& priors) {
  MonoPoseEstimator<double> est;
  EXPECT_TRUE(ok(est.configure(s.cam, s.m, kN, s.cfg)));
  RigidBodyState<double> state;
  state.omega_TN_T = s.omega0;
  bool have_prior = false;
  Vec3<double> prior = Vec3<double>::Zero();
  std::vector<MonoPoseResult<double>> out;
  for (int k = 0; k < 6; ++k) {
    MonoPoseResult<double> r;
    est.estimate(f.uv[k], f.vis[k], have_prior ? &prior : nullptr, r);
    if (ok(r.status)) state.dcm_TC = r.dcm_TC;
    if (ok(r.status) || have_prior) {
      RigidBodyState<double> next;
      Vec3<double> kp;
      if (ok(mono_predict(s.body, state, s.dt_s, s.steps, next, kp))) {
        state = next;
        prior = kp;
        have_prior = true;
      }
    }
    out.push_back(r);
    priors.push_back(prior);
  }
  return out;
}

void expect_equal(const std::uint8_t* e, const MonoPoseResult<double>& r, const Vec3<double>& prior, int k) {
  EXPECT_EQ(get_u32(e), static_cast<std::uint32_t>(k));
  EXPECT_EQ(get_u8(e + 12), static_cast<std::uint8_t>(Mode::kMonoPose));
  ASSERT_EQ(get_u8(e + 13), static_cast<std::uint8_t>(r.status)) << k;
  EXPECT_EQ(get_u32(e + 16), r.generations);
  EXPECT_EQ(get_u32(e + 20), r.evaluations);
  EXPECT_EQ((get_u8(e + 14) & 1u) != 0, r.used_prior);
  for (int d = 0; d < 3; ++d) EXPECT_EQ(get_f64(e + 224 + 8 * d), prior(d)) << k;
  if (!ok(r.status)) {
    for (std::size_t b = 32; b < 224; ++b) EXPECT_EQ(e[b], 0u);  // pose fields zero on failure
    return;
  }
  for (int d = 0; d < 3; ++d) {
    EXPECT_EQ(get_f64(e + 32 + 8 * d), r.krylov_rad(d)) << k;
    EXPECT_EQ(get_f64(e + 128 + 8 * d), r.r_TC_C(d)) << k;
    EXPECT_EQ(get_f64(e + 152 + 8 * d), r.r_TC_C_eq6(d)) << k;
    EXPECT_EQ(get_f64(e + 176 + 8 * d), r.r_TC_C_ls(d)) << k;
    for (int j = 0; j < 3; ++j) EXPECT_EQ(get_f64(e + 56 + 8 * (3 * d + j)), r.dcm_TC(d, j)) << k;
  }
  EXPECT_EQ(get_f64(e + 200), r.cost_px);
  EXPECT_EQ(get_u32(e + 24), r.markers_used);
}

Bytes mono_stream(const MonoSetup& s, const Frames& f, std::uint16_t seq0) {
  Bytes out;
  for (int k = 0; k < 6; ++k) {
    const Bytes p = packet(0x021, static_cast<std::uint16_t>(seq0 + k),
                           mono_frame_payload(k, 0.1 * k, f.uv[k], f.vis[k], kN));
    out.insert(out.end(), p.begin(), p.end());
  }
  (void)s;
  return out;
}

}  // namespace

TEST(PipelineMono, EstimatesEqualTheDirectEstimatorWithTheDynamicsPriorChain) {
  const MonoSetup s;
  const Frames f(s);
  std::vector<Vec3<double>> priors;
  const std::vector<MonoPoseResult<double>> ref = reference(s, f, priors);
  ASSERT_EQ(ref[3].status, Status::kTooFewPoints);  // the failed frame is exercised
  for (int k : {0, 1, 2, 4, 5}) ASSERT_TRUE(ok(ref[k].status)) << k;
  EXPECT_FALSE(ref[0].used_prior);
  EXPECT_TRUE(ref[5].used_prior);

  Bytes st = packet(0x012, 0, Bytes{3});
  const Bytes cfg = packet(0x014, 0, mono_configure_payload(s));
  st.insert(st.end(), cfg.begin(), cfg.end());
  const Bytes fr = mono_stream(s, f, 0);
  st.insert(st.end(), fr.begin(), fr.end());
  const Bytes rst = packet(0x011, 0, Bytes{});
  st.insert(st.end(), rst.begin(), rst.end());
  const Bytes fr2 = mono_stream(s, f, 6);  // after RESET: the same estimates again
  st.insert(st.end(), fr2.begin(), fr2.end());

  Sink sink;
  Pipeline<double>& p = fresh(sink);
  p.start();
  for (std::size_t off = 0; off < st.size(); off += 333)  // an odd split of the stream
    p.receive(st.data() + off, std::min<std::size_t>(333, st.size() - off));
  p.end_of_stream();
  ASSERT_EQ(sink.tm.size(), 1u + 2u + 6u + 1u + 6u);
  EXPECT_EQ(event_code(sink.tm[1]), static_cast<std::uint16_t>(EventCode::kModeChanged));
  EXPECT_EQ(event_code(sink.tm[2]), static_cast<std::uint16_t>(EventCode::kConfigured));
  EXPECT_EQ(event_code(sink.tm[9]), static_cast<std::uint16_t>(EventCode::kResetDone));
  for (int pass = 0; pass < 2; ++pass)
    for (int k = 0; k < 6; ++k) {
      const Bytes& tm = sink.tm[3 + 7 * pass + k];
      ASSERT_EQ(apid_of(tm), static_cast<std::uint16_t>(TmApid::kMonoEstimate));
      ASSERT_EQ(tm.size(), kAsmBytes + packet_bytes(kMonoEstimatePayload));
      expect_equal(payload_of(tm), ref[k], priors[k], k);
    }
  EXPECT_EQ(p.counters().frames_ok, 10u);
  EXPECT_EQ(p.mode(), Mode::kMonoPose);
}

TEST(PipelineMono, BadInputsAndOtherModeFramesAreAnsweredByEventsAndTheStateIsKept) {
  const MonoSetup s;
  const Frames f(s);
  std::vector<Vec3<double>> priors;
  const std::vector<MonoPoseResult<double>> ref = reference(s, f, priors);
  const Bytes good0 = mono_frame_payload(0, 0.0, f.uv[0], f.vis[0], kN);
  Bytes st;
  auto add = [&](const Bytes& x) { st.insert(st.end(), x.begin(), x.end()); };
  add(packet(0x021, 0, good0));                                  // MODE_MISMATCH (stereo mode)
  add(packet(0x012, 0, Bytes{3}));                               // MODE_CHANGED
  add(packet(0x021, 1, good0));                                  // NOT_CONFIGURED
  add(packet(0x014, 0, mono_configure_payload(s)));              // CONFIGURED
  Bytes badcam = mono_configure_payload(s);
  put_f64(badcam.data(), -5.0);
  add(packet(0x014, 1, badcam));                                 // CONFIG_REJECTED, camera
  Bytes badbody = mono_configure_payload(s);
  put_f64(badbody.data() + 84, 1.0);                             // I_x > I_y + I_z
  add(packet(0x014, 2, badbody));                                // CONFIG_REJECTED, dynamics
  Bytes badmarker = mono_configure_payload(s);
  put_f64(badmarker.data() + kMonoConfigureHeaderPayload + 8, std::nan(""));
  add(packet(0x014, 3, badmarker));                              // CONFIG_REJECTED, markers
  Bytes line = mono_configure_payload(s);
  for (std::size_t i = 0; i < kN; ++i)
    for (int j = 0; j < 3; ++j)
      put_f64(line.data() + kMonoConfigureHeaderPayload + kMonoMarkerBytes * i + 8 * j, j == 0 ? 0.1 * i : 0.0);
  add(packet(0x014, 5, line));                                   // CONFIG_REJECTED, collinear markers
  Bytes badlen = mono_configure_payload(s);
  badlen.pop_back();
  add(packet(0x014, 4, badlen));                                 // BAD_LENGTH
  add(packet(0x021, 2, mono_frame_payload(0, 0.0, f.uv[0], f.vis[0], kN - 1)));  // FRAME_REJECTED (count)
  Bytes badvis = good0;
  badvis[kMonoFrameHeaderPayload + 16] = 2;
  add(packet(0x021, 3, badvis));                                 // FRAME_REJECTED (flag)
  add(packet(0x020, 0, Bytes(kFrameHeaderPayload, 0)));          // MODE_MISMATCH (stereo FRAME)
  add(packet(0x021, 4, good0));                                  // MONO_ESTIMATE == reference frame 0
  Sink sink;
  Pipeline<double>& p = fresh(sink);
  p.receive(st.data(), st.size());
  p.end_of_stream();
  const EventCode want[] = {EventCode::kModeMismatch,   EventCode::kModeChanged,    EventCode::kNotConfigured,
                            EventCode::kConfigured,     EventCode::kConfigRejected, EventCode::kConfigRejected,
                            EventCode::kConfigRejected, EventCode::kConfigRejected, EventCode::kBadLength,
                            EventCode::kFrameRejected,  EventCode::kFrameRejected,  EventCode::kModeMismatch};
  ASSERT_EQ(sink.tm.size(), 13u);
  for (std::size_t i = 0; i < 12; ++i) {
    ASSERT_EQ(apid_of(sink.tm[i]), static_cast<std::uint16_t>(TmApid::kEvent)) << i;
    EXPECT_EQ(event_code(sink.tm[i]), static_cast<std::uint16_t>(want[i])) << i;
  }
  EXPECT_EQ(get_u32(payload_of(sink.tm[0]) + 8), static_cast<std::uint32_t>(Mode::kStereoMotion));
  EXPECT_EQ(get_u32(payload_of(sink.tm[4]) + 8), 1u);  // camera
  EXPECT_EQ(get_u32(payload_of(sink.tm[5]) + 8), 3u);  // dynamics
  EXPECT_EQ(get_u32(payload_of(sink.tm[6]) + 8), 4u);  // markers
  EXPECT_EQ(get_u8(payload_of(sink.tm[6]) + 3), static_cast<std::uint8_t>(Status::kNonFinite));
  EXPECT_EQ(get_u32(payload_of(sink.tm[7]) + 8), 4u);  // markers on one line
  EXPECT_EQ(get_u8(payload_of(sink.tm[7]) + 3), static_cast<std::uint8_t>(Status::kDegenerate));
  EXPECT_EQ(get_u32(payload_of(sink.tm[9]) + 8), static_cast<std::uint32_t>(kN - 1));
  EXPECT_EQ(get_u32(payload_of(sink.tm[11]) + 8), static_cast<std::uint32_t>(Mode::kMonoPose));
  ASSERT_EQ(apid_of(sink.tm[12]), static_cast<std::uint16_t>(TmApid::kMonoEstimate));
  expect_equal(payload_of(sink.tm[12]), ref[0], priors[0], 0);  // refused commands changed nothing
  EXPECT_TRUE(p.mono_configured());
}

TEST(PipelineMono, FloatPipelineRunsTheSeparationToo) {
  const MonoSetup s;
  const Frames f(s);
  Bytes st = packet(0x012, 0, Bytes{3});
  const Bytes cfg = packet(0x014, 0, mono_configure_payload(s));
  st.insert(st.end(), cfg.begin(), cfg.end());
  const Bytes fr = mono_stream(s, f, 0);
  st.insert(st.end(), fr.begin(), fr.end());
  static Pipeline<float> p;
  Sink sink;
  p.attach(&Sink::write, &sink, nullptr);
  p.receive(st.data(), st.size());
  ASSERT_EQ(sink.tm.size(), 8u);
  for (int k = 0; k < 6; ++k) {
    const std::uint8_t* e = payload_of(sink.tm[2 + k]);
    EXPECT_EQ(get_u8(e + 13) == 0, k != 3) << k;
    if (k == 3) continue;
    const Vec3<double> want(0.2 + 0.007 * k, -0.1 + 0.004 * k, 0.3 + 0.006 * k);
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(get_f64(e + 32 + 8 * d), want(d), 5e-3) << k;
    EXPECT_NEAR(get_f64(e + 128), 3.0 + 0.1 * k, 0.02) << k;
  }
}
