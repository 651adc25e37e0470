// Checkpoints: a versioned, checksummed, little-endian binary file of named tensors plus string metadata, and the
// model-level save/load on top of it (the role of torch.save(model.state_dict()) / load_state_dict(strict=True);
// FreeMo saves `ckpt-<epoch>.pth` with the model and optimiser state, official trainer/Trainer.py).
//
// File layout, version 1 (u32/u64 little-endian; str = u32 byte count, then the bytes):
//   8 bytes   magic "\x89FREEMO\n"
//   u32       format version (1)
//   str       model type name (Model<Net>::type_name())
//   u32       metadata entry count, then per entry: str key, str value (keys unique)
//   u32       tensor count, then per tensor:
//               str name (unique, non-empty) | u8 kind (0 parameter, 1 buffer, 2 extra)
//               u8 scalar type (1 float32, 2 float64) | u32 rank (<= 16) | u64 dims[rank]
//               data: product(dims) values, IEEE-754 little-endian
//               u32 CRC-32 of this tensor's bytes from its name's byte count through its data
//   u32       CRC-32 of every byte before it
// load_checkpoint checks every read against the bytes left, every count and size before allocating, the dims
// product for overflow, both checksums and the absence of trailing bytes, and throws freemo::format_error naming the
// file, the tensor when the problem is inside one, and the reason. Model-level load refuses any difference in model
// type, tensor names, kinds, shapes and scalar types, and validates everything before copying anything.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/io/crc32.hpp"
#include "freemo/nn/model.hpp"
#include "freemo/optim/adam.hpp"
#include "freemo/optim/schedule.hpp"
#include "freemo/optim/sgd.hpp"

namespace freemo::io {

inline constexpr std::string_view checkpoint_magic{"\x89" "FREEMO\n", 8};
inline constexpr std::uint32_t checkpoint_version = 1;
inline constexpr std::uint32_t checkpoint_max_rank = 16;

enum class TensorKind : std::uint8_t { parameter = 0, buffer = 1, extra = 2 };
enum class ScalarType : std::uint8_t { float32 = 1, float64 = 2 };

inline const char* kind_name(TensorKind k) {
  switch (k) {
    case TensorKind::parameter: return "parameter";
    case TensorKind::buffer: return "buffer";
    case TensorKind::extra: return "extra";
  }
  return "unknown";
}
inline const char* scalar_type_name(ScalarType s) {
  switch (s) {
    case ScalarType::float32: return "float32";
    case ScalarType::float64: return "float64";
  }
  return "unknown";
}
inline std::size_t scalar_size(ScalarType s) { return s == ScalarType::float64 ? 8 : 4; }

template <class T>
constexpr ScalarType scalar_type_of() {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, double>, "checkpoints store float or double");
  return std::is_same_v<T, float> ? ScalarType::float32 : ScalarType::float64;
}

namespace detail {
static_assert(std::numeric_limits<float>::is_iec559 && std::numeric_limits<double>::is_iec559,
              "checkpoints need IEEE-754 float and double");

/// Little-endian bytes of `n` values (a plain copy on little-endian machines).
template <class T>
void encode_values(const T* values, std::size_t n, unsigned char* out) {
  if constexpr (std::endian::native == std::endian::little) {
    if (n) std::memcpy(out, values, n * sizeof(T));
  } else {
    using U = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
    for (std::size_t i = 0; i < n; ++i) {
      U u = std::bit_cast<U>(values[i]);
      for (std::size_t b = 0; b < sizeof(T); ++b, u >>= 8) out[i * sizeof(T) + b] = static_cast<unsigned char>(u);
    }
  }
}
template <class T>
void decode_values(const unsigned char* in, std::size_t n, T* values) {
  if constexpr (std::endian::native == std::endian::little) {
    if (n) std::memcpy(values, in, n * sizeof(T));
  } else {
    using U = std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>;
    for (std::size_t i = 0; i < n; ++i) {
      U u = 0;
      for (std::size_t b = sizeof(T); b-- > 0;) u = (u << 8) | in[i * sizeof(T) + b];
      values[i] = std::bit_cast<T>(u);
    }
  }
}
}  // namespace detail

