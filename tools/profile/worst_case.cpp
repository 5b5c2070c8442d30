// Adversarial driver of the worst-case cost check (issue 10 item 4; tools/profile/worst_case.py,
// docs/robustness.md "Worst-case cost"): runs MotionEstimator::estimate over PAIRS frame pairs of
// one CASE and brackets every call with the marker functions, dumping callgrind's counters after
// each call, so that the instructions of every single frame pair can be read (the worst one, not
// the mean).
//
//   stereonav_worst_case METHOD CASE RANGE_M PAIRS W_MIN BUDGET
//   METHOD   fast|paper (every other setting at its default, as tools/profile/profile.py)
//   CASE     nominal | all-outliers | all-outliers-max | max-inliers | max-w75 | low-w | duplicated |
//            collinear | coplanar | nan-rows | huge-rows
//   W_MIN    EstimatorConfig::min_inlier_ratio (0: off, the default configuration)
//   BUDGET   EstimatorConfig::max_points (cap::kMaxLandmarks: off)
//
// The data are made before the first marker (outside the counted region). Prints one JSON line
// with the status of every pair. Under callgrind run with --collect-atstart=no; outside valgrind
// the client requests are no-ops.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>

#include "stereonav/config/capacities.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "support/synthetic_pairs.hpp"
#include "support/driver_args.hpp"

#if defined(__x86_64__) && defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define STEREONAV_PROF_CALLGRIND 1
#endif
#endif
#define STEREONAV_PROF_DUMP_PER_REGION 1  // one dump per frame pair: its own instruction count
#include "support/prof_markers.hpp"

using namespace stereonav;

