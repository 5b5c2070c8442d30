// Two-lane vectors for the per-point passes of the motion estimator (GCC / Clang vector
// extensions): two landmarks are processed per instruction, SSE2 on x86-64 and NEON on aarch64;
// a target without a vector unit (Cortex-M7) gets the same code lowered to scalar pairs. Each lane
// evaluates the scalar code's formulas, every three-term sum grouped left to right; Eigen, which
// the scalar code used, groups some of them otherwise (row 2 of a 3x3 product, float dot
// products, its NEON path), so a lane's value can differ from the old scalar one in the last bit.
// Sums over points are re-associated too (two partial sums, added at the end).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#if defined(__SSE2__)
#include <emmintrin.h>
#elif defined(__aarch64__)
#include <arm_neon.h>
#endif

namespace stereonav {
namespace lanes {

template <typename S>
struct Lane2;
template <>
struct Lane2<double> {
  typedef double V __attribute__((vector_size(16)));
  typedef std::int64_t M __attribute__((vector_size(16)));
};
template <>
struct Lane2<float> {
  typedef float V __attribute__((vector_size(8)));
  typedef std::int32_t M __attribute__((vector_size(8)));
};

template <typename S>
using V2 = typename Lane2<S>::V;  //!< two values of S
template <typename S>
using M2 = typename Lane2<S>::M;  //!< a lane mask: all bits set (true) or clear (false)

template <typename S>
inline V2<S> splat(S x) {
  return V2<S>{x, x};
}

/// a where the mask is set, +0 elsewhere (a NaN or Inf lane is cleared too).
template <typename S>
inline V2<S> select(M2<S> mask, V2<S> a) {
  return (V2<S>)((M2<S>)a & mask);
}

/// Lanes holding a finite value (false for NaN and +-Inf).
template <typename S>
inline M2<S> finite(V2<S> x) {
  const V2<S> big = splat(std::numeric_limits<S>::max());
  return (M2<S>)(x <= big) & (M2<S>)(x >= -big);
}

/// Lanes where a > b (false when either is NaN).
template <typename S>
inline M2<S> greater(V2<S> a, V2<S> b) {
  return (M2<S>)(a > b);
}

template <typename S>
inline bool any(M2<S> m) {
  return (m[0] | m[1]) != 0;
}

/// Lane-wise square root, correctly rounded as std::sqrt is (one sqrtpd on SSE2, one fsqrt on
/// NEON for double; per lane elsewhere). Inputs here are sums of squares (never negative).
template <typename S>
inline V2<S> sqrt(V2<S> x) {
#if defined(__SSE2__)
  if constexpr (sizeof(S) == 8) return (V2<S>)_mm_sqrt_pd((__m128d)x);
#elif defined(__aarch64__)
  if constexpr (sizeof(S) == 8) return (V2<S>)vsqrtq_f64((float64x2_t)x);
#endif
  return V2<S>{std::sqrt(x[0]), std::sqrt(x[1])};
}

/// The two lanes in double (the estimator's normal sums are double in both builds).
inline V2<double> to_double(V2<double> x) { return x; }
inline V2<double> to_double(V2<float> x) { return V2<double>{static_cast<double>(x[0]), static_cast<double>(x[1])}; }

/// Lane-wise inverse_spd3 (geometry/stereo_covariance.hpp): the same adjugate and the same tests,
/// on the six distinct entries (00 01 02 11 12 22) of a symmetric 3x3 matrix per lane. A lane that
/// is not positive definite or not finite gets all six entries +0; the mask says which lanes passed.
template <typename S>
inline M2<S> inverse_spd3(const V2<S> (&m)[6], V2<S> (&out)[6]) {
  typedef V2<S> V;
  const V a = m[0], b = m[1], c = m[2], d = m[3], e = m[4], f = m[5];
  const V A = d * f - e * e, B = c * e - b * f, C = b * e - c * d;
  const V det = a * A + b * B + c * C;
  const V zero = splat(S(0));
  const V minor = a * d - b * b;
  M2<S> ok = greater<S>(a, zero) & greater<S>(minor, zero) & greater<S>(det, zero) & finite<S>(det);
  const V one = splat(S(1));
  // lanes that failed may divide by zero: no trap (IEEE default), and the result is cleared below
  const V inv = one / det;
  ok &= finite<S>(inv);
  const V r00 = A * inv, r01 = B * inv, r02 = C * inv;
  const V r11 = (a * f - c * c) * inv, r12 = (b * c - a * e) * inv, r22 = minor * inv;
  ok &= finite<S>(r00 + r01 + r02 + r11 + r12 + r22);
  out[0] = select<S>(ok, r00);
  out[1] = select<S>(ok, r01);
  out[2] = select<S>(ok, r02);
  out[3] = select<S>(ok, r11);
  out[4] = select<S>(ok, r12);
  out[5] = select<S>(ok, r22);
  return ok;
}

}  // namespace lanes
}  // namespace stereonav