/// One named tensor of a checkpoint; `bytes` holds its values in the file's little-endian encoding.
struct StoredTensor {
  std::string name;
  TensorKind kind = TensorKind::extra;
  ScalarType scalar = ScalarType::float32;
  Shape shape;
  std::vector<unsigned char> bytes;

  [[nodiscard]] std::size_t size() const { return element_count(shape); }

  template <class T>
  static StoredTensor from(std::string name, TensorKind kind, Shape shape, std::span<const T> values) {
    if (element_count(shape) != values.size())
      throw shape_error("StoredTensor '" + name + "': shape " + shape_string(shape) + " holds " +
                        std::to_string(element_count(shape)) + " values, " + std::to_string(values.size()) +
                        " given");
    StoredTensor t{std::move(name), kind, scalar_type_of<T>(), std::move(shape), {}};
    t.bytes.resize(values.size() * sizeof(T));
    detail::encode_values(values.data(), values.size(), t.bytes.data());
    return t;
  }
  /// A float64 tensor of shape (1,) holding one number (steps, learning rates).
  static StoredTensor scalar_value(std::string name, double value) {
    return from(std::move(name), TensorKind::extra, Shape{1}, std::span<const double>(&value, 1));
  }

  /// Decodes into `out`, which must have exactly size() elements of this tensor's scalar type.
  template <class T>
  void copy_to(std::span<T> out) const {
    if (scalar_type_of<T>() != scalar)
      throw value_error("tensor '" + name + "' holds " + scalar_type_name(scalar) + " values, " +
                        scalar_type_name(scalar_type_of<T>()) + " requested");
    if (out.size() != size() || bytes.size() != size() * sizeof(T))
      throw shape_error("tensor '" + name + "' of shape " + shape_string(shape) + " copied into " +
                        std::to_string(out.size()) + " values");
    detail::decode_values(bytes.data(), out.size(), out.data());
  }
  template <class T>
  [[nodiscard]] std::vector<T> values() const {
    std::vector<T> v(size());
    copy_to(std::span<T>(v));
    return v;
  }
};

/// The contents of a checkpoint file.
struct Checkpoint {
  std::string model_type;
  std::map<std::string, std::string> metadata;
  std::vector<StoredTensor> tensors;

  /// The tensor called `name`, or null.
  [[nodiscard]] const StoredTensor* find(std::string_view name) const {
    for (const auto& t : tensors)
      if (t.name == name) return &t;
    return nullptr;
  }
};

namespace detail {
inline void put_u8(std::string& out, std::uint8_t v) { out.push_back(static_cast<char>(v)); }
inline void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i, v >>= 8) out.push_back(static_cast<char>(v & 0xFFu));
}
inline void put_u64(std::string& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i, v >>= 8) out.push_back(static_cast<char>(v & 0xFFu));
}
inline void put_str(std::string& out, std::string_view s, std::string_view what) {
  if (s.size() > std::numeric_limits<std::uint32_t>::max())
    throw value_error("checkpoint: " + std::string(what) + " is longer than 4 GiB");
  put_u32(out, static_cast<std::uint32_t>(s.size()));
  out.append(s);
}
inline std::uint32_t to_u32_count(std::size_t n, const char* what) {
  if (n > std::numeric_limits<std::uint32_t>::max())
    throw value_error(std::string("checkpoint: too many ") + what + " (" + std::to_string(n) + ")");
  return static_cast<std::uint32_t>(n);
}

/// Bounds-checked little-endian reads over the file's bytes, with errors naming the file and the current place.
class Reader {
 public:
  Reader(std::string_view data, std::string_view source) : data_(data), source_(source) {}

  [[noreturn]] void fail(const std::string& reason) const {
    throw format_error("checkpoint '" + std::string(source_) + "': " + reason);
  }
  void set_place(std::string place) { place_ = std::move(place); }
  [[nodiscard]] std::size_t pos() const { return pos_; }
  [[nodiscard]] std::size_t left() const { return data_.size() - pos_; }

