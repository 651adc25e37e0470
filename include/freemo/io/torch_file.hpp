// PyTorch checkpoint files (torch.save, torch/serialization.py) without Python: the ZIP format of PyTorch 1.6 and
// later (`<name>/data.pkl` + one record per storage) and the legacy format before it (a magic-number pickle, the
// protocol version, the system info, the object's pickle, the list of storage keys, then each storage as its element
// count and its bytes). Reads a state dict, bare or under a key of a training checkpoint (the official FreeMo trainer
// saves {'generator': state_dict, 'generator_optim': ..., 'epoch': ..., 'global_steps': ...}, src/nets/base.py), and
// writes a state dict in the ZIP format that torch.load reads.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/core/tensor.hpp"
#include "freemo/io/atomic_file.hpp"
#include "freemo/io/torch_pickle.hpp"
#include "freemo/io/zip.hpp"

namespace freemo::io {

/// Element types of torch storages the reader decodes.
enum class TorchDtype { float32, float64, float16, bfloat16, int64, int32, int16, int8, uint8, boolean };

inline const char* torch_dtype_name(TorchDtype d) {
  constexpr const char* names[] = {"float32", "float64", "float16", "bfloat16", "int64",
                                   "int32",   "int16",   "int8",    "uint8",    "bool"};
  return names[static_cast<int>(d)];
}
inline std::size_t torch_dtype_size(TorchDtype d) {
  constexpr std::size_t sizes[] = {4, 8, 2, 2, 8, 4, 2, 1, 1, 1};
  return sizes[static_cast<int>(d)];
}

namespace torch_detail {

inline std::optional<TorchDtype> dtype_of_storage(std::string_view type) {
  static const std::pair<std::string_view, TorchDtype> table[] = {
      {"FloatStorage", TorchDtype::float32}, {"DoubleStorage", TorchDtype::float64},
      {"HalfStorage", TorchDtype::float16},  {"BFloat16Storage", TorchDtype::bfloat16},
      {"LongStorage", TorchDtype::int64},    {"IntStorage", TorchDtype::int32},
      {"ShortStorage", TorchDtype::int16},   {"CharStorage", TorchDtype::int8},
      {"ByteStorage", TorchDtype::uint8},    {"BoolStorage", TorchDtype::boolean}};
  for (const auto& [name, d] : table)
    if (name == type) return d;
  return std::nullopt;
}

inline const char* storage_type_of(TorchDtype d) {
  constexpr const char* names[] = {"FloatStorage", "DoubleStorage", "HalfStorage", "BFloat16Storage", "LongStorage",
                                   "IntStorage",   "ShortStorage",  "CharStorage", "ByteStorage",     "BoolStorage"};
  return names[static_cast<int>(d)];
}

inline float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = (h & 0x8000u) << 16, exp = (h >> 10) & 0x1f, man = h & 0x3ffu;
  std::uint32_t bits;
  if (exp == 0) {
    if (man == 0) {
      bits = sign;
    } else {  // subnormal: renormalise
      int e = -1;
      std::uint32_t m = man;
      do {
        ++e;
        m <<= 1;
      } while ((m & 0x400u) == 0);
      bits = sign | ((127 - 15 - e) << 23) | ((m & 0x3ffu) << 13);
    }
  } else if (exp == 31) {
    bits = sign | 0x7f800000u | (man << 13);
  } else {
    bits = sign | ((exp + 127 - 15) << 23) | (man << 13);
  }
  return std::bit_cast<float>(bits);
}

inline std::uint64_t load_le(const unsigned char* p, std::size_t n) {
  std::uint64_t v = 0;
  for (std::size_t b = n; b-- > 0;) v = (v << 8) | p[b];
  return v;
}

/// The legacy format's first pickle: torch/serialization.py MAGIC_NUMBER 0x1950a86a20f9469cfc6c, little-endian.
inline constexpr std::string_view legacy_magic{"\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19", 10};

}  // namespace torch_detail

/// One tensor of a torch file: its element type, shape and strides over a storage held by the file's bytes.
struct TorchTensor {
  TorchDtype dtype = TorchDtype::float32;
  Shape shape;
  std::vector<std::uint64_t> stride;
  std::uint64_t offset = 0;         ///< in elements, into the storage
  std::string_view storage;         ///< the storage's bytes (owned by the TorchFile)
  std::string location = "cpu";

