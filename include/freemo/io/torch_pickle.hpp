// The part of Python's pickle protocol (protocols 2 to 5, Lib/pickletools.py) that torch.save writes for a state
// dict and its training checkpoint: dicts, OrderedDicts, lists, tuples, strings, numbers, booleans, None, and
// tensors (`torch._utils._rebuild_tensor_v2` over a storage named by a persistent id, torch/serialization.py
// `persistent_id`). Reading builds a tree of plain values and never runs code: a reference to any other Python
// object (a class, a function, a numpy scalar) is a format_error naming it. The writer emits the same subset at
// protocol 2, the protocol torch.save uses by default.
#pragma once

#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <deque>
#include <string>
#include <string_view>
#include <unordered_map>
#include <unordered_set>
#include <vector>

#include "freemo/core/error.hpp"

namespace freemo::io {

/// A storage a tensor views: the persistent id ('storage', torch.<Type>Storage, key, location, numel[, view]).
struct PickledStorage {
  std::string type;      ///< "FloatStorage", "DoubleStorage", "HalfStorage", "BFloat16Storage", "LongStorage", ...
  std::string key;       ///< the record data/<key> (ZIP format) or the key in the storage list (legacy format)
  std::string location;  ///< "cpu", "cuda:0", ...
  std::uint64_t numel = 0;
};

/// A tensor: `_rebuild_tensor_v2(storage, storage_offset, size, stride, requires_grad, backward_hooks)`.
struct PickledTensor {
  PickledStorage storage;
  std::uint64_t offset = 0;
  std::vector<std::uint64_t> size, stride;
};

/// One value of an unpickled tree. Containers hold pointers into the Unpickler's arena (pickle's memo can make one
/// object appear in several places, as in Python).
struct PickleValue {
  enum class Kind { none, boolean, integer, big_integer, real, string, bytes, list, tuple, dict, global, storage, tensor };
  Kind kind = Kind::none;
  bool boolean = false;
  std::int64_t integer = 0;
  double real = 0;
  std::string text;  ///< string, bytes; the little-endian bytes of a big_integer; "module.name" of a global
  std::vector<const PickleValue*> items;  ///< list and tuple elements; a dict's keys and values, alternating
  PickledTensor tensor;  ///< a tensor; a storage (tensor.storage only)

  [[nodiscard]] bool is_string(std::string_view s) const { return kind == Kind::string && text == s; }
  /// The value of `key` in a dict with string keys, or null.
  [[nodiscard]] const PickleValue* get(std::string_view key) const {
    if (kind != Kind::dict) return nullptr;
    for (std::size_t i = 0; i + 1 < items.size(); i += 2)
      if (items[i]->is_string(key)) return items[i + 1];
    return nullptr;
  }
};

/// A name for a value's kind in messages.
inline const char* pickle_kind_name(PickleValue::Kind k) {
  using K = PickleValue::Kind;
  switch (k) {
    case K::none: return "None";
    case K::boolean: return "a bool";
    case K::integer: case K::big_integer: return "an int";
    case K::real: return "a float";
    case K::string: return "a str";
    case K::bytes: return "bytes";
    case K::list: return "a list";
    case K::tuple: return "a tuple";
    case K::dict: return "a dict";
    case K::global: return "a Python class or function";
    case K::storage: return "a storage";
    case K::tensor: return "a tensor";
  }
  return "?";
}

/// Reads one pickle from `data` (which may continue past it: the legacy torch format holds several in a row).
class Unpickler {
 public:
  /// Values one pickle may hold at most: far above a state dict's (about 20 per tensor), far below what would
  /// exhaust memory.
  static constexpr std::size_t max_values = std::size_t{1} << 20;

  Unpickler(std::string_view data, std::string source) : data_(data), source_(std::move(source)) {}