  void need(std::size_t n, std::string_view what) const {
    if (left() < n)
      fail("truncated at byte " + std::to_string(data_.size()) + " while reading " + std::string(what) + place_ +
           " (" + std::to_string(n) + " bytes needed at byte " + std::to_string(pos_) + ", " +
           std::to_string(left()) + " left)");
  }
  std::string_view bytes(std::size_t n, std::string_view what) {
    need(n, what);
    const std::string_view s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  std::uint8_t u8(std::string_view what) { return static_cast<std::uint8_t>(bytes(1, what)[0]); }
  std::uint32_t u32(std::string_view what) {
    const std::string_view b = bytes(4, what);
    std::uint32_t v = 0;
    for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[static_cast<std::size_t>(i)]);
    return v;
  }
  std::uint64_t u64(std::string_view what) {
    const std::string_view b = bytes(8, what);
    std::uint64_t v = 0;
    for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(b[static_cast<std::size_t>(i)]);
    return v;
  }
  std::string str(std::string_view what) {
    const std::uint32_t n = u32(std::string("the length of ") + std::string(what));
    if (n > left())
      fail("truncated at byte " + std::to_string(data_.size()) + " while reading " + std::string(what) + place_ +
           " (its length field says " + std::to_string(n) + " bytes from byte " + std::to_string(pos_) + ", " +
           std::to_string(left()) + " left; or that length is corrupt)");
    return std::string(bytes(n, what));
  }
  /// A count of records, each at least `min_record` bytes: larger than the bytes left allow is corruption.
  std::uint32_t count(std::string_view what, std::size_t min_record) {
    const std::uint32_t n = u32(what);
    if (static_cast<std::uint64_t>(n) * min_record > left())
      fail("truncated at byte " + std::to_string(data_.size()) + ", or corrupt: " + std::string(what) + place_ +
           " is " + std::to_string(n) + ", impossible with " + std::to_string(left()) + " bytes left");
    return n;
  }

 private:
  std::string_view data_;
  std::string_view source_;
  std::string place_;
  std::size_t pos_ = 0;
};

inline void validate_for_save(const Checkpoint& ckpt) {
  std::map<std::string_view, int> seen;
  for (const auto& t : ckpt.tensors) {
    if (t.name.empty()) throw value_error("checkpoint: a tensor has an empty name");
    if (seen[t.name]++) throw value_error("checkpoint: two tensors are called '" + t.name + "'");
    if (t.kind != TensorKind::parameter && t.kind != TensorKind::buffer && t.kind != TensorKind::extra)
      throw value_error("checkpoint: tensor '" + t.name + "' has an invalid kind");
    if (t.scalar != ScalarType::float32 && t.scalar != ScalarType::float64)
      throw value_error("checkpoint: tensor '" + t.name + "' has an invalid scalar type");
    if (t.shape.size() > checkpoint_max_rank)
      throw value_error("checkpoint: tensor '" + t.name + "' has rank " + std::to_string(t.shape.size()) +
                        ", more than " + std::to_string(checkpoint_max_rank));
    if (t.bytes.size() != t.size() * scalar_size(t.scalar))
      throw value_error("checkpoint: tensor '" + t.name + "' of shape " + shape_string(t.shape) + " and type " +
                        scalar_type_name(t.scalar) + " holds " + std::to_string(t.bytes.size()) + " bytes");
  }
}
}  // namespace detail

