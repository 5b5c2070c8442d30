// Cortex-M7 link test: the Eigen-only flight core in a bare-metal image (float scalar), so that
// nothing platform-bound (exceptions, RTTI, heap, OS calls) creeps into the core unnoticed.
#include <cstdint>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/estimation/mono_pose.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
#include "stereonav/geometry/measurement_model.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "stereonav/math/krylov.hpp"
#include "stereonav/math/mrp.hpp"
#include "stereonav/math/prng.hpp"
#include "stereonav/platform/cycles.hpp"
#include "stereonav/platform/stage_profile.hpp"

namespace {
// Inputs live in volatile storage so the compiler cannot fold the whole computation away.
volatile float g_in[8] = {1050.0f, 980.0f, 1020.0f, 0.1f, -0.2f, 0.05f, 1.0f, 0.3f};
volatile float g_out[8];
volatile std::int32_t g_fixed[3];
// The estimator and tracker as a flight image would hold them: static storage, float scalar.
stereonav::MotionEstimator<float> g_estimator;
stereonav::MotionTracker<float> g_tracker;
stereonav::EstimateResult<float> g_result;
stereonav::Vec2<float> g_rows[4][8];
stereonav::platform::StageProfile g_profile;  // DWT CYCCNT per stage
volatile std::uint32_t g_cycles[3];
stereonav::MonoPoseEstimator<float> g_mono;  // paper 001 monocular pose
stereonav::MonoPoseResult<float> g_mono_result;
stereonav::Vec3<float> g_markers[8];
stereonav::Vec2<float> g_mono_uv[8];
// The relative-navigation filter of paper 002, float, in static storage.
stereonav::RelativeNavFilter<float> g_nav;
}  // namespace

