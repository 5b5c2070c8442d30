// "No heap after initialisation", proven at run time: this executable interposes malloc, calloc,
// realloc, the aligned allocators and the global operator new with counting versions
// (support/alloc_hooks.hpp), compiles the flight
// core with asserts on and EIGEN_RUNTIME_NO_MALLOC (Eigen calls malloc directly, so an operator
// new hook alone would miss it), builds the pipeline, forbids allocation, and runs a 2000-frame
// debris sequence through it. Any allocation after construction fails the test (exit code 1),
// and Eigen's own check asserts.
#include <Eigen/Core>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <new>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/platform/stage_profile.hpp"
#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/byte_order.hpp"
#include "stereonav/estimation/mono_pose.hpp"
#include "stereonav/math/krylov.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
#include "support/synthetic_pairs.hpp"
#include "support/alloc_hooks.hpp"  // the counting malloc/new interposers

using namespace stereonav;

// Static storage: constructed before main, like a flight pipeline object.
static MotionEstimator<double> g_fast;
static MotionEstimator<double> g_paper;
static MotionEstimator<float> g_fast_f;
static EstimateResult<double> g_res;
static MotionTracker<double> g_tracker;
static EstimateResult<float> g_res_f;
static bench::PairData g_pair;
static Vec2<float> g_pf[4][bench::PairData::kMax];
static platform::StageProfile g_profile;  // stage timing on (platform/stage_profile.hpp)
// The stereonav-fsw pipeline (issue 9): packets in, telemetry out, also without the heap.
static Pipeline<double> g_pipeline;
static std::uint8_t g_payload[io::kFrameHeaderPayload + io::kFrameRowBytes * cap::kMaxLandmarks];
static std::uint8_t g_packet[io::kAsmBytes + cap::kMaxPacketBytes];
static std::size_t g_tm_bytes = 0, g_tm_packets = 0;
static void count_tm(void*, const std::uint8_t*, std::size_t n) {
  g_tm_bytes += n;
  ++g_tm_packets;
}
// Encode a payload as a telecommand and feed it (and a few bytes of garbage) to the pipeline.
static void send_tc(std::uint16_t apid, std::uint16_t seq, std::size_t n, bool corrupt = false) {
  std::size_t w = 0;
  if (ok(io::encode_packet(io::kPacketTypeTc, apid, seq, g_payload, n, g_packet, sizeof(g_packet), w))) {
    if (corrupt) g_packet[30] ^= 0x01;  // after the CRC was computed: a BAD_CRC event, not a frame
    g_pipeline.receive(g_packet, w);
  }
  const std::uint8_t junk[3] = {0x1A, 0x00, 0x42};
  g_pipeline.receive(junk, sizeof(junk));
}
static std::size_t frame_payload(std::uint32_t id, double t_s, const bench::PairData& d) {
  io::put_u32(g_payload, id);
  io::put_f64(g_payload + 4, t_s);
  io::put_u16(g_payload + 12, static_cast<std::uint16_t>(d.n));
  io::put_u16(g_payload + 14, 0);
  for (std::size_t i = 0; i < d.n; ++i) {
    std::uint8_t* r = g_payload + io::kFrameHeaderPayload + io::kFrameRowBytes * i;
    const Vec2<double>* v[4] = {&d.l0[i], &d.r0[i], &d.l1[i], &d.r1[i]};
    for (int k = 0; k < 4; ++k) {
      io::put_f64(r + 16 * k, (*v[k])(0));
      io::put_f64(r + 16 * k + 8, (*v[k])(1));
    }
  }
  return io::kFrameHeaderPayload + io::kFrameRowBytes * d.n;
}
// Paper 001 monocular pose (float, as on the target) and its dynamics prediction.
static MonoPoseEstimator<float> g_mono;
static MonoPoseResult<float> g_mono_res;
static Vec3<float> g_markers[8];
static Vec2<float> g_mono_uv[8];
// The relative-navigation filter of paper 002 (double and float), 100 m from its target.
static RelativeNavFilter<double> g_nav;
static RelativeNavFilter<float> g_nav_f;
// ... and with the disparity-space step 2 and the nonlinear two-body + J2 mean (docs/filter.md).
static RelativeNavFilter<double> g_nav_dj;
static RelativeNavFilter<float> g_nav_dj_f;

