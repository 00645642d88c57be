// CRC-32 (IEEE 802.3, the checksum of zlib, PNG and gzip), for session-file records: zlib's,
// behind a header that does not pull zlib.h into its users.
#pragma once

#include <cstddef>
#include <cstdint>

namespace mocap {

// The CRC of `size` bytes, continuing from `crc` (0 to start). Crc32("123456789") = 0xCBF43926.
uint32_t Crc32(const void* data, size_t size, uint32_t crc = 0);

}  // namespace mocap
