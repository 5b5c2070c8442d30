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
// --- Monocular pose of paper 001 (estimation/mono_pose.hpp, dynamics/rigid_body.hpp) ---
/// RK4 steps of one rigid-body prediction (dynamics/rigid_body.hpp).
constexpr std::size_t kMaxRk4Steps = 1000;

/// Bounded iterations of scalar root finders (Kepler-type Newton loops).
constexpr std::size_t kMaxNewtonIterations = 32;

// ---- Packet link: io/ and app/ (the stereonav-fsw pipeline, issue 9) ----
/// Largest space packet accepted or sent [bytes], primary header and CRC included: a FRAME of
/// kMaxLandmarks rows is 6 + 16 + 64 * 256 + 2 = 16408 bytes (io/packet_defs.hpp checks it).
constexpr std::size_t kMaxPacketBytes = 16408;
/// Receive buffer of the stream framer [bytes]: two packets with their sync markers, so a
/// packet cut short by the next one can be rescanned for it.
constexpr std::size_t kFramerBufferBytes = 2 * (kMaxPacketBytes + 4);
// --- Image front-end (flight/vision, stereonav_vision) -------------------------------------
/// Features detected, stereo-matched and tracked per frame (= the estimator's landmark capacity).
constexpr std::size_t kMaxFeatures = kMaxLandmarks;
/// Corner candidates (local maxima of the min-eigenvalue image) ranked before spacing them out.
constexpr std::size_t kMaxCornerCandidates = 2048;
/// Largest image accepted by the front-end [px]; larger images return kCapacityExceeded.
constexpr std::size_t kMaxImageWidthPx = 4096;
constexpr std::size_t kMaxImageHeightPx = 4096;
/// Pyramid levels of the KLT tracker (level 0 = full resolution).
constexpr std::size_t kMaxPyramidLevels = 5;
/// Half size of the stereo-matching patch [px] (patch = 2 h + 1 square).
constexpr std::size_t kMaxPatchHalfPx = 10;
/// Disparity search window width [px] (candidates per stereo match).
constexpr std::size_t kMaxDisparitySearchPx = 1024;

// --- Relative-navigation filter (paper 002, flight/include/stereonav/filter/) ---
/// Substeps of one RelativeNavFilter::predict (each at most max_substep_s long, G at its midpoint).
constexpr std::size_t kMaxFilterSubsteps = 64;
/// Gauss-Newton iterations of the filter's line-of-sight update (iterated EKF).
constexpr std::size_t kMaxFilterIterations = 10;

}  // namespace cap
}  // namespace stereonav