  [[nodiscard]] std::size_t size() const { return element_count(shape); }
  /// Row-major without gaps (dimensions of size 1 may have any stride).
  [[nodiscard]] bool contiguous() const {
    std::uint64_t expected = 1;
    for (std::size_t d = shape.size(); d-- > 0;) {
      if (shape[d] != 1 && stride[d] != expected) return false;
      expected *= shape[d];
    }
    return true;
  }
  /// The values in row-major order, converted to T (float16 and bfloat16 widen exactly; integers convert).
  template <class T>
  [[nodiscard]] std::vector<T> values() const {
    const std::size_t n = size(), es = torch_dtype_size(dtype), rank = shape.size();
    std::vector<T> out(n);
    std::vector<std::size_t> index(rank, 0);
    const auto* base = reinterpret_cast<const unsigned char*>(storage.data());
    if constexpr (std::endian::native == std::endian::little && std::is_same_v<T, float>) {
      if (dtype == TorchDtype::float32 && contiguous()) {  // the usual case: the bytes as they are
        if (n > 0) std::memcpy(out.data(), base + offset * 4, n * 4);
        return out;
      }
    }
    for (std::size_t i = 0; i < n; ++i) {
      std::uint64_t at = offset;
      for (std::size_t d = 0; d < rank; ++d) at += index[d] * stride[d];
      const unsigned char* p = base + at * es;
      const std::uint64_t raw = torch_detail::load_le(p, es);
      double v = 0;
      switch (dtype) {
        case TorchDtype::float32: v = std::bit_cast<float>(static_cast<std::uint32_t>(raw)); break;
        case TorchDtype::float64: v = std::bit_cast<double>(raw); break;
        case TorchDtype::float16: v = torch_detail::half_to_float(static_cast<std::uint16_t>(raw)); break;
        case TorchDtype::bfloat16: v = std::bit_cast<float>(static_cast<std::uint32_t>(raw) << 16); break;
        case TorchDtype::int64: v = static_cast<double>(static_cast<std::int64_t>(raw)); break;
        case TorchDtype::int32: v = static_cast<std::int32_t>(static_cast<std::uint32_t>(raw)); break;
        case TorchDtype::int16: v = static_cast<std::int16_t>(static_cast<std::uint16_t>(raw)); break;
        case TorchDtype::int8: v = static_cast<std::int8_t>(static_cast<std::uint8_t>(raw)); break;
        case TorchDtype::uint8: case TorchDtype::boolean: v = static_cast<double>(raw); break;
      }
      if constexpr (std::is_same_v<T, float>) {  // float32 to float: the bits as they are
        out[i] = dtype == TorchDtype::float32 ? std::bit_cast<float>(static_cast<std::uint32_t>(raw))
                                              : static_cast<float>(v);
      } else {
        out[i] = static_cast<T>(v);
      }
      for (std::size_t d = rank; d-- > 0;) {
        if (++index[d] < shape[d]) break;
        index[d] = 0;
      }
    }
    return out;
  }
};

/// What a torch file holds: the state dict found in it and what else its top level has.
struct TorchFile {
  std::string format;  ///< "zip" or "legacy"
  /// The key of the top-level dict the state dict was under ("generator", "state_dict", "model"), or "" for a
  /// bare state dict.
  std::string state_dict_key;
  std::vector<std::pair<std::string, TorchTensor>> state_dict;  ///< in the file's order
  std::vector<std::string> other_keys;  ///< the other keys of a training checkpoint
  std::optional<std::int64_t> epoch, global_steps;
  std::shared_ptr<const std::string> bytes;  ///< the file, which the tensors view

  [[nodiscard]] const TorchTensor* find(std::string_view name) const {
    for (const auto& [n, t] : state_dict)
      if (n == name) return &t;
    return nullptr;
  }
};

