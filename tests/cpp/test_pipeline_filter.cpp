// The FILTER mode of the flight pipeline (app/pipeline.hpp, pipeline_filter.cpp) on packets: its
// FILTER_ESTIMATEs equal a direct RelativeNavFilter run driven as the formation campaign drives it
// (first frame at the initial state, then predict + bearing + stereo on the same pixels), bit for
// bit, a gated outlier included; RESET restarts from the configured initial state; bad
// configurations, frames and packets are each answered by an event with the last good estimate
// kept.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/byte_order.hpp"
#include "support/pipeline_stream.hpp"

using namespace stereonav;
using namespace stereonav::io;
using namespace stereonav::test;

namespace {

constexpr int kFrames = 8;
constexpr std::uint16_t kCfgApid = 0x015, kFrameApid = 0x022;

// Formation geometry of the formation-flying-close preset's kind: a target ~100 m down the
// boresight, the chief in LEO, the camera frame aligned with ECI.
struct Formation {
  RelativeNavConfig<double> cfg;
  Vec6<double> x0;
  Mat6<double> P0 = Mat6<double>::Zero();
  Vec3<double> rc = Vec3<double>(1.2e7, -1.4e7, 7e6), vc = Vec3<double>(2500.0, 2800.0, 1400.0);
  Mat3<double> dcm = Mat3<double>::Identity();
  Vec2<double> uvL[kFrames], uvR[kFrames];
  double t[kFrames];
  Formation() {
    cfg.camera.focal_px = 16891.9;
    cfg.camera.cx_px = 1023.5;
    cfg.camera.cy_px = 1023.5;
    cfg.camera.baseline_m = 1.0;
    cfg.accel_psd = 1e-8;
    x0 << 100.5, 2.1, -0.9, 0.01, 0.0, -0.01;
    for (int i = 0; i < 3; ++i) {
      P0(i, i) = 1.0;
      P0(i + 3, i + 3) = 1e-4;
    }
    const double f = cfg.camera.focal_px;
    for (int k = 0; k < kFrames; ++k) {
      t[k] = 10.0 + 1.0 * k;
      const double x = 100.0 + 0.02 * k, y = 2.0 + 0.001 * k, z = -1.0;
      const double n1 = 0.4 * std::sin(1.0 + k), n2 = 0.4 * std::cos(2.0 + k), n3 = 0.3 * std::sin(3.0 * k);
      uvL[k] = Vec2<double>(1023.5 + f * y / x + n1, 1023.5 + f * z / x + n2);
      uvR[k] = Vec2<double>(uvL[k](0) - f / x + n3, uvL[k](1));
    }
    uvL[5](0) += 400.0;  // an outlier: the bearing and the stereo step are gated
  }
};

Bytes configure_payload(const Formation& s) {
  Bytes p(kFilterConfigurePayload, 0);
  std::uint8_t* b = p.data();
  const RelativeNavConfig<double>& c = s.cfg;
  const double head[] = {c.camera.focal_px, c.camera.cx_px,     c.camera.cy_px,        c.camera.baseline_m,
                         c.pixel_sigma_px,  c.match_sigma_px,   c.accel_psd,           c.mu,
                         c.max_substep_s,   c.gate_bearing_chi2, c.gate_depth_chi2,    c.gate_stereo_chi2,
                         c.max_depth_rel_sigma};
  for (int i = 0; i < 13; ++i) put_f64(b + 8 * i, head[i]);
  for (int i = 0; i < 3; ++i) put_f64(b + 104 + 8 * i, c.r_camera_C(i));
  put_u32(b + 128, c.bearing_iterations);
  put_u8(b + 132, static_cast<std::uint8_t>(c.stereo_model));
  put_u8(b + 133, static_cast<std::uint8_t>(c.dynamics));
  for (int i = 0; i < 6; ++i) put_f64(b + 136 + 8 * i, s.x0(i));
  int k = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j) put_f64(b + 184 + 8 * k++, s.P0(i, j));
  for (int i = 0; i < 3; ++i) {
    put_f64(b + 352 + 8 * i, s.rc(i));
    put_f64(b + 376 + 8 * i, s.vc(i));
    for (int j = 0; j < 3; ++j) put_f64(b + 400 + 8 * (3 * i + j), s.dcm(i, j));
  }
  return p;
}

