// The packet link (io/): CRC-16/CCITT-FALSE against its catalogue check value and a bitwise
// reference, the primary header bit layout against CCSDS 133.0-B-2, and the framer's rules
// (docs/packets.md, "Framing") on garbage, corruption, truncation and arbitrary read splits.
#include <gtest/gtest.h>

#include <cstring>
#include <vector>

#include "stereonav/io/byte_order.hpp"
#include "stereonav/io/crc16.hpp"
#include "stereonav/io/space_packet.hpp"
#include "stereonav/math/prng.hpp"

using namespace stereonav;
using namespace stereonav::io;

namespace {

// Bit-by-bit CRC-16/CCITT-FALSE straight from the definition (independent of the table code).
std::uint16_t crc_reference(const std::vector<std::uint8_t>& d) {
  std::uint16_t crc = 0xFFFF;
  for (std::uint8_t b : d)
    for (int i = 7; i >= 0; --i) {
      const bool top = ((crc >> 15) & 1u) != (((b >> i) & 1u) != 0u);
      crc = static_cast<std::uint16_t>(crc << 1);
      if (top) crc ^= 0x1021;
    }
  return crc;
}

std::vector<std::uint8_t> tc(std::uint16_t apid, std::uint16_t seq, std::size_t payload_bytes, std::uint8_t fill = 0x5A) {
  std::vector<std::uint8_t> payload(payload_bytes, fill), out(kAsmBytes + packet_bytes(payload_bytes));
  for (std::size_t i = 0; i < payload_bytes; ++i) payload[i] = static_cast<std::uint8_t>(fill + 7 * i);
  std::size_t n = 0;
  EXPECT_EQ(encode_packet(kPacketTypeTc, apid, seq, payload.data(), payload_bytes, out.data(), out.size(), n),
            Status::kOk);
  EXPECT_EQ(n, out.size());
  return out;
}

struct Collected {
  std::vector<FramerItem> items;
  std::vector<std::vector<std::uint8_t>> packets;
};

// Feed a stream in pieces of `piece` bytes and collect every item (packets copied out).
Collected run(PacketFramer& f, const std::vector<std::uint8_t>& s, std::size_t piece, bool eos = true) {
  Collected c;
  auto drain = [&](bool end) {
    for (std::size_t k = 0; k < 100000; ++k) {
      FramerItem it = f.next(end);
      if (it.kind == FramerItemKind::kNone) return;
      c.items.push_back(it);
      c.packets.emplace_back(it.kind == FramerItemKind::kPacket
                                 ? std::vector<std::uint8_t>(it.packet, it.packet + it.size)
                                 : std::vector<std::uint8_t>());
    }
  };
  for (std::size_t off = 0; off < s.size();) {
    const std::size_t n = std::min(piece, s.size() - off);
    std::size_t taken = 0;
    while (taken < n) {
      taken += f.push(s.data() + off + taken, n - taken);
      drain(false);
    }
    off += n;
  }
  if (eos) drain(true);
  return c;
}

std::vector<std::uint8_t> cat(std::initializer_list<std::vector<std::uint8_t>> parts) {
  std::vector<std::uint8_t> s;
  for (const auto& p : parts) s.insert(s.end(), p.begin(), p.end());
  return s;
}

}  // namespace

TEST(Crc16, CatalogueCheckValueAndReference) {
  const char* check = "123456789";
  EXPECT_EQ(crc16_ccitt(reinterpret_cast<const std::uint8_t*>(check), 9), 0x29B1);  // CRC-16/CCITT-FALSE check
  EXPECT_EQ(crc16_ccitt(nullptr, 0), 0xFFFF);
  Prng rng(7);
  for (int t = 0; t < 50; ++t) {
    std::vector<std::uint8_t> d(static_cast<std::size_t>(rng.uniform(0.0, 300.0)));
    for (auto& b : d) b = static_cast<std::uint8_t>(rng.next() & 0xFF);
    const std::uint16_t whole = crc16_ccitt(d.data(), d.size());
    EXPECT_EQ(whole, crc_reference(d));
    const std::size_t cut = d.size() / 3;  // continuation over two calls
    EXPECT_EQ(crc16_ccitt(d.data() + cut, d.size() - cut, crc16_ccitt(d.data(), cut)), whole);
  }
}