namespace torch_detail {

/// The state dict of the unpickled root: a dict whose values are all tensors, or such a dict under one of the keys
/// training checkpoints use.
inline void take_state_dict(const PickleValue* root, TorchFile& out, const std::string& source,
                            const std::map<std::string, std::string_view>& storages, bool legacy) {
  if (root->kind != PickleValue::Kind::dict)
    throw format_error(source + ": the checkpoint holds " + pickle_kind_name(root->kind) + ", not a dict");
  const PickleValue* sd = root;
  for (const char* key : {"generator", "state_dict", "model"}) {
    const PickleValue* v = root->get(key);
    if (v && v->kind == PickleValue::Kind::dict) {
      sd = v;
      out.state_dict_key = key;
      break;
    }
  }
  if (!out.state_dict_key.empty()) {
    for (std::size_t i = 0; i < root->items.size(); i += 2) {
      const PickleValue* k = root->items[i];
      const std::string name = k->kind == PickleValue::Kind::string ? k->text : std::to_string(k->integer);
      if (name == out.state_dict_key) continue;
      out.other_keys.push_back(name);
      const PickleValue* v = root->items[i + 1];
      if (v->kind == PickleValue::Kind::integer && name == "epoch") out.epoch = v->integer;
      if (v->kind == PickleValue::Kind::integer && name == "global_steps") out.global_steps = v->integer;
    }
  }
  for (std::size_t i = 0; i < sd->items.size(); i += 2) {
    const PickleValue* k = sd->items[i];
    const PickleValue* v = sd->items[i + 1];
    if (k->kind != PickleValue::Kind::string)
      throw format_error(source + ": a state dict key that is not a string");
    if (v->kind != PickleValue::Kind::tensor) {
      if (out.state_dict_key.empty())
        throw format_error(source + ": neither a state dict (its entry '" + k->text + "' is " +
                           pickle_kind_name(v->kind) +
                           ", not a tensor) nor a training checkpoint with the state dict under 'generator', "
                           "'state_dict' or 'model'");
      throw format_error(source + ": the state dict under '" + out.state_dict_key + "' holds " +
                         pickle_kind_name(v->kind) + " at '" + k->text + "', not a tensor");
    }
    const PickledTensor& p = v->tensor;
    const auto dtype = dtype_of_storage(p.storage.type);
    if (!dtype) throw format_error(source + ": tensor '" + k->text + "' has the storage type " + p.storage.type);
    const auto it = storages.find(p.storage.key);
    if (it == storages.end())
      throw format_error(source + ": tensor '" + k->text + "' refers to storage '" + p.storage.key +
                         (legacy ? "', which the file does not hold" : "', which the archive has no record of"));
    TorchTensor t;
    t.dtype = *dtype;
    t.offset = p.offset;
    t.stride = p.stride;
    t.storage = it->second;
    t.location = p.storage.location;
    const std::size_t es = torch_dtype_size(*dtype);
    const std::uint64_t numel = t.storage.size() / es;
    if (t.storage.size() % es != 0 || numel < p.storage.numel)
      throw format_error(source + ": the storage of tensor '" + k->text + "' holds " +
                         std::to_string(t.storage.size()) + " bytes, not " + std::to_string(p.storage.numel) +
                         " values of " + torch_dtype_name(*dtype));
    // The last element the view reaches must lie inside the storage (no overflow: sizes and strides are checked
    // against the storage's element count one by one).
    std::uint64_t last = p.offset, count = 1;
    bool empty = false;
    for (std::size_t d = 0; d < p.size.size(); ++d) {
      if (p.size[d] == 0) empty = true;
      if (p.size[d] > numel + 1 || p.stride[d] > numel + 1)
        throw format_error(source + ": tensor '" + k->text + "' has a size or stride past its storage");
      t.shape.push_back(static_cast<std::size_t>(p.size[d]));
      if (p.size[d] > 0) last += (p.size[d] - 1) * p.stride[d];
      count = count * p.size[d];
      if (count > numel + 1 && !empty)
        throw format_error(source + ": tensor '" + k->text + "' has more values than its storage");
    }
    if (!empty && (p.offset >= numel || last >= numel))
      throw format_error(source + ": tensor '" + k->text + "' reaches past the end of its storage");
    out.state_dict.emplace_back(k->text, std::move(t));
  }
}

inline void require_little_endian(const PickleValue* info, const std::string& source) {
  const PickleValue* le = info->get("little_endian");
  if (!le || le->kind != PickleValue::Kind::boolean || !le->boolean)
    throw format_error(source + ": a legacy torch file written on a big-endian machine (not read)");
}

}  // namespace torch_detail