template <typename S>
static bool start_nav(RelativeNavFilter<S>& f, bool disparity_j2 = false) {
  RelativeNavConfig<S> c;
  if (disparity_j2) {
    c.stereo_model = StereoModel::kDisparity;
    c.dynamics = RelativeDynamics::kTwoBodyJ2;
  }
  c.camera.focal_px = S(16891.9);
  c.camera.cx_px = S(1023.5);
  c.camera.cy_px = S(1023.5);
  c.camera.baseline_m = S(1);
  Vec6<S> x0;
  x0 << S(100), S(2), S(-1), S(0), S(0), S(0);
  const Status a = f.configure(c);
  const Status b = f.initialise(x0, Mat6<S>::Identity(), Vec3<S>(S(1.2e7), S(-1.4e7), S(7e6)),
                                Vec3<S>(S(2500), S(2800), S(1400)), Mat3<S>::Identity());
  if (!ok(a) || !ok(b)) std::printf("noalloc: filter set-up failed: %s, %s\n", to_string(a), to_string(b));
  return ok(a) && ok(b);
}

// One filter epoch on the pixels of a target near (100, 2, -1) m, with bad input every 50 steps.
template <typename S>
static int nav_step(RelativeNavFilter<S>& f, int k, Prng& rng) {
  const S fpx = S(16891.9), x = S(100), y = S(2) + S(0.001) * S(k), z = S(-1);
  Vec2<S> l(S(1023.5) + fpx * y / x + S(0.5) * rng.normal<S>(), S(1023.5) + fpx * z / x + S(0.5) * rng.normal<S>());
  Vec2<S> r(l(0) - fpx / x + S(0.5) * rng.normal<S>(), l(1));
  int good = ok(f.predict(S(1)));
  good += ok(f.update_bearing(l));
  good += ok(f.update_stereo(l, r));
  if (k % 50 == 0) {  // bad time, non-finite pixels, an outlier: statuses, no allocation
    (void)f.predict(S(-1));
    (void)f.update_bearing(Vec2<S>(std::numeric_limits<S>::quiet_NaN(), S(0)));
    (void)f.update_bearing(l + Vec2<S>(S(1e5), S(0)));
  }
  return good == 3;
}

// The pipeline in MONO_POSE mode (float, as on the target): MONO_CONFIGURE, MONO_FRAMEs.
static Pipeline<float> g_mono_pipeline;
static void send_mono_tc(std::uint16_t apid, std::uint16_t seq, std::size_t n) {
  std::size_t w = 0;
  if (ok(io::encode_packet(io::kPacketTypeTc, apid, seq, g_payload, n, g_packet, sizeof(g_packet), w)))
    g_mono_pipeline.receive(g_packet, w);
}
static std::size_t mono_configure_payload(const RigidBodyParams<float>& body, const Vec3<float>& omega0) {
  std::uint8_t* b = g_payload;
  const std::size_t n = io::kMonoConfigureHeaderPayload + io::kMonoMarkerBytes * 8;
  for (std::size_t i = 0; i < n; ++i) b[i] = 0;
  io::put_f64(b + 0, 1090.9);
  io::put_f64(b + 8, 1023.5);
  io::put_f64(b + 16, 1023.5);
  io::put_u32(b + 24, 20);
  io::put_u32(b + 28, 30);
  io::put_f64(b + 32, 0.7);
  io::put_f64(b + 40, 0.9);
  io::put_u8(b + 50, 1);  // refine
  io::put_u8(b + 51, 1);  // use the dynamics prior
  io::put_f64(b + 52, 0.0872664626);
  io::put_f64(b + 68, 0.01);
  io::put_u64(b + 76, 7);
  for (int i = 0; i < 3; ++i) {
    io::put_f64(b + 84 + 8 * i, body.inertia_kgm2(i));
    io::put_f64(b + 116 + 8 * i, body.r_hat_C(i));
    io::put_f64(b + 176 + 8 * i, omega0(i));
  }
  io::put_f64(b + 108, body.gg_rate2_s2);
  io::put_f64(b + 164, 1.0);  // [s] one MONO_FRAME every 10 frames of 0.1 s
  io::put_u32(b + 172, 8);
  io::put_u16(b + 228, 8);
  for (int i = 0; i < 8; ++i)
    for (int d = 0; d < 3; ++d) io::put_f64(b + io::kMonoConfigureHeaderPayload + 24 * i + 8 * d, g_markers[i](d));
  return n;
}
static std::size_t mono_frame_payload(std::uint32_t id, double t_s) {
  std::uint8_t* b = g_payload;
  io::put_u32(b, id);
  io::put_f64(b + 4, t_s);
  io::put_u16(b + 12, 8);
  io::put_u16(b + 14, 0);
  for (int i = 0; i < 8; ++i) {
    std::uint8_t* r = b + io::kMonoFrameHeaderPayload + io::kMonoRowBytes * i;
    io::put_f64(r, g_mono_uv[i](0));
    io::put_f64(r + 8, g_mono_uv[i](1));
    io::put_u8(r + 16, 1);
  }
  return io::kMonoFrameHeaderPayload + io::kMonoRowBytes * 8;
}

