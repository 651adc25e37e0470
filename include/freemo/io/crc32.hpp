// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320): the checksum of zlib.crc32, gzip and PNG, table-driven and
// incremental. Checkpoints store one per tensor and one for the whole file.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace freemo::io {

namespace detail {
inline constexpr std::array<std::uint32_t, 256> crc32_table = [] {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}();
}  // namespace detail

/// Continues the CRC `crc` (0 to start) over `size` bytes, as zlib's crc32(crc, data, size).
inline std::uint32_t crc32_update(std::uint32_t crc, const void* data, std::size_t size) {
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint32_t c = ~crc;
  for (std::size_t i = 0; i < size; ++i) c = detail::crc32_table[(c ^ p[i]) & 0xFFu] ^ (c >> 8);
  return ~c;
}

/// CRC-32 of `bytes`, continuing from `crc` (Python: zlib.crc32(bytes, crc)).
inline std::uint32_t crc32(std::string_view bytes, std::uint32_t crc = 0) {
  return crc32_update(crc, bytes.data(), bytes.size());
}
inline std::uint32_t crc32(std::span<const std::byte> bytes, std::uint32_t crc = 0) {
  return crc32_update(crc, bytes.data(), bytes.size());
}

/// Incremental form: feed pieces with update(), read value() at any point.
class Crc32 {
 public:
  Crc32& update(const void* data, std::size_t size) {
    crc_ = crc32_update(crc_, data, size);
    return *this;
  }
  Crc32& update(std::string_view bytes) { return update(bytes.data(), bytes.size()); }
  [[nodiscard]] std::uint32_t value() const { return crc_; }

 private:
  std::uint32_t crc_ = 0;
};

}  // namespace freemo::io