TEST(SpacePacket, HeaderBitsFollowCcsds) {
  PrimaryHeader h;
  h.type = kPacketTypeTc;
  h.apid = 0x020;
  h.seq_count = 5;
  h.data_length = 17;
  std::uint8_t b[6];
  encode_header(h, b);
  // version 000, type 1, sec 0, apid 000 0010 0000 | flags 11, count 5 | length 17
  const std::uint8_t want[6] = {0x10, 0x20, 0xC0, 0x05, 0x00, 0x11};
  EXPECT_EQ(std::memcmp(b, want, 6), 0);
  PrimaryHeader back;
  ASSERT_EQ(decode_header(b, 6, back), Status::kOk);
  EXPECT_EQ(back.type, 1);
  EXPECT_EQ(back.apid, 0x020);
  EXPECT_EQ(back.seq_count, 5);
  EXPECT_EQ(back.seq_flags, 3);
  EXPECT_EQ(back.packet_bytes(), 6u + 18u);
  EXPECT_EQ(decode_header(b, 5, back), Status::kMalformedPacket);
  h.apid = 0x7FF;
  h.seq_count = 0x3FFF;
  encode_header(h, b);
  ASSERT_EQ(decode_header(b, 6, back), Status::kOk);
  EXPECT_EQ(back.apid, 0x7FF);
  EXPECT_EQ(back.seq_count, 0x3FFF);
}

TEST(SpacePacket, EncodeVerifyAndRefuse) {
  const auto s = tc(0x011, 3, 10);
  PrimaryHeader h;
  EXPECT_EQ(std::memcmp(s.data(), kAsm, 4), 0);
  EXPECT_EQ(verify_packet(s.data() + 4, s.size() - 4, h), Status::kOk);
  EXPECT_EQ(h.apid, 0x011);
  for (std::size_t i = 4; i < s.size(); ++i) {  // any single flipped bit is caught
    auto bad = s;
    bad[i] ^= 0x10;
    EXPECT_EQ(verify_packet(bad.data() + 4, bad.size() - 4, h), Status::kMalformedPacket) << i;
  }
  EXPECT_EQ(verify_packet(s.data() + 4, s.size() - 5, h), Status::kMalformedPacket);  // short
  std::uint8_t out[64];
  std::size_t n = 0;
  EXPECT_EQ(encode_packet(kPacketTypeTc, 0x800, 0, nullptr, 0, out, sizeof(out), n), Status::kInvalidArgument);
  EXPECT_EQ(encode_packet(kPacketTypeTc, 1, 16384, nullptr, 0, out, sizeof(out), n), Status::kInvalidArgument);
  std::uint8_t big[8] = {};
  EXPECT_EQ(encode_packet(kPacketTypeTc, 1, 0, big, sizeof(big), out, 10, n), Status::kCapacityExceeded);
}

TEST(PacketFramer, AnySplitGivesTheSamePackets) {
  const auto s = cat({tc(0x010, 0, 132), tc(0x020, 0, 16 + 64 * 40), tc(0x011, 0, 0), tc(0x012, 0, 1)});
  for (std::size_t piece : {std::size_t(1), std::size_t(3), std::size_t(7), std::size_t(100), s.size()}) {
    static PacketFramer f;
    f.reset();
    const Collected c = run(f, s, piece);
    ASSERT_EQ(c.items.size(), 4u) << piece;
    for (const auto& it : c.items) EXPECT_EQ(it.kind, FramerItemKind::kPacket);
    EXPECT_EQ(c.items[1].header.apid, 0x020);
    EXPECT_EQ(c.packets[1].size(), packet_bytes(16 + 64 * 40));
    EXPECT_EQ(f.buffered(), 0u);
  }
}

TEST(PacketFramer, GarbageIsCountedOnceAndSkipped) {
  const std::vector<std::uint8_t> junk = {'h', 'e', 'l', 'l', 'o', 0x1A, 0xCF, 0x00, 0x1A};
  const auto s = cat({junk, tc(0x011, 0, 0), junk});
  static PacketFramer f;
  f.reset();
  const Collected c = run(f, s, 2);
  ASSERT_EQ(c.items.size(), 3u);
  EXPECT_EQ(c.items[0].kind, FramerItemKind::kGarbage);
  EXPECT_EQ(c.items[0].detail, junk.size());
  EXPECT_EQ(c.items[1].kind, FramerItemKind::kPacket);
  EXPECT_EQ(c.items[2].kind, FramerItemKind::kGarbage);  // trailing junk, at the end of the stream
  EXPECT_EQ(c.items[2].detail, junk.size());
}

