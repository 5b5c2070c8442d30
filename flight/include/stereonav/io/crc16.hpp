// CRC-16/CCITT-FALSE (also catalogued as CRC-16/IBM-3740): polynomial 0x1021, initial value
// 0xFFFF, no reflection, no final XOR; check value 0x29B1 for the ASCII string "123456789".
// Every packet of the link carries it over all its bytes before the CRC (docs/packets.md).
#pragma once

#include <cstddef>
#include <cstdint>

namespace stereonav {
namespace io {

constexpr std::uint16_t kCrc16Init = 0xFFFFu;  //!< initial register value

/// Continue a CRC-16/CCITT-FALSE over n bytes from register value `crc` (kCrc16Init to start).
std::uint16_t crc16_ccitt(const std::uint8_t* data, std::size_t n, std::uint16_t crc = kCrc16Init);

}  // namespace io
}  // namespace stereonav