  /// The next pickle's value, read from `pos()`; the tree lives as long as this Unpickler.
  const PickleValue* load() {
    stack_.clear();
    marks_.clear();
    memo_.clear();
    dict_keys_.clear();
    for (;;) {
      const std::size_t at = pos_;
      const auto op = static_cast<unsigned char>(byte());
      switch (op) {
        case 0x80: {  // PROTO
          const int proto = static_cast<unsigned char>(byte());
          if (proto > 5) fail(at, "pickle protocol " + std::to_string(proto) + " (at most 5 is read)");
          break;
        }
        case 0x95: (void)uint(8); break;  // FRAME: the frame's length, then its opcodes
        case '.': {                        // STOP
          if (stack_.size() != 1 || !marks_.empty()) fail(at, "the pickle ends with a malformed stack");
          return stack_.back();
        }
        case '(': marks_.push_back(stack_.size()); break;  // MARK
        case '0': pop(at); break;                           // POP
        case '1': (void)pop_mark(at); break;                // POP_MARK
        case '2': push(top(at)); break;                     // DUP
        case 'N': push(make(PickleValue::Kind::none)); break;
        case 0x88: case 0x89: {  // NEWTRUE, NEWFALSE
          PickleValue* v = make(PickleValue::Kind::boolean);
          v->boolean = op == 0x88;
          push(v);
          break;
        }
        case 'K': push_int(static_cast<std::int64_t>(uint(1))); break;  // BININT1
        case 'M': push_int(static_cast<std::int64_t>(uint(2))); break;  // BININT2
        case 'J': push_int(static_cast<std::int32_t>(static_cast<std::uint32_t>(uint(4)))); break;  // BININT
        case 0x8a: push_long(at, uint(1)); break;                     // LONG1
        case 0x8b: push_long(at, uint(4)); break;                     // LONG4
        case 'G': {                                                   // BINFLOAT: big-endian double
          std::uint64_t bits = 0;
          for (int i = 0; i < 8; ++i) bits = (bits << 8) | static_cast<unsigned char>(byte());
          PickleValue* v = make(PickleValue::Kind::real);
          v->real = std::bit_cast<double>(bits);
          push(v);
          break;
        }
        case 'X': push_text(PickleValue::Kind::string, uint(4)); break;    // BINUNICODE
        case 0x8c: push_text(PickleValue::Kind::string, uint(1)); break;   // SHORT_BINUNICODE
        case 0x8d: push_text(PickleValue::Kind::string, uint(8)); break;   // BINUNICODE8
        case 'T': push_text(PickleValue::Kind::string, uint(4)); break;    // BINSTRING (Python 2 str)
        case 'U': push_text(PickleValue::Kind::string, uint(1)); break;    // SHORT_BINSTRING
        case 'B': push_text(PickleValue::Kind::bytes, uint(4)); break;     // BINBYTES
        case 'C': push_text(PickleValue::Kind::bytes, uint(1)); break;     // SHORT_BINBYTES
        case 0x8e: push_text(PickleValue::Kind::bytes, uint(8)); break;    // BINBYTES8
        case ']': push(make(PickleValue::Kind::list)); break;              // EMPTY_LIST
        case '}': push(make(PickleValue::Kind::dict)); break;              // EMPTY_DICT
        case ')': push(make(PickleValue::Kind::tuple)); break;             // EMPTY_TUPLE
        case 't': {                                                        // TUPLE
          PickleValue* v = make(PickleValue::Kind::tuple);
          v->items = pop_mark(at);
          push(v);
          break;
        }
        case 0x85: case 0x86: case 0x87: {  // TUPLE1, TUPLE2, TUPLE3
          const std::size_t n = op - 0x84u;
          if (stack_.size() < n + floor()) fail(at, "a tuple of " + std::to_string(n) + " items on a shorter stack");
          PickleValue* v = make(PickleValue::Kind::tuple);
          v->items.assign(stack_.end() - static_cast<std::ptrdiff_t>(n), stack_.end());
          stack_.resize(stack_.size() - n);
          push(v);
          break;
        }
        case 'a': {  // APPEND
          const PickleValue* item = pop(at);
          mutable_top(at, PickleValue::Kind::list)->items.push_back(item);
          break;
        }
        case 'e': {  // APPENDS
          std::vector<const PickleValue*> items = pop_mark(at);
          auto& dst = mutable_top(at, PickleValue::Kind::list)->items;
          dst.insert(dst.end(), items.begin(), items.end());
          break;
        }
        case 's': {  // SETITEM
          const PickleValue* value = pop(at);
          const PickleValue* key = pop(at);
          set_item(at, mutable_top(at, PickleValue::Kind::dict), key, value);
          break;
        }
        case 'u': {  // SETITEMS
          std::vector<const PickleValue*> kv = pop_mark(at);
          if (kv.size() % 2) fail(at, "SETITEMS with an odd number of items");
          PickleValue* d = mutable_top(at, PickleValue::Kind::dict);
          for (std::size_t i = 0; i < kv.size(); i += 2) set_item(at, d, kv[i], kv[i + 1]);
          break;
        }
        case 'q': memo_put(uint(1)); break;  // BINPUT
        case 'r': memo_put(uint(4)); break;  // LONG_BINPUT
        case 0x94: memo_put(memo_.size()); break;  // MEMOIZE
        case 'h': push(memo_get(at, uint(1))); break;  // BINGET
        case 'j': push(memo_get(at, uint(4))); break;  // LONG_BINGET
        case 'c': {                                    // GLOBAL "module\nname\n"
          std::string module = line(at), name = line(at);
          push_global(at, module + "." + name);
          break;
        }
        case 0x93: {  // STACK_GLOBAL
          const PickleValue* name = pop(at);
          const PickleValue* module = pop(at);
          if (module->kind != PickleValue::Kind::string || name->kind != PickleValue::Kind::string)
            fail(at, "STACK_GLOBAL of non-strings");
          push_global(at, module->text + "." + name->text);
          break;
        }
        case 'R': {  // REDUCE
          const PickleValue* args = pop(at);
          const PickleValue* callable = pop(at);
          push(reduce(at, callable, args));
          break;
        }
        case 0x81: {  // NEWOBJ: cls.__new__(cls, *args); only OrderedDict
          const PickleValue* args = pop(at);
          const PickleValue* cls = pop(at);
          push(reduce(at, cls, args));
          break;
        }
        case 'b': {  // BUILD: the state of the object below; an OrderedDict's attributes (state_dict's _metadata)
          const PickleValue* state = pop(at);
          const PickleValue* obj = top(at);
          if (obj->kind != PickleValue::Kind::dict && obj->kind != PickleValue::Kind::tensor)
            fail(at, "BUILD on " + std::string(pickle_kind_name(obj->kind)));
          (void)state;
          break;
        }
        case 'Q': {  // BINPERSID: a storage
          const PickleValue* pid = pop(at);
          push(storage(at, pid));
          break;
        }
        default: fail(at, "opcode 0x" + hex(op) + " is not part of what torch.save writes for tensors and dicts");
      }
    }
  }

