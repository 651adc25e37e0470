// The ZIP container of PyTorch's checkpoints (torch.save since PyTorch 1.6 writes an uncompressed ZIP archive:
// `<name>/data.pkl`, `<name>/data/<storage key>`, `<name>/version`; caffe2/serialize/inline_container.cc), read from
// memory and written byte for byte reproducibly. Only what such files use: stored (uncompressed) entries, ZIP64
// sizes and offsets on reading, no encryption, one disk. Every offset and size is checked against the bytes there
// are, and every entry's CRC-32 is verified when it is read, so a truncated or corrupt file is a format_error naming
// what is wrong, never a read out of bounds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/crc32.hpp"

namespace freemo::io {

/// One entry of an archive: its name and where its bytes are.
struct ZipEntry {
  std::string name;
  std::uint64_t offset = 0;  ///< of the entry's data in the archive
  std::uint64_t size = 0;
  std::uint32_t crc = 0;
};

namespace zip_detail {

inline constexpr std::uint32_t local_signature = 0x04034b50;
inline constexpr std::uint32_t central_signature = 0x02014b50;
inline constexpr std::uint32_t end_signature = 0x06054b50;
inline constexpr std::uint32_t end64_signature = 0x06064b50;
inline constexpr std::uint32_t end64_locator_signature = 0x07064b50;
inline constexpr std::size_t local_header_size = 30, central_header_size = 46, end_size = 22;
/// Entries of an archive at most (the central directory holds at least 46 bytes per entry anyway).
inline constexpr std::size_t max_entries = 1 << 20;

inline std::uint64_t get(std::string_view d, std::uint64_t at, int bytes) {
  std::uint64_t v = 0;
  for (int b = bytes; b-- > 0;) v = (v << 8) | static_cast<unsigned char>(d[static_cast<std::size_t>(at) + b]);
  return v;
}
inline void put(std::string& out, std::uint64_t v, int bytes) {
  for (int b = 0; b < bytes; ++b) out.push_back(static_cast<char>((v >> (8 * b)) & 0xff));
}

}  // namespace zip_detail

/// The entries of the ZIP archive `data` (which must outlive the reader); `source` names it in errors.
class ZipReader {
 public:
  ZipReader(std::string_view data, std::string_view source) : data_(data), source_(source) { parse(); }

  [[nodiscard]] const std::vector<ZipEntry>& entries() const { return entries_; }
  /// The entry called `name`, or null.
  [[nodiscard]] const ZipEntry* find(std::string_view name) const {
    for (const auto& e : entries_)
      if (e.name == name) return &e;
    return nullptr;
  }
  /// The bytes of `e`, after checking their CRC-32.
  [[nodiscard]] std::string_view read(const ZipEntry& e) const {
    const std::string_view bytes = data_.substr(static_cast<std::size_t>(e.offset), static_cast<std::size_t>(e.size));
    if (crc32(bytes) != e.crc) fail("entry '" + e.name + "' is corrupt (its CRC-32 does not match)");
    return bytes;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw format_error(std::string(source_) + ": not a readable ZIP archive: " + what);
  }
  void need(std::uint64_t at, std::uint64_t bytes, const char* what) const {
    if (at > data_.size() || bytes > data_.size() - at)
      fail(std::string(what) + " at byte " + std::to_string(at) + " runs past the end of the file (" +
           std::to_string(data_.size()) + " bytes; truncated?)");
  }
  [[nodiscard]] std::uint64_t u(std::uint64_t at, int bytes) const { return zip_detail::get(data_, at, bytes); }