/// Parses the bytes of a torch.save file; `source` names it in errors.
inline TorchFile parse_torch_file(std::string bytes, std::string source) {
  TorchFile out;
  out.bytes = std::make_shared<const std::string>(std::move(bytes));
  const std::string_view data = *out.bytes;
  std::map<std::string, std::string_view> storages;
  if (data.size() >= 4 && data.substr(0, 4) == std::string_view("PK\x03\x04", 4)) {
    out.format = "zip";
    ZipReader zip(data, source);
    const ZipEntry* pkl = nullptr;
    std::string prefix;
    for (const auto& e : zip.entries()) {  // <archive name>/data.pkl, the name torch.save gives its file's stem
      const std::size_t slash = e.name.find('/');
      if (slash != std::string::npos && e.name.substr(slash + 1) == "data.pkl") {
        pkl = &e;
        prefix = e.name.substr(0, slash + 1);
        break;
      }
    }
    if (!pkl) throw format_error(source + ": a ZIP archive without data.pkl (not a torch.save file)");
    for (const auto& e : zip.entries())
      if (e.name.rfind(prefix + "data/", 0) == 0) storages.emplace(e.name.substr(prefix.size() + 5), zip.read(e));
    Unpickler u(zip.read(*pkl), source + " (data.pkl)");
    torch_detail::take_state_dict(u.load(), out, source, storages, false);
    return out;
  }
  if (data.size() >= 2 && static_cast<unsigned char>(data[0]) == 0x80) {
    out.format = "legacy";
    Unpickler u(data, source);
    const PickleValue* magic = u.load();
    if (magic->kind != PickleValue::Kind::big_integer || magic->text != torch_detail::legacy_magic)
      throw format_error(source + ": a pickle, but not a torch.save file (no torch magic number)");
    const PickleValue* version = u.load();
    if (version->kind != PickleValue::Kind::integer || version->integer != 1001)
      throw format_error(source + ": legacy torch file of protocol version " +
                         (version->kind == PickleValue::Kind::integer ? std::to_string(version->integer) : "?") +
                         " (1001 is read)");
    const PickleValue* info = u.load();
    if (info->kind != PickleValue::Kind::dict) throw format_error(source + ": bad system info in a legacy torch file");
    torch_detail::require_little_endian(info, source);
    // The object, then the storage keys, then the storages, whose types and sizes come from the persistent ids of
    // the object's pickle.
    const PickleValue* root = u.load();
    const PickleValue* keys = u.load();
    if (keys->kind != PickleValue::Kind::list) throw format_error(source + ": bad storage list in a legacy torch file");
    std::size_t at = u.pos();
    std::map<std::string, const PickledStorage*> known;
    for (const auto& st : u.storages()) known.emplace(st.key, &st);
    for (const PickleValue* k : keys->items) {
      if (k->kind != PickleValue::Kind::string) throw format_error(source + ": a storage key that is not a string");
      if (data.size() - at < 8) throw format_error(source + ": the file ends before storage '" + k->text + "' (truncated?)");
      const std::uint64_t numel = torch_detail::load_le(reinterpret_cast<const unsigned char*>(data.data() + at), 8);
      at += 8;
      const auto e = known.find(k->text);
      if (e == known.end()) throw format_error(source + ": the file lists storage '" + k->text + "', which no tensor uses");
      const auto dt = torch_detail::dtype_of_storage(e->second->type);
      if (!dt) throw format_error(source + ": storage '" + k->text + "' has the type " + e->second->type);
      const std::size_t es = torch_dtype_size(*dt);
      if (numel != e->second->numel)
        throw format_error(source + ": storage '" + k->text + "' holds " + std::to_string(numel) + " values, its tensors say " +
                           std::to_string(e->second->numel));
      if (numel > (data.size() - at) / es)
        throw format_error(source + ": storage '" + k->text + "' of " + std::to_string(numel) +
                           " values runs past the end of the file (truncated?)");
      storages.emplace(k->text, data.substr(at, static_cast<std::size_t>(numel * es)));
      at += static_cast<std::size_t>(numel * es);
    }
    torch_detail::take_state_dict(root, out, source, storages, true);
    return out;
  }
  throw format_error(source + ": not a PyTorch checkpoint (neither a ZIP archive nor a pickle)");
}