int main() {
  using namespace stereonav;
  float in[8];
  for (int i = 0; i < 8; ++i) in[i] = g_in[i];
  StereoCamera<float> cam;
  cam.focal_px = 6909.0f;
  cam.cx_px = 1024.0f;
  cam.cy_px = 1024.0f;
  cam.baseline_m = 0.3f;
  Vec3<float> p;
  const Status s = triangulate_parallel(cam, Vec2<float>(in[0], in[1]),
                                        Vec2<float>(in[2], in[1]), p);
  Mat3<float> A;
  const Vec3<float> sigma(in[3], in[4], in[5]);
  (void)mrp_to_dcm(sigma, A);
  const Vec3<float> back = mrp_from_dcm(A);
  const Mat3<float> K = dcm_from_krylov(in[3], in[4], in[5]);
  Prng rng(42u);
  const float noise = rng.normal<float>();
  const Vec3<float> r2 = A * (p - Vec3<float>(in[6], in[7], 0.0f));
  float L = 0.0f;
  (void)unit_vector_cost(sigma, Vec3<float>(in[6], in[7], 0.0f), &p, &r2, 1, L);
  StereoCameraQ q;
  (void)quantise_camera(cam, q);
  PointQ16 pq;
  (void)triangulate_parallel_fixed(q, PixelQ8{268800, 250880}, 261120, pq);
  g_out[0] = p(0);
  g_out[1] = back(0);
  g_out[2] = K(0, 1);
  g_out[3] = noise;
  g_out[4] = L;
  g_out[5] = static_cast<float>(s == Status::kOk);
  g_fixed[0] = pq.x;
  // One estimator call on a tiny synthetic pair (8 landmarks translated by 1 cm): links the whole
  // estimation stage (RANSAC, DE, bundle adjustment, tracker) into the bare-metal image.
  // The cycle counter (DWT CYCCNT) and the per-stage accumulator, as the flight image uses them.
  const bool have_cycles = platform::cycles_init();
  const std::uint64_t c0 = platform::cycles_now();
  g_estimator.set_profile(&g_profile);
  if (ok(g_estimator.configure(cam, EstimatorConfig<float>())) && ok(g_tracker.configure(TrackerConfig<float>()))) {
    for (int i = 0; i < 8; ++i) {
      const float u = 1000.0f + 7.0f * static_cast<float>(i * i % 5), v = 990.0f + 9.0f * static_cast<float>(i % 3);
      g_rows[0][i] = Vec2<float>(u, v);
      g_rows[1][i] = Vec2<float>(u - 25.9f - 0.1f * static_cast<float>(i), v);
      g_rows[2][i] = Vec2<float>(u + 0.8f, v);
      g_rows[3][i] = Vec2<float>(u + 0.8f - 25.9f - 0.1f * static_cast<float>(i), v);
    }
    g_estimator.estimate(g_rows[0], g_rows[1], g_rows[2], g_rows[3], 8, g_result);
    platform::StageTimer t_tracker(&g_profile, platform::Stage::kTracker);
    g_tracker.update(g_result, 0.1f);
    t_tracker.stop();
    g_out[6] = g_result.sigma(0) + g_tracker.state().omega_TC_C(0);
  }
  g_cycles[0] = static_cast<std::uint32_t>(platform::cycles_elapsed(c0, platform::cycles_now()));
  g_cycles[1] = static_cast<std::uint32_t>(g_profile.stats(platform::Stage::kRansac).max);
  g_cycles[2] = have_cycles ? 1u : 0u;
  // Paper 001: one dynamics prediction and one monocular pose estimate (DE + eq 6/LS + LM).
  {
    MonoCamera<float> mc;
    mc.focal_px = 1090.9f;
    mc.cx_px = 1023.5f;
    mc.cy_px = 1023.5f;
    for (int i = 0; i < 8; ++i)
      g_markers[i] = Vec3<float>((i & 4) ? 0.15f : -0.15f, (i & 2) ? 0.05f : -0.05f, (i & 1) ? 0.05f : -0.05f);
    RigidBodyParams<float> body;
    body.inertia_kgm2 = Vec3<float>(0.00405f, 0.0146f, 0.0146f);
    body.gg_rate2_s2 = 1.2e-6f;
    RigidBodyState<float> st, next;
    st.omega_TN_T = Vec3<float>(in[3], in[4], in[5]);
    Vec3<float> prior = Vec3<float>::Zero();
    (void)mono_predict(body, st, 0.1f, 4u, next, prior);
    const Vec3<float> r(1.0f + in[7], 0.0f, 0.0f);
    for (int i = 0; i < 8; ++i) {
      const Vec3<float> pc = r + next.dcm_TC.transpose() * g_markers[i];
      g_mono_uv[i] = Vec2<float>(1023.5f + 1090.9f * pc(1) / pc(0), 1023.5f + 1090.9f * pc(2) / pc(0));
    }
    MonoPoseConfig<float> mcfg;
    mcfg.de.population = 16;
    mcfg.de.generations = 20;
    if (ok(g_mono.configure(mc, g_markers, 8, mcfg)) && ok(g_mono.estimate(g_mono_uv, nullptr, &prior, g_mono_result)))
      g_out[7] = g_mono_result.r_TC_C(0);
  }
  // One filter epoch (predict, line of sight, stereo): links the paper 002 filter bare metal.
  RelativeNavConfig<float> nc;
  nc.camera.focal_px = 16891.9f;
  nc.camera.cx_px = 1023.5f;
  nc.camera.cy_px = 1023.5f;
  nc.camera.baseline_m = 1.0f;
  Vec6<float> x0;
  x0 << 100.0f, 2.0f, -1.0f, 0.0f, 0.0f, 0.0f;
  if (ok(g_nav.configure(nc)) && ok(g_nav.initialise(x0, Mat6<float>::Identity(), Vec3<float>(1.2e7f, -1.4e7f, 7e6f),
                                                     Vec3<float>(2500.0f, 2800.0f, 1400.0f), Mat3<float>::Identity()))) {
    (void)g_nav.predict(in[6]);
    const Vec2<float> l(in[0] + 337.8f, in[1]), r(in[0] + 337.8f - 168.9f, in[1]);
    (void)g_nav.update_bearing(l);
    (void)g_nav.update_stereo(l, r);
    g_out[7] += g_nav.x()(0);  // both results observable: neither is optimised away
  }
  return 0;
}
