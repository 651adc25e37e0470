// NumPy .npy files to and from xtensor containers, with every header field and byte count checked: a truncated,
// corrupt or foreign file is a freemo::format_error naming the file and the reason, never a crash or silent garbage
// (xtensor's own xt::load_npy accepts a truncated data section). Writing is atomic (temporary file, then rename).
//
// Reads format versions 1.0, 2.0 and 3.0; little- and big-endian float32/float64, signed and unsigned integers of
// 1-8 bytes and bool, in C or Fortran order, converted to the requested scalar type in C (row-major) order.
// Writes version 1.0, C order, little-endian float32 (T = float) or float64 (T = double).
#pragma once

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>
#include <xtensor/xmanipulation.hpp>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/io/atomic_file.hpp"

namespace freemo::io {

namespace detail {

struct NpyHeader {
  char kind = 0;           // 'f', 'i', 'u', 'b'
  std::size_t item = 0;    // bytes per element
  bool big_endian = false;
  bool fortran_order = false;
  Shape shape;
  std::size_t data_offset = 0;
};

[[noreturn]] inline void npy_fail(const std::filesystem::path& path, const std::string& why) {
  throw format_error(path.string() + ": not a valid .npy file: " + why);
}

inline std::size_t skip_space(std::string_view s, std::size_t i) {
  while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\n')) ++i;
  return i;
}

/// Value text of `'key': value` in the header dictionary (quoted strings without quotes, tuples with parentheses).
inline std::string header_value(const std::filesystem::path& path, std::string_view dict, std::string_view key) {
  // Built by appends: `"'" + std::string(key)` trips GCC 12's false -Wrestrict (bug 105651) when inlined.
  std::string quoted1(1, '\''), quoted2(1, '"');
  quoted1.append(key).push_back('\'');
  quoted2.append(key).push_back('"');
  std::size_t k = dict.find(quoted1);
  if (k == std::string_view::npos) k = dict.find(quoted2);
  if (k == std::string_view::npos) npy_fail(path, "header has no '" + std::string(key) + "'");
  std::size_t i = skip_space(dict, k + quoted1.size());
  if (i >= dict.size() || dict[i] != ':') npy_fail(path, "malformed header near '" + std::string(key) + "'");
  i = skip_space(dict, i + 1);
  if (i >= dict.size()) npy_fail(path, "header ends after '" + std::string(key) + "'");
  if (dict[i] == '\'' || dict[i] == '"') {
    const std::size_t end = dict.find(dict[i], i + 1);
    if (end == std::string_view::npos) npy_fail(path, "unterminated string in header");
    return std::string(dict.substr(i + 1, end - i - 1));
  }
  if (dict[i] == '(') {
    const std::size_t end = dict.find(')', i);
    if (end == std::string_view::npos) npy_fail(path, "unterminated shape tuple in header");
    return std::string(dict.substr(i, end - i + 1));
  }
  std::size_t end = i;
  while (end < dict.size() && dict[end] != ',' && dict[end] != '}') ++end;
  std::string v(dict.substr(i, end - i));
  while (!v.empty() && v.back() == ' ') v.pop_back();
  return v;
}

inline NpyHeader parse_npy_header(const std::filesystem::path& path, std::string_view bytes) {
  static constexpr char magic[] = "\x93NUMPY";
  if (bytes.size() < 10 || bytes.substr(0, 6) != std::string_view(magic, 6)) npy_fail(path, "no NUMPY magic bytes");
  const auto major = static_cast<unsigned char>(bytes[6]);
  std::size_t header_len = 0, start = 0;
  if (major == 1) {
    header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<std::size_t>(static_cast<unsigned char>(bytes[9])) << 8);
    start = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) npy_fail(path, "truncated header");
    for (int b = 0; b < 4; ++b) header_len |= static_cast<std::size_t>(static_cast<unsigned char>(bytes[8 + b])) << (8 * b);
    start = 12;
  } else {
    npy_fail(path, "unsupported format version " + std::to_string(major));
  }
  if (header_len > bytes.size() - start) npy_fail(path, "truncated header");
  const std::string_view dict = bytes.substr(start, header_len);
  NpyHeader h;
  h.data_offset = start + header_len;