// The pipeline in FILTER mode (float, as on the target): SET_MODE, FILTER_CONFIGURE (the
// start_nav geometry), FILTER_FRAMEs, a refused frame and a RESET now and then.
static Pipeline<float> g_filter_pipeline;
static void send_filter_tc(std::uint16_t apid, std::uint16_t seq, std::size_t n) {
  std::size_t w = 0;
  if (ok(io::encode_packet(io::kPacketTypeTc, apid, seq, g_payload, n, g_packet, sizeof(g_packet), w)))
    g_filter_pipeline.receive(g_packet, w);
}
static std::size_t filter_configure_payload() {
  std::uint8_t* b = g_payload;
  for (std::size_t i = 0; i < io::kFilterConfigurePayload; ++i) b[i] = 0;
  const double head[13] = {16891.9, 1023.5, 1023.5, 1.0, 0.5, 0.5, 1e-10, 3.986004418e14, 10.0,
                           13.82,   10.83,  16.27,  0.1};
  for (int i = 0; i < 13; ++i) io::put_f64(b + 8 * i, head[i]);
  io::put_u32(b + 128, 5);
  const double x0[6] = {100.0, 2.0, -1.0, 0.0, 0.0, 0.0};
  for (int i = 0; i < 6; ++i) io::put_f64(b + 136 + 8 * i, x0[i]);
  int k = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j) io::put_f64(b + 184 + 8 * k++, i == j ? 1.0 : 0.0);
  const double rc[3] = {1.2e7, -1.4e7, 7e6}, vc[3] = {2500.0, 2800.0, 1400.0};
  for (int i = 0; i < 3; ++i) {
    io::put_f64(b + 352 + 8 * i, rc[i]);
    io::put_f64(b + 376 + 8 * i, vc[i]);
    io::put_f64(b + 400 + 8 * (3 * i + i), 1.0);
  }
  return io::kFilterConfigurePayload;
}
static std::size_t filter_frame_payload(int k, double t_s, Prng& rng) {
  std::uint8_t* b = g_payload;
  for (std::size_t i = 0; i < io::kFilterFramePayload; ++i) b[i] = 0;
  const double fpx = 16891.9, x = 100.0, y = 2.0 + 0.001 * k, z = -1.0;
  const double uL = 1023.5 + fpx * y / x + 0.5 * rng.normal<double>(), vL = 1023.5 + fpx * z / x + 0.5 * rng.normal<double>();
  io::put_u32(b, static_cast<std::uint32_t>(k));
  io::put_f64(b + 4, t_s);
  io::put_u8(b + 12, 3);
  io::put_f64(b + 16, uL);
  io::put_f64(b + 24, vL);
  io::put_f64(b + 32, uL - fpx / x + 0.5 * rng.normal<double>());
  io::put_f64(b + 40, vL);
  return io::kFilterFramePayload;
}

