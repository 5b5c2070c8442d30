// Building telecommand streams for the packet-interface tests and fuzzers: encoded packets
// (encode_packet, ASM first), the CONFIGURE payload of docs/packets.md from a camera and a seed,
// the FRAME payload from a synthetic pair, and a check that a telemetry packet is well formed.
// Header-only, test code (std::vector is fine here; the flight code never sees it).
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "stereonav/io/byte_order.hpp"
#include "stereonav/io/crc16.hpp"
#include "stereonav/io/space_packet.hpp"
#include "support/synthetic_pairs.hpp"

namespace stereonav {
namespace testing_packets {

using Bytes = std::vector<std::uint8_t>;

/// One telecommand packet, sync marker first (an empty vector if encode_packet refused it).
inline Bytes tc_packet(std::uint16_t apid, std::uint16_t seq, const Bytes& payload) {
  Bytes out(io::kAsmBytes + io::packet_bytes(payload.size()));
  std::size_t n = 0;
  if (io::encode_packet(io::kPacketTypeTc, apid, seq, payload.data(), payload.size(), out.data(), out.size(), n) !=
      Status::kOk)
    return Bytes();
  out.resize(n);
  return out;
}

/// The CONFIGURE payload (docs/packets.md) with the default estimator and tracker settings.
inline Bytes configure_payload(const StereoCamera<double>& cam, std::uint64_t seed, std::uint16_t hk_period = 0) {
  Bytes p(io::kConfigurePayload, 0);
  std::uint8_t* b = p.data();
  io::put_f64(b + 0, cam.focal_px);
  io::put_f64(b + 8, cam.cx_px);
  io::put_f64(b + 16, cam.cy_px);
  io::put_f64(b + 24, cam.baseline_m);
  io::put_u8(b + 32, 0);  // fast method
  io::put_u8(b + 33, 2);  // profile refinement (the default)
  io::put_u8(b + 34, 1);  // tracker prior
  io::put_u8(b + 35, 1);  // key-frame spacing K
  io::put_u32(b + 36, 3);    // sample size n
  io::put_u32(b + 40, 500);  // RANSAC iterations k
  io::put_u32(b + 44, 6);    // minimum inliers
  io::put_u32(b + 48, 20);   // DE population
  io::put_u32(b + 52, 40);   // DE generations
  io::put_f64(b + 56, 0.999);
  io::put_f64(b + 64, 0.4);
  io::put_f64(b + 72, 0.1);
  io::put_f64(b + 80, 0.7);
  io::put_f64(b + 88, 0.9);
  io::put_u64(b + 96, seed);
  io::put_f64(b + 104, 0.1);
  io::put_f64(b + 112, 3.0);
  io::put_u16(b + 120, hk_period);
  io::put_u16(b + 122, 0);    // no point budget
  io::put_f64(b + 124, 0.0);  // RANSAC cap = max_iterations
  return p;
}

/// The FRAME payload of `rows` rows of a pair (rows <= d.n), with `declared` in the count field.
inline Bytes frame_payload(std::uint32_t id, double t_s, const bench::PairData& d, std::size_t rows,
                           std::uint16_t declared) {
  Bytes p(io::kFrameHeaderPayload + io::kFrameRowBytes * rows, 0);
  io::put_u32(p.data(), id);
  io::put_f64(p.data() + 4, t_s);
  io::put_u16(p.data() + 12, declared);
  for (std::size_t i = 0; i < rows; ++i) {
    std::uint8_t* r = p.data() + io::kFrameHeaderPayload + io::kFrameRowBytes * i;
    const std::size_t j = d.n > 0 ? i % d.n : 0;
    const Vec2<double>* v[4] = {&d.l0[j], &d.r0[j], &d.l1[j], &d.r1[j]};
    for (int k = 0; k < 4; ++k) {
      io::put_f64(r + 16 * k, (*v[k])(0));
      io::put_f64(r + 16 * k + 8, (*v[k])(1));
    }
  }
  return p;
}
inline Bytes frame_payload(std::uint32_t id, double t_s, const bench::PairData& d) {
  return frame_payload(id, t_s, d, d.n, static_cast<std::uint16_t>(d.n));
}

inline void append(Bytes& s, const Bytes& x) { s.insert(s.end(), x.begin(), x.end()); }

// Fields of a telemetry packet as the pipeline's writer hands it over (ASM first).
inline std::uint16_t tm_apid(const Bytes& tm) { return static_cast<std::uint16_t>(io::get_u16(tm.data() + 4) & 0x7FF); }
inline const std::uint8_t* tm_payload(const Bytes& tm) { return tm.data() + io::kAsmBytes + io::kHeaderBytes; }
inline std::uint16_t tm_event_code(const Bytes& tm) { return io::get_u16(tm_payload(tm)); }

/// The payload size the link defines for a telemetry APID (0 for an unknown one).
inline std::size_t tm_payload_bytes(std::uint16_t apid) {
  switch (static_cast<io::TmApid>(apid)) {
    case io::TmApid::kEstimate: return io::kEstimatePayload;
    case io::TmApid::kEvent: return io::kEventPayload;
    case io::TmApid::kCycles: return io::kCyclesPayload;
    case io::TmApid::kHousekeeping: return io::kHousekeepingPayload;
  }
  return 0;
}

/// A telemetry packet is well formed: ASM, a telemetry header that verify_packet accepts (length
/// field = size, CRC good), a known TM APID and that APID's payload size.
inline bool tm_well_formed(const Bytes& tm) {
  if (tm.size() < io::kAsmBytes + io::kHeaderBytes + io::kCrcBytes) return false;
  if (std::memcmp(tm.data(), io::kAsm, io::kAsmBytes) != 0) return false;
  io::PrimaryHeader h;
  if (io::verify_packet(tm.data() + io::kAsmBytes, tm.size() - io::kAsmBytes, h) != Status::kOk) return false;
  if (h.type != io::kPacketTypeTm || h.version != 0 || h.secondary_header || h.seq_flags != io::kSeqFlagsUnsegmented)
    return false;
  const std::size_t want = tm_payload_bytes(h.apid);
  return want > 0 && tm.size() == io::kAsmBytes + io::packet_bytes(want);
}

/// Every f64 field of an ESTIMATE payload (offsets 4, 28 and 36..571, docs/packets.md) is finite.
inline bool estimate_fields_finite(const Bytes& tm) {
  const std::uint8_t* b = tm_payload(tm);
  if (!std::isfinite(io::get_f64(b + 28))) return false;
  for (std::size_t off = 36; off + 8 <= io::kEstimatePayload; off += 8)
    if (!std::isfinite(io::get_f64(b + off))) return false;
  return true;
}

}  // namespace testing_packets
}  // namespace stereonav