/// The file's bytes for `ckpt` (the layout at the top of this header). Throws value_error for an invalid checkpoint.
inline std::string serialize_checkpoint(const Checkpoint& ckpt) {
  detail::validate_for_save(ckpt);
  std::string out(checkpoint_magic);
  detail::put_u32(out, checkpoint_version);
  detail::put_str(out, ckpt.model_type, "the model type");
  detail::put_u32(out, detail::to_u32_count(ckpt.metadata.size(), "metadata entries"));
  for (const auto& [k, v] : ckpt.metadata) {
    detail::put_str(out, k, "a metadata key");
    detail::put_str(out, v, "metadata value '" + k + "'");
  }
  detail::put_u32(out, detail::to_u32_count(ckpt.tensors.size(), "tensors"));
  for (const auto& t : ckpt.tensors) {
    const std::size_t start = out.size();
    detail::put_str(out, t.name, "a tensor name");
    detail::put_u8(out, static_cast<std::uint8_t>(t.kind));
    detail::put_u8(out, static_cast<std::uint8_t>(t.scalar));
    detail::put_u32(out, static_cast<std::uint32_t>(t.shape.size()));
    for (auto d : t.shape) detail::put_u64(out, d);
    out.append(reinterpret_cast<const char*>(t.bytes.data()), t.bytes.size());
    detail::put_u32(out, crc32(std::string_view(out).substr(start)));
  }
  detail::put_u32(out, crc32(out));
  return out;
}

/// Parses and fully validates a checkpoint's bytes; `source` names it in errors (the file's path).
inline Checkpoint parse_checkpoint(std::string_view data, std::string_view source) {
  detail::Reader r(data, source);
  if (data.size() < checkpoint_magic.size()) {
    if (checkpoint_magic.substr(0, data.size()) == data)
      r.need(checkpoint_magic.size(), "the magic bytes");  // a truncated checkpoint
    r.fail("not a freemo checkpoint (" + std::to_string(data.size()) + " bytes, no magic bytes)");
  }
  if (r.bytes(checkpoint_magic.size(), "the magic bytes") != checkpoint_magic)
    r.fail("not a freemo checkpoint (wrong magic bytes)");
  const std::uint32_t version = r.u32("the format version");
  if (version != checkpoint_version)
    r.fail("unknown format version " + std::to_string(version) + " (this build reads version " +
           std::to_string(checkpoint_version) + ")");

  Checkpoint ckpt;
  ckpt.model_type = r.str("the model type");
  const std::uint32_t n_meta = r.count("the metadata entry count", 8);
  for (std::uint32_t i = 0; i < n_meta; ++i) {
    r.set_place(" of metadata entry " + std::to_string(i));
    std::string key = r.str("the key");
    r.set_place(" of metadata entry '" + key + "'");
    std::string value = r.str("the value");
    if (ckpt.metadata.count(key)) r.fail("duplicate metadata key '" + key + "'");
    ckpt.metadata.emplace(std::move(key), std::move(value));
  }
  r.set_place("");
  const std::uint32_t n_tensors = r.count("the tensor count", 4 + 1 + 1 + 4 + 4);
  ckpt.tensors.reserve(n_tensors);
  std::map<std::string, std::uint32_t, std::less<>> seen;
  for (std::uint32_t i = 0; i < n_tensors; ++i) {
    const std::size_t start = r.pos();
    r.set_place(" of tensor #" + std::to_string(i));
    StoredTensor t;
    t.name = r.str("the name");
    if (t.name.empty()) r.fail("tensor #" + std::to_string(i) + " has an empty name");
    r.set_place(" of tensor '" + t.name + "'");
    if (seen.count(t.name)) r.fail("duplicate tensor '" + t.name + "'");
    seen.emplace(t.name, i);
    const std::uint8_t kind = r.u8("the kind");
    if (kind > 2) r.fail("unknown kind " + std::to_string(kind) + " of tensor '" + t.name + "'");
    t.kind = static_cast<TensorKind>(kind);
    const std::uint8_t scalar = r.u8("the scalar type");
    if (scalar != 1 && scalar != 2) r.fail("unknown scalar type " + std::to_string(scalar) + " of tensor '" + t.name + "'");
    t.scalar = static_cast<ScalarType>(scalar);
    const std::uint32_t rank = r.u32("the rank");
    if (rank > checkpoint_max_rank)
      r.fail("tensor '" + t.name + "' has rank " + std::to_string(rank) + ", more than " +
             std::to_string(checkpoint_max_rank) + " (corrupt file)");
    std::uint64_t bytes = scalar_size(t.scalar);
    bool overflow = false;
    for (std::uint32_t d = 0; d < rank; ++d) {
      const std::uint64_t dim = r.u64("the dimensions");
      if (dim != 0 && bytes > std::numeric_limits<std::uint64_t>::max() / dim) overflow = true;
      if (!overflow) bytes *= dim;
      if (dim > std::numeric_limits<std::size_t>::max()) overflow = true;
      t.shape.push_back(static_cast<std::size_t>(dim));
    }
    if (overflow) r.fail("tensor '" + t.name + "' has dimensions " + shape_string(t.shape) + " whose size overflows");
    if (bytes > r.left())
      r.fail("truncated at byte " + std::to_string(data.size()) + " while reading the data of tensor '" + t.name +
             "' (shape " + shape_string(t.shape) + " needs " + std::to_string(bytes) + " bytes, " +
             std::to_string(r.left()) + " left; or the shape is corrupt)");
    const std::string_view values = r.bytes(static_cast<std::size_t>(bytes), "the data");
    t.bytes.assign(values.begin(), values.end());
    const std::uint32_t computed = crc32(data.substr(start, r.pos() - start));
    const std::uint32_t stored = r.u32("the checksum");
    if (stored != computed) r.fail("checksum mismatch in tensor '" + t.name + "' (the file is corrupt)");
    ckpt.tensors.push_back(std::move(t));
  }
  r.set_place("");
  const std::size_t body = r.pos();
  const std::uint32_t stored = r.u32("the file checksum");
  if (stored != crc32(data.substr(0, body))) r.fail("checksum mismatch of the whole file (the file is corrupt)");
  if (r.left() != 0)
    r.fail(std::to_string(r.left()) + " unexpected bytes after the end of the checkpoint at byte " +
           std::to_string(r.pos()));
  return ckpt;
}