Bytes frame_payload(std::uint32_t id, double t_s, const Vec2<double>& l, const Vec2<double>& r, std::uint8_t mask = 3) {
  Bytes p(kFilterFramePayload, 0);
  put_u32(p.data(), id);
  put_f64(p.data() + 4, t_s);
  put_u8(p.data() + 12, mask);
  put_f64(p.data() + 16, l(0));
  put_f64(p.data() + 24, l(1));
  put_f64(p.data() + 32, r(0));
  put_f64(p.data() + 40, r(1));
  return p;
}

Bytes frames(const Formation& s, std::uint16_t seq0) {
  Bytes out;
  for (int k = 0; k < kFrames; ++k)
    append(out, packet(kFrameApid, static_cast<std::uint16_t>(seq0 + k), frame_payload(k, s.t[k], s.uvL[k], s.uvR[k])));
  return out;
}

struct Ref {
  Vec6<double> x;
  Mat6<double> P;
  Status sp, sb, ss;
  RelativeNavInfo<double> info;
};

// The reference: formation.run_filter's loop (sim/stereonav/montecarlo/formation.py), written out.
std::vector<Ref> reference(const Formation& s) {
  RelativeNavFilter<double> f;
  EXPECT_EQ(f.configure(s.cfg), Status::kOk);
  EXPECT_EQ(f.initialise(s.x0, s.P0, s.rc, s.vc, s.dcm), Status::kOk);
  std::vector<Ref> out;
  for (int k = 0; k < kFrames; ++k) {
    Ref r;
    r.sp = k > 0 ? f.predict(s.t[k] - s.t[k - 1]) : Status::kNotInitialised;
    r.sb = f.update_bearing(s.uvL[k]);
    r.ss = f.update_stereo(s.uvL[k], s.uvR[k]);
    r.x = f.x();
    r.P = f.P();
    r.info = f.info();
    out.push_back(r);
  }
  return out;
}

void expect_equal(const std::uint8_t* e, const Ref& r, int k) {
  EXPECT_EQ(get_u32(e), static_cast<std::uint32_t>(k));
  EXPECT_EQ(get_u8(e + 12), static_cast<std::uint8_t>(Mode::kFilter));
  EXPECT_EQ(get_u8(e + 13), static_cast<std::uint8_t>(r.sp)) << k;
  EXPECT_EQ(get_u8(e + 14), static_cast<std::uint8_t>(r.sb)) << k;
  EXPECT_EQ(get_u8(e + 15), static_cast<std::uint8_t>(r.ss)) << k;
  EXPECT_EQ((get_u8(e + 16) & 16u) != 0, r.sb == Status::kRejected) << k;
  EXPECT_EQ(get_u32(e + 20), r.info.steps);
  EXPECT_EQ(get_u32(e + 24), r.info.bearing_accepted);
  EXPECT_EQ(get_u32(e + 28), r.info.bearing_rejected);
  if (ok(r.sb)) {
    EXPECT_EQ(get_f64(e + 40), r.info.nis_bearing) << k;
  }
  if (ok(r.ss)) {
    EXPECT_EQ(get_f64(e + 48), r.info.nis_stereo) << k;
  }
  for (int i = 0; i < 6; ++i) EXPECT_EQ(get_f64(e + 56 + 8 * i), r.x(i)) << k << " x" << i;
  int n = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j) EXPECT_EQ(get_f64(e + 104 + 8 * n++), r.P(i, j)) << k << " P" << i << j;
}

std::vector<const std::uint8_t*> estimates(const Sink& sink) {
  std::vector<const std::uint8_t*> out;
  for (const Bytes& t : sink.tm)
    if (apid_of(t) == static_cast<std::uint16_t>(TmApid::kFilterEstimate)) out.push_back(payload_of(t));
  return out;
}

}  // namespace

// Every step-2 model and every dynamics model of FILTER_CONFIGURE (bytes 132 and 133): the paper's
// defaults, the formation presets' (disparity, two-body + J2) and the remaining pair.
class PipelineFilterModels : public ::testing::TestWithParam<std::pair<StereoModel, RelativeDynamics>> {};

