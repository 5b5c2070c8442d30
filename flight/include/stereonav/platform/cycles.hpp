// PLACEHOLDER FOR HOSTED BUILDS ONLY -- to be replaced by the platform issue's cycles.hpp
// (flight/platform/cycles: the architecture's cycle counters, CNTVCT_EL0 / rdtsc / DWT_CYCCNT).
// Until it lands, stereonav::platform::cycles_now() returns std::chrono::steady_clock ticks,
// which are monotonic but are nanoseconds, not CPU cycles. Only stereonav-fsw and the Python
// binding include it; the flight core takes the clock as a function pointer (app/stage_cycles.hpp).
#pragma once

#include <chrono>
#include <cstdint>

namespace stereonav {
namespace platform {

inline std::uint64_t cycles_now() {
  return static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
}

}  // namespace platform
}  // namespace stereonav
