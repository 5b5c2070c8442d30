// Compile-time capacities of the flight software: the one place where every static buffer's size
// is set. Nothing in flight/ allocates on the heap after initialisation; every loop is bounded by
// one of these constants (Power of Ten rules 2 and 3).
#pragma once

#include <cstddef>
#include <cstdint>

namespace stereonav {
namespace cap {

/// Landmarks (stereo correspondences) per frame pair.
constexpr std::size_t kMaxLandmarks = 256;
/// Points in one RANSAC subsample (paper 000 studies n = 2..20).
constexpr std::size_t kMaxSampleSize = 20;
/// Hard ceiling on RANSAC iterations (paper 000 studies k = 10..1000).
constexpr std::size_t kMaxRansacIterations = 1000;
/// Differential-evolution population size (NP) ceiling.
constexpr std::size_t kMaxDePopulation = 64;
/// Differential-evolution generation (G) ceiling.
constexpr std::size_t kMaxDeGenerations = 1000;
/// Dimension of the DE search space (x = [sigma, r_c], paper 000 eq 1).
constexpr std::size_t kMaxDeDimensions = 6;
/// Gauss-Newton / Levenberg-Marquardt iterations in a refinement.
constexpr std::size_t kMaxRefineIterations = 20;
/// Key-frame spacing K (compare frame t with t - K), paper 000 recommendation 3.
constexpr std::size_t kMaxKeyFrameSpacing = 16;
/// Frames kept in the motion tracker's sliding window for the rate fit.
constexpr std::size_t kMaxTrackerWindow = 64;
/// Marker points of the monocular pose estimator (paper 001).
constexpr std::size_t kMaxMarkers = 64;
/// Bounded iterations of scalar root finders (Kepler-type Newton loops).
constexpr std::size_t kMaxNewtonIterations = 32;


// --- Relative-navigation filter (paper 002, flight/include/stereonav/filter/) ---
/// Substeps of one RelativeNavFilter::predict (each at most max_substep_s long, G at its midpoint).
constexpr std::size_t kMaxFilterSubsteps = 64;
/// Gauss-Newton iterations of the filter's line-of-sight update (iterated EKF).
constexpr std::size_t kMaxFilterIterations = 10;

}  // namespace cap
}  // namespace stereonav