TEST_P(PipelineFilterModels, EstimatesEqualTheDirectFilterAndResetRestartsIt) {
  Formation s;
  s.cfg.stereo_model = GetParam().first;
  s.cfg.dynamics = GetParam().second;
  const std::vector<Ref> ref = reference(s);
  ASSERT_EQ(ref[5].sb, Status::kRejected);  // the outlier is gated ...
  ASSERT_EQ(ref[6].sb, Status::kOk);        // ... and the filter goes on
  Bytes in = packet(0x012, 0, Bytes{2});
  append(in, packet(kCfgApid, 0, configure_payload(s)));
  append(in, frames(s, 0));
  append(in, packet(0x011, 0, Bytes{}));  // RESET: the same frames again give the same estimates
  append(in, frames(s, kFrames));
  Sink sink;
  Pipeline<double>& p = fresh(sink);
  p.receive(in.data(), in.size());
  p.end_of_stream();
  EXPECT_EQ(event_code(sink.tm[0]), static_cast<std::uint16_t>(EventCode::kModeChanged));
  EXPECT_EQ(event_code(sink.tm[1]), static_cast<std::uint16_t>(EventCode::kConfigured));
  const auto est = estimates(sink);
  ASSERT_EQ(est.size(), 2u * kFrames);
  for (int k = 0; k < kFrames; ++k) {
    expect_equal(est[k], ref[k], k);
    expect_equal(est[kFrames + k], ref[k], k);
  }
  EXPECT_EQ(p.mode(), Mode::kFilter);
  std::uint32_t good = 0;  // frames with at least one update applied
  for (const Ref& r : ref) good += (ok(r.sb) || ok(r.ss)) ? 1u : 0u;
  EXPECT_EQ(p.counters().frames_ok, 2u * good);
}

std::string models_name(const ::testing::TestParamInfo<std::pair<StereoModel, RelativeDynamics>>& info) {
  static const char* const kStereo[] = {"Decorrelated", "Independent", "Disparity"};
  static const char* const kDynamics[] = {"Eq4", "TwoBody", "TwoBodyJ2"};
  return std::string(kStereo[static_cast<int>(info.param.first)]) + kDynamics[static_cast<int>(info.param.second)];
}

INSTANTIATE_TEST_SUITE_P(
    StereoAndDynamicsModels, PipelineFilterModels,
    ::testing::Values(std::make_pair(StereoModel::kDecorrelated, RelativeDynamics::kLinearEq4),
                      std::make_pair(StereoModel::kDisparity, RelativeDynamics::kTwoBodyJ2),
                      std::make_pair(StereoModel::kIndependent, RelativeDynamics::kTwoBody)),
    models_name);

