// Stage driver of the profile tool (tools/profile/profile.py): runs the flight pipeline of one
// frame pair -- MotionEstimator::estimate (triangulation, RANSAC, refinement) then
// MotionTracker::update -- over PAIRS synthetic debris pairs, and one epoch of the paper 002
// relative-navigation filter per pair (RelativeNavFilter::predict over 1 s, update_bearing and
// update_stereo on the same pixels: the FILTER mode's frame) on the formation-flying-close
// geometry (a target 100 m down the boresight, f = 125 mm / 7.4 um, B = 1 m, chief in MEO), and brackets every occurrence of ONE
// selected stage with the marker functions stereonav_prof_begin / stereonav_prof_end:
//
//   stereonav_profile_stages METHOD RANGE_M W PAIRS LANDMARKS STAGE
//   METHOD fast|paper; STAGE triangulation|ransac|refinement|tracker|filter|estimate
//
// Instruction counters key on the markers (support/prof_markers.hpp): under callgrind (the host's,
// or valgrind for arm64 run under qemu-aarch64) each marker toggles collection (valgrind client
// request, run with --collect-atstart=no); under qemu-aarch64 the project's plugin
// (qemu_insn_plugin.c) counts between the markers' entries. Outside valgrind the request is a few
// no-op instructions. The data are made before the first marker, so only the selected stage is
// counted. Prints one JSON line (the cycle-counter statistics of every stage in this run, from
// platform::StageProfile).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
#include "stereonav/platform/cycles.hpp"
#include "stereonav/platform/stage_profile.hpp"
#include "support/synthetic_pairs.hpp"
#include "support/driver_args.hpp"

#if (defined(__x86_64__) || defined(__aarch64__)) && defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define STEREONAV_PROF_CALLGRIND 1
#endif
#endif
#include "support/prof_markers.hpp"  // (with the callgrind toggles when the headers are there)

using namespace stereonav;
using platform::Stage;

namespace {

// What is counted. kEstimate: the whole MotionEstimator::estimate call (issue 3's cost per pair).
enum class Selected { kStage, kEstimate };

struct Selection {
  Selected kind = Selected::kStage;
  Stage stage = Stage::kTriangulation;
};

// The observer of the StageProfile: markers around the selected stage only.
void observe(void* ctx, Stage s, bool begin) {
  const Selection& sel = *static_cast<const Selection*>(ctx);
  if (sel.kind != Selected::kStage || s != sel.stage) return;
  if (begin) {
    stereonav_prof_begin();
  } else {
    stereonav_prof_end();
  }
}

// The stages the driver knows, and whether this build has them. A stage whose flight code does
// not exist yet is reported as not built (exit 4), never counted as zero.
struct StageEntry {
  const char* name;
  Selected kind;
  Stage stage;
  bool built;
};
constexpr StageEntry kStages[] = {
    {"triangulation", Selected::kStage, Stage::kTriangulation, true},
    {"ransac", Selected::kStage, Stage::kRansac, true},
    {"refinement", Selected::kStage, Stage::kRefinement, true},
    {"tracker", Selected::kStage, Stage::kTracker, true},
    {"filter", Selected::kStage, Stage::kFilter, true},
    {"estimate", Selected::kEstimate, Stage::kTriangulation, true},
};

// The formation-flying-close geometry (sim/stereonav/presets/formation-flying-close.toml): the
// filter configured as the formation campaign configures it, started 1 m / 1 cm/s off.
constexpr double kFocalPx = 125e-3 / 7.4e-6, kCxPx = 1023.5, kBaselineM = 1.0;

bool start_filter(RelativeNavFilter<double>& f) {
  RelativeNavConfig<double> c;
  c.camera.focal_px = kFocalPx;
  c.camera.cx_px = kCxPx;
  c.camera.cy_px = kCxPx;
  c.camera.baseline_m = kBaselineM;
  c.pixel_sigma_px = 0.5;
  c.match_sigma_px = 0.5;
  c.accel_psd = 1e-12;
  Vec6<double> x0;
  x0 << 101.0, 2.0, -1.0, 0.01, 0.0, 0.0;
  Mat6<double> P0 = Mat6<double>::Identity();
  for (int i = 3; i < 6; ++i) P0(i, i) = 1e-4;
  return ok(f.configure(c)) && ok(f.initialise(x0, P0, Vec3<double>(1.2e7, -1.4e7, 7e6),
                                                Vec3<double>(2500.0, 2800.0, 1400.0), Mat3<double>::Identity()));
}

/// The target's left and right pixels of frame k (a target near (100, 2, -1) m in C), noisy.
void filter_pixels(Prng& rng, int k, Vec2<double>& l, Vec2<double>& r) {
  const double x = 100.0, y = 2.0 + 0.001 * k, z = -1.0;
  l = Vec2<double>(kCxPx + kFocalPx * y / x + 0.5 * rng.normal<double>(), kCxPx + kFocalPx * z / x + 0.5 * rng.normal<double>());
  r = Vec2<double>(l(0) - kFocalPx * kBaselineM / x + 0.5 * rng.normal<double>(), l(1));
}

}  // namespace