namespace {

constexpr std::size_t kMax = bench::PairData::kMax;
static_assert(kMax == cap::kMaxLandmarks, "the driver's frames hold the estimator's capacity");
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

// Project the camera-frame points p0 (t) and p1 = A (p0 - r_c) (t + 1) with 0.1 px noise (the
// camera and motion of the debris preset, bench::make_pair).
void project_points(Prng& rng, const Vec3<double>* p0, std::size_t n, const Mat3<double>& A,
                    const Vec3<double>& r_c, bench::PairData& out) {
  const StereoCamera<double> cam = bench::debris_camera();
  auto project = [&](const Vec3<double>& p, Vec2<double>& l, Vec2<double>& r) {
    l << cam.cx_px + cam.focal_px * p(1) / p(0) + 0.1 * rng.normal<double>(),
        cam.cy_px + cam.focal_px * p(2) / p(0) + 0.1 * rng.normal<double>();
    r << cam.cx_px + cam.focal_px * (p(1) - cam.baseline_m) / p(0) + 0.1 * rng.normal<double>(), l(1);
  };
  for (std::size_t k = 0; k < n && k < kMax; ++k) {
    project(p0[k], out.l0[k], out.r0[k]);
    project(A * (p0[k] - r_c), out.l1[k], out.r1[k]);
    out.inlier[k] = true;
  }
  out.n = n < kMax ? n : kMax;
}

// Every row's t + 1 measurement replaced by another row's: all rows are wrong correspondences.
void make_all_outliers(bench::PairData& d) {
  const std::size_t n = d.n, s = n / 2 + 1;
  Vec2<double> l1[kMax], r1[kMax];
  for (std::size_t k = 0; k < n; ++k) {
    l1[k] = d.l1[(k + s) % n];
    r1[k] = d.r1[(k + s) % n];
  }
  for (std::size_t k = 0; k < n; ++k) {
    d.l1[k] = l1[k];
    d.r1[k] = r1[k];
    d.inlier[k] = false;
  }
}

// One frame pair of the case. Returns false on an unknown case name.
bool make_case(const char* name, Prng& rng, double range_m, bench::PairData& d) {
  if (std::strcmp(name, "nominal") == 0) {  // the debris preset: 60 landmarks, w = 0.75 (80 rows)
    bench::make_pair(rng, range_m, 60, 0.75, d);
  } else if (std::strcmp(name, "all-outliers") == 0) {  // the nominal rows, every one mismatched
    bench::make_pair(rng, range_m, 60, 0.75, d);
    make_all_outliers(d);
  } else if (std::strcmp(name, "all-outliers-max") == 0) {  // kMaxLandmarks rows, all mismatched
    bench::make_pair(rng, range_m, 192, 0.75, d);
    make_all_outliers(d);
  } else if (std::strcmp(name, "max-inliers") == 0) {  // kMaxLandmarks good rows
    bench::make_pair(rng, range_m, kMax, 1.0, d);
  } else if (std::strcmp(name, "max-w75") == 0) {  // kMaxLandmarks rows at the nominal w
    bench::make_pair(rng, range_m, 192, 0.75, d);
  } else if (std::strcmp(name, "low-w") == 0) {  // kMaxLandmarks rows at w = 0.3, below the spec
    bench::make_pair(rng, range_m, 77, 0.3, d);
  } else if (std::strcmp(name, "duplicated") == 0) {  // kMaxLandmarks copies of one good row
    bench::make_pair(rng, range_m, 60, 1.0, d);
    for (std::size_t k = 1; k < kMax; ++k) {
      d.l0[k] = d.l0[0];
      d.r0[k] = d.r0[0];
      d.l1[k] = d.l1[0];
      d.r1[k] = d.r1[0];
    }
    d.n = kMax;
  } else if (std::strcmp(name, "collinear") == 0 || std::strcmp(name, "coplanar") == 0) {
    // kMaxLandmarks points on one 3-D line (0.6 m long) or on one face-on plane (0.6 x 0.6 m)
    // at the range, moving with the preset's motion (taken from a nominal pair).
    bench::make_pair(rng, range_m, 60, 1.0, d);
    const Mat3<double> A = dcm_from_mrp(d.sigma);
    const Vec3<double> c = Vec3<double>(80, 20, 5).normalized() * range_m;
    const bool line = name[1] == 'o' && name[2] == 'l';
    Vec3<double> p0[kMax];
    for (std::size_t k = 0; k < kMax; ++k) {
      const double a = rng.uniform(-0.3, 0.3), b = line ? 0.0 : rng.uniform(-0.3, 0.3);
      p0[k] = c + Vec3<double>(0.2 * a, a, 0.5 * a) * (line ? 1.0 : 0.0) + Vec3<double>(0, a, b) * (line ? 0.0 : 1.0);
    }
    project_points(rng, p0, kMax, A, d.r_c, d);
  } else if (std::strcmp(name, "nan-rows") == 0) {  // the nominal 80 rows spread among NaN rows
    bench::PairData good;
    bench::make_pair(rng, range_m, 60, 0.75, good);
    std::size_t g = 0;
    for (std::size_t k = 0; k < kMax; ++k) {
      const bool take = g < good.n && (k % 3 == 0);
      const Vec2<double> nan2(kNan, kNan);
      d.l0[k] = take ? good.l0[g] : nan2;
      d.r0[k] = take ? good.r0[g] : nan2;
      d.l1[k] = take ? good.l1[g] : nan2;
      d.r1[k] = take ? good.r1[g] : nan2;
      d.inlier[k] = take && good.inlier[g];
      if (take) ++g;
    }
    d.n = kMax;
  } else if (std::strcmp(name, "huge-rows") == 0) {  // nominal rows, the rest 1e12 px off
    bench::make_pair(rng, range_m, 60, 0.75, d);
    for (std::size_t k = d.n; k < kMax; ++k) {
      d.l0[k] = d.l0[k % d.n] + Vec2<double>(1e12, 0);
      d.r0[k] = d.r0[k % d.n] + Vec2<double>(1e12, 0);
      d.l1[k] = d.l1[k % d.n];
      d.r1[k] = d.r1[k % d.n];
      d.inlier[k] = false;
    }
    d.n = kMax;
  } else {
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  EstimatorConfig<double> cfg;
  if (!bench::parse_driver_args(argc, argv, 7, "fast|paper CASE RANGE_M PAIRS W_MIN BUDGET", cfg)) return 2;
  const double range = std::atof(argv[3]);
  const int pairs = std::atoi(argv[4]);
  cfg.min_inlier_ratio = std::atof(argv[5]);
  cfg.max_points = static_cast<std::uint32_t>(std::atoi(argv[6]));
  if (pairs <= 0 || pairs > 1000 || !(range > 1)) {
    std::fprintf(stderr, "bad arguments\n");
    return 2;
  }
  auto data = std::make_unique<bench::PairData[]>(static_cast<std::size_t>(pairs));
  Prng rng(7);
  for (int k = 0; k < pairs; ++k) {
    if (!make_case(argv[2], rng, range, data[k])) {
      std::fprintf(stderr, "unknown case '%s'\n", argv[2]);
      return 2;
    }
  }
  auto est = std::make_unique<MotionEstimator<double>>();
  if (!ok(est->configure(bench::debris_camera(), cfg))) {
    std::fprintf(stderr, "configuration refused (W_MIN in [0, 1], BUDGET in [min_inliers, %zu])\n",
                 cap::kMaxLandmarks);
    return 3;
  }
  auto res = std::make_unique<EstimateResult<double>>();
  {  // warm-up outside the counted region (lazy symbol binding of libm), on its own estimator
    auto warm = std::make_unique<MotionEstimator<double>>();
    bench::PairData* w = new bench::PairData;
    Prng wr(99);
    bench::make_pair(wr, range, 60, 0.75, *w);
    if (ok(warm->configure(bench::debris_camera(), cfg))) warm->estimate(w->l0, w->r0, w->l1, w->r1, w->n, *res);
    delete w;
  }
  std::printf("{\"method\": \"%s\", \"case\": \"%s\", \"range_m\": %g, \"pairs\": %d, \"w_min\": %g, "
              "\"budget\": %u, \"rows\": %zu, \"results\": [",
              argv[1], argv[2], range, pairs, static_cast<double>(cfg.min_inlier_ratio), cfg.max_points, data[0].n);
  for (int k = 0; k < pairs; ++k) {
    const auto& d = data[k];
    stereonav_prof_begin();
    est->estimate(d.l0, d.r0, d.l1, d.r1, d.n, *res);
    stereonav_prof_end();
    std::printf("%s[\"%s\", %u, %u, %u]", k ? ", " : "", to_string(res->status), res->iterations, res->num_valid,
                res->num_inliers);
  }
  std::printf("]}\n");
  return 0;
}
