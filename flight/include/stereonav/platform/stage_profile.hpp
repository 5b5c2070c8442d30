// Per-stage cost accumulator of the flight pipeline (issue 9, item 3): for each stage of a frame
// (triangulation, RANSAC, refinement, tracker, filter), the count of calls and the min / mean /
// max of the cycle counter (cycles.hpp) over them, for the telemetry. Fixed-size, no heap.
//
// A StageProfile may also carry an observer called at the start and end of every timed stage;
// the instruction-count profiler (tools/profile) uses it to bracket a stage with marker functions.
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereonav/platform/cycles.hpp"

namespace stereonav {
namespace platform {

/// The stages of one frame, in pipeline order.
enum class Stage : std::uint8_t {
  kTriangulation = 0,  //!< both frames triangulated, with the per-point covariance (estimator prepare)
  kRansac = 1,         //!< prior weights, bounded RANSAC with LO steps
  kRefinement = 2,     //!< consensus refinement: DE (paper) or Gauss-Newton + bundle adjustment (fast)
  kTracker = 3,        //!< MotionTracker::update
  kFilter = 4,         //!< relative-navigation Kalman filter (paper 002)
};
constexpr std::size_t kNumStages = 5;

/// Short stable name of a stage (telemetry decoders, the profile table).
constexpr const char* to_string(Stage s) {
  switch (s) {
    case Stage::kTriangulation: return "triangulation";
    case Stage::kRansac: return "ransac";
    case Stage::kRefinement: return "refinement";
    case Stage::kTracker: return "tracker";
    case Stage::kFilter: return "filter";
  }
  return "unknown";
}

/// min / mean / max of one stage's counter deltas, in cycles_unit().
struct StageStats {
  std::uint64_t count = 0;
  std::uint64_t min = 0;
  std::uint64_t max = 0;
  std::uint64_t sum = 0;  //!< wraps after 2^64 units (centuries at GHz rates)
  std::uint64_t mean() const { return count == 0 ? 0 : sum / count; }
};

class StageProfile {
 public:
  /// Called with begin = true when a timed stage starts and false when it ends.
  using Observer = void (*)(void* context, Stage stage, bool begin);

  void reset() {
    for (std::size_t i = 0; i < kNumStages; ++i) stats_[i] = StageStats();
  }
  /// Record one sample of `ticks` for stage s.
  void add(Stage s, std::uint64_t ticks) {
    const std::size_t i = static_cast<std::size_t>(s);
    if (i >= kNumStages) return;
    StageStats& st = stats_[i];
    if (st.count == 0 || ticks < st.min) st.min = ticks;
    if (st.count == 0 || ticks > st.max) st.max = ticks;
    st.sum += ticks;
    ++st.count;
  }
  const StageStats& stats(Stage s) const {
    const std::size_t i = static_cast<std::size_t>(s);
    return stats_[i < kNumStages ? i : 0];
  }
  void set_observer(Observer fn, void* context) {
    observer_ = fn;
    observer_context_ = context;
  }
  void notify(Stage s, bool begin) const {
    if (observer_ != nullptr) observer_(observer_context_, s, begin);
  }

 private:
  StageStats stats_[kNumStages];
  Observer observer_ = nullptr;
  void* observer_context_ = nullptr;
};

/// Times one stage: starts at construction, records at stop() or at destruction (once).
/// A null profile makes it a no-op, so instrumented code costs one branch when profiling is off.
class StageTimer {
 public:
  StageTimer(StageProfile* profile, Stage s) : profile_(profile), stage_(s) {
    if (profile_ == nullptr) return;
    profile_->notify(stage_, true);
    start_ = cycles_now();
  }
  ~StageTimer() { stop(); }
  StageTimer(const StageTimer&) = delete;
  StageTimer& operator=(const StageTimer&) = delete;
  void stop() {
    if (profile_ == nullptr) return;
    const std::uint64_t end = cycles_now();
    profile_->add(stage_, cycles_elapsed(start_, end));
    profile_->notify(stage_, false);
    profile_ = nullptr;
  }

 private:
  StageProfile* profile_;
  Stage stage_;
  std::uint64_t start_ = 0;
};

}  // namespace platform
}  // namespace stereonav
