// CCSDS space packet header, CRC trailer and the stream framer (docs/packets.md).
#include "stereonav/io/space_packet.hpp"

#include <cstring>

#include "stereonav/io/byte_order.hpp"
#include "stereonav/io/crc16.hpp"

namespace stereonav {
namespace io {

// CCSDS 133.0-B-2 4.1.3: version(3) type(1) sec-hdr(1) apid(11) | flags(2) count(14) | length(16).
void encode_header(const PrimaryHeader& h, std::uint8_t* out) {
  const std::uint32_t id = (static_cast<std::uint32_t>(h.version & 0x7u) << 13) |
                           (static_cast<std::uint32_t>(h.type & 0x1u) << 12) |
                           (static_cast<std::uint32_t>(h.secondary_header ? 1u : 0u) << 11) | (h.apid & 0x7FFu);
  const std::uint32_t psc = (static_cast<std::uint32_t>(h.seq_flags & 0x3u) << 14) | (h.seq_count & 0x3FFFu);
  put_u16(out, static_cast<std::uint16_t>(id));
  put_u16(out + 2, static_cast<std::uint16_t>(psc));
  put_u16(out + 4, h.data_length);
}

Status decode_header(const std::uint8_t* p, std::size_t n, PrimaryHeader& h) {
  if (p == nullptr || n < kHeaderBytes) return Status::kMalformedPacket;
  const std::uint16_t id = get_u16(p), psc = get_u16(p + 2);
  h.version = static_cast<std::uint8_t>(id >> 13);
  h.type = static_cast<std::uint8_t>((id >> 12) & 0x1u);
  h.secondary_header = ((id >> 11) & 0x1u) != 0u;
  h.apid = static_cast<std::uint16_t>(id & 0x7FFu);
  h.seq_flags = static_cast<std::uint8_t>(psc >> 14);
  h.seq_count = static_cast<std::uint16_t>(psc & 0x3FFFu);
  h.data_length = get_u16(p + 4);
  return Status::kOk;
}

Status check_tc_header(const PrimaryHeader& h) {
  if (h.version != 0 || h.type != kPacketTypeTc || h.secondary_header || h.seq_flags != kSeqFlagsUnsegmented)
    return Status::kMalformedPacket;
  if (static_cast<std::size_t>(h.data_length) + 1u < kCrcBytes || h.packet_bytes() > cap::kMaxPacketBytes)
    return Status::kMalformedPacket;
  return Status::kOk;
}

Status encode_packet(std::uint8_t type, std::uint16_t apid, std::uint16_t seq_count, const std::uint8_t* payload,
                     std::size_t n, std::uint8_t* out, std::size_t out_capacity, std::size_t& written) {
  written = 0;
  if (out == nullptr || (payload == nullptr && n > 0) || type > 1 || apid > 0x7FFu || seq_count >= kSeqCountModulo)
    return Status::kInvalidArgument;
  const std::size_t total = packet_bytes(n);
  if (total > cap::kMaxPacketBytes || kAsmBytes + total > out_capacity) return Status::kCapacityExceeded;
  std::memcpy(out, kAsm, kAsmBytes);
  PrimaryHeader h;
  h.type = type;
  h.apid = apid;
  h.seq_count = seq_count;
  h.data_length = static_cast<std::uint16_t>(n + kCrcBytes - 1u);
  std::uint8_t* pkt = out + kAsmBytes;
  encode_header(h, pkt);
  if (n > 0) std::memcpy(pkt + kHeaderBytes, payload, n);
  put_u16(pkt + kHeaderBytes + n, crc16_ccitt(pkt, kHeaderBytes + n));
  written = kAsmBytes + total;
  return Status::kOk;
}

Status verify_packet(const std::uint8_t* pkt, std::size_t n, PrimaryHeader& h) {
  if (!ok(decode_header(pkt, n, h))) return Status::kMalformedPacket;
  if (h.packet_bytes() != n || n < kHeaderBytes + kCrcBytes) return Status::kMalformedPacket;
  const std::uint16_t computed = crc16_ccitt(pkt, n - kCrcBytes);
  return computed == get_u16(pkt + n - kCrcBytes) ? Status::kOk : Status::kMalformedPacket;
}

// ---- Framer ----

void PacketFramer::reset() {
  head_ = len_ = quiet_ = 0;
  garbage_ = 0;
}

void PacketFramer::compact() {
  if (head_ == 0) return;
  const std::size_t n = len_ - head_;
  if (n > 0) std::memmove(buf_, buf_ + head_, n);
  head_ = 0;
  len_ = n;
}

std::size_t PacketFramer::push(const std::uint8_t* data, std::size_t n) {
  if (data == nullptr || n == 0) return 0;
  compact();
  const std::size_t room = cap::kFramerBufferBytes - len_;
  const std::size_t take = n < room ? n : room;
  std::memcpy(buf_ + len_, data, take);
  len_ += take;
  return take;
}

// Consume n bytes; those inside the region of an already-reported packet are not garbage.
void PacketFramer::skip(std::size_t n) {
  const std::size_t q = n < quiet_ ? n : quiet_;
  quiet_ -= q;
  const std::size_t g = n - q;
  garbage_ = (g > 0xFFFFFFFFu - garbage_) ? 0xFFFFFFFFu : garbage_ + static_cast<std::uint32_t>(g);
  head_ += n;
}

FramerItem PacketFramer::take_garbage() {
  FramerItem it;
  it.kind = FramerItemKind::kGarbage;
  it.detail = garbage_;
  garbage_ = 0;
  return it;
}

FramerItem PacketFramer::next(bool end_of_stream) {
  compact();
  FramerItem it;
  // Hunt: the first ASM in the buffer (bounded by the buffer length).
  std::size_t p = 0;
  bool found = false;
  for (; p + kAsmBytes <= len_; ++p) {
    if (buf_[p] == kAsm[0] && buf_[p + 1] == kAsm[1] && buf_[p + 2] == kAsm[2] && buf_[p + 3] == kAsm[3]) {
      found = true;
      break;
    }
  }
  if (!found) {
    // Keep a possible partial ASM at the end, unless the stream is over. Garbage is reported
    // when the next ASM turns up (or at the end), so the events do not depend on how the
    // stream was cut into reads.
    const std::size_t keep = end_of_stream ? 0 : (len_ < kAsmBytes - 1 ? len_ : kAsmBytes - 1);
    skip(len_ - keep);
    if (end_of_stream && garbage_ > 0) return take_garbage();
    return it;
  }
  if (p > 0) skip(p);
  if (garbage_ > 0) return take_garbage();  // the ASM stays at the front for the next call
  const std::size_t avail = len_ - head_;
  const std::uint8_t* a = buf_ + head_;
  if (avail < kAsmBytes + kHeaderBytes) {
    if (!end_of_stream) return it;
    it.kind = FramerItemKind::kTruncated;
    it.detail = static_cast<std::uint32_t>(avail - kAsmBytes);
    quiet_ = avail;
    skip(1);
    return it;
  }
  (void)decode_header(a + kAsmBytes, kHeaderBytes, it.header);
  const PrimaryHeader& h = it.header;
  if (h.version != 0 || h.type != kPacketTypeTc || h.secondary_header || h.seq_flags != kSeqFlagsUnsegmented) {
    it.kind = FramerItemKind::kBadHeader;
    it.detail = get_u16(a + kAsmBytes);
    quiet_ = kAsmBytes + kHeaderBytes;
    skip(1);
    return it;
  }
  if (!ok(check_tc_header(h))) {
    it.kind = FramerItemKind::kBadLength;
    it.detail = static_cast<std::uint32_t>(h.packet_bytes());
    quiet_ = kAsmBytes + kHeaderBytes;
    skip(1);
    return it;
  }
  const std::size_t total = h.packet_bytes();
  if (avail < kAsmBytes + total) {
    if (!end_of_stream) return it;
    it.kind = FramerItemKind::kTruncated;
    it.detail = static_cast<std::uint32_t>(avail - kAsmBytes);
    quiet_ = avail;
    skip(1);
    return it;
  }
  const std::uint8_t* pkt = a + kAsmBytes;
  const std::uint16_t computed = crc16_ccitt(pkt, total - kCrcBytes);
  const std::uint16_t received = get_u16(pkt + total - kCrcBytes);
  if (computed != received) {
    it.kind = FramerItemKind::kBadCrc;
    it.detail = (static_cast<std::uint32_t>(computed) << 16) | received;
    quiet_ = kAsmBytes + total;
    skip(1);
    return it;
  }
  it.kind = FramerItemKind::kPacket;
  it.packet = pkt;
  it.size = total;
  quiet_ = 0;
  head_ += kAsmBytes + total;  // compacted at the next call, so `packet` stays valid until then
  return it;
}

}  // namespace io
}  // namespace stereonav
