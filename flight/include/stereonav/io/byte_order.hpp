// Big-endian (network order) field access for the packet link: every multi-byte field of every
// packet is big-endian, as the CCSDS primary header is (docs/packets.md). Doubles travel as
// their IEEE 754 binary64 bit pattern, so a value crosses the link bit-exactly.
#pragma once

#include <cstdint>
#include <cstring>

namespace stereonav {
namespace io {

inline void put_u8(std::uint8_t* p, std::uint8_t v) { p[0] = v; }
inline void put_u16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v >> 8);
  p[1] = static_cast<std::uint8_t>(v & 0xFFu);
}
inline void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((v >> (24 - 8 * i)) & 0xFFu);
}
inline void put_u64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>((v >> (56 - 8 * i)) & 0xFFu);
}
inline void put_f64(std::uint8_t* p, double v) {
  std::uint64_t bits = 0;
  static_assert(sizeof(bits) == sizeof(v), "binary64 double");
  std::memcpy(&bits, &v, sizeof(bits));
  put_u64(p, bits);
}

inline std::uint8_t get_u8(const std::uint8_t* p) { return p[0]; }
inline std::uint16_t get_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>((static_cast<std::uint32_t>(p[0]) << 8) | p[1]);
}
inline std::uint32_t get_u32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v = (v << 8) | p[i];
  return v;
}
inline std::uint64_t get_u64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}
inline double get_f64(const std::uint8_t* p) {
  const std::uint64_t bits = get_u64(p);
  double v = 0.0;
  std::memcpy(&v, &bits, sizeof(v));
  return v;
}

}  // namespace io
}  // namespace stereonav
