// Deterministic, seedable pseudo-random numbers with no global state: xoshiro256** seeded by
// SplitMix64 (Blackman & Vigna 2018). Integer-only core, so the same seed gives the same bits on
// every platform; the floating-point helpers use only exactly-rounded operations except normal().
#pragma once

#include <cstddef>
#include <cstdint>
#include <cmath>

namespace stereonav {

class Prng {
 public:
  explicit Prng(std::uint64_t seed = 0) { reseed(seed); }

  /// Reset the state from a 64-bit seed through SplitMix64 (never all-zero).
  void reseed(std::uint64_t seed) {
    std::uint64_t z = seed;
    for (int i = 0; i < 4; ++i) s_[i] = splitmix64(z);
  }

  /// Next 64 random bits (xoshiro256**).
  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5u, 7) * 9u;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  /// Uniform integer in [0, n) by Lemire's multiply-shift (no loop; bias <= n / 2^32).
  std::uint32_t below(std::uint32_t n) {
    const std::uint64_t x = next() >> 32;
    return static_cast<std::uint32_t>((x * static_cast<std::uint64_t>(n)) >> 32);
  }

  /// Uniform in [0, 1): the top 53 bits (double) or 24 bits (float), exact in either type.
  template <typename S>
  S uniform() {
    if (sizeof(S) >= 8) return static_cast<S>(next() >> 11) * static_cast<S>(1.0 / 9007199254740992.0);
    return static_cast<S>(next() >> 40) * static_cast<S>(1.0f / 16777216.0f);
  }

  /// Uniform in [lo, hi).
  template <typename S>
  S uniform(S lo, S hi) { return lo + (hi - lo) * uniform<S>(); }

  /// Standard normal by Box-Muller (uses libm: bit-identical on one platform, close across).
  template <typename S>
  S normal() {
    const S u1 = S(1) - uniform<S>();  // (0, 1]
    const S u2 = uniform<S>();
    return std::sqrt(S(-2) * std::log(u1)) * std::cos(S(6.283185307179586) * u2);
  }

  /// n distinct indices out of [0, count) into out[0..n), by a partial Fisher-Yates shuffle of
  /// the caller's scratch buffer idx[0..count). Bounded: n swaps. Requires n <= count.
  void sample_distinct(std::uint32_t* idx, std::size_t count, std::size_t n, std::uint32_t* out) {
    for (std::size_t i = 0; i < count; ++i) idx[i] = static_cast<std::uint32_t>(i);
    for (std::size_t i = 0; i < n && i < count; ++i) {
      const std::size_t j = i + below(static_cast<std::uint32_t>(count - i));
      const std::uint32_t tmp = idx[i];
      idx[i] = idx[j];
      idx[j] = tmp;
      out[i] = idx[i];
    }
  }

  /// The same draws as sample_distinct (the same indices from the same state), for a caller whose
  /// idx[0..count) holds the identity permutation 0..count-1 on entry: the swaps are undone before
  /// returning, so idx holds it again and a call costs O(n) instead of O(count) (the RANSAC loop
  /// fills its buffer once per frame pair). Requires n <= kMaxN and n <= count.
  template <std::size_t kMaxN>
  void sample_distinct_from_identity(std::uint32_t* idx, std::size_t count, std::size_t n, std::uint32_t* out) {
    std::uint32_t js[kMaxN];
    const std::size_t m = n < kMaxN ? n : kMaxN;
    std::size_t done = 0;
    for (std::size_t i = 0; i < m && i < count; ++i) {  // m <= kMaxN
      const std::size_t j = i + below(static_cast<std::uint32_t>(count - i));
      js[i] = static_cast<std::uint32_t>(j);
      const std::uint32_t tmp = idx[i];
      idx[i] = idx[j];
      idx[j] = tmp;
      out[i] = idx[i];
      done = i + 1;
    }
    for (std::size_t u = 0; u < done; ++u) {  // undo in reverse order; done <= kMaxN
      const std::size_t i = done - 1 - u, j = js[i];
      const std::uint32_t tmp = idx[i];
      idx[i] = idx[j];
      idx[j] = tmp;
    }
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix64(std::uint64_t& z) {
    z += 0x9e3779b97f4a7c15ull;
    std::uint64_t r = z;
    r = (r ^ (r >> 30)) * 0xbf58476d1ce4e5b9ull;
    r = (r ^ (r >> 27)) * 0x94d049bb133111ebull;
    return r ^ (r >> 31);
  }
  std::uint64_t s_[4];
};

}  // namespace stereonav
