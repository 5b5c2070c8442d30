// Status codes returned by every flight entry point. Nothing in the Eigen-only core throws.
#pragma once

#include <cstdint>

namespace stereonav {

enum class Status : std::uint8_t {
  kOk = 0,                  //!< result valid
  kInvalidArgument = 1,     //!< a count, size or option outside its allowed set
  kNonFinite = 2,           //!< a NaN or Inf in the input
  kNonPositiveDisparity = 3,//!< stereo disparity p = u_L - u_R <= 0 (paper 000 eq 8)
  kOutOfRange = 4,          //!< finite but outside the documented working range
  kTooFewPoints = 5,        //!< fewer points than the minimal sample
  kDegenerate = 6,          //!< geometry does not determine the unknowns (collinear, coplanar, ...)
  kNotConverged = 7,        //!< an iterative solver hit its bound without meeting its tolerance
  kCapacityExceeded = 8,    //!< more items than a compile-time capacity
  kNoConsensus = 9,         //!< RANSAC found no hypothesis with enough inliers
  kRejected = 10,           //!< a measurement failed its innovation gate
  kNotInitialised = 11,     //!< an object used before a successful configure/reset
  kBadTime = 12,            //!< time step zero, negative or non-finite
  kNotPositiveDefinite = 13,//!< a covariance lost positive-definiteness (repaired or rejected)
  kMalformedPacket = 14,    //!< a telecommand/frame packet failed length, CRC or APID checks
};

/// Short, stable name of a status (used in telemetry decoders and Python).
constexpr const char* to_string(Status s) {
  switch (s) {
    case Status::kOk: return "ok";
    case Status::kInvalidArgument: return "invalid_argument";
    case Status::kNonFinite: return "non_finite";
    case Status::kNonPositiveDisparity: return "non_positive_disparity";
    case Status::kOutOfRange: return "out_of_range";
    case Status::kTooFewPoints: return "too_few_points";
    case Status::kDegenerate: return "degenerate";
    case Status::kNotConverged: return "not_converged";
    case Status::kCapacityExceeded: return "capacity_exceeded";
    case Status::kNoConsensus: return "no_consensus";
    case Status::kRejected: return "rejected";
    case Status::kNotInitialised: return "not_initialised";
    case Status::kBadTime: return "bad_time";
    case Status::kNotPositiveDefinite: return "not_positive_definite";
    case Status::kMalformedPacket: return "malformed_packet";
  }
  return "unknown";
}

constexpr bool ok(Status s) { return s == Status::kOk; }

}  // namespace stereonav
