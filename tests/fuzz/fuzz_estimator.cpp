// libFuzzer harness: MotionEstimator::estimate (paper 000 section 3, both methods) on frame pairs
// made from the input bytes: a synthetic debris pair (seed, range, landmarks, inlier ratio from
// the bytes) corrupted by byte-chosen operations: NaN/Inf/huge pixels, zero or negative
// disparity, duplicated rows, collinear and coincident point sets, wrong counts, and
// out-of-range configurations. Properties checked on every input:
//  * configure() refuses a bad configuration with a status; estimate() returns a status;
//  * kOk implies a finite sigma (|sigma| <= 1, the short MRP set), r_c and covariance, inliers
//    only among the rows given, and iterations within the configured bound;
//  * a failed estimate keeps the estimator's stored prior (the last good estimate);
//  * determinism: a second estimator configured alike gives the same bits.
#include <cstdint>
#include <cstring>
#include <memory>

#include "fuzz_input.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "support/synthetic_pairs.hpp"

using namespace stereonav;
using stereonav::fuzz::FuzzInput;

namespace {

void corrupt(FuzzInput& in, bench::PairData& d) {
  const std::uint32_t ops = in.in(0, 8);
  for (std::uint32_t k = 0; k < ops && d.n > 0; ++k) {
    const std::size_t i = in.in(0, static_cast<std::uint32_t>(d.n - 1));
    Vec2<double>* arrays[4] = {d.l0, d.r0, d.l1, d.r1};
    Vec2<double>& px = arrays[in.u8() % 4][i];
    switch (in.u8() % 7) {
      case 0: px(in.u8() % 2) = in.edge(); break;                       // NaN, Inf, huge, 0
      case 1: px(in.u8() % 2) = in.raw_f64(); break;                     // any bit pattern
      case 2: d.r0[i](0) = d.l0[i](0) + in.uniform(0.0, 50.0); break;    // zero/negative disparity
      case 3: {                                                          // duplicated landmark
        const std::size_t j = in.in(0, static_cast<std::uint32_t>(d.n - 1));
        d.l0[j] = d.l0[i]; d.r0[j] = d.r0[i]; d.l1[j] = d.l1[i]; d.r1[j] = d.r1[i];
        break;
      }
      case 4:                                                            // collinear set
        for (std::size_t j = 0; j < d.n; ++j) {
          d.l0[j](1) = d.l0[0](1); d.r0[j](1) = d.l0[0](1);
          d.l1[j](1) = d.l1[0](1); d.r1[j](1) = d.l1[0](1);
        }
        break;
      case 5:                                                            // all rows the same point
        for (std::size_t j = 1; j < d.n; ++j) {
          d.l0[j] = d.l0[0]; d.r0[j] = d.r0[0]; d.l1[j] = d.l1[0]; d.r1[j] = d.r1[0];
        }
        break;
      default: px(in.u8() % 2) += in.uniform(-1e6, 1e6); break;          // huge offsets
    }
  }
}

EstimatorConfig<double> config(FuzzInput& in) {
  EstimatorConfig<double> c;
  c.method = in.coin(4) ? EstimatorMethod::kPaper : EstimatorMethod::kFast;
  if (c.method == EstimatorMethod::kPaper) {  // a small DE so that one input runs in milliseconds
    c.de.population = in.in(4, 12);
    c.de.generations = in.in(1, 8);
    c.de_refine_generations = in.in(1, 8);
    c.max_iterations = in.in(1, 8);
  } else {
    c.max_iterations = in.in(1, 64);
  }
  c.sample_size = in.in(3, 6);
  c.refinement = in.coin(3) ? Refinement::kWeighted : in.coin(2) ? Refinement::kBundle : Refinement::kProfile;
  if (in.coin(6)) {  // an out-of-range configuration: must be refused by configure()
    switch (in.u8() % 6) {
      case 0: c.sample_size = in.u32(); break;
      case 1: c.max_iterations = in.u32(); break;
      case 2: c.confidence = in.value(-1.0, 2.0); break;
      case 3: c.inlier_threshold_px = in.value(-1.0, 1.0); break;
      case 4: c.pixel_sigma_px = in.edge(); break;
      default: c.refine_iterations = in.u32(); break;
    }
  }
  c.seed = in.u64();
  return c;
}

bool same_bits(const EstimateResult<double>& a, const EstimateResult<double>& b) {
  return a.status == b.status && a.iterations == b.iterations && a.num_inliers == b.num_inliers &&
         std::memcmp(a.sigma.data(), b.sigma.data(), sizeof(double) * 3) == 0 &&
         std::memcmp(a.r_c.data(), b.r_c.data(), sizeof(double) * 3) == 0 &&
         std::memcmp(a.covariance.data(), b.covariance.data(), sizeof(double) * 36) == 0;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Static: construct once (as the flight software does), reuse across inputs.
  static auto est = std::make_unique<MotionEstimator<double>>();
  static auto est2 = std::make_unique<MotionEstimator<double>>();
  static auto pair = std::make_unique<bench::PairData>();
  static auto res = std::make_unique<EstimateResult<double>>();
  static auto res2 = std::make_unique<EstimateResult<double>>();
  FuzzInput in(data, size);
  const EstimatorConfig<double> cfg = config(in);
  const Status cs = est->configure(bench::debris_camera(), cfg);
  if (!ok(cs)) {
    STEREONAV_FUZZ_CHECK(cs == cfg.validate());
    return 0;
  }
  STEREONAV_FUZZ_CHECK(ok(est2->configure(bench::debris_camera(), cfg)));
  Prng rng(in.u64());
  const double range = in.uniform(3.0, 120.0);
  const std::size_t landmarks = in.in(0, 100);
  const double w = in.uniform(0.05, 1.0);
  bench::make_pair(rng, range, landmarks, w, *pair);
  corrupt(in, *pair);
  std::size_t count = pair->n;
  // A wrong count, up to kMaxLandmarks + 2: beyond the capacity it must be refused. The rows go
  // into arrays of exactly `count` elements, so that any read past them is an ASan finding.
  if (in.coin(16)) count = in.in(0, static_cast<std::uint32_t>(cap::kMaxLandmarks + 2));
  const std::size_t alloc = count > 0 ? count : 1;
  std::unique_ptr<Vec2<double>[]> l0(new Vec2<double>[alloc]), r0(new Vec2<double>[alloc]),
      l1(new Vec2<double>[alloc]), r1(new Vec2<double>[alloc]);
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t j = pair->n > 0 ? i % pair->n : 0;
    l0[i] = pair->l0[j]; r0[i] = pair->r0[j]; l1[i] = pair->l1[j]; r1[i] = pair->r1[j];
  }
  const bool with_prior = in.coin(2);
  const Vec3<double> prior_sigma(in.value(-0.1, 0.1), in.value(-0.1, 0.1), in.value(-0.1, 0.1));
  const Vec3<double> prior_r_c(in.value(-2.0, 2.0), in.value(-2.0, 2.0), in.value(-2.0, 2.0));
  // Two estimates in a row: the second uses the first's result as its stored prior.
  for (int rep = 0; rep < 2; ++rep) {
    Vec3<double> s_before, r_before;
    const bool had_prior = est->prior(s_before, r_before);
    const Status st = est->estimate(l0.get(), r0.get(), l1.get(), r1.get(), count, *res,
                                    with_prior ? &prior_sigma : nullptr, with_prior ? &prior_r_c : nullptr);
    const Status st2 = est2->estimate(l0.get(), r0.get(), l1.get(), r1.get(), count, *res2,
                                      with_prior ? &prior_sigma : nullptr, with_prior ? &prior_r_c : nullptr);
    STEREONAV_FUZZ_CHECK(st == res->status && st2 == st && same_bits(*res, *res2));
    if (ok(st)) {
      STEREONAV_FUZZ_CHECK(all_finite(res->sigma) && res->sigma.norm() <= 1.0 + 1e-12);
      STEREONAV_FUZZ_CHECK(all_finite(res->r_c) && all_finite(res->covariance));
      for (int k = 0; k < 6; ++k) STEREONAV_FUZZ_CHECK(res->covariance(k, k) >= 0.0);
      STEREONAV_FUZZ_CHECK(res->iterations <= cfg.max_iterations);
      STEREONAV_FUZZ_CHECK(res->num_inliers <= count);
      std::uint32_t n_in = 0;
      for (std::size_t i = 0; i < count && i < cap::kMaxLandmarks; ++i) n_in += res->inliers[i] ? 1u : 0u;
      STEREONAV_FUZZ_CHECK(n_in == res->num_inliers);
    } else {
      Vec3<double> s_after, r_after;
      const bool has_prior = est->prior(s_after, r_after);
      STEREONAV_FUZZ_CHECK(has_prior == had_prior);
      if (had_prior) STEREONAV_FUZZ_CHECK(s_after == s_before && r_after == r_before);
    }
  }
  return 0;
}
