// "No heap after initialisation", proven at run time: this executable interposes malloc, calloc,
// realloc, free and the global operator new/delete with counting versions, compiles the flight
// core with asserts on and EIGEN_RUNTIME_NO_MALLOC (Eigen calls malloc directly, so an operator
// new hook alone would miss it), builds the pipeline, forbids allocation, and runs a 2000-frame
// debris sequence through it. Any allocation after construction fails the test (exit code 1),
// and Eigen's own check asserts.
#include <Eigen/Core>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/estimation/mono_pose.hpp"
#include "stereonav/math/krylov.hpp"
#include "support/synthetic_pairs.hpp"

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void __libc_free(void*);
}

namespace {
std::atomic<long> g_allocs{0};
std::atomic<bool> g_counting{false};
void note() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace

extern "C" void* malloc(std::size_t n) {
  note();
  return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t a, std::size_t b) {
  note();
  return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, std::size_t n) {
  note();
  return __libc_realloc(p, n);
}
extern "C" void free(void* p) { __libc_free(p); }
void* operator new(std::size_t n) {
  note();
  void* p = __libc_malloc(n ? n : 1);
  if (!p) std::abort();
  return p;
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { __libc_free(p); }
void operator delete[](void* p) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t) noexcept { __libc_free(p); }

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
// Paper 001 monocular pose (float, as on the target) and its dynamics prediction.
static MonoPoseEstimator<float> g_mono;
static MonoPoseResult<float> g_mono_res;
static Vec3<float> g_markers[8];
static Vec2<float> g_mono_uv[8];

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
      !ok(g_fast_f.configure(camf, EstimatorConfig<float>())) || !ok(g_tracker.configure(TrackerConfig<double>())))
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

  // The hooks are live: a deliberate allocation is counted (else this test could not fail).
  g_counting = true;
  void* volatile canary = std::malloc(16);
  std::free(canary);
  int* volatile boxed = new int(3);
  delete boxed;
  if (g_allocs.load() != 2) {
    std::printf("noalloc: allocation hooks not active (%ld)\n", g_allocs.load());
    return 3;
  }
  g_allocs = 0;

  // From here on, nothing may allocate.
  Eigen::internal::set_is_malloc_allowed(false);
  const int frames = 2000;
  int good = 0;
  for (int k = 0; k < frames; ++k) {
    const double range = 80.0 - 75.0 * k / frames;  // the approach, 80 m -> 5 m
    const double w = (k % 3 == 0) ? 0.25 : ((k % 3 == 1) ? 0.5 : 0.75);
    bench::make_pair(rng, range, 60, w, g_pair);
    Vec3<double> ps, pr;
    const bool have = g_tracker.predict_increment(ps, pr);
    good += ok(g_fast.estimate(g_pair.l0, g_pair.r0, g_pair.l1, g_pair.r1, g_pair.n, g_res, have ? &ps : nullptr,
                               have ? &pr : nullptr));
    g_tracker.update(g_res, 0.1 * (k + 1));
    if (k % 20 == 0) g_paper.estimate(g_pair.l0, g_pair.r0, g_pair.l1, g_pair.r1, g_pair.n, g_res);
    for (std::size_t i = 0; i < g_pair.n; ++i) {
      g_pf[0][i] = g_pair.l0[i].cast<float>();
      g_pf[1][i] = g_pair.r0[i].cast<float>();
      g_pf[2][i] = g_pair.l1[i].cast<float>();
      g_pf[3][i] = g_pair.r1[i].cast<float>();
    }
    g_fast_f.estimate(g_pf[0], g_pf[1], g_pf[2], g_pf[3], g_pair.n, g_res_f);
    // Bad input on the same objects must not allocate either.
    if (k % 100 == 0) g_fast.estimate(g_pair.l0, g_pair.r0, g_pair.l1, g_pair.r1, 2, g_res);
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
      if (k % 100 == 0) g_mono.estimate(g_mono_uv, nullptr, &prior, g_mono_res);  // repeat, prior path
      g_mono_uv[0](0) = 0.0f / 0.0f;  // bad input must not allocate either
      g_mono.estimate(g_mono_uv, nullptr, nullptr, g_mono_res);
    }
  }
  g_counting = false;
  Eigen::internal::set_is_malloc_allowed(true);
  const long n = g_allocs.load();
  std::printf("noalloc: %d frames, %d estimated, %ld heap allocations after initialisation\n", frames, good, n);
  std::printf("noalloc: %d mono-pose frames estimated\n", mono_good);
  return (n == 0 && good > frames * 9 / 10 && mono_good == frames / 10) ? 0 : 1;
}
