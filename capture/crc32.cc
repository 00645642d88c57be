#include "capture/crc32.h"

#include <zlib.h>

namespace mocap {

uint32_t Crc32(const void* data, size_t size, uint32_t crc) {
  return static_cast<uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), size));
}

}  // namespace mocap