/// Writes `ckpt` to `path` atomically (the old file stays intact when anything fails).
inline void save_checkpoint(const std::filesystem::path& path, const Checkpoint& ckpt) {
  write_file_atomically(path, serialize_checkpoint(ckpt));
}

/// Reads and validates the checkpoint at `path` (io_error when unreadable, format_error when not valid).
inline Checkpoint load_checkpoint(const std::filesystem::path& path) {
  return parse_checkpoint(read_file(path), path.string());
}

// ---- model level ---------------------------------------------------------------------------------------------------

/// A model's parameters (kind parameter) and buffers (kind buffer), by their state_dict names, as a Checkpoint: any
/// ParameterStore (an nn::Model, a model::Parameters of a whole FreeMo).
/// `extra` tensors (optimiser state, ...) must have kind extra and names of their own.
template <class Net>
Checkpoint make_checkpoint(const nn::ParameterStore<Net>& model, std::map<std::string, std::string> metadata = {},
                           std::vector<StoredTensor> extra = {}) {
  using T = typename nn::ParameterStore<Net>::scalar_type;
  Checkpoint ckpt{nn::ParameterStore<Net>::type_name(), std::move(metadata), {}};
  const auto& table = model.table();
  ckpt.tensors.reserve(table.parameters.size() + table.buffers.size() + extra.size());
  for (const auto& info : table.parameters)
    ckpt.tensors.push_back(StoredTensor::from(info.name, TensorKind::parameter, info.shape,
                                              std::span<const T>(model.parameters()).subspan(info.offset, info.size())));
  for (const auto& info : table.buffers)
    ckpt.tensors.push_back(StoredTensor::from(info.name, TensorKind::buffer, info.shape,
                                              std::span<const T>(model.buffers()).subspan(info.offset, info.size())));
  for (auto& t : extra) {
    if (t.kind != TensorKind::extra)
      throw value_error("checkpoint: extra tensor '" + t.name + "' must have kind extra, not " + kind_name(t.kind));
    ckpt.tensors.push_back(std::move(t));
  }
  return ckpt;
}