/// Reads a torch.save file (io_error when unreadable, format_error when it is not a state dict as above).
inline TorchFile read_torch_file(const std::filesystem::path& path) {
  return parse_torch_file(read_file(path), path.string());
}

/// A tensor to write: float32 values in row-major order.
struct TorchTensorOut {
  std::string name;
  Shape shape;
  std::vector<float> values;
};

/// The bytes of a torch.save file in the ZIP format holding {state_dict_key: OrderedDict(tensors), and `integers`}
/// (or the bare OrderedDict when `state_dict_key` is empty), each tensor contiguous float32 on the CPU.
inline std::string serialize_torch_file(const std::vector<TorchTensorOut>& tensors, const std::string& state_dict_key,
                                        const std::vector<std::pair<std::string, std::int64_t>>& integers = {}) {
  PickleWriter w;
  if (!state_dict_key.empty()) {
    w.empty_dict();
    w.mark();
    w.string(state_dict_key);
  }
  w.global("collections", "OrderedDict");
  w.empty_tuple();
  w.reduce();
  w.mark();
  for (std::size_t i = 0; i < tensors.size(); ++i) {
    const auto& t = tensors[i];
    if (element_count(t.shape) != t.values.size())
      throw shape_error("torch file: tensor '" + t.name + "' has " + std::to_string(t.values.size()) +
                        " values for shape " + shape_string(t.shape));
    w.string(t.name);
    w.global("torch._utils", "_rebuild_tensor_v2");
    w.mark();
    w.mark();  // the persistent id
    w.string("storage");
    w.global("torch", "FloatStorage");
    w.string(std::to_string(i));
    w.string("cpu");
    w.integer(static_cast<std::int64_t>(t.values.size()));
    w.tuple();
    w.persistent_id();
    w.integer(0);
    w.mark();
    for (std::size_t d : t.shape) w.integer(static_cast<std::int64_t>(d));
    w.tuple();
    w.mark();
    std::size_t stride = 1;
    std::vector<std::size_t> strides(t.shape.size());
    for (std::size_t d = t.shape.size(); d-- > 0;) {
      strides[d] = stride;
      stride *= t.shape[d];
    }
    for (std::size_t s : strides) w.integer(static_cast<std::int64_t>(s));
    w.tuple();
    w.boolean(false);
    w.global("collections", "OrderedDict");
    w.empty_tuple();
    w.reduce();
    w.tuple();
    w.reduce();
  }
  w.setitems();
  if (!state_dict_key.empty()) {
    for (const auto& [key, value] : integers) {
      w.string(key);
      w.integer(value);
    }
    w.setitems();
  }
  ZipWriter zip;
  zip.add("archive/data.pkl", w.finish());
  for (std::size_t i = 0; i < tensors.size(); ++i) {
    std::string bytes(tensors[i].values.size() * 4, '\0');
    if constexpr (std::endian::native == std::endian::little) {
      if (!bytes.empty()) std::memcpy(bytes.data(), tensors[i].values.data(), bytes.size());
    } else {
      for (std::size_t k = 0; k < tensors[i].values.size(); ++k) {
        const auto u = std::bit_cast<std::uint32_t>(tensors[i].values[k]);
        for (int b = 0; b < 4; ++b) bytes[4 * k + b] = static_cast<char>((u >> (8 * b)) & 0xff);
      }
    }
    zip.add("archive/data/" + std::to_string(i), bytes);
  }
  zip.add("archive/version", "3\n");
  return zip.finish();
}

/// Writes it atomically.
inline void write_torch_file(const std::filesystem::path& path, const std::vector<TorchTensorOut>& tensors,
                             const std::string& state_dict_key,
                             const std::vector<std::pair<std::string, std::int64_t>>& integers = {}) {
  write_file_atomically(path, serialize_torch_file(tensors, state_dict_key, integers));
}

}  // namespace freemo::io