int main() {
  // Initialisation (allowed to allocate, though nothing here does).
  EstimatorConfig<double> cfg;
  EstimatorConfig<double> paper = cfg;
  paper.method = EstimatorMethod::kPaper;
  paper.sample_size = 5;
  paper.de.population = 12;
  paper.de.generations = 10;
  paper.de_refine_generations = 10;
  StereoCamera<float> camf;
  camf.focal_px = 6909.0f;
  camf.cx_px = 1024.0f;
  camf.cy_px = 1024.0f;
  camf.baseline_m = 0.3f;
  if (!ok(g_fast.configure(bench::debris_camera(), cfg)) || !ok(g_paper.configure(bench::debris_camera(), paper)) ||
      !ok(g_fast_f.configure(camf, EstimatorConfig<float>())) || !ok(g_tracker.configure(TrackerConfig<double>())) ||
      !start_nav(g_nav) || !start_nav(g_nav_f) || !start_nav(g_nav_dj, true) || !start_nav(g_nav_dj_f, true))
    return 2;
  MonoCamera<float> monocam;
  monocam.focal_px = 1090.9f;
  monocam.cx_px = 1023.5f;
  monocam.cy_px = 1023.5f;
  for (int i = 0; i < 8; ++i)
    g_markers[i] = Vec3<float>((i & 4) ? 0.15f : -0.15f, (i & 2) ? 0.05f : -0.05f, (i & 1) ? 0.05f : -0.05f);
  MonoPoseConfig<float> monocfg;
  monocfg.de.population = 20;
  monocfg.de.generations = 30;
  if (!ok(g_mono.configure(monocam, g_markers, 8, monocfg))) return 2;
  RigidBodyParams<float> body;
  body.inertia_kgm2 = Vec3<float>(0.00405f, 0.0146f, 0.0146f);
  body.gg_rate2_s2 = 1.2e-6f;
  RigidBodyState<float> mono_state;
  mono_state.omega_TN_T = Vec3<float>(0.0f, 0.0698f, 0.0698f);
  int mono_good = 0;
  Prng rng(2026);
  (void)platform::cycles_init();
  g_fast.set_profile(&g_profile);
  g_paper.set_profile(&g_profile);
  g_pipeline.attach(&count_tm, nullptr, nullptr);
  g_mono_pipeline.attach(&count_tm, nullptr, nullptr);
  g_filter_pipeline.attach(&count_tm, nullptr, nullptr);
  {
    const StereoCamera<double> c = bench::debris_camera();
    std::uint8_t* b = g_payload;
    for (std::size_t i = 0; i < io::kConfigurePayload; ++i) b[i] = 0;
    io::put_f64(b + 0, c.focal_px);
    io::put_f64(b + 8, c.cx_px);
    io::put_f64(b + 16, c.cy_px);
    io::put_f64(b + 24, c.baseline_m);
    io::put_u8(b + 33, 1);
    io::put_u8(b + 34, 1);
    io::put_u8(b + 35, 1);
    io::put_u32(b + 36, 3);
    io::put_u32(b + 40, 500);
    io::put_u32(b + 44, 6);
    io::put_u32(b + 48, 20);
    io::put_u32(b + 52, 40);
    io::put_f64(b + 56, 0.999);
    io::put_f64(b + 64, 0.4);
    io::put_f64(b + 72, 0.1);
    io::put_f64(b + 80, 0.7);
    io::put_f64(b + 88, 0.9);
    io::put_u64(b + 96, 1);
    io::put_f64(b + 104, 0.1);
    io::put_f64(b + 112, 3.0);
    io::put_u16(b + 120, 50);  // HOUSEKEEPING + CYCLES every 50 frames
  }

  // The hooks are live: a deliberate allocation is counted (else this test could not fail).
  alloc_hooks::counting = true;
  void* volatile canary = std::malloc(16);
  std::free(canary);
  int* volatile boxed = new int(3);
  delete boxed;
  if (alloc_hooks::allocs.load() != 2) {
    std::printf("noalloc: allocation hooks not active (%ld)\n", alloc_hooks::allocs.load());
    return 3;
  }
  alloc_hooks::allocs = 0;

  // From here on, nothing may allocate.
  Eigen::internal::set_is_malloc_allowed(false);
  const int frames = 2000;
  int good = 0, nav_good = 0;
  for (int k = 0; k < frames; ++k) {
    nav_good += nav_step(g_nav, k, rng) + nav_step(g_nav_f, k, rng);
    nav_good += nav_step(g_nav_dj, k, rng) + nav_step(g_nav_dj_f, k, rng);
    const double range = 80.0 - 75.0 * k / frames;  // the approach, 80 m -> 5 m
    const double w = (k % 3 == 0) ? 0.25 : ((k % 3 == 1) ? 0.5 : 0.75);
    bench::make_pair(rng, range, 60, w, g_pair);
    Vec3<double> ps, pr;
    const bool have = g_tracker.predict_increment(ps, pr);
    good += ok(g_fast.estimate(g_pair.l0, g_pair.r0, g_pair.l1, g_pair.r1, g_pair.n, g_res, have ? &ps : nullptr,
                               have ? &pr : nullptr));
    {
      platform::StageTimer t(&g_profile, platform::Stage::kTracker);
      g_tracker.update(g_res, 0.1 * (k + 1));
    }
    if (k % 20 == 0) g_paper.estimate(g_pair.l0, g_pair.r0, g_pair.l1, g_pair.r1, g_pair.n, g_res);
    for (std::size_t i = 0; i < g_pair.n; ++i) {
      g_pf[0][i] = g_pair.l0[i].cast<float>();
      g_pf[1][i] = g_pair.r0[i].cast<float>();
      g_pf[2][i] = g_pair.l1[i].cast<float>();
      g_pf[3][i] = g_pair.r1[i].cast<float>();
    }
    g_fast_f.estimate(g_pf[0], g_pf[1], g_pf[2], g_pf[3], g_pair.n, g_res_f);
    // Every 10th pair also through the flight pipeline as a FRAME packet (CONFIGURE first), with
    // garbage after each packet and a corrupted packet now and then.
    if (k == 0) send_tc(0x010, 0, io::kConfigurePayload);
    if (k % 10 == 0) {
      const std::size_t n = frame_payload(static_cast<std::uint32_t>(k), 0.1 * (k + 1), g_pair);
      send_tc(0x020, static_cast<std::uint16_t>(k / 10), n, k % 100 == 50);
    }
    // Bad input on the same objects must not allocate either.
    if (k % 100 == 0) g_fast.estimate(g_pair.l0, g_pair.r0, g_pair.l1, g_pair.r1, 2, g_res);
    // Every 10th frame also through the pipeline in FILTER mode (configured at k = 0, a frame with
    // a non-finite time every 100 frames, a RESET at k = 1000); after the stereo pipeline's CONFIGURE, which
    // is sent from g_payload at k = 0. One FILTER_FRAME a second of the static-target geometry.
    if (k == 0) {
      g_payload[0] = static_cast<std::uint8_t>(io::Mode::kFilter);
      send_filter_tc(0x012, 0, 1);
      send_filter_tc(0x015, 0, filter_configure_payload());
    }
    if (k == 1000) send_filter_tc(0x011, 0, 0);
    if (k % 10 == 0) {
      const std::uint16_t seq = static_cast<std::uint16_t>(k / 10 + k / 100);
      send_filter_tc(0x022, seq, filter_frame_payload(k, 0.1 * k, rng));
      if (k % 100 == 50) send_filter_tc(0x022, static_cast<std::uint16_t>(seq + 1), filter_frame_payload(k, std::numeric_limits<double>::quiet_NaN(), rng));
    }
    // Mono pose every 10th frame: predict (RK4), project the markers, estimate with the prior.
    if (k % 10 == 0) {
      RigidBodyState<float> next;
      Vec3<float> prior;
      if (ok(mono_predict(body, mono_state, 0.1f, 4u, next, prior))) mono_state = next;
      const Vec3<float> r(0.5f + 0.009f * static_cast<float>(k % 1000), 0.01f, -0.02f);
      for (int i = 0; i < 8; ++i) {
        const Vec3<float> p = r + mono_state.dcm_TC.transpose() * g_markers[i];
        g_mono_uv[i] = Vec2<float>(1023.5f + 1090.9f * p(1) / p(0), 1023.5f + 1090.9f * p(2) / p(0));
      }
      mono_good += ok(g_mono.estimate(g_mono_uv, nullptr, (k % 20 == 0) ? &prior : nullptr, g_mono_res));
      // Every 100th frame also through the pipeline in MONO_POSE mode (its own prior chain).
      if (k == 0) {
        g_payload[0] = static_cast<std::uint8_t>(io::Mode::kMonoPose);
        send_mono_tc(0x012, 0, 1);
        send_mono_tc(0x014, 0, mono_configure_payload(body, mono_state.omega_TN_T));
      }
      if (k % 100 == 0) {
        send_mono_tc(0x021, static_cast<std::uint16_t>(k / 100), mono_frame_payload(k, 0.1 * k));
      }
      if (k % 100 == 0) g_mono.estimate(g_mono_uv, nullptr, &prior, g_mono_res);  // repeat, prior path
      g_mono_uv[0](0) = 0.0f / 0.0f;  // bad input must not allocate either
      g_mono.estimate(g_mono_uv, nullptr, nullptr, g_mono_res);
    }
  }
  g_pipeline.end_of_stream();
  g_mono_pipeline.end_of_stream();
  g_filter_pipeline.end_of_stream();
  alloc_hooks::counting = false;
  Eigen::internal::set_is_malloc_allowed(true);
  const long n = alloc_hooks::allocs.load();
  const PipelineCounters& pc = g_pipeline.counters();
  std::printf("noalloc: %d frames, %d estimated, %ld heap allocations after initialisation\n", frames, good, n);
  std::printf("noalloc: pipeline %u frames (%u ok), %u packets rejected, %zu telemetry packets (%zu bytes)\n",
              pc.frames_received, pc.frames_ok, pc.packets_rejected, g_tm_packets, g_tm_bytes);
  const bool pipeline_ok = pc.frames_received == frames / 10 - frames / 100 && pc.frames_ok > pc.frames_received * 9 / 10 &&
                           pc.packets_rejected == static_cast<std::uint32_t>(frames / 100);
  std::printf("noalloc: %d mono-pose frames estimated\n", mono_good);
  std::printf("noalloc: %d/%d filter epochs\n", nav_good, 4 * frames);
  const PipelineCounters& mc = g_mono_pipeline.counters();
  std::printf("noalloc: mono pipeline %u frames (%u ok)\n", mc.frames_received, mc.frames_ok);
  const bool mono_pipeline_ok = mc.frames_received == static_cast<std::uint32_t>(frames / 100) &&
                                mc.frames_ok >= mc.frames_received * 9 / 10 && mc.packets_rejected == 0;
  const PipelineCounters& fc = g_filter_pipeline.counters();
  std::printf("noalloc: filter pipeline %u frames (%u ok)\n", fc.frames_received, fc.frames_ok);
  const bool filter_pipeline_ok = fc.frames_received == static_cast<std::uint32_t>(frames / 10 + frames / 100) &&
                                  fc.frames_ok >= static_cast<std::uint32_t>(frames / 10) * 9 / 10 &&
                                  g_filter_pipeline.filter_configured();
  return (n == 0 && good > frames * 9 / 10 && pipeline_ok && mono_good == frames / 10 && mono_pipeline_ok &&
          nav_good > 4 * frames * 9 / 10 && filter_pipeline_ok)
             ? 0
             : 1;
}