/// Saves `model` (and `metadata`, `extra` tensors) to `path` atomically.
template <class Net>
void save(const nn::ParameterStore<Net>& model, const std::filesystem::path& path,
          std::map<std::string, std::string> metadata = {}, std::vector<StoredTensor> extra = {}) {
  save_checkpoint(path, make_checkpoint(model, std::move(metadata), std::move(extra)));
}

/// Copies a checkpoint's parameters and buffers into `model` after checking that they match it exactly: the same
/// model type, every parameter and buffer present with the same kind, shape and scalar type, nothing unknown (extra
/// tensors are ignored). On any mismatch it throws format_error listing the problems and leaves `model` unchanged.
template <class Net>
void load_into(nn::ParameterStore<Net>& model, const Checkpoint& ckpt, std::string_view source = "(in memory)") {
  using T = typename nn::ParameterStore<Net>::scalar_type;
  const std::string where = "checkpoint '" + std::string(source) + "'";
  const std::string type = nn::ParameterStore<Net>::type_name();
  if (ckpt.model_type != type)
    throw format_error(where + " holds a model of type '" + ckpt.model_type + "', this model is '" + type + "'");

  std::map<std::string_view, const StoredTensor*> stored;
  for (const auto& t : ckpt.tensors)
    if (t.kind != TensorKind::extra) stored.emplace(t.name, &t);
  std::vector<std::string> problems;
  std::vector<std::pair<const StoredTensor*, std::span<T>>> copies;
  auto match = [&](const nn::TensorInfo& info, TensorKind kind, std::span<T> memory) {
    const auto it = stored.find(info.name);
    if (it == stored.end()) {
      problems.push_back(std::string(kind_name(kind)) + " '" + info.name + "' of shape " + shape_string(info.shape) +
                         " is missing");
      return;
    }
    const StoredTensor& t = *it->second;
    stored.erase(it);
    if (t.kind != kind)
      problems.push_back("'" + info.name + "' is a " + kind_name(t.kind) + " in the file, a " + kind_name(kind) +
                         " in the model");
    else if (t.scalar != scalar_type_of<T>())
      problems.push_back(std::string(kind_name(kind)) + " '" + info.name + "' is " + scalar_type_name(t.scalar) +
                         " in the file, " + scalar_type_name(scalar_type_of<T>()) + " in the model");
    else if (t.shape != info.shape)
      problems.push_back(std::string(kind_name(kind)) + " '" + info.name + "' has shape " + shape_string(t.shape) +
                         " in the file, " + shape_string(info.shape) + " in the model");
    else
      copies.emplace_back(&t, memory.subspan(info.offset, info.size()));
  };
  for (const auto& info : model.table().parameters) match(info, TensorKind::parameter, model.parameters());
  for (const auto& info : model.table().buffers) match(info, TensorKind::buffer, model.buffers());
  for (const auto& [name, t] : stored)
    problems.push_back("unexpected " + std::string(kind_name(t->kind)) + " '" + std::string(name) + "' of shape " +
                       shape_string(t->shape) + " (not in " + type + ")");
  if (!problems.empty()) {
    std::string msg = where + " does not fit " + type + ": ";
    for (std::size_t i = 0; i < problems.size(); ++i) msg += (i ? "; " : "") + problems[i];
    throw format_error(msg);
  }
  // The values, staged first: a NaN or an infinity (valid checksums do not exclude them) would make every output NaN.
  std::vector<std::vector<T>> staged(copies.size());
  for (std::size_t c = 0; c < copies.size(); ++c) {
    staged[c].resize(copies[c].second.size());
    copies[c].first->copy_to(std::span<T>(staged[c]));
    for (std::size_t i = 0; i < staged[c].size(); ++i)
      if (!std::isfinite(static_cast<double>(staged[c][i])))
        throw format_error(where + ": " + kind_name(copies[c].first->kind) + " '" + copies[c].first->name +
                           "' holds a non-finite value (" + std::to_string(static_cast<double>(staged[c][i])) +
                           ") at index " + std::to_string(i));
  }
  for (std::size_t c = 0; c < copies.size(); ++c)
    std::copy(staged[c].begin(), staged[c].end(), copies[c].second.begin());
}