int main(int argc, char** argv) {
  EstimatorConfig<double> cfg;
  if (!bench::parse_driver_args(argc, argv, 7, "fast|paper RANGE_M W PAIRS LANDMARKS STAGE", cfg)) return 2;
  const double range = std::atof(argv[2]), w = std::atof(argv[3]);
  const int pairs = std::atoi(argv[4]);
  const int landmarks = std::atoi(argv[5]);
  const StageEntry* entry = nullptr;
  for (const StageEntry& e : kStages) {
    if (std::strcmp(argv[6], e.name) == 0) entry = &e;
  }
  if (entry == nullptr) {
    std::fprintf(stderr, "unknown stage '%s'\n", argv[6]);
    return 2;
  }
  if (pairs <= 0 || pairs > 10000 || !(w > 0 && w <= 1) || !(range > 1) || landmarks < 3 ||
      landmarks > static_cast<int>(bench::PairData::kMax)) {
    std::fprintf(stderr, "bad arguments\n");
    return 2;
  }
  if (!entry->built) {
    std::printf("{\"stage\": \"%s\", \"built\": false}\n", entry->name);
    return 4;
  }
  Selection sel;
  sel.kind = entry->kind;
  sel.stage = entry->stage;

  auto data = std::make_unique<bench::PairData[]>(static_cast<std::size_t>(pairs));
  Prng rng(7);
  for (int k = 0; k < pairs; ++k) bench::make_pair(rng, range, static_cast<std::size_t>(landmarks), w, data[k]);
  auto fl = std::make_unique<Vec2<double>[]>(static_cast<std::size_t>(pairs));
  auto fr = std::make_unique<Vec2<double>[]>(static_cast<std::size_t>(pairs));
  for (int k = 0; k < pairs; ++k) filter_pixels(rng, k, fl[k], fr[k]);
  auto nav = std::make_unique<RelativeNavFilter<double>>();
  if (!start_filter(*nav)) return 3;
  (void)platform::cycles_init();
  auto est = std::make_unique<MotionEstimator<double>>();
  auto trk = std::make_unique<MotionTracker<double>>();
  if (!ok(est->configure(bench::debris_camera(), cfg)) || !ok(trk->configure(TrackerConfig<double>()))) return 3;
  platform::StageProfile prof;
  prof.set_observer(observe, &sel);
  est->set_profile(&prof);
  auto res = std::make_unique<EstimateResult<double>>();
  int fails = 0, filter_fails = 0;
  const double dt_s = 0.1;
  for (int k = 0; k < pairs; ++k) {
    const auto& d = data[k];
    if (sel.kind == Selected::kEstimate) stereonav_prof_begin();
    est->estimate(d.l0, d.r0, d.l1, d.r1, d.n, *res);
    if (sel.kind == Selected::kEstimate) stereonav_prof_end();
    if (!ok(res->status)) ++fails;
    {
      platform::StageTimer t(&prof, Stage::kTracker);
      (void)trk->update(*res, dt_s * (k + 1));
    }
    // One FILTER-mode frame: paper 002 eq 4 over 1 s, step 1 (bearing), step 2 (stereo).
    platform::StageTimer t(&prof, Stage::kFilter);
    const bool good = ok(nav->predict(1.0)) && ok(nav->update_bearing(fl[k])) && ok(nav->update_stereo(fl[k], fr[k]));
    if (!good) ++filter_fails;
  }
  std::printf("{\"method\": \"%s\", \"range_m\": %g, \"w\": %g, \"pairs\": %d, \"landmarks\": %d, \"stage\": \"%s\", "
              "\"fails\": %d, \"filter_fails\": %d, \"cycles_unit\": \"%s\"",
              argv[1], range, w, pairs, landmarks, entry->name, fails, filter_fails, platform::cycles_unit());
  for (std::size_t i = 0; i < platform::kNumStages; ++i) {
    const platform::StageStats& s = prof.stats(static_cast<Stage>(i));
    std::printf(", \"%s\": [%llu, %llu, %llu, %llu]", platform::to_string(static_cast<Stage>(i)),
                static_cast<unsigned long long>(s.count), static_cast<unsigned long long>(s.min),
                static_cast<unsigned long long>(s.mean()), static_cast<unsigned long long>(s.max));
  }
  std::printf("}\n");
  return 0;
}