  void parse() {
    using namespace zip_detail;
    if (data_.size() < end_size) fail("the file holds " + std::to_string(data_.size()) + " bytes");
    // The end record is the last 22 bytes plus a comment of at most 65535 bytes.
    std::uint64_t end = data_.size() - end_size;
    const std::uint64_t lowest = data_.size() > end_size + 0xffff ? data_.size() - end_size - 0xffff : 0;
    while (u(end, 4) != end_signature) {
      if (end == lowest) fail("no end of central directory record (truncated, or not a ZIP file)");
      --end;
    }
    if (u(end + 4, 2) != 0 || u(end + 6, 2) != 0) fail("archives split over several disks are not supported");
    std::uint64_t count = u(end + 10, 2), cd_size = u(end + 12, 4), cd_offset = u(end + 16, 4);
    if (count == 0xffff || cd_size == 0xffffffff || cd_offset == 0xffffffff) {  // ZIP64
      if (end < 20 || u(end - 20, 4) != end64_locator_signature) fail("a ZIP64 archive without its locator");
      const std::uint64_t at = u(end - 12, 8);
      need(at, 56, "the ZIP64 end of central directory");
      if (u(at, 4) != end64_signature) fail("bad ZIP64 end of central directory signature");
      count = u(at + 32, 8);
      cd_size = u(at + 40, 8);
      cd_offset = u(at + 48, 8);
    }
    need(cd_offset, cd_size, "the central directory");
    if (count > max_entries || count > cd_size / central_header_size + 1)
      fail("the central directory claims " + std::to_string(count) + " entries in " + std::to_string(cd_size) +
           " bytes");
    entries_.reserve(static_cast<std::size_t>(count));
    std::uint64_t at = cd_offset;
    for (std::uint64_t i = 0; i < count; ++i) {
      need(at, central_header_size, "a central directory entry");
      if (u(at, 4) != central_signature) fail("bad central directory entry " + std::to_string(i));
      const std::uint64_t flags = u(at + 8, 2), method = u(at + 10, 2);
      const std::uint64_t name_len = u(at + 28, 2), extra_len = u(at + 30, 2), comment_len = u(at + 32, 2);
      need(at + central_header_size, name_len + extra_len + comment_len, "a central directory entry's name");
      ZipEntry e;
      e.name.assign(data_.substr(static_cast<std::size_t>(at + central_header_size), static_cast<std::size_t>(name_len)));
      e.crc = static_cast<std::uint32_t>(u(at + 16, 4));
      std::uint64_t csize = u(at + 20, 4), usize = u(at + 24, 4), local = u(at + 42, 4);
      // ZIP64 extended information: the 8-byte values of the fields that hold 0xffffffff, in this order.
      std::uint64_t x = at + central_header_size + name_len;
      const std::uint64_t x_end = x + extra_len;
      while (x + 4 <= x_end) {
        const std::uint64_t id = u(x, 2), len = u(x + 2, 2);
        if (x + 4 + len > x_end) fail("entry '" + e.name + "' has a malformed extra field");
        if (id == 1) {
          std::uint64_t p = x + 4;
          auto take = [&](std::uint64_t& field) {
            if (field != 0xffffffff) return;
            if (p + 8 > x + 4 + len) fail("entry '" + e.name + "' has a short ZIP64 field");
            field = u(p, 8);
            p += 8;
          };
          take(usize);
          take(csize);
          take(local);
        }
        x += 4 + len;
      }
      if (flags & 1) fail("entry '" + e.name + "' is encrypted");
      if (method != 0 || csize != usize)
        fail("entry '" + e.name + "' is compressed (method " + std::to_string(method) +
             "); torch.save stores its entries uncompressed, and only such archives are read");
      need(local, local_header_size, "a local header");
      if (u(local, 4) != local_signature) fail("bad local header of entry '" + e.name + "'");
      const std::uint64_t data_at = local + local_header_size + u(local + 26, 2) + u(local + 28, 2);
      need(data_at, usize, ("the data of entry '" + e.name + "'").c_str());
      e.offset = data_at;
      e.size = usize;
      entries_.push_back(std::move(e));
      at += central_header_size + name_len + extra_len + comment_len;
    }
  }

  std::string_view data_;
  std::string source_;
  std::vector<ZipEntry> entries_;
};

/// Builds an uncompressed ZIP archive in memory the way PyTorch's writer lays it out: each entry's data starts at a
/// multiple of 64 bytes (padding in the local header's extra field), fixed timestamps, so the same entries give the
/// same bytes. Archives over 4 GiB (ZIP64) are refused.
class ZipWriter {
 public:
  void add(std::string_view name, std::string_view bytes) {
    using namespace zip_detail;
    if (name.empty() || name.size() > 0xffff) throw value_error("zip: bad entry name length");
    Central c{std::string(name), crc32(bytes), bytes.size(), out_.size()};
    const std::size_t header_end = out_.size() + local_header_size + name.size() + 4;
    const std::size_t pad = (64 - header_end % 64) % 64;
    put(out_, local_signature, 4);
    put(out_, 20, 2);  // version needed: 2.0
    put(out_, 0, 2);   // flags
    put(out_, 0, 2);   // method: stored
    put(out_, 0, 2);   // time 00:00
    put(out_, 33, 2);  // date 1980-01-01
    put(out_, c.crc, 4);
    put(out_, bytes.size(), 4);
    put(out_, bytes.size(), 4);
    put(out_, name.size(), 2);
    put(out_, 4 + pad, 2);
    out_.append(name);
    put(out_, 0x4246, 2);  // "FB": the padding field PyTorch's writer uses
    put(out_, pad, 2);
    out_.append(pad, 'Z');
    out_.append(bytes);
    check_size();
    central_.push_back(std::move(c));
  }

  /// The archive; the writer is empty afterwards.
  [[nodiscard]] std::string finish() {
    using namespace zip_detail;
    const std::size_t cd_offset = out_.size();
    for (const auto& c : central_) {
      put(out_, central_signature, 4);
      put(out_, 20, 2);  // version made by
      put(out_, 20, 2);  // version needed
      put(out_, 0, 2);
      put(out_, 0, 2);
      put(out_, 0, 2);
      put(out_, 33, 2);
      put(out_, c.crc, 4);
      put(out_, c.size, 4);
      put(out_, c.size, 4);
      put(out_, c.name.size(), 2);
      put(out_, 0, 2);  // extra
      put(out_, 0, 2);  // comment
      put(out_, 0, 2);  // disk
      put(out_, 0, 2);  // internal attributes
      put(out_, 0, 4);  // external attributes
      put(out_, c.local, 4);
      out_.append(c.name);
    }
    const std::size_t cd_size = out_.size() - cd_offset;
    if (central_.size() > 0xfffe) throw value_error("zip: more than 65534 entries");
    put(out_, end_signature, 4);
    put(out_, 0, 2);
    put(out_, 0, 2);
    put(out_, central_.size(), 2);
    put(out_, central_.size(), 2);
    put(out_, cd_size, 4);
    put(out_, cd_offset, 4);
    put(out_, 0, 2);
    check_size();
    central_.clear();
    return std::move(out_);
  }

 private:
  struct Central {
    std::string name;
    std::uint32_t crc;
    std::size_t size, local;
  };
  void check_size() const {
    if (out_.size() >= 0xffffffffULL) throw value_error("zip: archives of 4 GiB or more are not written");
  }
  std::string out_;
  std::vector<Central> central_;
};

}  // namespace freemo::io
