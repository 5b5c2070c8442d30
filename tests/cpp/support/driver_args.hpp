// The instruction-count drivers' common command line (tools/profile/stage_instructions.cpp,
// tools/profile/worst_case.cpp, tools/bench/estimator_instructions.cpp): argv[1] is the method.
#pragma once

#include <cstdio>
#include <cstring>

#include "stereonav/estimation/motion_estimator.hpp"

namespace stereonav {
namespace bench {

/// Checks that there are at least min_argc arguments and reads argv[1] ("fast" or "paper") into
/// cfg.method; on bad arguments prints the usage or the unknown method and returns false.
inline bool parse_driver_args(int argc, char** argv, int min_argc, const char* usage, EstimatorConfig<double>& cfg) {
  if (argc < min_argc) {
    std::fprintf(stderr, "usage: %s %s\n", argv[0], usage);
    return false;
  }
  if (std::strcmp(argv[1], "paper") == 0) {
    cfg.method = EstimatorMethod::kPaper;
  } else if (std::strcmp(argv[1], "fast") == 0) {
    cfg.method = EstimatorMethod::kFast;
  } else {
    std::fprintf(stderr, "unknown method '%s' (fast|paper)\n", argv[1]);
    return false;
  }
  return true;
}

}  // namespace bench
}  // namespace stereonav
