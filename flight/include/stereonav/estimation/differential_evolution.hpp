// Differential evolution with a fixed population (Storn & Price 1997, cited by papers 000 and
// 001): DE/rand/1/bin and DE/best/1/bin in a bounded box, deterministic for a seed, no heap.
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/math/prng.hpp"

namespace stereonav {

enum class DeStrategy : std::uint8_t {
  kRand1Bin = 0,  //!< v = x_r1 + F (x_r2 - x_r3)
  kBest1Bin = 1,  //!< v = x_best + F (x_r1 - x_r2)
};

template <typename S>
struct DeConfig {
  std::uint32_t population = 20;   //!< NP, 4..cap::kMaxDePopulation
  std::uint32_t generations = 40;  //!< G, 1..cap::kMaxDeGenerations
  S F = S(0.7);                    //!< differential weight, (0, 2]
  S CR = S(0.9);                   //!< crossover probability, [0, 1]
  DeStrategy strategy = DeStrategy::kRand1Bin;
  S tolerance = S(0);              //!< stop when (worst - best) fitness <= tolerance (0: run all G)
  S target_cost = S(-1);           //!< stop once the best cost <= target_cost (< 0: off; paper 001 step 6)

  Status validate() const {
    if (population < 4 || population > cap::kMaxDePopulation) return Status::kOutOfRange;
    if (generations < 1 || generations > cap::kMaxDeGenerations) return Status::kOutOfRange;
    if (!(F > S(0) && F <= S(2)) || !(CR >= S(0) && CR <= S(1))) return Status::kOutOfRange;
    if (!(tolerance >= S(0))) return Status::kOutOfRange;
    if (!is_finite(target_cost)) return Status::kOutOfRange;
    return Status::kOk;
  }
};

/// Population storage, sized by the compile-time capacities; owned by the caller (no heap).
template <typename S>
struct DeWorkspace {
  S pop[cap::kMaxDePopulation][cap::kMaxDeDimensions];
  S fit[cap::kMaxDePopulation];
  S trial[cap::kMaxDeDimensions];
};

template <typename S>
struct DeResult {
  S x[cap::kMaxDeDimensions];  //!< best member
  S f = S(0);                  //!< its cost
  std::uint32_t evaluations = 0;
  std::uint32_t generations = 0;
};

namespace de_detail {
/// Uniform index in [0, n) avoiding the sorted-or-not set ex[0..m) (all < n + m); bounded: m <= 3.
inline std::uint32_t draw_excluding(Prng& rng, std::uint32_t n_total, const std::uint32_t* ex, int m) {
  std::uint32_t r = rng.below(n_total - static_cast<std::uint32_t>(m));
  // Map r onto [0, n_total) \ ex by stepping over excluded values in increasing order.
  std::uint32_t sorted[3];
  for (int i = 0; i < m; ++i) sorted[i] = ex[i];
  for (int i = 1; i < m; ++i)  // insertion sort of <= 3 values
    for (int j = i; j > 0 && sorted[j - 1] > sorted[j]; --j) {
      const std::uint32_t t = sorted[j];
      sorted[j] = sorted[j - 1];
      sorted[j - 1] = t;
    }
  for (int i = 0; i < m; ++i)
    if (r >= sorted[i]) ++r;
  return r;
}
}  // namespace de_detail

/// Minimise cost(x) over the box lo[d] <= x[d] <= hi[d], d < D (D <= cap::kMaxDeDimensions).
/// If seed_x is given it replaces the first member of the initial population (a prior or a
/// closed-form hypothesis). Mutants leaving the box are reflected back into it. Bounded: at most
/// NP * (G + 1) cost evaluations. Cost returns a non-negative value; non-finite costs lose, and
/// kNonFinite (out.x untouched) when no evaluation was finite. A non-finite seed_x: kNonFinite;
/// a box that is not finite, inverted or whose width overflows: kInvalidArgument.
template <typename S, typename Cost>
Status differential_evolution(const DeConfig<S>& cfg, std::size_t D, const S* lo, const S* hi,
                              const std::common_type_t<S>* seed_x, Prng& rng, Cost&& cost, DeWorkspace<S>& ws,
                              DeResult<S>& out) {
  const Status cs = cfg.validate();
  if (!ok(cs)) return cs;
  if (D == 0 || D > cap::kMaxDeDimensions || lo == nullptr || hi == nullptr) return Status::kInvalidArgument;
  for (std::size_t d = 0; d < D; ++d)  // a box whose width overflows cannot be sampled
    if (!is_finite(lo[d]) || !is_finite(hi[d]) || !(hi[d] >= lo[d]) || !is_finite(hi[d] - lo[d]))
      return Status::kInvalidArgument;
  if (seed_x)
    for (std::size_t d = 0; d < D; ++d)
      if (!is_finite(seed_x[d])) return Status::kNonFinite;
  const std::uint32_t NP = cfg.population;
  constexpr S kLost = S(3.0e38);  // the fitness of a non-finite cost (it loses every selection)
  auto safe = [](S f) { return is_finite(f) ? f : kLost; };
  std::uint32_t best = 0;
  for (std::uint32_t i = 0; i < NP; ++i) {
    for (std::size_t d = 0; d < D; ++d)
      ws.pop[i][d] = (i == 0 && seed_x) ? seed_x[d] : rng.uniform<S>(lo[d], hi[d]);
    ws.fit[i] = safe(cost(ws.pop[i]));
    if (ws.fit[i] < ws.fit[best]) best = i;
  }
  std::uint32_t evals = NP, gen = 0;
  const bool stop_at_target = cfg.target_cost >= S(0);
  for (gen = 0; gen < cfg.generations && !(stop_at_target && ws.fit[best] <= cfg.target_cost); ++gen) {
    for (std::uint32_t i = 0; i < NP; ++i) {
      std::uint32_t ex[3] = {i, 0, 0};
      const std::uint32_t r1 = de_detail::draw_excluding(rng, NP, ex, 1);
      ex[1] = r1;
      const std::uint32_t r2 = de_detail::draw_excluding(rng, NP, ex, 2);
      ex[2] = r2;
      const std::uint32_t r3 = de_detail::draw_excluding(rng, NP, ex, 3);
      const std::size_t jrand = rng.below(static_cast<std::uint32_t>(D));
      for (std::size_t d = 0; d < D; ++d) {
        if (d == jrand || rng.uniform<S>() < cfg.CR) {
          S v = (cfg.strategy == DeStrategy::kBest1Bin)
                    ? ws.pop[best][d] + cfg.F * (ws.pop[r1][d] - ws.pop[r2][d])
                    : ws.pop[r1][d] + cfg.F * (ws.pop[r2][d] - ws.pop[r3][d]);
          if (v < lo[d]) v = lo[d] + (lo[d] - v);  // reflect into the box
          if (v > hi[d]) v = hi[d] - (v - hi[d]);
          if (v < lo[d] || v > hi[d]) v = rng.uniform<S>(lo[d], hi[d]);  // far outside: resample
          ws.trial[d] = v;
        } else {
          ws.trial[d] = ws.pop[i][d];
        }
      }
      const S ft = safe(cost(ws.trial));
      ++evals;
      if (ft <= ws.fit[i]) {  // greedy selection
        for (std::size_t d = 0; d < D; ++d) ws.pop[i][d] = ws.trial[d];
        ws.fit[i] = ft;
        if (ft < ws.fit[best]) best = i;
      }
    }
    if (cfg.tolerance > S(0)) {
      S worst = ws.fit[0];
      for (std::uint32_t i = 1; i < NP; ++i) worst = ws.fit[i] > worst ? ws.fit[i] : worst;
      if (worst - ws.fit[best] <= cfg.tolerance) {
        ++gen;
        break;
      }
    }
  }
  out.evaluations = evals;
  out.generations = gen;
  if (!(ws.fit[best] < kLost)) return Status::kNonFinite;  // the cost was never finite: no minimum
  for (std::size_t d = 0; d < D; ++d) out.x[d] = ws.pop[best][d];
  out.f = ws.fit[best];
  return Status::kOk;
}

}  // namespace stereonav