/// Loads the model saved at `path` into `model` (see load_into) and returns the whole checkpoint, so its metadata
/// and extra tensors (optimiser state) can be used too.
template <class Net>
Checkpoint load(nn::ParameterStore<Net>& model, const std::filesystem::path& path) {
  Checkpoint ckpt = load_checkpoint(path);
  load_into(model, ckpt, path.string());
  return ckpt;
}

// ---- optimiser and scheduler state as extra tensors ---------------------------------------------------------------

namespace detail {
inline const StoredTensor& require_extra(const Checkpoint& ckpt, const std::string& name, std::string_view who) {
  const StoredTensor* t = ckpt.find(name);
  if (!t) throw format_error(std::string(who) + ": the checkpoint has no tensor '" + name + "'");
  if (t->kind != TensorKind::extra)
    throw format_error(std::string(who) + ": tensor '" + name + "' is a " + kind_name(t->kind) + ", not extra");
  if (t->shape.size() != 1)
    throw format_error(std::string(who) + ": tensor '" + name + "' has shape " + shape_string(t->shape) +
                       ", expected a vector");
  return *t;
}
inline double read_number(const Checkpoint& ckpt, const std::string& name, std::string_view who) {
  const StoredTensor& t = require_extra(ckpt, name, who);
  if (t.scalar != ScalarType::float64 || t.size() != 1)
    throw format_error(std::string(who) + ": tensor '" + name + "' must be one float64 value, it is " +
                       scalar_type_name(t.scalar) + " of shape " + shape_string(t.shape));
  return t.values<double>()[0];
}
template <class T>
std::vector<T> read_state(const Checkpoint& ckpt, const std::string& name, std::string_view who) {
  const StoredTensor& t = require_extra(ckpt, name, who);
  if (t.scalar != scalar_type_of<T>())
    throw format_error(std::string(who) + ": tensor '" + name + "' is " + scalar_type_name(t.scalar) +
                       ", the optimiser is " + scalar_type_name(scalar_type_of<T>()));
  return t.values<T>();
}
inline std::uint64_t read_count(const Checkpoint& ckpt, const std::string& name, std::string_view who) {
  const double v = read_number(ckpt, name, who);
  if (!(v >= 0.0 && v <= 9007199254740992.0) || v != static_cast<double>(static_cast<std::uint64_t>(v)))
    throw format_error(std::string(who) + ": tensor '" + name + "' holds " + std::to_string(v) +
                       ", not a step count");
  return static_cast<std::uint64_t>(v);
}
template <class T>
StoredTensor state_tensor(std::string name, std::span<const T> values) {
  return StoredTensor::from(std::move(name), TensorKind::extra, Shape{values.size()}, values);
}
}  // namespace detail

// The building blocks of an optimiser's saved state, for optimiser policies of one's own (optim/policy.hpp):
// state_tensor(name, values) makes a float vector, StoredTensor::scalar_value one number; read_state, read_number
// and read_count read them back, with a format_error naming `who` when the tensor is missing or of another kind.
using detail::read_count;
using detail::read_number;
using detail::read_state;
using detail::state_tensor;

/// Adam's state as extra tensors `<prefix>step`, `lr`, `exp_avg`, `exp_avg_sq` (and `max_exp_avg_sq` with amsgrad).
/// The hyper-parameters other than lr come from the optimiser the state is restored into.
template <class T>
std::vector<StoredTensor> optimizer_state(const optim::Adam<T>& adam, const std::string& prefix = "optim.") {
  std::vector<StoredTensor> out;
  out.push_back(StoredTensor::scalar_value(prefix + "step", static_cast<double>(adam.step_count())));
  out.push_back(StoredTensor::scalar_value(prefix + "lr", adam.lr()));
  out.push_back(detail::state_tensor(prefix + "exp_avg", adam.exp_avg()));
  out.push_back(detail::state_tensor(prefix + "exp_avg_sq", adam.exp_avg_sq()));
  if (adam.options().amsgrad) out.push_back(detail::state_tensor(prefix + "max_exp_avg_sq", adam.max_exp_avg_sq()));
  return out;
}

