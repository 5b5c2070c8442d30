// A good estimator increment for tracker tests: the debris tumble (0, 4, 4) deg/s over 0.1 s,
// a tight covariance and a centroid at (20, 5, 1) m. Shared by the bad-input catalogue and the
// fuzz regressions.
#pragma once

#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"

namespace stereonav {
namespace testing_support {

inline EstimateResult<double> good_increment() {
  EstimateResult<double> r;
  r.status = Status::kOk;
  r.sigma = MotionTracker<double>::increment_from_rate(Vec3<double>(0, 0.07, 0.07), 0.1);
  r.covariance = Mat6<double>::Identity() * 1e-8;
  r.centroid_t1_C = Vec3<double>(20, 5, 1);
  r.centroid_cov = Mat3<double>::Identity() * 1e-4;
  return r;
}

}  // namespace testing_support
}  // namespace stereonav
