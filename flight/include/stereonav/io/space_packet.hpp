// CCSDS space packets (CCSDS 133.0-B-2) on a byte stream: the primary header, the CRC-16 trailer,
// and a framer that finds packets behind their sync markers and re-synchronises after garbage,
// corrupted or truncated packets. Allocation-free and Eigen-free: part of stereonav_core, built
// for the host, aarch64 and Cortex-M7. Layout and rules: docs/packets.md.
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/io/packet_defs.hpp"

namespace stereonav {
namespace io {

constexpr std::uint8_t kPacketTypeTm = 0;
constexpr std::uint8_t kPacketTypeTc = 1;
constexpr std::uint8_t kSeqFlagsUnsegmented = 3;
constexpr std::uint16_t kSeqCountModulo = 16384;  //!< 14-bit sequence count

/// The 6-byte primary header, field by field (CCSDS 133.0-B-2 section 4.1.3).
struct PrimaryHeader {
  std::uint8_t version = 0;       //!< 3 bits, 0
  std::uint8_t type = 0;          //!< 1 bit: 0 telemetry, 1 telecommand
  bool secondary_header = false;  //!< 1 bit: always false on this link
  std::uint16_t apid = 0;         //!< 11 bits
  std::uint8_t seq_flags = kSeqFlagsUnsegmented;  //!< 2 bits: 3 = unsegmented
  std::uint16_t seq_count = 0;    //!< 14 bits
  std::uint16_t data_length = 0;  //!< data field bytes - 1 (the CRC is part of the data field)
  /// Total packet length [bytes]: header + data field.
  std::size_t packet_bytes() const { return kHeaderBytes + static_cast<std::size_t>(data_length) + 1u; }
};

/// Write the 6 header bytes (fields masked to their widths).
void encode_header(const PrimaryHeader& h, std::uint8_t* out);
/// Read the 6 header bytes; kMalformedPacket when n < 6.
Status decode_header(const std::uint8_t* p, std::size_t n, PrimaryHeader& h);
/// kOk when the header is one this link accepts from the ground: version 0, telecommand, no
/// secondary header, unsegmented, and a data field of at least the 2 CRC bytes within
/// cap::kMaxPacketBytes. kMalformedPacket otherwise.
Status check_tc_header(const PrimaryHeader& h);

/// Encode one packet of the link, sync marker first: ASM, header (data_length from n), the n
/// payload bytes and the CRC over header and payload. `written` = kAsmBytes + packet length.
/// kInvalidArgument for a null pointer or an apid/seq out of range, kCapacityExceeded when the
/// packet exceeds cap::kMaxPacketBytes or `out_capacity`.
Status encode_packet(std::uint8_t type, std::uint16_t apid, std::uint16_t seq_count, const std::uint8_t* payload,
                     std::size_t n, std::uint8_t* out, std::size_t out_capacity, std::size_t& written);

/// Check a complete packet (no ASM): header decodes, its length field equals n, and the CRC in
/// its last two bytes matches. kMalformedPacket otherwise; `h` is filled whenever n >= 6.
Status verify_packet(const std::uint8_t* pkt, std::size_t n, PrimaryHeader& h);

/// What the framer found.
enum class FramerItemKind : std::uint8_t {
  kNone = 0,       //!< nothing complete yet (push more bytes)
  kPacket = 1,     //!< a telecommand packet with a good header and CRC
  kGarbage = 2,    //!< bytes skipped outside any packet; detail = count
  kBadHeader = 3,  //!< sync marker followed by a header the link refuses; detail = first 2 header bytes
  kBadLength = 4,  //!< length field out of range; detail = claimed packet length
  kBadCrc = 5,     //!< CRC mismatch; detail = (computed << 16) | received
  kTruncated = 6,  //!< end of stream inside a packet; detail = bytes of it received
};

struct FramerItem {
  FramerItemKind kind = FramerItemKind::kNone;
  const std::uint8_t* packet = nullptr;  //!< kPacket: header..CRC, valid until the next push/next call
  std::size_t size = 0;                  //!< kPacket: packet length [bytes]
  PrimaryHeader header;                  //!< decoded header (kPacket, kBadLength, kBadCrc, kTruncated)
  std::uint32_t detail = 0;
};

/// Byte-stream framer. Rules (docs/packets.md, "Framing"): hunt for the ASM; read the header
/// behind it; refuse it (kBadHeader, kBadLength) or wait for the whole packet; check the CRC.
/// After any refusal the hunt resumes one byte after the refused ASM, so a good packet that a
/// truncated one ran into is found again; bytes of a refused packet are not counted twice as
/// garbage. At the end of the stream a partial packet is reported as kTruncated.
class PacketFramer {
 public:
  /// Append up to n bytes; returns how many were taken (less than n when the buffer is full:
  /// call next() until kNone and push the rest).
  std::size_t push(const std::uint8_t* data, std::size_t n);
  /// The next item. With end_of_stream, everything buffered is resolved (kTruncated, kGarbage).
  FramerItem next(bool end_of_stream);
  /// Drop everything buffered.
  void reset();
  std::size_t buffered() const { return len_ - head_; }
  /// Upper bound on next() items per buffered byte, for callers' bounded loops.
  static constexpr std::size_t kMaxItemsPerCall = 2 * cap::kFramerBufferBytes + 2;

 private:
  void compact();
  void skip(std::size_t n);
  FramerItem take_garbage();
  std::uint8_t buf_[cap::kFramerBufferBytes] = {};
  std::size_t head_ = 0;    //!< first unconsumed byte
  std::size_t len_ = 0;     //!< end of the buffered bytes
  std::size_t quiet_ = 0;   //!< bytes ahead that belong to an already-reported packet
  std::uint32_t garbage_ = 0;  //!< skipped bytes not yet reported
};

}  // namespace io
}  // namespace stereonav
