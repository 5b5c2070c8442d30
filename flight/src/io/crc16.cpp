// CRC-16/CCITT-FALSE, table driven (one 256-entry table built at compile time).
#include "stereonav/io/crc16.hpp"

namespace stereonav {
namespace io {

namespace {
struct Crc16Table {
  std::uint16_t v[256];
  constexpr Crc16Table() : v() {
    for (std::uint32_t b = 0; b < 256u; ++b) {
      std::uint32_t r = b << 8;
      for (int k = 0; k < 8; ++k) r = (r & 0x8000u) ? ((r << 1) ^ 0x1021u) : (r << 1);
      v[b] = static_cast<std::uint16_t>(r & 0xFFFFu);
    }
  }
};
constexpr Crc16Table kTable{};
}  // namespace

std::uint16_t crc16_ccitt(const std::uint8_t* data, std::size_t n, std::uint16_t crc) {
  if (data == nullptr) return crc;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t idx = ((static_cast<std::uint32_t>(crc) >> 8) ^ data[i]) & 0xFFu;
    crc = static_cast<std::uint16_t>(((static_cast<std::uint32_t>(crc) << 8) ^ kTable.v[idx]) & 0xFFFFu);
  }
  return crc;
}

}  // namespace io
}  // namespace stereonav
