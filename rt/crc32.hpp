// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), as zlib's crc32(): the checksum of
// the map file and of each file of a recording (DESIGN.md section 11). Pure computation.
#pragma once

#include <cstdint>
#include <span>

namespace scooter::rt {

// The CRC of bytes; pass the CRC of what came before to continue it over a stream in pieces:
// crc32(b, crc32(a)) == crc32(a followed by b), and crc32({}) == 0.
uint32_t crc32(std::span<const uint8_t> bytes, uint32_t previous = 0);

}  // namespace scooter::rt
