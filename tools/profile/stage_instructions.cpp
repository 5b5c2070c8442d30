// Stage driver of the profile tool (tools/profile/profile.py): runs the flight pipeline of one
// frame pair -- MotionEstimator::estimate (triangulation, RANSAC, refinement) then
// MotionTracker::update -- over PAIRS synthetic debris pairs, and brackets every occurrence of ONE
// selected stage with the marker functions stereonav_prof_begin / stereonav_prof_end:
//
//   stereonav_profile_stages METHOD RANGE_M W PAIRS LANDMARKS STAGE
//   METHOD fast|paper; STAGE triangulation|ransac|refinement|tracker|filter|estimate
//
// Instruction counters key on the markers: under callgrind (host) each marker toggles collection
// (valgrind client request, run with --collect-atstart=no); under qemu-aarch64 the project's
// plugin (qemu_insn_plugin.c) counts between the markers' entries. The data are made before the
// first marker, so only the selected stage is counted. Prints one JSON line (the cycle-counter
// statistics of every stage in this run, from platform::StageProfile).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/platform/cycles.hpp"
#include "stereonav/platform/stage_profile.hpp"
#include "support/synthetic_pairs.hpp"

#if defined(__x86_64__) && defined(__has_include)
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#define STEREONAV_PROF_CALLGRIND 1
#endif
#endif

using namespace stereonav;
using platform::Stage;

extern "C" {
volatile int stereonav_prof_marker = 0;
// Distinct bodies and noipa, so identical-code folding cannot merge the two into one symbol.
__attribute__((noinline, noipa)) void stereonav_prof_begin() {
  stereonav_prof_marker = 1;
#if defined(STEREONAV_PROF_CALLGRIND)
  CALLGRIND_TOGGLE_COLLECT;
#endif
}
__attribute__((noinline, noipa)) void stereonav_prof_end() {
#if defined(STEREONAV_PROF_CALLGRIND)
  CALLGRIND_TOGGLE_COLLECT;
#endif
  stereonav_prof_marker = 2;
}
}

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
    {"filter", Selected::kStage, Stage::kFilter, false},  // stereonav::filter: not in this tree yet
    {"estimate", Selected::kEstimate, Stage::kTriangulation, true},
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 7) {
    std::fprintf(stderr, "usage: %s fast|paper RANGE_M W PAIRS LANDMARKS STAGE\n", argv[0]);
    return 2;
  }
  EstimatorConfig<double> cfg;
  if (std::strcmp(argv[1], "paper") == 0) {
    cfg.method = EstimatorMethod::kPaper;
  } else if (std::strcmp(argv[1], "fast") != 0) {
    std::fprintf(stderr, "unknown method '%s' (fast|paper)\n", argv[1]);
    return 2;
  }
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
  (void)platform::cycles_init();
  auto est = std::make_unique<MotionEstimator<double>>();
  auto trk = std::make_unique<MotionTracker<double>>();
  if (!ok(est->configure(bench::debris_camera(), cfg)) || !ok(trk->configure(TrackerConfig<double>()))) return 3;
  platform::StageProfile prof;
  prof.set_observer(observe, &sel);
  est->set_profile(&prof);
  auto res = std::make_unique<EstimateResult<double>>();
  int fails = 0;
  const double dt_s = 0.1;
  for (int k = 0; k < pairs; ++k) {
    const auto& d = data[k];
    if (sel.kind == Selected::kEstimate) stereonav_prof_begin();
    est->estimate(d.l0, d.r0, d.l1, d.r1, d.n, *res);
    if (sel.kind == Selected::kEstimate) stereonav_prof_end();
    if (!ok(res->status)) ++fails;
    platform::StageTimer t(&prof, Stage::kTracker);
    (void)trk->update(*res, dt_s * (k + 1));
  }
  std::printf("{\"method\": \"%s\", \"range_m\": %g, \"w\": %g, \"pairs\": %d, \"landmarks\": %d, \"stage\": \"%s\", "
              "\"fails\": %d, \"cycles_unit\": \"%s\"",
              argv[1], range, w, pairs, landmarks, entry->name, fails, platform::cycles_unit());
  for (std::size_t i = 0; i < platform::kNumStages; ++i) {
    const platform::StageStats& s = prof.stats(static_cast<Stage>(i));
    std::printf(", \"%s\": [%llu, %llu, %llu, %llu]", platform::to_string(static_cast<Stage>(i)),
                static_cast<unsigned long long>(s.count), static_cast<unsigned long long>(s.min),
                static_cast<unsigned long long>(s.mean()), static_cast<unsigned long long>(s.max));
  }
  std::printf("}\n");
  return 0;
}