  const std::string descr = header_value(path, dict, "descr");
  if (descr.size() < 3) npy_fail(path, "unsupported dtype '" + descr + "'");
  const char order = descr[0];
  if (order != '<' && order != '>' && order != '|' && order != '=') npy_fail(path, "unsupported dtype '" + descr + "'");
  h.big_endian = order == '>';
  h.kind = descr[1];
  std::size_t item = 0;
  for (std::size_t i = 2; i < descr.size(); ++i) {
    if (descr[i] < '0' || descr[i] > '9') npy_fail(path, "unsupported dtype '" + descr + "'");
    item = item * 10 + static_cast<std::size_t>(descr[i] - '0');
  }
  h.item = item;
  const bool ok_kind = (h.kind == 'f' && (item == 4 || item == 8)) ||
                       ((h.kind == 'i' || h.kind == 'u') && (item == 1 || item == 2 || item == 4 || item == 8)) ||
                       (h.kind == 'b' && item == 1);
  if (!ok_kind) npy_fail(path, "unsupported dtype '" + descr + "' (floats, integers and bool are read)");

  const std::string fo = header_value(path, dict, "fortran_order");
  if (fo == "True")
    h.fortran_order = true;
  else if (fo != "False")
    npy_fail(path, "fortran_order is '" + fo + "'");

  const std::string shape = header_value(path, dict, "shape");
  std::size_t i = 1;
  while (i < shape.size()) {
    i = skip_space(shape, i);
    if (i >= shape.size() || shape[i] == ')') break;
    std::size_t d = 0;
    bool digits = false;
    while (i < shape.size() && shape[i] >= '0' && shape[i] <= '9') {
      if (d > (std::numeric_limits<std::size_t>::max() - 9) / 10) npy_fail(path, "dimension too large");
      d = d * 10 + static_cast<std::size_t>(shape[i] - '0');
      digits = true;
      ++i;
    }
    if (!digits) npy_fail(path, "malformed shape " + shape);
    h.shape.push_back(d);
    i = skip_space(shape, i);
    if (i < shape.size() && shape[i] == ',') ++i;
  }
  return h;
}

template <class T, class S>
void convert_elements(const char* src, std::size_t n, bool swap, T* out) {
  for (std::size_t k = 0; k < n; ++k) {
    unsigned char buf[sizeof(S)];
    std::memcpy(buf, src + k * sizeof(S), sizeof(S));
    if (swap) std::reverse(buf, buf + sizeof(S));
    S v;
    std::memcpy(&v, buf, sizeof(S));
    out[k] = static_cast<T>(v);
  }
}

}  // namespace detail

