// Turning a libFuzzer byte string into the inputs of a flight entry point.
//
// Every harness draws its values through FuzzInput, so one byte string always decodes to the same
// inputs (deterministic, replayable from the corpus). Values are a mix the flight code must
// survive: mostly plausible numbers (so that the fuzzer reaches deep code), sometimes raw IEEE
// bit patterns (NaN, +-Inf, denormals, 1e308) and edge values (0, -0, tiny, huge).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <limits>

namespace stereonav {
namespace fuzz {

class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t size) : p_(data), n_(size) {}

  std::size_t remaining() const { return n_ - k_; }

  std::uint8_t u8() { return k_ < n_ ? p_[k_++] : 0; }

  std::uint32_t u32() {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v = (v << 8) | u8();
    return v;
  }

  std::uint64_t u64() { return (static_cast<std::uint64_t>(u32()) << 32) | u32(); }

  /// An integer in [lo, hi] (hi - lo < 2^32).
  std::uint32_t in(std::uint32_t lo, std::uint32_t hi) {
    if (hi <= lo) return lo;
    return lo + u32() % (hi - lo + 1);
  }

  bool coin(int one_in) { return one_in > 0 && u8() % one_in == 0; }

  /// Raw 8-byte IEEE double: any bit pattern, NaN and Inf included.
  double raw_f64() {
    const std::uint64_t b = u64();
    double d;
    std::memcpy(&d, &b, sizeof d);
    return d;
  }

  /// A value in [lo, hi] at 16-bit resolution.
  double uniform(double lo, double hi) {
    const std::uint32_t a = (static_cast<std::uint32_t>(u8()) << 8) | u8();
    return lo + (hi - lo) * (static_cast<double>(a) / 65535.0);
  }

  /// An edge value: 0, -0, NaN, +-Inf, the largest, the smallest normal, a denormal, -1.
  double edge() {
    switch (u8() % 9) {
      case 0: return 0.0;
      case 1: return -0.0;
      case 2: return std::numeric_limits<double>::quiet_NaN();
      case 3: return std::numeric_limits<double>::infinity();
      case 4: return -std::numeric_limits<double>::infinity();
      case 5: return std::numeric_limits<double>::max();
      case 6: return std::numeric_limits<double>::min();
      case 7: return std::numeric_limits<double>::denorm_min();
      default: return -1.0;
    }
  }

  /// Mostly `plausible` (a value in [lo, hi]); 1 in 16 an edge value, 1 in 32 raw bits.
  double value(double lo, double hi) {
    const std::uint8_t sel = u8();
    if (sel < 8) return raw_f64();
    if (sel < 24) return edge();
    return uniform(lo, hi);
  }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
  std::size_t k_ = 0;
};

/// A finding: abort so that libFuzzer (and ASan) report it with the input that caused it.
[[noreturn]] inline void finding(const char* what) {
  std::fprintf(stderr, "stereonav fuzz finding: %s\n", what);
  std::abort();
}

#define STEREONAV_FUZZ_CHECK(cond)                                   \
  do {                                                               \
    if (!(cond)) ::stereonav::fuzz::finding(#cond);                  \
  } while (0)

}  // namespace fuzz
}  // namespace stereonav
