// Two-lane vectors for the per-point passes of the motion estimator (GCC / Clang vector
// extensions): two landmarks are processed per instruction, SSE2 on x86-64 and NEON on aarch64;
// a target without a vector unit (Cortex-M7) gets the same code lowered to scalar pairs. Each lane
// evaluates the scalar code's formulas, every three-term sum grouped left to right; Eigen, which
// the scalar code used, groups some of them otherwise (row 2 of a 3x3 product, float dot
// products, its NEON path), so a lane's value can differ from the old scalar one in the last bit.
// Sums over points are re-associated too (two partial sums, added at the end).
#pragma once

#include <cmath>
#include <cstddef>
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

/// Lanes holding a finite value (false for NaN and +-Inf): x - x is exactly +0 for a finite x and
/// NaN for NaN or +-Inf (IEEE 754; the flight builds do not use -ffinite-math-only, which would let
/// the compiler fold it).
template <typename S>
inline M2<S> finite(V2<S> x) {
  return (M2<S>)((x - x) == splat(S(0)));
}

/// Lanes where a > b (false when either is NaN).
template <typename S>
inline M2<S> greater(V2<S> a, V2<S> b) {
  return (M2<S>)(a > b);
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

// Four-lane float vectors for the inlier metric (score(), inlier_list() of the motion estimator):
// four rows per instruction, SSE on x86-64, NEON on aarch64, scalar quadruples elsewhere. The
// metric only decides inlier or outlier and ranks hypotheses; the fits stay in the estimator's
// precision (docs/results.md section 4 has the precision budget).
typedef float F4 __attribute__((vector_size(16)));        //!< four floats
typedef std::int32_t M4 __attribute__((vector_size(16)));  //!< a four-lane mask (all bits set = true)

inline F4 splat4(float x) { return F4{x, x, x, x}; }

/// a where the mask is set, b elsewhere.
inline F4 blend4(M4 mask, F4 a, F4 b) { return (F4)(((M4)a & mask) | ((M4)b & ~mask)); }

/// Lane-wise square root of four floats, correctly rounded (sqrtps on SSE, fsqrt on NEON).
inline F4 sqrt4(F4 x) {
#if defined(__SSE2__)
  return (F4)_mm_sqrt_ps((__m128)x);
#elif defined(__aarch64__)
  return (F4)vsqrtq_f32((float32x4_t)x);
#else
  return F4{std::sqrt(x[0]), std::sqrt(x[1]), std::sqrt(x[2]), std::sqrt(x[3])};
#endif
}

/// Four consecutive values of S (float or double) as four floats (round to nearest), and back.
template <typename S>
inline F4 load4f(const S* src) {
  if constexpr (sizeof(S) == 4) {
    F4 v;
    __builtin_memcpy(&v, src, sizeof v);
    return v;
  } else {
    typedef double D4 __attribute__((vector_size(32)));
    D4 d;
    __builtin_memcpy(&d, src, sizeof d);
    return __builtin_convertvector(d, F4);
  }
}
template <typename S>
inline void store4f(S* dst, F4 x) {
  if constexpr (sizeof(S) == 4) {
    __builtin_memcpy(dst, &x, sizeof x);
  } else {
    typedef double D4 __attribute__((vector_size(32)));
    const D4 d = __builtin_convertvector(x, D4);
    __builtin_memcpy(dst, &d, sizeof d);
  }
}

/// Lanes 0..n-1 set (n <= 4).
inline M4 first_lanes4(std::size_t n) {
  const M4 lane = M4{0, 1, 2, 3};
  return lane < M4{static_cast<std::int32_t>(n), static_cast<std::int32_t>(n), static_cast<std::int32_t>(n),
                   static_cast<std::int32_t>(n)};
}

/// Bit j set when lane j of the mask is (movmskps on SSE; a weighted sum of the lanes on NEON).
inline unsigned bits4(M4 m) {
#if defined(__SSE2__)
  return static_cast<unsigned>(_mm_movemask_ps((__m128)m));
#elif defined(__aarch64__)
  const uint32x4_t w = {1u, 2u, 4u, 8u};
  return vaddvq_u32(vandq_u32((uint32x4_t)m, w));
#else
  return (m[0] ? 1u : 0u) | (m[1] ? 2u : 0u) | (m[2] ? 4u : 0u) | (m[3] ? 8u : 0u);
#endif
}

/// The sum of the four lanes, ((0 + 2) + (1 + 3)).
inline float sum4(F4 x) {
  return (x[0] + x[2]) + (x[1] + x[3]);
}

/// Two lanes of S as floats, written to dst[0], dst[1] (round to nearest).
template <typename S>
inline void store2f(float* dst, V2<S> x) {
  typedef float F2 __attribute__((vector_size(8)));
  const F2 f = __builtin_convertvector(x, F2);
  __builtin_memcpy(dst, &f, sizeof f);
}

/// Both lanes of a mask set.
template <typename S>
inline bool all(M2<S> m) {
  return (m[0] & m[1]) != 0;
}

namespace detail {
inline V2<double> vsqrt(V2<double> x) { return sqrt<double>(x); }
inline V2<float> vsqrt(V2<float> x) { return sqrt<float>(x); }
inline F4 vsqrt(F4 x) { return sqrt4(x); }
inline bool all_set(M2<double> m) { return all<double>(m); }
inline bool all_set(M2<float> m) { return all<float>(m); }
inline bool all_set(M4 m) { return bits4(m) == 0xFu; }
template <typename V, typename S>
inline V bcast(S x) {
  V v = {};
  return v + x;  // every lane x (0 + x is x for the constants used here: 1, 0, NaN)
}

/// inverse_factor_spd3 for any lane type V (two lanes of S, four floats) with mask type M.
template <typename V, typename M, typename S>
inline M inverse_factor_spd3_v(const V (&m)[6], V (&w)[6], V (&q)[6]) {
  const V one = bcast<V>(S(1)), zero = bcast<V>(S(0));
  const V r00 = vsqrt(m[0]);
  const V q00 = one / r00;
  const V r10 = m[1] * q00, r20 = m[2] * q00;
  const V t11 = m[3] - r10 * r10;
  const V r11 = vsqrt(t11);
  const V q11 = one / r11;
  const V r21 = (m[4] - r20 * r10) * q11;
  const V t22 = m[5] - r20 * r20 - r21 * r21;
  const V r22 = vsqrt(t22);
  const V q22 = one / r22;
  const V q10 = -(r10 * q00) * q11;
  const V q21 = -(r21 * q11) * q22;
  const V q20 = -(r20 * q00 + r21 * q10) * q22;
  w[0] = q00 * q00 + q10 * q10 + q20 * q20;
  w[1] = q10 * q11 + q20 * q21;
  w[2] = q20 * q22;
  w[3] = q11 * q11 + q21 * q21;
  w[4] = q21 * q22;
  w[5] = q22 * q22;
  q[0] = q00;
  q[1] = q10;
  q[2] = q11;
  q[3] = q20;
  q[4] = q21;
  q[5] = q22;
  // one finiteness test of the sum of every input and output entry: a NaN or an infinity in any
  // of them makes the sum NaN or infinite (a sum of finite entries that overflowed is refused too)
  const V all = ((m[0] + m[1]) + (m[2] + m[3]) + (m[4] + m[5])) + ((w[0] + w[1]) + (w[2] + w[3]) + (w[4] + w[5])) +
                (q10 + q20 + q21);
  const M ok = (M)(m[0] > zero) & (M)(t11 > zero) & (M)(t22 > zero) & (M)((all - all) == zero);
  if (!all_set(ok)) {
    const V nan = bcast<V>(std::numeric_limits<S>::quiet_NaN());
    for (int j = 0; j < 6; ++j) {
      w[j] = (V)((M)w[j] & ok);
      q[j] = (V)(((M)q[j] & ok) | ((M)nan & ~ok));
    }
  }
  return ok;
}
}  // namespace detail

/// Lane-wise inverse of a symmetric positive-definite 3x3 matrix M (six distinct entries 00 01 02
/// 11 12 22) through its Cholesky factor: M = R R^T (R lower), Q = R^-1 (lower) and W = M^-1 =
/// Q^T Q. w: W's six distinct entries (00 01 02 11 12 22); q: Q's entries (00 10 11 20 21 22),
/// so that e^T W e = |Q e|^2, a sum of squares (the inlier metric: no cancellation along the
/// depth axis, whose weight is ~1e-5 of the lateral one at 80 m). Three divisions, no adjugate:
/// at the estimator's condition numbers (1e5) the factor loses ~eps * kappa^(1/2) where the
/// cofactors lose ~eps * kappa. A lane whose M is not positive definite (a pivot not > 0) or not
/// finite gets W = +0 and Q = NaN, so that it carries no weight in a fit and its metric is NaN
/// (never an inlier); the mask says which lanes passed. (Lanes that fail may divide by zero or
/// take the root of a negative number: no trap, IEEE default, and they are overwritten.)
template <typename S>
inline M2<S> inverse_factor_spd3(const V2<S> (&m)[6], V2<S> (&w)[6], V2<S> (&q)[6]) {
  return detail::inverse_factor_spd3_v<V2<S>, M2<S>, S>(m, w, q);
}

/// inverse_factor_spd3 on four lanes of float (the weight pass of compute_weights): the same
/// operations, four rows per instruction. A lane that fails gets W = +0 and Q = NaN.
inline M4 inverse_factor_spd3_4(const F4 (&m)[6], F4 (&w)[6], F4 (&q)[6]) {
  return detail::inverse_factor_spd3_v<F4, M4, float>(m, w, q);
}

}  // namespace lanes
}  // namespace stereonav
