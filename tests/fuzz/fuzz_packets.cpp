// libFuzzer harness: the packet framer (io/space_packet.hpp) on arbitrary byte streams.
//
// Input: byte 0 = m (mod 16), then m 16-bit split offsets, then the stream itself. The stream is
// framed three ways: pushed whole, pushed in the pieces the split offsets cut it into, and pushed
// one byte at a time. Properties checked on every input:
//  * push/next never crash, never read or write out of bounds (ASan) and never loop unboundedly
//    (next() items per stream are bounded by PacketFramer::kMaxItemsPerCall per push);
//  * every kPacket item verifies on its own (verify_packet: header decodes, length field equals
//    its size, CRC good), is a telecommand header the link accepts (check_tc_header), is at most
//    cap::kMaxPacketBytes and its bytes appear in the stream right after a sync marker;
//  * the three item sequences are identical (kind, detail, header, packet bytes): the framer's
//    output does not depend on how the stream is split;
//  * at the end of the stream nothing stays buffered.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <vector>

#include "fuzz_input.hpp"
#include "stereonav/io/space_packet.hpp"

using namespace stereonav;
using namespace stereonav::io;
using stereonav::fuzz::FuzzInput;

namespace {

struct Item {
  FramerItemKind kind;
  std::uint32_t detail;
  std::uint16_t apid, seq, data_length;
  std::vector<std::uint8_t> bytes;
  bool operator==(const Item& o) const {
    return kind == o.kind && detail == o.detail && apid == o.apid && seq == o.seq && data_length == o.data_length &&
           bytes == o.bytes;
  }
};

void check_packet(const FramerItem& it, const std::uint8_t* stream, std::size_t n) {
  STEREONAV_FUZZ_CHECK(it.packet != nullptr);
  STEREONAV_FUZZ_CHECK(it.size >= kHeaderBytes + kCrcBytes && it.size <= cap::kMaxPacketBytes);
  PrimaryHeader h;
  STEREONAV_FUZZ_CHECK(verify_packet(it.packet, it.size, h) == Status::kOk);
  STEREONAV_FUZZ_CHECK(check_tc_header(h) == Status::kOk);
  STEREONAV_FUZZ_CHECK(h.packet_bytes() == it.size && h.apid == it.header.apid);
  // The packet is a substring of the stream that follows a sync marker.
  bool found = false;
  for (std::size_t off = kAsmBytes; !found && off + it.size <= n; ++off)
    found = std::memcmp(stream + off - kAsmBytes, kAsm, kAsmBytes) == 0 &&
            std::memcmp(stream + off, it.packet, it.size) == 0;
  STEREONAV_FUZZ_CHECK(found);
}

void drain(PacketFramer& f, bool eos, const std::uint8_t* s, std::size_t n, std::vector<Item>& out) {
  for (std::size_t k = 0; k < PacketFramer::kMaxItemsPerCall; ++k) {
    const FramerItem it = f.next(eos);
    if (it.kind == FramerItemKind::kNone) return;
    Item c{it.kind, it.detail, it.header.apid, it.header.seq_count, it.header.data_length, {}};
    if (it.kind == FramerItemKind::kPacket) {
      check_packet(it, s, n);
      c.bytes.assign(it.packet, it.packet + it.size);
    }
    out.push_back(std::move(c));
  }
  fuzz::finding("next() did not reach kNone within kMaxItemsPerCall items");
}

// Frame s[0, n) cut at the sorted offsets `cuts` (each piece pushed, then drained).
std::vector<Item> frame(PacketFramer& f, const std::uint8_t* s, std::size_t n, const std::vector<std::size_t>& cuts) {
  f.reset();
  std::vector<Item> out;
  std::size_t off = 0;
  for (std::size_t c = 0; c <= cuts.size(); ++c) {
    const std::size_t end = c < cuts.size() ? cuts[c] : n;
    for (std::size_t round = 0; off < end; ++round) {
      STEREONAV_FUZZ_CHECK(round <= end);  // push takes at least one byte once drained
      off += f.push(s + off, end - off);
      drain(f, false, s, n, out);
    }
  }
  drain(f, true, s, n, out);
  STEREONAV_FUZZ_CHECK(f.buffered() == 0);
  return out;
}

PacketFramer g_whole, g_split, g_bytes;  // large buffers: static storage, reset per input

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzInput in(data, size);
  const std::size_t m = in.u8() % 16;
  std::vector<std::uint16_t> raw(m);
  for (auto& r : raw) r = static_cast<std::uint16_t>((in.u8() << 8) | in.u8());
  const std::size_t head = size - in.remaining();
  const std::uint8_t* s = data + head;
  const std::size_t n = size - head;

  std::vector<std::size_t> cuts;
  for (std::uint16_t r : raw) cuts.push_back(n > 0 ? r % (n + 1) : 0);
  std::sort(cuts.begin(), cuts.end());
  std::vector<std::size_t> every;
  for (std::size_t i = 1; i < n; ++i) every.push_back(i);

  const std::vector<Item> a = frame(g_whole, s, n, {});
  const std::vector<Item> b = frame(g_split, s, n, cuts);
  STEREONAV_FUZZ_CHECK(a == b);
  const std::vector<Item> c = frame(g_bytes, s, n, every);
  STEREONAV_FUZZ_CHECK(a == c);
  return 0;
}