  [[nodiscard]] std::size_t pos() const { return pos_; }
  /// Every storage the pickles read so far named, in their order.
  [[nodiscard]] const std::vector<PickledStorage>& storages() const { return storages_; }

 private:
  [[noreturn]] void fail(std::size_t at, const std::string& what) const {
    throw format_error(source_ + ": bad pickle at byte " + std::to_string(at) + ": " + what);
  }
  static std::string hex(unsigned v) {
    const char* d = "0123456789abcdef";
    return {d[(v >> 4) & 15], d[v & 15]};
  }
  char byte() {
    if (pos_ >= data_.size()) fail(pos_, "the data ends inside the pickle (truncated?)");
    return data_[pos_++];
  }
  std::uint64_t uint(int bytes) {
    if (data_.size() - pos_ < static_cast<std::size_t>(bytes)) fail(pos_, "the data ends inside the pickle (truncated?)");
    std::uint64_t v = 0;
    for (int b = bytes; b-- > 0;) v = (v << 8) | static_cast<unsigned char>(data_[pos_ + b]);
    pos_ += static_cast<std::size_t>(bytes);
    return v;
  }
  std::string_view take(std::size_t at, std::uint64_t n) {
    if (n > data_.size() - pos_) fail(at, "a value of " + std::to_string(n) + " bytes runs past the end (truncated?)");
    const std::string_view s = data_.substr(pos_, static_cast<std::size_t>(n));
    pos_ += static_cast<std::size_t>(n);
    return s;
  }
  std::string line(std::size_t at) {
    const std::size_t nl = data_.find('\n', pos_);
    if (nl == std::string_view::npos || nl - pos_ > 256) fail(at, "a GLOBAL without its name");
    std::string s(data_.substr(pos_, nl - pos_));
    pos_ = nl + 1;
    return s;
  }
  PickleValue* make(PickleValue::Kind k) {
    if (arena_.size() >= max_values)
      fail(pos_, "more than " + std::to_string(max_values) + " values (not a state dict)");
    arena_.emplace_back();
    arena_.back().kind = k;
    return &arena_.back();
  }
  void push(const PickleValue* v) { stack_.push_back(v); }
  [[nodiscard]] std::size_t floor() const { return marks_.empty() ? 0 : marks_.back(); }
  const PickleValue* pop(std::size_t at) {
    if (stack_.size() <= floor()) fail(at, "an opcode needs a value the stack does not hold");
    const PickleValue* v = stack_.back();
    stack_.pop_back();
    return v;
  }
  const PickleValue* top(std::size_t at) const {
    if (stack_.size() <= floor()) fail(at, "an opcode needs a value the stack does not hold");
    return stack_.back();
  }
  /// The top of the stack as a container to fill: it was made by this unpickler, so it is safe to change.
  PickleValue* mutable_top(std::size_t at, PickleValue::Kind k) {
    const PickleValue* v = top(at);
    if (v->kind != k)
      fail(at, std::string("adding items to ") + pickle_kind_name(v->kind) + ", not " + pickle_kind_name(k));
    return const_cast<PickleValue*>(v);
  }
  std::vector<const PickleValue*> pop_mark(std::size_t at) {
    if (marks_.empty()) fail(at, "an opcode needs a MARK the stack does not hold");
    const std::size_t m = marks_.back();
    marks_.pop_back();
    std::vector<const PickleValue*> items(stack_.begin() + static_cast<std::ptrdiff_t>(m), stack_.end());
    stack_.resize(m);
    return items;
  }
  void set_item(std::size_t at, PickleValue* d, const PickleValue* key, const PickleValue* value) {
    if (key->kind != PickleValue::Kind::string && key->kind != PickleValue::Kind::integer)
      fail(at, std::string("a dict key that is ") + pickle_kind_name(key->kind));
    // A key twice (which a pickled dict never holds) is refused; the index keeps this linear in the dict's size.
    auto& keys = dict_keys_[d];
    const std::string id = key->kind == PickleValue::Kind::string ? "s" + key->text : "i" + std::to_string(key->integer);
    if (!keys.insert(id).second) fail(at, "a dict with the key '" + id.substr(1) + "' twice");
    d->items.push_back(key);
    d->items.push_back(value);
  }
  void memo_put(std::uint64_t index) {
    if (stack_.empty()) fail(pos_, "memoizing an empty stack");
    memo_[index] = stack_.back();
  }
  const PickleValue* memo_get(std::size_t at, std::uint64_t index) {
    const auto it = memo_.find(index);
    if (it == memo_.end()) fail(at, "a reference to memo entry " + std::to_string(index) + ", which was never stored");
    return it->second;
  }
  void push_int(std::int64_t v) {
    PickleValue* p = make(PickleValue::Kind::integer);
    p->integer = v;
    push(p);
  }
  void push_long(std::size_t at, std::uint64_t n) {
    const std::string_view b = take(at, n);
    if (n <= 8) {
      std::uint64_t v = 0;
      for (std::size_t i = n; i-- > 0;) v = (v << 8) | static_cast<unsigned char>(b[i]);
      if (n > 0 && n < 8 && (static_cast<unsigned char>(b[n - 1]) & 0x80)) v |= ~std::uint64_t{0} << (8 * n);
      push_int(static_cast<std::int64_t>(v));
      return;
    }
    PickleValue* p = make(PickleValue::Kind::big_integer);
    p->text.assign(b);
    push(p);
  }
  void push_text(PickleValue::Kind k, std::uint64_t n) {
    const std::size_t at = pos_;
    PickleValue* p = make(k);
    p->text.assign(take(at, n));
    push(p);
  }
  static bool known_global(std::string_view name) {
    static constexpr std::string_view allowed[] = {
        "collections.OrderedDict", "torch._utils._rebuild_tensor_v2", "torch._utils._rebuild_parameter",
        "torch.FloatStorage", "torch.DoubleStorage", "torch.HalfStorage", "torch.BFloat16Storage",
        "torch.LongStorage", "torch.IntStorage", "torch.ShortStorage", "torch.CharStorage", "torch.ByteStorage",
        "torch.BoolStorage"};
    for (auto a : allowed)
      if (a == name) return true;
    return false;
  }
  void push_global(std::size_t at, const std::string& name) {
    if (!known_global(name))
      fail(at, "it refers to the Python object '" + name +
                   "'; only tensors, dicts, lists, tuples, strings and numbers are read (no code is run)");
    PickleValue* p = make(PickleValue::Kind::global);
    p->text = name;
    push(p);
  }
  std::uint64_t count(std::size_t at, const PickleValue* v, const char* what) const {
    if (v->kind != PickleValue::Kind::integer || v->integer < 0)
      fail(at, std::string("a tensor's ") + what + " is " + pickle_kind_name(v->kind) + ", not a count");
    return static_cast<std::uint64_t>(v->integer);
  }
  const PickleValue* reduce(std::size_t at, const PickleValue* callable, const PickleValue* args) {
    if (callable->kind != PickleValue::Kind::global) fail(at, "a call of something that is not a class or function");
    if (args->kind != PickleValue::Kind::tuple) fail(at, "a call whose arguments are not a tuple");
    const auto& a = args->items;
    if (callable->text == "collections.OrderedDict") {
      if (!a.empty()) fail(at, "OrderedDict called with arguments");
      return make(PickleValue::Kind::dict);
    }
    if (callable->text == "torch._utils._rebuild_parameter") {  // (data, requires_grad, backward_hooks)
      if (a.size() < 1 || a[0]->kind != PickleValue::Kind::tensor) fail(at, "_rebuild_parameter without a tensor");
      return a[0];
    }
    if (callable->text == "torch._utils._rebuild_tensor_v2") {
      // (storage, storage_offset, size, stride, requires_grad, backward_hooks[, metadata])
      if (a.size() < 4 || a.size() > 7) fail(at, "_rebuild_tensor_v2 with " + std::to_string(a.size()) + " arguments");
      if (a[0]->kind != PickleValue::Kind::storage) fail(at, "_rebuild_tensor_v2 of something that is not a storage");
      PickleValue* t = make(PickleValue::Kind::tensor);
      t->tensor.storage = a[0]->tensor.storage;
      t->tensor.offset = count(at, a[1], "storage offset");
      if (a[2]->kind != PickleValue::Kind::tuple || a[3]->kind != PickleValue::Kind::tuple ||
          a[2]->items.size() != a[3]->items.size())
        fail(at, "a tensor's size and stride are not tuples of one length");
      if (a[2]->items.size() > 16) fail(at, "a tensor of more than 16 dimensions");
      for (std::size_t d = 0; d < a[2]->items.size(); ++d) {
        t->tensor.size.push_back(count(at, a[2]->items[d], "size"));
        t->tensor.stride.push_back(count(at, a[3]->items[d], "stride"));
      }
      return t;
    }
    fail(at, "a call of '" + callable->text + "', which builds no tensor or dict");
  }
  /// The storage a persistent id names.
  const PickleValue* storage(std::size_t at, const PickleValue* pid) {
    const auto& a = pid->items;
    if (pid->kind != PickleValue::Kind::tuple || a.size() < 5 || a.size() > 6 || !a[0]->is_string("storage"))
      fail(at, "a persistent id that is not a storage ('storage', type, key, location, size)");
    if (a[1]->kind != PickleValue::Kind::global || a[1]->text.rfind("torch.", 0) != 0 ||
        a[1]->text.find("Storage") == std::string::npos)
      fail(at, "a storage without its torch storage type");
    if (a[2]->kind != PickleValue::Kind::string || a[3]->kind != PickleValue::Kind::string)
      fail(at, "a storage whose key or location is not a string");
    if (a.size() == 6 && a[5]->kind != PickleValue::Kind::none)
      fail(at, "a view into a shared storage (legacy view_metadata), which is not read");
    PickleValue* s = make(PickleValue::Kind::storage);
    s->tensor.storage.type = a[1]->text.substr(6);
    s->tensor.storage.key = a[2]->text;
    s->tensor.storage.location = a[3]->text;
    s->tensor.storage.numel = count(at, a[4], "storage size");
    storages_.push_back(s->tensor.storage);
    return s;
  }

