// CRC-32 (ISO-HDLC / zlib polynomial 0xEDB88320), the checksum MCAP uses for chunks, the data
// section and the summary.
#pragma once

#include <cstdint>
#include <span>

namespace jetswarm::mcap {

/// Incremental CRC-32: Crc32 c; c.update(a); c.update(b); c.value() == crc32(a ++ b).
class Crc32 {
 public:
  void update(std::span<const std::uint8_t> bytes);
  std::uint32_t value() const { return ~state_; }

 private:
  std::uint32_t state_ = 0xFFFFFFFFu;
};

/// CRC-32 of one buffer ("123456789" gives 0xCBF43926).
std::uint32_t crc32(std::span<const std::uint8_t> bytes);

}  // namespace jetswarm::mcap
