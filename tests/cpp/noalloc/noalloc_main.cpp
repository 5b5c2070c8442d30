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
#include <limits>
#include <new>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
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
// The relative-navigation filter of paper 002 (double and float), 100 m from its target.
static RelativeNavFilter<double> g_nav;
static RelativeNavFilter<float> g_nav_f;

template <typename S>
static bool start_nav(RelativeNavFilter<S>& f) {
  RelativeNavConfig<S> c;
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
      !start_nav(g_nav) || !start_nav(g_nav_f))
    return 2;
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
  int good = 0, nav_good = 0;
  for (int k = 0; k < frames; ++k) {
    nav_good += nav_step(g_nav, k, rng) + nav_step(g_nav_f, k, rng);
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
  }
  g_counting = false;
  Eigen::internal::set_is_malloc_allowed(true);
  const long n = g_allocs.load();
  std::printf("noalloc: %d frames, %d estimated, %d/%d filter epochs, %ld heap allocations after initialisation\n",
              frames, good, nav_good, 2 * frames, n);
  return (n == 0 && good > frames * 9 / 10 && nav_good > 2 * frames * 9 / 10) ? 0 : 1;
}
