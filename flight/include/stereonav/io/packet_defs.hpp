// The packet link of stereonav-fsw: APIDs, event codes, modes and the byte layout of every
// payload. docs/packets.md is the prose form of this file (byte offsets, types, units); the two
// must change together. All fields are big-endian; f64 is IEEE 754 binary64.
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereonav/config/capacities.hpp"

namespace stereonav {
namespace io {

/// Attached sync marker in front of every packet on the byte stream (CCSDS 131.0-B, the 32-bit
/// ASM 0x1ACFFC1D), so that a receiver re-synchronises after garbage or a truncated packet.
constexpr std::uint8_t kAsm[4] = {0x1A, 0xCF, 0xFC, 0x1D};
constexpr std::size_t kAsmBytes = 4;
constexpr std::size_t kHeaderBytes = 6;  //!< CCSDS space packet primary header
constexpr std::size_t kCrcBytes = 2;     //!< CRC-16/CCITT-FALSE trailer, last two bytes of the data field

/// Telecommand APIDs (packet type 1, ground -> fsw).
enum class TcApid : std::uint16_t {
  kConfigure = 0x010,   //!< camera, estimator and tracker configuration
  kReset = 0x011,       //!< forget the estimator prior and the tracker state
  kSetMode = 0x012,     //!< select the pipeline mode
  kRequestHk = 0x013,   //!< ask for a housekeeping and a cycle-count packet now
  kFrame = 0x020,       //!< measurement frame: stereo correspondences of a frame pair
  // Monocular pose (paper 001, issue 9 MONO_POSE mode).
  kMonoConfigure = 0x014,  //!< mono camera, marker points, DE settings, rigid-body prior
  kMonoFrame = 0x021,      //!< mono measurement frame: per-marker pixels and visibility
  // Relative-navigation filter (paper 002, issue 9 FILTER mode).
  kFilterConfigure = 0x015,  //!< filter camera, noise, gates, initial state/covariance, chief state, attitude
  kFilterFrame = 0x022,      //!< filter measurement frame: the target's left and right pixel, timestamped
};

/// Telemetry APIDs (packet type 0, fsw -> ground).
enum class TmApid : std::uint16_t {
  kEstimate = 0x100,      //!< increment, tracker state, status and covariances of one frame
  kEvent = 0x101,         //!< an event (command accepted/rejected, link errors)
  kCycles = 0x102,        //!< per-stage cycle counts (min / mean / max)
  kHousekeeping = 0x103,  //!< counters and mode
  kMonoEstimate = 0x104,  //!< monocular pose of one MONO_FRAME (paper 001)
  kFilterEstimate = 0x105,  //!< relative-navigation filter state of one FILTER_FRAME (paper 002)
};

/// The pipeline's modes (all three implemented).
enum class Mode : std::uint8_t {
  kStereoMotion = 1,  //!< MotionEstimator + MotionTracker (paper 000)
  kFilter = 2,        //!< RelativeNavFilter (paper 002), pipeline_filter.cpp
  kMonoPose = 3,      //!< MonoPoseEstimator + rigid-body prior (paper 001)
};

enum class Severity : std::uint8_t { kInfo = 0, kWarning = 1, kError = 2 };

/// Event codes of the EVENT packet (docs/packets.md, "Events").
enum class EventCode : std::uint16_t {
  kBoot = 1,             //!< fsw started; detail = packet format version
  kConfigured = 2,       //!< CONFIGURE accepted
  kConfigRejected = 3,   //!< CONFIGURE refused; status = reason, detail = 1 camera, 2 estimator, 3 tracker, 4 hk period
  kResetDone = 4,        //!< RESET done
  kModeChanged = 5,      //!< SET_MODE accepted; detail = new mode
  kModeUnavailable = 6,  //!< SET_MODE to a reserved mode; detail = requested mode
  kNotConfigured = 7,    //!< FRAME before a successful CONFIGURE
  kFrameRejected = 8,    //!< FRAME refused before estimation; status = reason, detail = landmark count
  kBadParameter = 9,     //!< a telecommand field outside its set; detail = the value
  kGarbage = 10,         //!< bytes skipped while hunting for a sync marker; detail = byte count
  kBadCrc = 11,          //!< CRC mismatch; detail = (computed << 16) | received
  kBadLength = 12,       //!< length field out of range or wrong for the APID; detail = packet length [bytes]
  kUnknownApid = 13,     //!< CRC valid but no such telecommand APID
  kTruncated = 14,       //!< stream ended inside a packet; detail = bytes received of the packet
  kBadHeader = 15,       //!< version, type, secondary-header flag or sequence flags not as required; detail = first 2 header bytes
  kModeMismatch = 16,    //!< a frame packet of another mode than the current one; detail = current mode
};

constexpr std::uint16_t kPacketFormatVersion = 3;  //!< BOOT event detail; bump on any layout change
constexpr std::uint16_t kNoApid = 0x7FF;           //!< "no packet" in an event's apid field (the idle APID)
constexpr std::uint16_t kNoSeq = 0xFFFF;           //!< "no packet" in an event's sequence field

// ---- Payload sizes [bytes] (user data; the CRC follows) ----
constexpr std::size_t kConfigurePayload = 132;
constexpr std::size_t kResetPayload = 0;
constexpr std::size_t kSetModePayload = 1;
constexpr std::size_t kRequestHkPayload = 0;
constexpr std::size_t kFrameHeaderPayload = 16;  //!< fixed part of FRAME, then kFrameRowBytes per landmark
constexpr std::size_t kFrameRowBytes = 64;       //!< 8 x f64: uL_t vL_t uR_t vR_t uL_t1 vL_t1 uR_t1 vR_t1 [px]
constexpr std::size_t kEstimatePayload = 572;
constexpr std::size_t kEventPayload = 12;
constexpr std::size_t kCyclesStages = 5;
constexpr std::size_t kCyclesPayload = 4 + 32 * kCyclesStages;
constexpr std::size_t kHousekeepingPayload = 36;
// Monocular pose (docs/packets.md, "MONO_CONFIGURE", "MONO_FRAME", "MONO_ESTIMATE").
constexpr std::size_t kMonoConfigureHeaderPayload = 232;  //!< fixed part, then kMonoMarkerBytes per marker
constexpr std::size_t kMonoMarkerBytes = 24;              //!< 3 x f64: marker point in T [m]
constexpr std::size_t kMonoFrameHeaderPayload = 16;       //!< fixed part, then kMonoRowBytes per marker
constexpr std::size_t kMonoRowBytes = 17;                 //!< u, v [px] (f64), visible (u8)
constexpr std::size_t kMonoEstimatePayload = 248;
// Relative-navigation filter (docs/packets.md, "FILTER_CONFIGURE", "FILTER_FRAME", "FILTER_ESTIMATE").
constexpr std::size_t kFilterConfigurePayload = 472;
constexpr std::size_t kFilterFramePayload = 48;
constexpr std::size_t kFilterEstimatePayload = 320;

/// Total packet length [bytes] (header, payload, CRC) of a payload of n bytes.
constexpr std::size_t packet_bytes(std::size_t payload) { return kHeaderBytes + payload + kCrcBytes; }

static_assert(packet_bytes(kFrameHeaderPayload + kFrameRowBytes * cap::kMaxLandmarks) <= cap::kMaxPacketBytes,
              "a FRAME of kMaxLandmarks rows must fit in kMaxPacketBytes");
static_assert(packet_bytes(kEstimatePayload) <= cap::kMaxPacketBytes, "ESTIMATE must fit");
static_assert(packet_bytes(kMonoConfigureHeaderPayload + kMonoMarkerBytes * cap::kMaxMarkers) <= cap::kMaxPacketBytes,
              "a MONO_CONFIGURE of kMaxMarkers markers must fit");
static_assert(kMonoEstimatePayload <= kEstimatePayload, "MONO_ESTIMATE is encoded in the ESTIMATE buffers");
static_assert(kFilterEstimatePayload <= kEstimatePayload, "FILTER_ESTIMATE is encoded in the ESTIMATE buffers");
static_assert(packet_bytes(kFilterConfigurePayload) <= cap::kMaxPacketBytes, "FILTER_CONFIGURE must fit");

}  // namespace io
}  // namespace stereonav