  std::string_view data_;
  std::string source_;
  std::size_t pos_ = 0;
  std::deque<PickleValue> arena_;
  std::vector<const PickleValue*> stack_;
  std::vector<std::size_t> marks_;
  std::unordered_map<std::uint64_t, const PickleValue*> memo_;
  std::vector<PickledStorage> storages_;
  std::unordered_map<const PickleValue*, std::unordered_set<std::string>> dict_keys_;
};

/// Emits pickle opcodes at protocol 2 (the caller composes them; see torch_file.hpp's writer).
class PickleWriter {
 public:
  PickleWriter() { out_ += "\x80\x02"; }
  void mark() { out_ += '('; }
  void empty_dict() { out_ += '}'; }
  void empty_tuple() { out_ += ')'; }
  void tuple() { out_ += 't'; }
  void setitems() { out_ += 'u'; }
  void reduce() { out_ += 'R'; }
  void persistent_id() { out_ += 'Q'; }
  void none() { out_ += 'N'; }
  void boolean(bool b) { out_ += b ? '\x88' : '\x89'; }
  void integer(std::int64_t v) {
    if (v >= 0 && v < 256) {
      out_ += 'K';
      put(static_cast<std::uint64_t>(v), 1);
    } else if (v >= INT32_MIN && v <= INT32_MAX) {
      out_ += 'J';
      put(static_cast<std::uint32_t>(static_cast<std::int32_t>(v)), 4);
    } else {
      out_ += '\x8a';
      out_ += '\x08';
      put(static_cast<std::uint64_t>(v), 8);
    }
  }
  void string(std::string_view s) {
    out_ += 'X';
    put(s.size(), 4);
    out_ += s;
  }
  void global(std::string_view module, std::string_view name) {
    out_ += 'c';
    out_ += module;
    out_ += '\n';
    out_ += name;
    out_ += '\n';
  }
  [[nodiscard]] std::string finish() {
    out_ += '.';
    return std::move(out_);
  }

 private:
  void put(std::uint64_t v, int bytes) {
    for (int b = 0; b < bytes; ++b) out_ += static_cast<char>((v >> (8 * b)) & 0xff);
  }
  std::string out_;
};

}  // namespace freemo::io
