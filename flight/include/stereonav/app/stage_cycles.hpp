// Per-stage cycle accounting of the flight pipeline: min / mean / max of each stage's cost in
// counter ticks, reported in the CYCLES telemetry packet (docs/packets.md). The clock is a plain
// function pointer: stereonav-fsw and the Python binding pass stereonav::platform::cycles_now
// (flight/include/stereonav/platform/cycles.hpp); a build without a counter passes nullptr and
// every count is 0 (the CYCLES packet then says clock_source = 0).
#pragma once

#include <cstddef>
#include <cstdint>

namespace stereonav {

/// A cycle counter read: monotonic ticks of the platform's counter.
using CycleClock = std::uint64_t (*)();

/// The stages of one FRAME, in the order of the CYCLES packet.
enum class Stage : std::uint8_t {
  kDecode = 0,    //!< framing, CRC and parsing of the FRAME packet
  kEstimate = 1,  //!< MotionEstimator::estimate (triangulation, RANSAC, refinement)
  kTrack = 2,     //!< MotionTracker::update and the next prior
  kEncode = 3,    //!< ESTIMATE packet encoding and CRC
  kFrame = 4,     //!< the whole FRAME, decode to encode
};
constexpr std::size_t kStageCount = 5;

/// Running min / mean / max of one stage [ticks].
struct StageStats {
  std::uint64_t count = 0;
  std::uint64_t min = 0;
  std::uint64_t max = 0;
  std::uint64_t sum = 0;  //!< saturates at 2^64 - 1
  void add(std::uint64_t ticks) {
    if (count == 0 || ticks < min) min = ticks;
    if (count == 0 || ticks > max) max = ticks;
    sum = (ticks > ~std::uint64_t(0) - sum) ? ~std::uint64_t(0) : sum + ticks;
    ++count;
  }
  std::uint64_t mean() const { return count ? sum / count : 0; }
};

/// All stages, with the clock that feeds them.
struct StageCycles {
  CycleClock clock = nullptr;
  StageStats stage[kStageCount];
  std::uint64_t now() const { return clock ? clock() : 0; }
  void add(Stage s, std::uint64_t t0, std::uint64_t t1) {
    stage[static_cast<std::size_t>(s)].add(t1 >= t0 ? t1 - t0 : 0);
  }
  void clear() {
    for (std::size_t i = 0; i < kStageCount; ++i) stage[i] = StageStats();
  }
};

}  // namespace stereonav
