// The cycle counter (platform/cycles.hpp) and the per-stage accumulator (platform/stage_profile.hpp).
// Runs on the host and, cross-built, on aarch64 under qemu (ctest), so both counters are exercised.
#include <gtest/gtest.h>

#include <cstdint>
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/platform/cycles.hpp"
#include "stereonav/platform/stage_profile.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;
using namespace stereonav::platform;

namespace {
// Work the compiler cannot remove, so that the counter has something to count.
std::uint64_t busy(std::uint32_t n) {
  volatile std::uint64_t acc = 1;
  for (std::uint32_t i = 0; i < n; ++i) acc = acc * 6364136223846793005ull + i;
  return acc;
}
}  // namespace

TEST(Cycles, InitSucceedsAndUnitMatchesTheArchitecture) {
  EXPECT_TRUE(cycles_init());
#if defined(__x86_64__)
  EXPECT_STREQ(cycles_unit(), "cycles");
  EXPECT_EQ(cycles_frequency_hz(), 0u);
#elif defined(__aarch64__) && !defined(STEREONAV_AARCH64_PMCCNTR)
  EXPECT_STREQ(cycles_unit(), "timer ticks");
  EXPECT_GT(cycles_frequency_hz(), 0u);  // CNTFRQ_EL0 states the generic timer's rate
#endif
}

TEST(Cycles, NonZeroAndMonotonic) {
  ASSERT_TRUE(cycles_init());
  std::uint64_t prev = cycles_now();
  EXPECT_NE(prev, 0u);
  for (int i = 0; i < 10000; ++i) {  // consecutive reads never go backwards
    const std::uint64_t now = cycles_now();
    ASSERT_GE(now, prev) << "read " << i;
    prev = now;
  }
}

TEST(Cycles, AdvancesOverWorkAndMoreOverMoreWork) {
  // A counter that advances at all must advance over ~10 ms of work; 20x the work must take more
  // counts than 1x (medians of 5, so one pre-emption does not decide the result).
  auto median_delta = [](std::uint32_t n) {
    std::vector<std::uint64_t> d;
    for (int r = 0; r < 5; ++r) {
      const std::uint64_t a = cycles_now();
      (void)busy(n);
      d.push_back(cycles_elapsed(a, cycles_now()));
    }
    std::sort(d.begin(), d.end());
    return d[2];
  };
  const std::uint64_t small = median_delta(50000), large = median_delta(1000000);
  EXPECT_GT(small, 0u);
  EXPECT_GT(large, small);
}

TEST(Cycles, PmccntrProbeDoesNotCrash) {
  const bool readable = pmccntr_user_access();  // SIGILL is caught where the read traps
#if defined(__aarch64__) && defined(__linux__)
  std::printf("PMCCNTR_EL0 readable from EL0: %s\n", readable ? "yes" : "no");
  if (readable) {
    std::uint64_t a, b;
    __asm__ __volatile__("mrs %0, pmccntr_el0" : "=r"(a));
    (void)busy(100000);
    __asm__ __volatile__("mrs %0, pmccntr_el0" : "=r"(b));
    EXPECT_GE(b, a);
  }
#else
  EXPECT_FALSE(readable);
#endif
  // The process still has its counter and its SIGILL disposition afterwards.
  EXPECT_NE(cycles_now(), 0u);
}

TEST(StageProfile, MinMeanMaxCount) {
  StageProfile p;
  for (std::uint64_t t : {30u, 10u, 20u, 40u}) p.add(Stage::kRansac, t);
  const StageStats& s = p.stats(Stage::kRansac);
  EXPECT_EQ(s.count, 4u);
  EXPECT_EQ(s.min, 10u);
  EXPECT_EQ(s.max, 40u);
  EXPECT_EQ(s.sum, 100u);
  EXPECT_EQ(s.mean(), 25u);
  EXPECT_EQ(p.stats(Stage::kTracker).count, 0u);
  EXPECT_EQ(p.stats(Stage::kTracker).mean(), 0u);
  p.reset();
  EXPECT_EQ(p.stats(Stage::kRansac).count, 0u);
  EXPECT_STREQ(to_string(Stage::kRefinement), "refinement");
  EXPECT_STREQ(to_string(Stage::kFilter), "filter");
}

namespace {
struct Log {
  int events = 0;
  Stage stage[8];
  bool begin[8];
};
void record(void* ctx, Stage s, bool begin) {
  Log& l = *static_cast<Log*>(ctx);
  if (l.events < 8) {
    l.stage[l.events] = s;
    l.begin[l.events] = begin;
  }
  ++l.events;
}
}  // namespace

TEST(StageProfile, TimerRecordsOnceAndNotifiesTheObserver) {
  StageProfile p;
  Log log;
  p.set_observer(record, &log);
  {
    StageTimer t(&p, Stage::kTracker);
    (void)busy(100000);
    t.stop();
    t.stop();  // a second stop (and the destructor) record nothing more
  }
  EXPECT_EQ(p.stats(Stage::kTracker).count, 1u);
  EXPECT_GT(p.stats(Stage::kTracker).max, 0u);
  ASSERT_EQ(log.events, 2);
  EXPECT_EQ(log.stage[0], Stage::kTracker);
  EXPECT_TRUE(log.begin[0]);
  EXPECT_FALSE(log.begin[1]);
  StageTimer off(nullptr, Stage::kTracker);  // null profile: a no-op
  off.stop();
}

TEST(StageProfile, EstimatorTimesItsThreeStagesWithinTheWholeCall) {
  auto data = std::make_unique<bench::PairData>();
  Prng rng(3);
  bench::make_pair(rng, 20.0, 60, 0.75, *data);
  auto est = std::make_unique<MotionEstimator<double>>();
  ASSERT_TRUE(ok(est->configure(bench::debris_camera(), EstimatorConfig<double>())));
  StageProfile prof;
  Log log;
  prof.set_observer(record, &log);
  est->set_profile(&prof);
  auto res = std::make_unique<EstimateResult<double>>();
  const int calls = 3;
  std::uint64_t whole = 0;
  for (int k = 0; k < calls; ++k) {
    const std::uint64_t a = cycles_now();
    est->estimate(data->l0, data->r0, data->l1, data->r1, data->n, *res);
    whole += cycles_elapsed(a, cycles_now());
    ASSERT_TRUE(ok(res->status));
  }
  std::uint64_t parts = 0;
  for (Stage s : {Stage::kTriangulation, Stage::kRansac, Stage::kRefinement}) {
    EXPECT_EQ(prof.stats(s).count, static_cast<std::uint64_t>(calls)) << to_string(s);
    EXPECT_LE(prof.stats(s).min, prof.stats(s).mean());
    EXPECT_LE(prof.stats(s).mean(), prof.stats(s).max);
    parts += prof.stats(s).sum;
  }
  EXPECT_LE(parts, whole);  // the stages are disjoint parts of the call
  EXPECT_EQ(prof.stats(Stage::kTracker).count, 0u);
  // The observer saw begin/end pairs in pipeline order.
  ASSERT_EQ(log.events, 6 * calls);
  EXPECT_EQ(log.stage[0], Stage::kTriangulation);
  EXPECT_EQ(log.stage[2], Stage::kRansac);
  EXPECT_EQ(log.stage[4], Stage::kRefinement);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(log.begin[i], i % 2 == 0);
  // Timing off again: no more samples.
  est->set_profile(nullptr);
  est->estimate(data->l0, data->r0, data->l1, data->r1, data->n, *res);
  EXPECT_EQ(prof.stats(Stage::kRansac).count, static_cast<std::uint64_t>(calls));
}