TEST(PacketFramer, BadCrcIsReportedOnceAndTheNextPacketFound) {
  auto bad = tc(0x020, 1, 16 + 64 * 3);
  bad[40] ^= 0x01;
  const auto s = cat({tc(0x020, 0, 16 + 64 * 3), bad, tc(0x020, 2, 16 + 64 * 3)});
  static PacketFramer f;
  f.reset();
  const Collected c = run(f, s, 64);
  ASSERT_EQ(c.items.size(), 3u);  // no garbage event for the refused packet's own bytes
  EXPECT_EQ(c.items[0].kind, FramerItemKind::kPacket);
  EXPECT_EQ(c.items[1].kind, FramerItemKind::kBadCrc);
  EXPECT_EQ(c.items[1].header.seq_count, 1);
  EXPECT_EQ(c.items[1].detail & 0xFFFFu, get_u16(bad.data() + bad.size() - 2));
  EXPECT_EQ(c.items[2].kind, FramerItemKind::kPacket);
  EXPECT_EQ(c.items[2].header.seq_count, 2);
}

TEST(PacketFramer, TruncatedPacketDoesNotSwallowTheNextOne) {
  // A FRAME cut after 100 bytes, then three whole packets: the cut one runs into them, fails its
  // CRC, and the hunt resumes inside it and finds every following packet.
  const auto cut = tc(0x020, 0, 16 + 64 * 20);
  const std::vector<std::uint8_t> head(cut.begin(), cut.begin() + 100);
  const auto s = cat({head, tc(0x020, 1, 16 + 64 * 20), tc(0x011, 0, 0), tc(0x020, 2, 16 + 64 * 20)});
  static PacketFramer f;
  f.reset();
  const Collected c = run(f, s, 333);
  std::vector<FramerItemKind> kinds;
  int packets = 0;
  for (const auto& it : c.items) {
    kinds.push_back(it.kind);
    packets += it.kind == FramerItemKind::kPacket;
  }
  ASSERT_GE(c.items.size(), 4u);
  EXPECT_EQ(c.items[0].kind, FramerItemKind::kBadCrc);
  EXPECT_EQ(packets, 3);
  // And cut at the very end of the stream: kTruncated with the bytes received.
  f.reset();
  const Collected e = run(f, cat({tc(0x011, 0, 0), head}), 50);
  ASSERT_EQ(e.items.size(), 2u);
  EXPECT_EQ(e.items[1].kind, FramerItemKind::kTruncated);
  EXPECT_EQ(e.items[1].detail, 96u);
}

TEST(PacketFramer, RefusesHeadersOfTheWrongKindOrLength) {
  // Telemetry type on the uplink.
  std::vector<std::uint8_t> tm(4 + 6 + 2);
  std::size_t n = 0;
  ASSERT_EQ(encode_packet(kPacketTypeTm, 0x100, 0, nullptr, 0, tm.data(), tm.size(), n), Status::kOk);
  // Length field past kMaxPacketBytes.
  std::vector<std::uint8_t> huge = {0x1A, 0xCF, 0xFC, 0x1D, 0x10, 0x20, 0xC0, 0x00, 0xFF, 0xFF, 1, 2, 3};
  const auto s = cat({tm, huge, tc(0x012, 0, 1)});
  static PacketFramer f;
  f.reset();
  const Collected c = run(f, s, 5);
  // The refused headers' lengths are not trusted: the bytes behind them (the telemetry packet's
  // CRC, the three stray bytes) are garbage.
  ASSERT_EQ(c.items.size(), 5u);
  EXPECT_EQ(c.items[0].kind, FramerItemKind::kBadHeader);
  EXPECT_EQ(c.items[0].detail, 0x0100u);
  EXPECT_EQ(c.items[1].kind, FramerItemKind::kGarbage);
  EXPECT_EQ(c.items[1].detail, 2u);
  EXPECT_EQ(c.items[2].kind, FramerItemKind::kBadLength);
  EXPECT_EQ(c.items[2].detail, 6u + 65536u);
  EXPECT_EQ(c.items[3].kind, FramerItemKind::kGarbage);
  EXPECT_EQ(c.items[3].detail, 3u);
  EXPECT_EQ(c.items[4].kind, FramerItemKind::kPacket);
}