/// Parses .npy bytes (named `path` in messages) into a row-major tensor of T.
template <class T>
Tensor<T> parse_npy(std::string_view bytes, const std::filesystem::path& path = "<memory>") {
  const detail::NpyHeader h = detail::parse_npy_header(path, bytes);
  // The product of the non-zero dimensions is bounded too, even when another dimension is 0 (no data): the tensor's
  // strides are those products, in signed integers.
  std::size_t n = 1, nonzero_bytes = h.item;
  for (auto d : h.shape) {
    if (d != 0 && nonzero_bytes > static_cast<std::size_t>(std::numeric_limits<std::ptrdiff_t>::max()) / d)
      detail::npy_fail(path, "shape " + shape_string(h.shape) + " is too large");
    if (d != 0) nonzero_bytes *= d;
    n *= d;
  }
  const std::size_t need = n * h.item, have = bytes.size() - h.data_offset;
  if (have < need)
    detail::npy_fail(path, "truncated: shape " + shape_string(h.shape) + " needs " + std::to_string(need) +
                               " data bytes, the file has " + std::to_string(have));
  if (have > need)
    detail::npy_fail(path, std::to_string(have - need) + " bytes after the data of shape " + shape_string(h.shape));

  Tensor<T> flat = Tensor<T>::from_shape(h.fortran_order ? Shape(h.shape.rbegin(), h.shape.rend()) : h.shape);
  const char* src = bytes.data() + h.data_offset;
  const bool swap = h.big_endian != (std::endian::native == std::endian::big);
  T* out = flat.data();
  switch (h.kind) {
    case 'f':
      if (h.item == 4) detail::convert_elements<T, float>(src, n, swap, out);
      else detail::convert_elements<T, double>(src, n, swap, out);
      break;
    case 'i':
      if (h.item == 1) detail::convert_elements<T, std::int8_t>(src, n, swap, out);
      else if (h.item == 2) detail::convert_elements<T, std::int16_t>(src, n, swap, out);
      else if (h.item == 4) detail::convert_elements<T, std::int32_t>(src, n, swap, out);
      else detail::convert_elements<T, std::int64_t>(src, n, swap, out);
      break;
    case 'u':
      if (h.item == 1) detail::convert_elements<T, std::uint8_t>(src, n, swap, out);
      else if (h.item == 2) detail::convert_elements<T, std::uint16_t>(src, n, swap, out);
      else if (h.item == 4) detail::convert_elements<T, std::uint32_t>(src, n, swap, out);
      else detail::convert_elements<T, std::uint64_t>(src, n, swap, out);
      break;
    default:  // 'b'
      for (std::size_t k = 0; k < n; ++k) out[k] = src[k] ? T(1) : T(0);
  }
  if (!h.fortran_order) return flat;
  // Fortran order: the data is the C-order array of the reversed shape; transposing it restores the axes.
  Tensor<T> c = xt::transpose(flat);
  return c;
}

/// Reads a .npy file into a row-major tensor of T (converting the stored dtype).
template <class T>
Tensor<T> load_npy(const std::filesystem::path& path) {
  return parse_npy<T>(read_file(path), path);
}

/// The .npy bytes of a tensor (version 1.0, C order, little-endian float32 or float64).
template <class T>
std::string npy_bytes(const Tensor<T>& t) {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "npy_bytes writes float32 or float64");
  std::string shape = "(";  // Python tuple syntax: (), (n,), (a, b, c)
  for (std::size_t i = 0; i < t.dimension(); ++i) shape += (i ? ", " : "") + std::to_string(t.shape()[i]);
  shape += t.dimension() == 1 ? ",)" : ")";
  std::string dict = std::string("{'descr': '<f") + (sizeof(T) == 4 ? "4" : "8") +
                     "', 'fortran_order': False, 'shape': " + shape + ", }";
  // The header is padded with spaces and ends with a newline so the data starts on a 64-byte boundary.
  const std::size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  out += static_cast<char>(dict.size() & 0xff);
  out += static_cast<char>((dict.size() >> 8) & 0xff);
  out += dict;
  const std::size_t offset = out.size();
  out.resize(offset + t.size() * sizeof(T));
  for (std::size_t k = 0; k < t.size(); ++k) {
    unsigned char buf[sizeof(T)];
    std::memcpy(buf, t.data() + k, sizeof(T));
    if constexpr (std::endian::native == std::endian::big) std::reverse(buf, buf + sizeof(T));
    std::memcpy(out.data() + offset + k * sizeof(T), buf, sizeof(T));
  }
  return out;
}

/// Writes a tensor as .npy, atomically: the file is either the old one or the complete new one.
template <class T>
void save_npy(const std::filesystem::path& path, const Tensor<T>& t) {
  write_file_atomically(path, npy_bytes(t));
}

}  // namespace freemo::io