/// Restores what optimizer_state saved; validates everything first (format_error) and leaves `adam` unchanged then.
template <class T>
void restore_optimizer_state(optim::Adam<T>& adam, const Checkpoint& ckpt, const std::string& prefix = "optim.") {
  const char* who = "restoring Adam state";
  const std::uint64_t step = detail::read_count(ckpt, prefix + "step", who);
  const double lr = detail::read_number(ckpt, prefix + "lr", who);
  auto m = detail::read_state<T>(ckpt, prefix + "exp_avg", who);
  auto v = detail::read_state<T>(ckpt, prefix + "exp_avg_sq", who);
  std::vector<T> vmax;
  const bool has_max = ckpt.find(prefix + "max_exp_avg_sq") != nullptr;
  if (has_max != adam.options().amsgrad)
    throw format_error(std::string(who) + ": the checkpoint was saved with amsgrad " + (has_max ? "on" : "off") +
                       ", this optimiser has it " + (adam.options().amsgrad ? "on" : "off"));
  if (has_max) vmax = detail::read_state<T>(ckpt, prefix + "max_exp_avg_sq", who);
  if (!(lr >= 0.0)) throw format_error(std::string(who) + ": invalid learning rate " + std::to_string(lr));
  if (v.size() != m.size() || (has_max && vmax.size() != m.size()) || (step == 0 && !m.empty()))
    throw format_error(std::string(who) + ": inconsistent state sizes (exp_avg " + std::to_string(m.size()) +
                       ", exp_avg_sq " + std::to_string(v.size()) + ", step " + std::to_string(step) + ")");
  adam.set_state(step, std::move(m), std::move(v), std::move(vmax));
  adam.set_lr(lr);
}

/// SGD's state as extra tensors `<prefix>lr` and, once it exists, `<prefix>momentum_buffer`.
template <class T>
std::vector<StoredTensor> optimizer_state(const optim::SGD<T>& sgd, const std::string& prefix = "optim.") {
  std::vector<StoredTensor> out;
  out.push_back(StoredTensor::scalar_value(prefix + "lr", sgd.lr()));
  if (sgd.has_momentum_buffer()) out.push_back(detail::state_tensor(prefix + "momentum_buffer", sgd.momentum_buffer()));
  return out;
}

template <class T>
void restore_optimizer_state(optim::SGD<T>& sgd, const Checkpoint& ckpt, const std::string& prefix = "optim.") {
  const char* who = "restoring SGD state";
  const double lr = detail::read_number(ckpt, prefix + "lr", who);
  if (!(lr >= 0.0)) throw format_error(std::string(who) + ": invalid learning rate " + std::to_string(lr));
  std::vector<T> buf;
  if (ckpt.find(prefix + "momentum_buffer")) buf = detail::read_state<T>(ckpt, prefix + "momentum_buffer", who);
  sgd.set_momentum_buffer(std::move(buf));
  sgd.set_lr(lr);
}

/// StepLR's position as extra tensors `<prefix>last_epoch` and `<prefix>lr`.
inline std::vector<StoredTensor> scheduler_state(const optim::StepLR& s, const std::string& prefix = "sched.") {
  return {StoredTensor::scalar_value(prefix + "last_epoch", static_cast<double>(s.last_epoch())),
          StoredTensor::scalar_value(prefix + "lr", s.lr())};
}
inline void restore_scheduler_state(optim::StepLR& s, const Checkpoint& ckpt, const std::string& prefix = "sched.") {
  const char* who = "restoring StepLR state";
  const std::uint64_t epoch = detail::read_count(ckpt, prefix + "last_epoch", who);
  const double lr = detail::read_number(ckpt, prefix + "lr", who);
  s.restore(static_cast<std::int64_t>(epoch), lr);
}

}  // namespace freemo::io
