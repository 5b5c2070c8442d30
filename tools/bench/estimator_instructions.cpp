// Instruction counting of the motion estimator: `estimator_instructions METHOD RANGE_M W PAIRS`.
// The data are made first (outside the counted region); only MotionEstimator::estimate runs
// between CALLGRIND_START_INSTRUMENTATION-free markers: run under
//   valgrind --tool=callgrind --toggle-collect='*MotionEstimator*estimate*' ...
// and divide the total by PAIRS (docs/results.md section 4). On aarch64 the project's qemu plugin
// counts the same calls between the marker functions stereonav_prof_begin / stereonav_prof_end
// around each one (tools/profile/qemu_insn_plugin.c; plain functions, no client requests, so
// they do not disturb callgrind's toggle):
//   qemu-aarch64 -L /usr/aarch64-linux-gnu -plugin libstereonav_insn.so,out=FILE DRIVER ...
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "stereonav/estimation/motion_estimator.hpp"
#include "support/synthetic_pairs.hpp"
#include "support/driver_args.hpp"
#include "support/prof_markers.hpp"  // plain markers: no client requests (see the comment above)

using namespace stereonav;

int main(int argc, char** argv) {
  // --prior=previous (default: each estimate starts from the last pair's result, a pair of another
  // attitude, so the prior rotation is ~0.8 deg off), --prior=zero (no prior: zero motion) or
  // --prior=truth (the pair's true increment, what a converged constant-rate tracker predicts at
  // best). The option may stand anywhere; it is removed before the positional arguments are read.
  enum class Prior { kPrevious, kZero, kTruth } prior = Prior::kPrevious;
  {
    int out = 1;
    for (int k = 1; k < argc; ++k) {
      if (std::strcmp(argv[k], "--prior=previous") == 0) {
        prior = Prior::kPrevious;
      } else if (std::strcmp(argv[k], "--prior=zero") == 0) {
        prior = Prior::kZero;
      } else if (std::strcmp(argv[k], "--prior=truth") == 0) {
        prior = Prior::kTruth;
      } else if (std::strncmp(argv[k], "--prior=", 8) == 0) {
        std::fprintf(stderr, "unknown prior '%s' (previous|zero|truth)\n", argv[k] + 8);
        return 2;
      } else {
        argv[out++] = argv[k];
      }
    }
    argc = out;
  }
  EstimatorConfig<double> cfg;
  if (!bench::parse_driver_args(argc, argv, 5, "fast|paper RANGE_M W PAIRS [LANDMARKS [NP G G_REFINE N]] [--prior=previous|zero|truth]", cfg)) return 2;
  const double range = std::atof(argv[2]), w = std::atof(argv[3]);
  const int pairs = std::atoi(argv[4]);
  const std::size_t landmarks = argc > 5 ? static_cast<std::size_t>(std::atoi(argv[5])) : 60;
  // Optional overrides: NP G G_refine n (paper method), e.g. "12 20 30 3".
  if (argc > 9) {
    cfg.de.population = static_cast<std::uint32_t>(std::atoi(argv[6]));
    cfg.de.generations = static_cast<std::uint32_t>(std::atoi(argv[7]));
    cfg.de_refine_generations = static_cast<std::uint32_t>(std::atoi(argv[8]));
    cfg.sample_size = static_cast<std::uint32_t>(std::atoi(argv[9]));
  }
  if (pairs <= 0 || pairs > 10000 || !(w > 0 && w <= 1) || !(range > 1)) return 2;
  auto data = std::make_unique<bench::PairData[]>(static_cast<std::size_t>(pairs));
  Prng rng(7);
  for (int k = 0; k < pairs; ++k) bench::make_pair(rng, range, landmarks, w, data[k]);
  auto est = std::make_unique<MotionEstimator<double>>();
  if (prior == Prior::kZero) cfg.use_previous_as_prior = false;
  if (!ok(est->configure(bench::debris_camera(), cfg))) return 3;
  auto res = std::make_unique<EstimateResult<double>>();
  int fails = 0;
  double err_sum = 0;
  for (int k = 0; k < pairs; ++k) {
    const auto& d = data[k];
    stereonav_prof_begin();
    if (prior == Prior::kTruth)
      est->estimate(d.l0, d.r0, d.l1, d.r1, d.n, *res, &d.sigma, &d.r_c);
    else
      est->estimate(d.l0, d.r0, d.l1, d.r1, d.n, *res);
    stereonav_prof_end();
    if (!ok(res->status)) {
      ++fails;
      continue;
    }
    err_sum += mrp_principal_angle(Vec3<double>(mrp_from_dcm(Mat3<double>(dcm_from_mrp(res->sigma) *
                                                                          dcm_from_mrp(d.sigma).transpose()))));
  }
  std::printf("{\"method\": \"%s\", \"range_m\": %g, \"w\": %g, \"pairs\": %d, \"landmarks\": %zu, \"fails\": %d, "
              "\"mean_rot_err_deg\": %.5f}\n",
              argv[1], range, w, pairs, landmarks, fails, err_sum / (pairs - fails) * 180 / M_PI);
  return 0;
}