TEST(PipelineFilter, BadPacketsAndCommandsAreAnsweredByEventsAndTheEstimateIsKept) {
  const Formation s;
  const std::vector<Ref> ref = reference(s);
  Bytes in;
  std::vector<EventCode> want;
  auto add = [&](const Bytes& b, EventCode e) {
    append(in, b);
    want.push_back(e);
  };
  add(packet(kFrameApid, 0, frame_payload(0, s.t[0], s.uvL[0], s.uvR[0])), EventCode::kModeMismatch);  // STEREO mode
  add(packet(0x012, 0, Bytes{2}), EventCode::kModeChanged);
  add(packet(kFrameApid, 1, frame_payload(0, s.t[0], s.uvL[0], s.uvR[0])), EventCode::kNotConfigured);
  Bytes badcam = configure_payload(s);
  put_f64(badcam.data() + 24, -1.0);  // negative baseline
  add(packet(kCfgApid, 0, badcam), EventCode::kConfigRejected);
  Bytes badp0 = configure_payload(s);
  put_f64(badp0.data() + 184, -1.0);  // P0(0,0) < 0: not positive definite
  add(packet(kCfgApid, 1, badp0), EventCode::kConfigRejected);
  Bytes baddyn = configure_payload(s);
  put_u8(baddyn.data() + 133, 3);  // no such dynamics model
  add(packet(kCfgApid, 1, baddyn), EventCode::kConfigRejected);
  Bytes badlen = configure_payload(s);
  badlen.pop_back();
  add(packet(kCfgApid, 2, badlen), EventCode::kBadLength);
  add(packet(kCfgApid, 3, configure_payload(s)), EventCode::kConfigured);
  // Frames 0..3 good, then the bad ones, then 4..7: the estimates must still equal the reference.
  std::uint16_t seq = 2;
  for (int k = 0; k < 4; ++k) {
    append(in, packet(kFrameApid, seq++, frame_payload(k, s.t[k], s.uvL[k], s.uvR[k])));
  }
  Bytes shortf = frame_payload(9, s.t[4], s.uvL[4], s.uvR[4]);
  shortf.pop_back();
  add(packet(kFrameApid, seq++, shortf), EventCode::kBadLength);
  add(packet(kFrameApid, seq++, frame_payload(9, std::nan(""), s.uvL[4], s.uvR[4])), EventCode::kFrameRejected);
  add(packet(kFrameApid, seq++, frame_payload(9, s.t[4], s.uvL[4], s.uvR[4], 7)), EventCode::kFrameRejected);
  Bytes crc = packet(kFrameApid, seq++, frame_payload(9, s.t[4], s.uvL[4], s.uvR[4]));
  crc[20] ^= 0x40;
  add(crc, EventCode::kBadCrc);
  add(packet(0x016, 0, Bytes(48, 0)), EventCode::kUnknownApid);
  // A frame back in time: the filter refuses the prediction, nothing is applied (an estimate
  // with the last good state, no event).
  append(in, packet(kFrameApid, seq++, frame_payload(99, s.t[1], s.uvL[4], s.uvR[4])));
  for (int k = 4; k < kFrames; ++k) append(in, packet(kFrameApid, seq++, frame_payload(k, s.t[k], s.uvL[k], s.uvR[k])));
  const Bytes cut = packet(kFrameApid, seq++, frame_payload(50, 99.0, s.uvL[0], s.uvR[0]));
  add(Bytes(cut.begin(), cut.begin() + 30), EventCode::kTruncated);

  Sink sink;
  Pipeline<double>& p = fresh(sink);
  p.receive(in.data(), in.size());
  p.end_of_stream();
  std::vector<EventCode> got;
  std::vector<const std::uint8_t*> est;
  for (const Bytes& t : sink.tm) {
    if (apid_of(t) == static_cast<std::uint16_t>(TmApid::kEvent)) got.push_back(static_cast<EventCode>(event_code(t)));
    if (apid_of(t) == static_cast<std::uint16_t>(TmApid::kFilterEstimate)) est.push_back(payload_of(t));
  }
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(got[i], want[i]) << i;
  ASSERT_EQ(est.size(), static_cast<std::size_t>(kFrames) + 1u);
  for (int k = 0; k < 4; ++k) expect_equal(est[k], ref[k], k);
  // The frame back in time: BAD_TIME, no update, the state of frame 3.
  const std::uint8_t* back = est[4];
  EXPECT_EQ(get_u8(back + 13), static_cast<std::uint8_t>(Status::kBadTime));
  EXPECT_EQ(get_u8(back + 14), static_cast<std::uint8_t>(Status::kNotInitialised));
  for (int i = 0; i < 6; ++i) EXPECT_EQ(get_f64(back + 56 + 8 * i), ref[3].x(i));
  for (int k = 4; k < kFrames; ++k) expect_equal(est[k + 1], ref[k], k);
  EXPECT_TRUE(p.filter_configured());
  EXPECT_EQ(p.counters().packets_rejected, 5u);  // bad length twice, bad CRC, unknown APID, truncated
}

TEST(PipelineFilter, FloatPipelineRunsTheFormationToo) {
  const Formation s;
  Bytes in = packet(0x012, 0, Bytes{2});
  append(in, packet(kCfgApid, 0, configure_payload(s)));
  append(in, frames(s, 0));
  Sink sink;
  static Pipeline<float> p;
  p.attach(&Sink::write, &sink, nullptr);
  p.receive(in.data(), in.size());
  const auto est = estimates(sink);
  ASSERT_EQ(est.size(), static_cast<std::size_t>(kFrames));
  const std::vector<Ref> ref = reference(s);
  for (int k = 0; k < kFrames; ++k) {
    if (k == 5) continue;  // the outlier
    EXPECT_EQ(get_u8(est[k] + 14), 0u) << k;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(get_f64(est[k] + 56 + 8 * i), ref[k].x(i), 0.05) << k;
  }
}
