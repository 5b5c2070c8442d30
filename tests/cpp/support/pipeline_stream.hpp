// Test support for the flight pipeline's packet tests (test_pipeline*.cpp): a telemetry sink,
// telecommand packets (sync marker + CCSDS space packet by the flight encoder) and the fields of
// telemetry packets every such test reads.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <vector>

#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/byte_order.hpp"

namespace stereonav {
namespace test {

using Bytes = std::vector<std::uint8_t>;

/// Collects the telemetry packets (sync marker first) the pipeline writes.
struct Sink {
  std::vector<Bytes> tm;
  static void write(void* ctx, const std::uint8_t* b, std::size_t n) {
    static_cast<Sink*>(ctx)->tm.emplace_back(b, b + n);
  }
};

/// One telecommand: sync marker + space packet of `payload` with its CRC.
inline Bytes packet(std::uint16_t apid, std::uint16_t seq, const Bytes& payload) {
  Bytes out(io::kAsmBytes + io::packet_bytes(payload.size()));
  std::size_t n = 0;
  EXPECT_EQ(io::encode_packet(io::kPacketTypeTc, apid, seq, payload.data(), payload.size(), out.data(), out.size(), n),
            Status::kOk);
  return out;
}
inline void append(Bytes& s, const Bytes& b) { s.insert(s.end(), b.begin(), b.end()); }

inline std::uint16_t apid_of(const Bytes& tm) { return static_cast<std::uint16_t>(io::get_u16(tm.data() + 4) & 0x7FF); }
inline const std::uint8_t* payload_of(const Bytes& tm) { return tm.data() + 4 + 6; }
inline std::uint16_t event_code(const Bytes& tm) { return io::get_u16(payload_of(tm)); }

/// A new pipeline (heap: the tests' own; the flight object is static) writing into `sink`.
template <typename S = double>
Pipeline<S>& fresh(Sink& sink) {
  static std::unique_ptr<Pipeline<S>> p;
  p = std::make_unique<Pipeline<S>>();
  p->attach(&Sink::write, &sink, nullptr);
  return *p;
}

}  // namespace test
}  // namespace stereonav
